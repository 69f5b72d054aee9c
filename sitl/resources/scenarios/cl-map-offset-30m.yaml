name: cl-map-offset-30m
description: Closed loop - the autopilot believes the runway 30 m to the right; vision sees the offset and aborts.
seed: 1
airport: EGFD
runway: "17"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
approach: {glideslope_deg: 6.0, start_distance_m: 1500, map_offset: {lateral_m: 30}}
camera: {width_px: 640, height_px: 360, fps: 10}
vision: {enabled: true, start_distance_m: 1500}
expect: {outcome: go-around, decision: abort}
