"""The companion computer's seat on the in-memory MAVLink link in lockstep runs.

Until the vision module takes this seat, a scripted companion plays it: it sends its heartbeat,
reads the vehicle's telemetry like any MAVLink peer, and commands the scripted go-around
(``approach.go_around_at_height_m``) as MAV_CMD_DO_GO_AROUND, retrying until acknowledged. Every
lockstep run thus exercises the same protocol code as a live run.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from autopilot_stub.endpoint import Endpoint, mavlink

M = mavlink


@dataclass
class ScriptedCompanion:
    endpoint: Endpoint
    go_around_at_height_m: float | None = None
    heartbeat_period_s: float = 1.0
    retry_period_s: float = 0.5
    relative_alt_m: float | None = None
    landing: bool = False
    sent_at_s: list[float] = field(default_factory=list)
    acked: bool = False
    ack_result: int | None = None
    _next_heartbeat_s: float = 0.0

    def update(self, now_s: float) -> None:
        for msg in self.endpoint.poll():
            kind = msg.get_type()
            if kind == "GLOBAL_POSITION_INT":
                self.relative_alt_m = msg.relative_alt / 1000.0
            elif kind == "EXTENDED_SYS_STATE":
                self.landing = msg.landed_state == M.MAV_LANDED_STATE_LANDING
            elif kind == "COMMAND_ACK" and msg.command == M.MAV_CMD_DO_GO_AROUND:
                self.acked = msg.result == M.MAV_RESULT_ACCEPTED
                self.ack_result = msg.result
        if now_s + 1e-9 >= self._next_heartbeat_s:
            self._next_heartbeat_s += self.heartbeat_period_s
            self.endpoint.mav.heartbeat_send(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0,
                                             M.MAV_STATE_ACTIVE)
        h = self.go_around_at_height_m
        if h is None or self.acked or not self.landing or self.relative_alt_m is None:
            return
        if self.relative_alt_m <= h and (not self.sent_at_s or now_s - self.sent_at_s[-1] >= self.retry_period_s):
            self.endpoint.mav.command_long_send(1, 1, M.MAV_CMD_DO_GO_AROUND, len(self.sent_at_s), 0, 0, 0, 0, 0, 0, 0)
            self.sent_at_s.append(round(now_s, 4))
