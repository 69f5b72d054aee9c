name: cl-belly-4deg
description: Closed loop - 4 deg with a belly camera (no airframe in view); LAND.
seed: 1
airport: EGFD
runway: "17"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
approach: {glideslope_deg: 4.0, start_distance_m: 1500}
camera: {mount: belly, pitch_deg: -10, width_px: 640, height_px: 360, fps: 10}
vision: {enabled: true, start_distance_m: 1500}
expect: {outcome: landed, decision: land, touchdown: {}, max_sink_rate_m_s: 3.0}
