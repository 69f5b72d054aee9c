"""Three real runways used across the scenes tests (dimensions from OurAirports)."""

from scenes.types import RunwayGeometry

# EGFD (Llanbedr) 17, KSEA 16L and EGHF (Solent) 05, dimensions from OurAirports.
EGFD_17 = RunwayGeometry("17", "35", 46.0, 2286.0, 95.0, heading_deg=168.0)
KSEA_16L = RunwayGeometry("16L", "34R", 46.0, 3627.0, 0.0, heading_deg=180.0, surface="concrete")
EGHF_05 = RunwayGeometry("05", "23", 30.0, 1029.0, 0.0, heading_deg=48.0)
