name: cl-parallel-map-error
description: Closed loop - KSEA 16L with a map error of the parallel spacing (16C lies 226 m to the right); the module sees 16C straight ahead and aborts, wrong runway.
seed: 1
airport: KSEA
runway: "16L"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
approach: {glideslope_deg: 6.0, start_distance_m: 1500, map_offset: {lateral_m: 226}}
camera: {width_px: 640, height_px: 360, fps: 10}
vision: {enabled: true, start_distance_m: 1500}
expect: {outcome: go-around, decision: abort}
