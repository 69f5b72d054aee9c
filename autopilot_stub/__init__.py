"""autopilot_stub package."""
