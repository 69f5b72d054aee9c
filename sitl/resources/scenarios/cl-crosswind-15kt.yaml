name: cl-crosswind-15kt
description: Closed loop - 15 kt crosswind from the right, light turbulence; vision decides LAND and the aircraft lands.
seed: 2
airport: EGFD
runway: "17"
scene: {water: "off"}  # the sea is drawn with water: auto; off keeps this scenario's reference results (see README)
approach: {glideslope_deg: 6.0, start_distance_m: 1500}
wind: {crosswind_kt: 15, turbulence: light}
camera: {width_px: 640, height_px: 360, fps: 10}
# Crabbed 20 deg into a 15 kt crosswind, a 60 deg camera loses the upwind sideline below ~40 m: the
# decision accepts one measured sideline (confidence 0.5) when the offset and track agree.
vision: {enabled: true, start_distance_m: 1500, decision: {min_confidence: 0.45}}
expect: {outcome: landed, decision: land, max_sink_rate_m_s: 3.0}
