name: paper-pitch
description: >-
  The paper's pitch finding (Tsapparellas et al. 2024: the nose camera is unreliable below a 6 deg
  glideslope): detection and accuracy against glideslope 4-10 deg for a nose camera and for a
  belly camera (pitched 10 deg down, no airframe in view), clear weather, Structured Forests edges,
  EGFD 17. 14 closed-loop runs.
base: ../paper-base.yaml
mode: grid
cases:
  - {name: nose, set: {camera.mount: nose}}
  - {name: belly, set: {camera.mount: belly, camera.pitch_deg: -10}}
axes:
  approach.glideslope_deg: [4, 5, 6, 7, 8, 9, 10]
