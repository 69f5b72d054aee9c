"""A quick rig for the MAVLink link: the real autopilot and link on a real in-memory MAVLink pipe,
with a ground-station endpoint on the other end. The aircraft state is held still on the approach
(no JSBSim) so that hundreds of hostile examples run in seconds; the clocks are injected."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from autopilot_stub import mission as ms
from autopilot_stub.autopilot import Autopilot
from autopilot_stub.endpoint import Endpoint, MemoryPipe, mavlink
from autopilot_stub.mavlink_link import AutopilotLink, allow_unsigned
from autopilot_stub.state import AircraftState, Controls

M = mavlink
ROOT = Path(__file__).resolve().parents[2]
MISSION = ms.load_mission(ROOT / "missions" / "egfd-17-circuit.waypoints")
UNIX_T0 = 1_750_000_000.0  # the rigs' "real time" at start (2025-06-15), injected, never read from the machine


def approach_state(mission: ms.Mission, time_s: float = 0.0) -> AircraftState:
    """Level on the approach at the waypoint before NAV_LAND, heading for the runway at 22 m/s."""
    a, b = mission.items[7], mission.items[8]
    course = math.atan2((b.lon_deg - a.lon_deg) * math.cos(math.radians(a.lat_deg)), b.lat_deg - a.lat_deg)
    home = mission.home.alt_m
    return AircraftState(
        time_s=time_s, lat_deg=a.lat_deg, lon_deg=a.lon_deg, alt_msl_m=a.alt_msl_m(home),
        height_agl_m=a.alt_m, vel_north_m_s=22 * math.cos(course), vel_east_m_s=22 * math.sin(course),
        vel_down_m_s=0.0, roll_rad=0.0, pitch_rad=0.0, yaw_rad=course, roll_rate_rad_s=0.0,
        pitch_rate_rad_s=0.0, yaw_rate_rad_s=0.0, airspeed_m_s=22.0, alpha_rad=0.05, beta_rad=0.0,
        on_ground=False,
    )


class LinkRig:
    """Autopilot + AutopilotLink at 50 Hz over a MemoryPipe; ``gcs`` is the peer's endpoint."""

    def __init__(self, signing_key: bytes | None = None, unix_t0: float = UNIX_T0) -> None:
        self.t = 0.0
        self.unix_t0 = unix_t0
        self.ap = Autopilot(MISSION)
        self.state = approach_state(MISSION)
        self.ap.engage(self.state, 8, Controls(throttle=0.5, flap=1.0))
        a, b = MemoryPipe.pair()
        self.vehicle = Endpoint(a, 1, 1, clock=self.sim_time, signing_clock=self.unix_time)
        if signing_key is not None:
            self.vehicle.setup_signing(signing_key, allow_unsigned)
        self.link = AutopilotLink(self.vehicle, self.ap)
        self.gcs = Endpoint(b, 255, 190, clock=self.sim_time, signing_clock=self.unix_time)
        self.received: list = []
        self.last_controls = Controls()

    def sim_time(self) -> float:
        return self.t

    def unix_time(self) -> float:
        return self.unix_t0 + self.t

    def step(self, ticks: int = 1) -> list:
        out = []
        for _ in range(ticks):
            self.t = round(self.t + 0.02, 6)
            s = replace(self.state, time_s=self.t)
            self.last_controls = self.ap.tick(s)
            self.link.update(s, self.last_controls)
            out.extend(self.gcs.poll())
        self.received.extend(out)
        return out

    def of_type(self, msgs: list, kind: str) -> list:
        return [m for m in msgs if m.get_type() == kind]

    def command(self, command: int, *params: float, as_int: bool = False) -> list:
        """Send a command (COMMAND_LONG, or COMMAND_INT), run a tick, return the COMMAND_ACKs."""
        p = list(params) + [0.0] * (7 - len(params))
        if as_int:
            self.gcs.mav.command_int_send(1, 1, M.MAV_FRAME_GLOBAL, command, 0, 0, *p[:4],
                                          int(p[4]), int(p[5]), p[6])
        else:
            self.gcs.mav.command_long_send(1, 1, command, 0, *p)
        return self.of_type(self.step(), "COMMAND_ACK")

    def upload(self, items: list[ms.MissionItem], count: int | None = None, as_int: bool = True,
               seqs: list[int] | None = None, ticks: int = 400) -> list:
        """Upload ``items`` answering the vehicle's requests (``seqs`` overrides which item is sent
        for each request, to send gaps); returns the MISSION_ACKs."""
        self.gcs.mav.mission_count_send(1, 1, len(items) if count is None else count)
        acks: list = []
        sent = 0
        for _ in range(ticks):
            for m in self.step():
                if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                    k = m.seq if seqs is None else (seqs[sent] if sent < len(seqs) else None)
                    sent += 1
                    if k is None or k >= len(items):
                        continue
                    it = items[k]
                    if as_int:
                        self.gcs.mav.mission_item_int_send(
                            1, 1, it.seq, it.frame, it.command, 0, it.autocontinue, it.param1, it.param2,
                            it.param3, it.param4, _deg_e7(it.lat_deg), _deg_e7(it.lon_deg), it.alt_m)
                    else:
                        self.gcs.mav.mission_item_send(
                            1, 1, it.seq, it.frame, it.command, 0, it.autocontinue, it.param1, it.param2,
                            it.param3, it.param4, it.lat_deg, it.lon_deg, it.alt_m)
                if m.get_type() == "MISSION_ACK":
                    acks.append(m)
            if acks:
                return acks
        return acks


def _deg_e7(deg: float) -> int:
    """Degrees to MISSION_ITEM_INT's int32 degE7, saturating (so hostile values stay encodable)."""
    if math.isnan(deg):
        return 0
    return int(round(max(min(deg * 1e7, 2**31 - 1), -(2**31))))
