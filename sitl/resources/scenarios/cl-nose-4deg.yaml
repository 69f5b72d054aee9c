name: cl-nose-4deg
description: Closed loop - 4 deg with the nose camera; lands only if the runway is really seen, else goes around.
seed: 1
airport: EGFD
runway: "17"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
approach: {glideslope_deg: 4.0, start_distance_m: 1500}
camera: {mount: nose, width_px: 640, height_px: 360, fps: 10}
vision: {enabled: true, start_distance_m: 1500}
expect: {outcome: any}
