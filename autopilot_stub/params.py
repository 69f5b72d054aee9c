"""The stub's tunables as MAVLink parameters (PARAM_REQUEST_LIST / READ / SET -> PARAM_VALUE).

Names follow ArduPlane's style (upper case, 16 characters at most). Each maps to a field of
``AutopilotParams`` or of the link's own settings, with bounds. A value that is not finite, lies
outside the bounds, or is fractional for an integer parameter is refused (``check_value`` says
why), never clamped: NaN compares false with everything, so a clamp would let it through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from autopilot_stub.autopilot import AutopilotParams
from autopilot_stub.link_checks import Bound

LOST_LINK_CONTINUE = 0  # keep landing on GNSS
LOST_LINK_GO_AROUND = 1


@dataclass(frozen=True)
class ParamSpec:
    name: str
    field: str  # AutopilotParams field, or "link.<name>"
    lo: float
    hi: float
    doc: str
    integer: bool = False


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("LAND_APR_SPD", "approach_speed_m_s", 18.0, 35.0, "approach airspeed, m/s"),
    ParamSpec("LAND_GLIDE_DEG", "glideslope_deg", 4.0, 10.0, "glideslope, deg"),
    ParamSpec("LAND_FLARE_ALT", "flare_height_m", 0.0, 30.0, "flare height, m (0: from the sink rate)"),
    ParamSpec("LAND_DH", "decision_height_m", 5.0, 300.0, "decision height for the vision module, m"),
    ParamSpec("LAND_ABORT_ALT", "missed_approach_height_m", 30.0, 1000.0, "missed-approach height, m"),
    ParamSpec("TRIM_ARSPD", "cruise_speed_m_s", 20.0, 40.0, "cruise airspeed, m/s"),
    ParamSpec("ROLL_LIMIT_DEG", "bank_limit_deg", 10.0, 45.0, "bank limit, deg"),
    ParamSpec("WP_RADIUS", "waypoint_radius_m", 5.0, 500.0, "waypoint acceptance radius, m"),
    ParamSpec("WP_LOITER_RAD", "loiter_radius_m", 30.0, 1000.0, "loiter radius, m"),
    ParamSpec(
        "LINK_LOST_ACT", "link.lost_link_action", 0.0, 1.0, "onboard link lost on approach: 0 continue, 1 go around",
        integer=True,
    ),
    ParamSpec("LINK_LOST_TMO", "link.lost_link_timeout_s", 1.0, 60.0, "seconds without onboard heartbeat = lost"),
)
BY_NAME = {s.name: s for s in SPECS}


@dataclass
class LinkSettings:
    lost_link_action: int = LOST_LINK_GO_AROUND
    lost_link_timeout_s: float = 5.0


def get(spec: ParamSpec, params: AutopilotParams, link: LinkSettings) -> float:
    if spec.field.startswith("link."):
        return float(getattr(link, spec.field[5:]))
    value = getattr(params, spec.field)
    return 0.0 if value is None else float(value)


def check_value(spec: ParamSpec, value: float) -> str | None:
    """Why ``value`` cannot be stored in ``spec`` (None if it can)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return f"{spec.name}: not a number ({value!r})"
    if not math.isfinite(v):
        return f"{spec.name}: {v} is not a finite number"
    why = Bound(spec.lo, spec.hi, spec.integer).problem(v)
    return None if why is None else f"{spec.name}: {why}"


def set_value(spec: ParamSpec, value: float, params: AutopilotParams, link: LinkSettings) -> AutopilotParams:
    """Store a checked value; returns the (new) AutopilotParams. Raises ValueError (the reason
    from ``check_value``) for a value it refuses, leaving everything unchanged."""
    problem = check_value(spec, value)
    if problem is not None:
        raise ValueError(problem)
    v = float(value)
    if spec.field.startswith("link."):
        name = spec.field[5:]
        setattr(link, name, int(round(v)) if name == "lost_link_action" else v)
        return params
    if spec.field == "flare_height_m" and v == 0.0:
        return replace(params, flare_height_m=None)
    return replace(params, **{spec.field: v})
