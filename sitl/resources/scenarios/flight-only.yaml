name: flight-only
description: Flight only (no camera, no vision) - clear-weather 6 deg approach to Llanbedr (EGFD) runway 17, calm air, from 3 km.
seed: 1
airport: EGFD
runway: "17"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
approach:
  glideslope_deg: 6.0
  start_distance_m: 3000
expect:
  outcome: landed
  touchdown: {}          # the touchdown zone, within a quarter of the runway width
  max_sink_rate_m_s: 3.0
  max_glideslope_error_deg_rms: 0.5
