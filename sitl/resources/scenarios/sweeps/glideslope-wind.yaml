name: glideslope-wind
description: Flight core over glideslope 4-10 deg, crosswind 0-15 kt and turbulence, 3 seeds (72 runs).
base: ../flight-only.yaml
mode: grid
axes:
  approach.glideslope_deg: [4, 6, 8, 10]
  wind.crosswind_kt: [0, 10, 15]
  wind.turbulence: [none, light]
  seed: [1, 2, 3]
