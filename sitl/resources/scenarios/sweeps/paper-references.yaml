name: paper-references
description: >-
  Figures 6 and 7 of Tsapparellas et al. (2024): processing time and sideline accuracy against the
  number of reference images in the bank (1-20), clear weather, Structured Forests edges, at
  EGFD 17 and EGHF 05. 18 closed-loop runs.
base: ../paper-base.yaml
mode: grid
cases:
  - {name: egfd-17, group: clear, set: {airport: EGFD, runway: "17"}}
  - {name: eghf-05, group: clear, set: {airport: EGHF, runway: "05"}}
axes:
  vision.references: [1, 2, 4, 6, 8, 10, 12, 15, 20]
