name: cl-clear-6deg
description: Closed loop, vision in the seat - clear weather, 6 deg, nose camera; LAND and touch down in the zone.
seed: 1
airport: EGFD
runway: "17"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
approach: {glideslope_deg: 6.0, start_distance_m: 1500}
camera: {width_px: 640, height_px: 360, fps: 10}
vision: {enabled: true, start_distance_m: 1500}
expect: {outcome: landed, decision: land, touchdown: {}, max_sink_rate_m_s: 3.0}
