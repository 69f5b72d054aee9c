name: cl-dense-fog
description: Closed loop - 150 m visibility, below the slant range at the decision height; ABORT and go around.
seed: 1
airport: EGFD
runway: "17"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
approach: {glideslope_deg: 6.0, start_distance_m: 1500}
camera: {width_px: 640, height_px: 360, fps: 10}
weather: {visibility_m: 150}
vision: {enabled: true, start_distance_m: 1500}
expect: {outcome: go-around, decision: abort}
