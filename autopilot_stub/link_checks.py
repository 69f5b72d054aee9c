"""Checks of what arrives over MAVLink, as pure functions: a command's parameters, a mission item
as uploaded, and the shape of a whole uploaded mission. Each returns the MAVLink result to answer
with (MAV_RESULT for commands, MAV_MISSION_RESULT for missions) and why, or None when it is fine.

The rule for numbers: a value the flight controller uses must be finite and within bounds; a value
it ignores may be NaN (MAVLink's "unused / unchanged") and is stored as 0; infinity is refused
everywhere. Nothing non-finite reaches the autopilot's state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot_stub import mission as ms
from autopilot_stub.endpoint import mavlink

M = mavlink
MAX_MISSION_ITEMS = 1000
MIN_MESSAGE_INTERVAL_US = 1000.0  # 1 kHz; faster than the autopilot tick sends once a tick anyway
MAX_MESSAGE_INTERVAL_US = 3.6e9  # an hour
ALT_RANGE_M = (-500.0, 10_000.0)  # MSL or above home


@dataclass(frozen=True)
class Bound:
    lo: float
    hi: float
    integer: bool = False
    nan_ok: bool = False  # NaN means "keep the present value" here (MAVLink convention)

    def problem(self, v: float) -> str | None:
        if math.isnan(v):
            return None if self.nan_ok else "NaN"
        if not math.isfinite(v):
            return f"{v}"
        if not self.lo <= v <= self.hi:
            return f"{v:g} outside {self.lo:g}..{self.hi:g}"
        if self.integer and v != round(v):
            return f"{v:g} is not an integer"
        return None


_LAT = Bound(-90.0, 90.0)
_LON = Bound(-180.0, 180.0)
_ALT = Bound(*ALT_RANGE_M)
_MSG_ID = Bound(0, 2**24 - 1, integer=True)

# For each command the stub executes: the parameters it reads (index 0..6 = param1..param7) and
# their bounds. Parameters not listed are ignored whatever their value.
COMMAND_PARAMS: dict[int, dict[int, Bound]] = {
    M.MAV_CMD_DO_GO_AROUND: {0: Bound(0.0, 10_000.0)},  # altitude (0: the missed-approach height)
    M.MAV_CMD_NAV_LAND: {
        0: Bound(0.0, 10_000.0),  # abort altitude
        1: Bound(0, 2, integer=True),  # precision-land mode
        # yaw and the landing point: NaN is "not given" (the onboard computer sends it so), else in range
        3: Bound(-360.0, 360.0, nan_ok=True),
        4: Bound(-90.0, 90.0, nan_ok=True), 5: Bound(-180.0, 180.0, nan_ok=True), 6: Bound(*ALT_RANGE_M, nan_ok=True),
    },
    M.MAV_CMD_DO_SET_MODE: {0: Bound(0, 255, integer=True), 1: Bound(0, 2**32 - 1, integer=True)},
    M.MAV_CMD_MISSION_START: {0: Bound(0, 65535, integer=True), 1: Bound(0, 65535, integer=True)},
    M.MAV_CMD_DO_LAND_START: {},
    M.MAV_CMD_SET_MESSAGE_INTERVAL: {0: _MSG_ID, 1: Bound(-1.0, MAX_MESSAGE_INTERVAL_US)},
    M.MAV_CMD_REQUEST_MESSAGE: {0: _MSG_ID},
}


def validate_command(command: int, params: list[float]) -> tuple[int, str] | None:
    """(MAV_RESULT_DENIED, why) if a parameter the command uses is unusable; None if fine (or if the
    command is not one the stub executes: that is answered UNSUPPORTED elsewhere)."""
    spec = COMMAND_PARAMS.get(command)
    if spec is None:
        return None
    if len(params) != 7:
        return M.MAV_RESULT_DENIED, f"expected 7 parameters, got {len(params)}"
    for i, bound in spec.items():
        why = bound.problem(float(params[i]))
        if why is not None:
            return M.MAV_RESULT_DENIED, f"param{i + 1} {why}"
    if command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
        interval = float(params[1])
        if interval not in (-1.0, 0.0) and interval < MIN_MESSAGE_INTERVAL_US:
            return M.MAV_RESULT_DENIED, (f"interval {interval:g} us: -1 (off), 0 (default) "
                                         f"or >= {MIN_MESSAGE_INTERVAL_US:g}")
    return None


# Mission items ---------------------------------------------------------------------------------

_POSITION_FRAMES = frozenset(f for f in ms.SUPPORTED_FRAMES if f != ms.FRAME_MISSION)
_RADIUS = Bound(-10_000.0, 10_000.0)  # negative: counter-clockwise
# The params (index 0..2 = param1..param3) each mission command uses, with bounds. DO_JUMP's
# target is also checked against the mission in validate_mission_shape.
ITEM_PARAMS: dict[int, dict[int, Bound]] = {
    ms.NAV_WAYPOINT: {0: Bound(0.0, 3600.0), 1: Bound(0.0, 10_000.0), 2: _RADIUS},
    ms.NAV_LOITER_UNLIM: {2: _RADIUS},
    ms.NAV_LOITER_TURNS: {0: Bound(0.0, 1000.0), 2: _RADIUS},
    ms.NAV_LOITER_TIME: {0: Bound(0.0, 86_400.0), 2: _RADIUS},
    ms.NAV_LOITER_TO_ALT: {0: Bound(0, 1, integer=True), 1: _RADIUS},
    ms.NAV_RETURN_TO_LAUNCH: {},
    ms.NAV_LAND: {0: Bound(0.0, 10_000.0), 1: Bound(0, 2, integer=True)},
    ms.NAV_TAKEOFF: {0: Bound(-90.0, 90.0)},
    ms.DO_JUMP: {0: Bound(0, MAX_MISSION_ITEMS, integer=True), 1: Bound(-1, 10_000, integer=True)},
    ms.DO_CHANGE_SPEED: {0: Bound(0, 3, integer=True), 1: Bound(-2.0, 60.0), 2: Bound(-2.0, 100.0)},
    ms.DO_LAND_START: {},
}
_PARAM_RESULTS = (M.MAV_MISSION_INVALID_PARAM1, M.MAV_MISSION_INVALID_PARAM2, M.MAV_MISSION_INVALID_PARAM3,
                  M.MAV_MISSION_INVALID_PARAM4)


def check_item(item: ms.MissionItem) -> tuple[ms.MissionItem | None, int, str]:
    """Check one uploaded item. Returns (the item to store, with ignored NaNs set to 0,
    MAV_MISSION_ACCEPTED, "") or (None, the MAV_MISSION_* error, why)."""
    home = item.seq == 0
    positioned = home or item.command in ms.NAV_COMMANDS
    if not home and item.command not in ms.SUPPORTED_COMMANDS:
        return None, M.MAV_MISSION_UNSUPPORTED, f"unsupported command {ms.command_name(item.command)}"
    frames = _POSITION_FRAMES if positioned else ms.SUPPORTED_FRAMES
    if item.frame not in frames:
        return None, M.MAV_MISSION_UNSUPPORTED_FRAME, f"unsupported frame {item.frame}"
    # A supported command without an entry here has no parameter the stub reads: NaNs are zeroed, the rest
    # must be finite (a command added to the mission module is never a KeyError here).
    used = {} if home else ITEM_PARAMS.get(item.command, {})
    values = [item.param1, item.param2, item.param3, item.param4]
    for i in range(4):
        v = float(values[i])
        if i in used:
            why = used[i].problem(v)
            if why is not None:
                return None, _PARAM_RESULTS[i], f"param{i + 1} {why}"
        elif math.isnan(v):
            values[i] = 0.0
        elif not math.isfinite(v):
            return None, _PARAM_RESULTS[i], f"param{i + 1} {v}"
    coords = [item.lat_deg, item.lon_deg, item.alt_m]
    results = (M.MAV_MISSION_INVALID_PARAM5_X, M.MAV_MISSION_INVALID_PARAM6_Y, M.MAV_MISSION_INVALID_PARAM7)
    for i, (bound, name) in enumerate(((_LAT, "latitude"), (_LON, "longitude"), (_ALT, "altitude"))):
        v = float(coords[i])
        if positioned:
            why = bound.problem(v)
            if why is not None:
                return None, results[i], f"{name} {why}"
        elif math.isnan(v):
            coords[i] = 0.0
        elif not math.isfinite(v):
            return None, results[i], f"{name} {v}"
    clean = ms.MissionItem(
        seq=item.seq, command=item.command, frame=item.frame, current=item.current, autocontinue=item.autocontinue,
        param1=values[0], param2=values[1], param3=values[2], param4=values[3],
        lat_deg=coords[0], lon_deg=coords[1], alt_m=coords[2],
    )
    return clean, M.MAV_MISSION_ACCEPTED, ""


def validate_mission_shape(items: list[ms.MissionItem]) -> tuple[int, str] | None:
    """Whole-mission checks after every item arrived: a NAV item after home, DO_JUMP targets that
    are items of this mission (not the jump itself), and no loop made of DO items only (the
    autopilot would spin on it without flying). (MAV_MISSION_* error, why) or None."""
    n = len(items)
    if n < 2:
        return M.MAV_MISSION_INVALID, "a mission needs home and at least one item"
    if not any(it.command in ms.NAV_COMMANDS for it in items[1:]):
        return M.MAV_MISSION_INVALID, "no NAV item after home"
    for i, it in enumerate(items[1:], start=1):
        if it.command == ms.DO_JUMP:
            target = int(it.param1)
            if not 1 <= target < n or target == i:
                return M.MAV_MISSION_INVALID_PARAM1, f"item {i}: DO_JUMP target {target} is not another item"
    # DO-only cycles: from each DO item, follow "next" and jump edges through DO items only.
    state = [0] * n  # 0 unseen, 1 on the path, 2 done

    def successors(i: int) -> list[int]:
        it = items[i]
        nxt = [i + 1] if i + 1 < n else []
        if it.command == ms.DO_JUMP and int(it.param2) != 0:
            nxt.append(int(it.param1))
        return [j for j in nxt if items[j].command not in ms.NAV_COMMANDS]

    for start in range(1, n):
        if items[start].command in ms.NAV_COMMANDS or state[start]:
            continue
        stack = [(start, iter(successors(start)))]
        state[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
            elif state[nxt] == 1:
                return M.MAV_MISSION_INVALID, f"item {nxt}: DO_JUMP loop without a NAV item"
            elif state[nxt] == 0:
                state[nxt] = 1
                stack.append((nxt, iter(successors(nxt))))
    return None
