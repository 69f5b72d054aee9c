name: paper-tables-robust-sf
description: >-
  The paper-tables sweep (the pipeline's own RoI: SURF + homography + CSRT) with the RoI stage's
  options for poor visibility switched on: CLAHE before features, reference banks rendered in
  clear weather, 1.2 km fog, at night and in rain, and the runway-light pattern as a fallback at
  night (docs/vision-real-world.md). Same 20 runs, so each class compares with paper-tables.
base: ../paper-base.yaml  # found in the package when not beside this file
mode: grid
fixed:
  runway: "05"
  vision.contrast: clahe
  vision.bank_conditions: [clear, fog, night, rain]
  vision.lights: true
cases:
  - {name: clear, set: {}}
  - name: fog-crosswind
    set: {weather.visibility_m: 1200, wind.crosswind_kt: 10, wind.turbulence: light}
  - name: low-sun
    group: adverse-lighting
    set: {weather.sun_elevation_deg: 4, weather.sun_azimuth_deg: 50}
  - name: night
    group: adverse-lighting
    set: {weather.night: true}
axes:
  airport: [EGFD, EGHF]
  vision.edges: [sf]
