"""Missions: QGC WPL 110 files read and written with pymavlink's waypoint loader, checked against
what this flight controller can fly, and the approach mission the hall generates for a scenario.
"""

from __future__ import annotations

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
NAV_LAND = MAV.MAV_CMD_NAV_LAND  # 21
NAV_TAKEOFF = MAV.MAV_CMD_NAV_TAKEOFF  # 22
DO_JUMP = MAV.MAV_CMD_DO_JUMP  # 177
DO_CHANGE_SPEED = MAV.MAV_CMD_DO_CHANGE_SPEED  # 178
DO_LAND_START = MAV.MAV_CMD_DO_LAND_START  # 189

NAV_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF})
DO_COMMANDS = frozenset({DO_JUMP, DO_CHANGE_SPEED, DO_LAND_START})
SUPPORTED_COMMANDS = NAV_COMMANDS | DO_COMMANDS

FRAME_GLOBAL = MAV.MAV_FRAME_GLOBAL  # 0: altitude above mean sea level
FRAME_MISSION = MAV.MAV_FRAME_MISSION  # 2: no position (DO commands)
FRAME_RELATIVE = MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3: altitude above home
SUPPORTED_FRAMES = {
    FRAME_GLOBAL: "GLOBAL",
    FRAME_MISSION: "MISSION",
    FRAME_RELATIVE: "GLOBAL_RELATIVE_ALT",
    MAV.MAV_FRAME_GLOBAL_INT: "GLOBAL_INT",
    MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "GLOBAL_RELATIVE_ALT_INT",
}
_RELATIVE_FRAMES = {FRAME_RELATIVE, MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}


class MissionError(ValueError):
    """A mission this flight controller will not fly; names the item and the reason."""

    def __init__(self, index: int | None, message: str) -> None:
        self.index = index
        self.message = message
        super().__init__(f"item {index}: {message}" if index is not None else message)


def command_name(command: int) -> str:
    entry = MAV.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"command {command}"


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

    def alt_msl_m(self, home_alt_msl_m: float) -> float:
        return self.alt_m + home_alt_msl_m if self.frame in _RELATIVE_FRAMES else self.alt_m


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


def validate(mission: Mission) -> None:
    """Raise MissionError for anything this flight controller does not fly."""
    if len(mission.items) < 2:
        raise MissionError(None, "a mission needs home (item 0) and at least one item")
    for i, item in enumerate(mission.items):
        if i == 0:
            continue
        if item.command not in SUPPORTED_COMMANDS:
            supported = ", ".join(sorted(command_name(c) for c in SUPPORTED_COMMANDS))
            raise MissionError(
                i, f"unsupported command {command_name(item.command)} ({item.command}); supported: {supported}"
            )
        if item.is_nav and item.frame not in SUPPORTED_FRAMES:
            raise MissionError(
                i, f"unsupported frame {item.frame}; supported: "
                + ", ".join(f"{k} ({v})" for k, v in SUPPORTED_FRAMES.items())
            )
        if item.is_nav and not (-90 <= item.lat_deg <= 90 and -180 <= item.lon_deg <= 180):
            raise MissionError(i, f"position out of range ({item.lat_deg}, {item.lon_deg})")
        if item.is_nav and item.lat_deg == 0.0 and item.lon_deg == 0.0 and item.command != NAV_TAKEOFF:
            raise MissionError(i, f"{command_name(item.command)} has no position (lat/lon 0, 0)")
        if item.command == DO_JUMP and not (1 <= int(item.param1) < len(mission.items)):
            raise MissionError(i, f"DO_JUMP target {int(item.param1)} is not an item of this mission")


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
