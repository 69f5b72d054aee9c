name: lowi-valley
description: Terrain - Innsbruck (LOWI) 26 in a made-up Inn valley (ridges 1,500 m above the runway at 5 km; tools/make_valley_dem.py), 6 deg approach from 6 km, scripted go-around at 100 m, climbing to 700 m along the valley; the terrain clearance is reported and required.
seed: 1
airport: LOWI
runway: "26"
approach:
  glideslope_deg: 6.0
  start_distance_m: 6000
  go_around_at_height_m: 100
  missed_approach_height_m: 700
scene:
  elevation: ../terrain/lowi-valley.tif   # resolved beside this file, else the packaged copy
  water: "off"                            # inland: no sea within reach
  terrain_radius_m: 15000
expect:
  outcome: go-around
  min_terrain_clearance_m: 30
