"""The flight controller: flies JSBSim along the mission and answers MAVLink.

It knows nothing of rendering or vision.
"""

import os

os.environ.setdefault("MAVLINK20", "1")  # before any pymavlink import: MAVLink 2 (signing needs it)
