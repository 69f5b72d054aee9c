name: paper-base
description: >-
  Base of the paper reproductions (scenarios/sweeps/paper-*.yaml): a 6 deg approach from 1.5 km,
  nose camera 640x360 at 10 frames/s, vision in the seat from the start; the sweeps vary the rest.
seed: 1
airport: EGFD
runway: "17"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
approach: {glideslope_deg: 6.0, start_distance_m: 1500}
camera: {width_px: 640, height_px: 360, fps: 10}
vision: {enabled: true, start_distance_m: 1500, edges: sf}
expect: {outcome: any}
