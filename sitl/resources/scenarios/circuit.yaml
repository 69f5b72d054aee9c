name: circuit
description: ArduPlane-style circuit at Llanbedr (EGFD) 17 - takeoff, climb-out, loiter, downwind, DO_LAND_START, land.
seed: 3
airport: EGFD
runway: "17"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
mission: ../missions/egfd-17-circuit.waypoints
approach:
  glideslope_deg: 6.0
limits:
  max_sim_time_s: 900
expect:
  outcome: landed
  touchdown: {}
  max_sink_rate_m_s: 3.0
