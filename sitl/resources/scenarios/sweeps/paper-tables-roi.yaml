name: paper-tables-roi
description: >-
  Tables 1 and 2 of Tsapparellas et al. (2024), the edge stages alone: the same 20 runs as
  paper-tables, but the runway RoI each frame is the ground-truth polygon (what a perfect SURF
  homography would give) instead of the pipeline's SURF + homography + CSRT, so the scores measure
  Canny against Structured Forests, Hough and the Kalman filter, as the paper's tables compare them.
base: ../paper-base.yaml
mode: grid
fixed:
  runway: "05"
  vision.roi_source: truth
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
  - name: realistic-camera
    set: {camera.k1: -0.12, camera.k2: 0.03, camera.noise_sigma: 6, camera.motion_blur: true,
          weather.visibility_m: 6000, weather.overcast: 0.5}
axes:
  airport: [EGFD, EGHF]
  vision.edges: [canny, sf]
