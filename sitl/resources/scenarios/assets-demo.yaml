name: assets-demo
description: Llanbedr (EGFD) 17 with mesh assets from the scenario - a control tower (OBJ) left and right of the runway.
seed: 1
airport: EGFD
runway: "17"
approach:
  glideslope_deg: 6.0
  start_distance_m: 3000
scene:
  water: "off"  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
  assets:
    # written by scenes/assets/make_tower.py: +Y up, metres, base centred on the origin. Paths resolve
    # like `mission`: absolute, from the working directory, beside this file, or from the project root.
    - path: ../assets/control_tower.obj
      along_m: 420
      cross_m: -75
      heading_deg: 0
    - path: ../assets/control_tower.obj
      along_m: 900
      cross_m: 70
      heading_deg: 35
      scale: 1.3
      colour_rgb: [0.45, 0.12, 0.08]
expect:
  outcome: landed
  touchdown: {}
  max_sink_rate_m_s: 3.0
