name: default
description: The main job - closed loop at Llanbedr (EGFD) 17, 6 deg, clear weather - nose camera, SURF + CSRT + Structured Forests vision deciding LAND at the decision height, then touchdown.
seed: 1
airport: EGFD
runway: "17"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
approach: {glideslope_deg: 6.0, start_distance_m: 1800}
camera: {width_px: 640, height_px: 360, fps: 15}
vision: {enabled: true, edges: sf, start_distance_m: 1800}
expect: {outcome: landed, decision: land, touchdown: {}, max_sink_rate_m_s: 3.0}
