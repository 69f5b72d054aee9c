"""Mission files written here as another ground station would write them for ArduPlane (QGC WPL
110, relative altitudes, a LOITER_TIME with param3 = 1, a non-zero NAV_LAND altitude), for a field
that is not in the runway data. Geometry in metres east/north of home, turned into lat/lon here."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from autopilot_stub.geo import EnuFrame

HOME = (51.2, -1.8, 120.0)  # a made-up field: lat, lon, elevation (m MSL)


def _ll(e: float, n: float) -> tuple[float, float]:
    lat, lon, _ = EnuFrame(*HOME).to_geodetic(np.array([e, n, 0.0]))
    return lat, lon


def row(seq: int, frame: int, cmd: int, p: tuple[float, float, float, float] = (0, 0, 0, 0),
        en: tuple[float, float] | None = None, alt: float = 0.0) -> str:
    lat, lon = _ll(*en) if en is not None else (0.0, 0.0)
    fields = [seq, 1 if seq == 0 else 0, frame, cmd, *p, f"{lat:.7f}", f"{lon:.7f}", alt, 1]
    return "\t".join(str(f) for f in fields)


def circuit_rows(final_m: float = 1000.0, land_alt_m: float = 3.0, loiter: tuple = (19, 30, 0, 1),
                 final_alt_m: float = 60.0) -> list[str]:
    """Takeoff east, left-hand circuit, a LOITER on the downwind leg, DO_LAND_START, base, land.
    ``final_m``: distance from the base turn to the NAV_LAND point; ``loiter``: (command, p1, p2, p3)."""
    cmd, p1, p2, p3 = loiter
    return [
        row(0, 0, 16, en=(0, 0), alt=HOME[2]),
        row(1, 3, 22, (8, 0, 0, 0), alt=40),  # takeoff with no position, as many ground stations write it
        row(2, 3, 16, en=(1300, 0), alt=80),
        row(3, 3, 16, en=(1300, 700), alt=120),
        row(4, 3, cmd, (p1, p2, p3, 0), en=(300, 700), alt=120),
        row(5, 3, 16, en=(-900, 700), alt=120),
        row(6, 2, 189),
        row(7, 3, 16, en=(150 - final_m, 0), alt=final_alt_m),
        row(8, 3, 21, (0, 0, 0, 0), en=(150, 0), alt=land_alt_m),
    ]


def write(path: Path, rows: list[str]) -> Path:
    path.write_text("QGC WPL 110\n" + "\n".join(rows) + "\n")
    return path


def scenario(tmp: Path, mission: Path, extra: str = "") -> Path:
    sc = tmp / f"{mission.stem}.yaml"
    sc.write_text(f"name: {mission.stem}\nmission: {mission}\nlimits: {{max_sim_time_s: 900}}\n{extra}")
    return sc
