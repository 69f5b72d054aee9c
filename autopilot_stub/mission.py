"""Missions: QGC WPL 110 files read and written with pymavlink's waypoint loader, checked against
what this flight controller can fly, and the approach mission the hall generates for a scenario.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil, mavwp  # noqa: E402

MAV = mavutil.mavlink

NAV_WAYPOINT = MAV.MAV_CMD_NAV_WAYPOINT  # 16
NAV_LOITER_UNLIM = MAV.MAV_CMD_NAV_LOITER_UNLIM  # 17
NAV_LOITER_TURNS = MAV.MAV_CMD_NAV_LOITER_TURNS  # 18
NAV_LOITER_TIME = MAV.MAV_CMD_NAV_LOITER_TIME  # 19
NAV_RETURN_TO_LAUNCH = MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH  # 20
NAV_LAND = MAV.MAV_CMD_NAV_LAND  # 21
NAV_TAKEOFF = MAV.MAV_CMD_NAV_TAKEOFF  # 22
NAV_LOITER_TO_ALT = MAV.MAV_CMD_NAV_LOITER_TO_ALT  # 31
DO_JUMP = MAV.MAV_CMD_DO_JUMP  # 177
DO_CHANGE_SPEED = MAV.MAV_CMD_DO_CHANGE_SPEED  # 178
DO_LAND_START = MAV.MAV_CMD_DO_LAND_START  # 189

LOITER_COMMANDS = frozenset({NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_LOITER_TO_ALT})
NAV_COMMANDS = LOITER_COMMANDS | {NAV_WAYPOINT, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF}
DO_COMMANDS = frozenset({DO_JUMP, DO_CHANGE_SPEED, DO_LAND_START})
SUPPORTED_COMMANDS = NAV_COMMANDS | DO_COMMANDS
# NAV items whose latitude/longitude may be 0, 0: "here" (takeoff: straight ahead; RTL: home).
_POSITIONLESS_NAV = frozenset({NAV_TAKEOFF, NAV_RETURN_TO_LAUNCH})

FRAME_GLOBAL = MAV.MAV_FRAME_GLOBAL  # 0: altitude above mean sea level
FRAME_MISSION = MAV.MAV_FRAME_MISSION  # 2: no position (DO commands)
FRAME_RELATIVE = MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3: altitude above home
FRAME_GLOBAL_INT = MAV.MAV_FRAME_GLOBAL_INT  # 5
FRAME_RELATIVE_INT = MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT  # 6
FRAME_TERRAIN = MAV.MAV_FRAME_GLOBAL_TERRAIN_ALT  # 10: altitude above the terrain
FRAME_TERRAIN_INT = MAV.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT  # 11
SUPPORTED_FRAMES = {
    FRAME_GLOBAL: "GLOBAL",
    FRAME_MISSION: "MISSION",
    FRAME_RELATIVE: "GLOBAL_RELATIVE_ALT",
    FRAME_GLOBAL_INT: "GLOBAL_INT",
    FRAME_RELATIVE_INT: "GLOBAL_RELATIVE_ALT_INT",
    FRAME_TERRAIN: "GLOBAL_TERRAIN_ALT",
    FRAME_TERRAIN_INT: "GLOBAL_TERRAIN_ALT_INT",
}
_RELATIVE_FRAMES = frozenset({FRAME_RELATIVE, FRAME_RELATIVE_INT})
TERRAIN_FRAMES = frozenset({FRAME_TERRAIN, FRAME_TERRAIN_INT})

# Bounds a sane mission stays within: anything beyond is a typo or a corrupted file.
MAX_ALTITUDE_M = 20000.0
MAX_PARAM = 1e7

# ArduPlane's defaults for what a mission item leaves to the parameters.
WP_LOITER_RAD_DEFAULT_M = 60.0  # WP_LOITER_RAD
RTL_ALTITUDE_DEFAULT_M = 100.0  # ALT_HOLD_RTL (100 m above home)


class MissionError(ValueError):
    """A mission this flight controller will not fly; names the item and the reason."""

    def __init__(self, index: int | None, message: str) -> None:
        self.index = index
        self.message = message
        super().__init__(f"item {index}: {message}" if index is not None else message)


def command_name(command: int) -> str:
    entry = MAV.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"command {command}"


def frame_name(frame: int) -> str:
    entry = MAV.enums["MAV_FRAME"].get(frame)
    return entry.name if entry is not None else f"frame {frame}"


@dataclass(frozen=True)
class MissionItem:
    seq: int
    command: int
    frame: int = FRAME_RELATIVE
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    lat_deg: float = 0.0
    lon_deg: float = 0.0
    alt_m: float = 0.0

    @property
    def is_nav(self) -> bool:
        return self.command in NAV_COMMANDS

    @property
    def is_loiter(self) -> bool:
        return self.command in LOITER_COMMANDS

    @property
    def terrain_relative(self) -> bool:
        return self.frame in TERRAIN_FRAMES

    @property
    def has_position(self) -> bool:
        return not (self.lat_deg == 0.0 and self.lon_deg == 0.0)

    def alt_msl_m(self, home_alt_msl_m: float, terrain_msl_m: float | None = None) -> float:
        """The item's altitude above mean sea level. Relative frames are above home (item 0);
        terrain frames are above the terrain (``terrain_msl_m``: the terrain under the aircraft,
        or under the item; home's elevation when no terrain model is given)."""
        if self.frame in _RELATIVE_FRAMES:
            return self.alt_m + home_alt_msl_m
        if self.frame in TERRAIN_FRAMES:
            return self.alt_m + (home_alt_msl_m if terrain_msl_m is None else terrain_msl_m)
        return self.alt_m

    # ArduPlane's loiter rules (AP_Mission's conversion of the MAVLink item, Plane's loiter).
    def loiter_radius_m(self, default_radius_m: float) -> float:
        """LOITER_UNLIM and LOITER_TURNS: |param3| is the radius; LOITER_TO_ALT: |param2|.
        LOITER_TIME carries no radius (param3 is only a direction): WP_LOITER_RAD. A radius of
        1 m or less means WP_LOITER_RAD as well."""
        if self.command in (NAV_LOITER_UNLIM, NAV_LOITER_TURNS):
            r = abs(self.param3)
        elif self.command == NAV_LOITER_TO_ALT:
            r = abs(self.param2)
        else:
            r = 0.0
        return r if r > 1.0 else abs(default_radius_m)

    def loiter_clockwise(self) -> bool:
        """The sign of the radius field picks the direction: negative is counter-clockwise."""
        value = self.param2 if self.command == NAV_LOITER_TO_ALT else self.param3
        return value >= 0.0

    def loiter_heading_required(self) -> bool:
        """Leave the circle only when heading towards the next waypoint (LOITER_TIME/TURNS:
        param2; LOITER_TO_ALT: param1)."""
        if self.command in (NAV_LOITER_TIME, NAV_LOITER_TURNS):
            return self.param2 != 0.0
        if self.command == NAV_LOITER_TO_ALT:
            return self.param1 != 0.0
        return False


@dataclass(frozen=True)
class Mission:
    """Item 0 is home (its altitude is MSL), as in QGC WPL files and ArduPilot."""

    items: tuple[MissionItem, ...]

    @property
    def home(self) -> MissionItem:
        return self.items[0]

    def __len__(self) -> int:
        return len(self.items)

    def index_of(self, command: int) -> int | None:
        return next((i for i, it in enumerate(self.items) if it.command == command), None)

    def indices_of(self, command: int) -> list[int]:
        return [i for i, it in enumerate(self.items) if i > 0 and it.command == command]


@dataclass(frozen=True)
class MissionProblem:
    """One reason a mission will not be flown: the item (None: the whole mission) and why."""

    index: int | None
    message: str

    def __str__(self) -> str:
        return f"item {self.index}: {self.message}" if self.index is not None else self.message


def _finite_problems(i: int, item: MissionItem) -> list[MissionProblem]:
    out = []
    for name in ("param1", "param2", "param3", "param4", "lat_deg", "lon_deg", "alt_m"):
        v = getattr(item, name)
        if not math.isfinite(v):
            out.append(MissionProblem(i, f"{command_name(item.command)} {name} is not a finite number ({v})"))
        elif name.startswith("param") and abs(v) > MAX_PARAM:
            out.append(MissionProblem(i, f"{command_name(item.command)} {name} = {v:g} is out of range "
                                         f"(|value| <= {MAX_PARAM:g})"))
    if math.isfinite(item.alt_m) and abs(item.alt_m) > MAX_ALTITUDE_M:
        out.append(MissionProblem(i, f"altitude {item.alt_m:g} m is out of range (|alt| <= {MAX_ALTITUDE_M:g} m)"))
    return out


def _jump_loop_problems(mission: Mission) -> list[MissionProblem]:
    """A chain of DO items that jumps back on itself without a NAV item in between, with a jump
    that repeats forever, would hang the executor: refuse it."""
    items = mission.items
    out: list[MissionProblem] = []
    reported: set[int] = set()
    for start in range(1, len(items)):
        if items[start].command != DO_JUMP:
            continue
        seen: list[int] = []
        i = start
        while 1 <= i < len(items) and not items[i].is_nav and i not in seen:
            seen.append(i)
            it = items[i]
            i = int(it.param1) if it.command == DO_JUMP and int(it.param2) != 0 else i + 1
        if i in seen:
            loop = seen[seen.index(i):]
            forever = any(items[j].command == DO_JUMP and int(items[j].param2) < 0 for j in loop)
            key = min(loop)
            if forever and key not in reported:
                reported.add(key)
                out.append(MissionProblem(start, f"DO_JUMP loop over items {sorted(loop)} without a NAV item "
                                                 "repeats forever"))
    return out


def validate_mission(mission: Mission) -> list[MissionProblem]:
    """Everything that stops this flight controller from flying ``mission``, item by item (empty:
    it will fly it). For the file loader and for uploads over MAVLink alike."""
    items = mission.items
    if not items:
        return [MissionProblem(None, "empty mission: home (item 0) is missing")]
    problems: list[MissionProblem] = []
    home = items[0]
    problems += _finite_problems(0, home)
    if not home.has_position or not (-90 <= home.lat_deg <= 90 and -180 <= home.lon_deg <= 180):
        problems.append(MissionProblem(0, f"home (item 0) has no valid position ({home.lat_deg}, {home.lon_deg})"))
    if len(items) < 2:
        problems.append(MissionProblem(None, "a mission needs home (item 0) and at least one item"))
    supported = ", ".join(f"{command_name(c)} ({c})" for c in sorted(SUPPORTED_COMMANDS))
    frames = ", ".join(f"{v} ({k})" for k, v in SUPPORTED_FRAMES.items())
    for i, item in enumerate(items):
        if i == 0:
            continue
        problems += _finite_problems(i, item)
        if item.command not in SUPPORTED_COMMANDS:
            problems.append(MissionProblem(
                i, f"unsupported command {command_name(item.command)} ({item.command}); supported: {supported}"))
            continue
        if item.is_nav and item.frame not in SUPPORTED_FRAMES:
            problems.append(MissionProblem(
                i, f"{command_name(item.command)}: unsupported frame {frame_name(item.frame)} ({item.frame}); "
                f"supported: {frames}"))
        if item.is_nav and not (-90 <= item.lat_deg <= 90 and -180 <= item.lon_deg <= 180):
            problems.append(MissionProblem(i, f"position out of range ({item.lat_deg}, {item.lon_deg})"))
        elif item.is_nav and not item.has_position and item.command not in _POSITIONLESS_NAV:
            problems.append(MissionProblem(i, f"{command_name(item.command)} has no position (lat/lon 0, 0)"))
        if item.command == DO_JUMP:
            target = item.param1
            if target != int(target) or not (1 <= target < len(items)):
                problems.append(MissionProblem(i, f"DO_JUMP target {target:g} is not an item of this mission "
                                                  f"(1..{len(items) - 1})"))
            elif int(target) == i:
                problems.append(MissionProblem(i, "DO_JUMP jumps to itself"))
        if item.command in (NAV_LOITER_TIME, NAV_LOITER_TURNS) and item.param1 < 0:
            problems.append(MissionProblem(i, f"{command_name(item.command)} param1 = {item.param1:g} must be >= 0"))
    if len(items) >= 2 and not any(it.is_nav for it in items[1:]):
        problems.append(MissionProblem(None, "no NAV item after home: nothing to fly"))
    if not problems:
        problems += _jump_loop_problems(mission)
    return problems


def validate(mission: Mission) -> None:
    """Raise MissionError for the first thing this flight controller does not fly."""
    problems = validate_mission(mission)
    if problems:
        raise MissionError(problems[0].index, problems[0].message)


def load_mission(path: str | Path) -> Mission:
    """Read a QGC WPL 110 file with pymavlink and validate it. Raises MissionError."""
    path = Path(path)
    loader = mavwp.MAVWPLoader()
    try:
        loader.load(str(path))
    except (mavwp.MAVWPError, ValueError, OSError) as exc:
        raise MissionError(None, f"not a QGC WPL 110 file: {exc}") from None
    items = []
    for i in range(loader.count()):
        w = loader.wp(i)
        items.append(
            MissionItem(
                seq=i,
                command=int(w.command),
                frame=int(w.frame),
                current=int(w.current),
                autocontinue=int(w.autocontinue),
                param1=float(w.param1),
                param2=float(w.param2),
                param3=float(w.param3),
                param4=float(w.param4),
                lat_deg=float(w.x),
                lon_deg=float(w.y),
                alt_m=float(w.z),
            )
        )
    mission = Mission(tuple(items))
    validate(mission)
    return mission


def save_mission(mission: Mission, path: str | Path) -> None:
    """Write a QGC WPL 110 file with pymavlink (atomically: temp file, then rename)."""
    path = Path(path)
    loader = mavwp.MAVWPLoader()
    for it in mission.items:
        loader.add(
            MAV.MAVLink_mission_item_message(
                1, 1, it.seq, it.frame, it.command, it.current, it.autocontinue,
                it.param1, it.param2, it.param3, it.param4, it.lat_deg, it.lon_deg, it.alt_m,
            )
        )
    tmp = path.with_name(path.name + ".tmp")
    loader.save(str(tmp))
    os.replace(tmp, path)


def renumber(items: list[MissionItem]) -> Mission:
    return Mission(tuple(replace(it, seq=i) for i, it in enumerate(items)))
