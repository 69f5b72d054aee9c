name: paper-tables
description: >-
  Tables 1 and 2 of Tsapparellas et al. (2024): sideline accuracy and F1 of Canny and Structured
  Forests over four scenario classes - clear weather, fog and crosswind, adverse lighting (low sun
  ahead, and night with the runway lights on) and a realistic camera (sensor noise, lens
  distortion, motion blur, haze) in place of the paper's real flight videos - at two airports
  (EGFD 05, in the Structured Forests training set, and EGHF 05, held out of it). 20 closed-loop
  runs, about 8,000 camera frames per edge detector.
base: ../paper-base.yaml
mode: grid
fixed:
  runway: "05"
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
