"""The flight controller's MAVLink face: telemetry, parameters, the mission protocol both ways,
commands with acknowledgements, and message signing.

It identifies as an ArduPilot fixed-wing (MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA, ArduPlane
mode numbers) so that ground stations show mode names. ``update(state)`` is called at the
autopilot rate with simulated time; it handles what arrived and sends what is due.

No message can raise out of a handler: what cannot be used is answered with the proper
MAV_RESULT (COMMAND_ACK), MAV_MISSION_* (MISSION_ACK) or the unchanged PARAM_VALUE, and counted
in the endpoint's counters (``rejected_command``, ``rejected_mission``, ``rejected_param``); the
checks are the pure functions of ``autopilot_stub.link_checks``. A handler that raises anyway is
a bug: it is caught, counted in ``handler_errors`` and the run goes on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from autopilot_stub import link_checks as lc
from autopilot_stub import mission as ms
from autopilot_stub import params as pm
from autopilot_stub.autopilot import Autopilot
from autopilot_stub.endpoint import Endpoint, mavlink
from autopilot_stub.guidance import Phase
from autopilot_stub.state import AircraftState, Controls

M = mavlink
PLANE_MODES = {"MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "FBWA": 5, "AUTO": 10, "RTL": 11, "LOITER": 12, "GUIDED": 15}
ONBOARD_COMPONENT = M.MAV_COMP_ID_ONBOARD_COMPUTER  # 191: the vision companion computer

DEFAULT_RATES_HZ = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "ATTITUDE": 10.0,
    "GLOBAL_POSITION_INT": 10.0,
    "VFR_HUD": 4.0,
    "GPS_RAW_INT": 2.0,
    "HOME_POSITION": 0.5,
    "MISSION_CURRENT": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "VIDEO_STREAM_INFORMATION": 0.2,
}
_MSG_IDS = {
    "HEARTBEAT": M.MAVLINK_MSG_ID_HEARTBEAT, "SYS_STATUS": M.MAVLINK_MSG_ID_SYS_STATUS,
    "ATTITUDE": M.MAVLINK_MSG_ID_ATTITUDE, "GLOBAL_POSITION_INT": M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "VFR_HUD": M.MAVLINK_MSG_ID_VFR_HUD, "GPS_RAW_INT": M.MAVLINK_MSG_ID_GPS_RAW_INT,
    "HOME_POSITION": M.MAVLINK_MSG_ID_HOME_POSITION, "MISSION_CURRENT": M.MAVLINK_MSG_ID_MISSION_CURRENT,
    "EXTENDED_SYS_STATE": M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "VIDEO_STREAM_INFORMATION": M.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION,
}
_UNSIGNED_OK = frozenset({M.MAVLINK_MSG_ID_RADIO_STATUS})  # what radios inject, never acted upon


@dataclass
class _Upload:
    count: int
    items: list[ms.MissionItem] = field(default_factory=list)  # received in order: items[i].seq == i
    use_int: bool = True
    peer: tuple[int, int] = (255, 0)
    last_request_s: float = 0.0
    retries: int = 0


@dataclass
class CommandRecord:
    time_s: float
    command: str
    source: tuple[int, int]
    result: str
    signed: bool


class AutopilotLink:
    """MAVLink server side of the autopilot stub."""

    def __init__(
        self,
        endpoint: Endpoint,
        autopilot: Autopilot,
        rates_hz: dict[str, float] | None = None,
        settings: pm.LinkSettings | None = None,
        video_stream: dict | None = None,
    ) -> None:
        self.ep = endpoint
        self.ap = autopilot
        self.settings = settings or pm.LinkSettings()
        self.rates = dict(DEFAULT_RATES_HZ)
        self.rates.update(rates_hz or {})
        self.video_stream = video_stream
        self._next_due: dict[str, float] = {name: 0.0 for name in self.rates}
        self._upload: _Upload | None = None
        self._events_sent = 0
        self.commands: list[CommandRecord] = []
        self.handler_errors: list[str] = []
        self.onboard_last_heartbeat_s: float | None = None
        self.onboard_seen = False
        self.lost_link_triggered = False
        self.controls = Controls()
        self.now_s = 0.0
        self.state: AircraftState | None = None

    # The tick ----------------------------------------------------------------------------------
    def update(self, s: AircraftState, controls: Controls | None = None) -> None:
        self.now_s = s.time_s
        self.state = s
        if controls is not None:
            self.controls = controls
        for msg in self.ep.poll():
            self._handle(msg)
        self._upload_timeouts()
        self._lost_link_policy(s)
        self._send_events()
        self._send_due(s)

    # Outgoing ----------------------------------------------------------------------------------
    def _send_due(self, s: AircraftState) -> None:
        for name, rate in self.rates.items():
            if rate <= 0 or self.now_s + 1e-9 < self._next_due[name]:
                continue
            self._next_due[name] = self._next_due[name] + 1.0 / rate
            if self._next_due[name] <= self.now_s:  # fell behind (rate changed): don't burst
                self._next_due[name] = self.now_s + 1.0 / rate
            self.send_message(name, s)

    def send_message(self, name: str, s: AircraftState) -> None:
        mav = self.ep.mav
        t_ms = int(s.time_s * 1000) & 0xFFFFFFFF
        home = self.ap.mission.home
        lat, lon = int(round(s.lat_deg * 1e7)), int(round(s.lon_deg * 1e7))
        if name == "HEARTBEAT":
            mav.heartbeat_send(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                               M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_SAFETY_ARMED
                               | M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED,
                               PLANE_MODES[self.ap.mode], M.MAV_STATE_ACTIVE)
        elif name == "SYS_STATUS":
            sensors = (M.MAV_SYS_STATUS_SENSOR_3D_GYRO | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                       | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | M.MAV_SYS_STATUS_SENSOR_GPS)
            mav.sys_status_send(sensors, sensors, sensors, 100, 24000, 1000, 90, 0, 0, 0, 0, 0, 0)
        elif name == "ATTITUDE":
            mav.attitude_send(t_ms, s.roll_rad, s.pitch_rad, s.yaw_rad, s.roll_rate_rad_s,
                              s.pitch_rate_rad_s, s.yaw_rate_rad_s)
        elif name == "GLOBAL_POSITION_INT":
            mav.global_position_int_send(
                t_ms, lat, lon, int(s.alt_msl_m * 1000), int((s.alt_msl_m - home.alt_m) * 1000),
                int(s.vel_north_m_s * 100), int(s.vel_east_m_s * 100), int(s.vel_down_m_s * 100),
                int(math.degrees(s.yaw_rad) % 360 * 100))
        elif name == "VFR_HUD":
            mav.vfr_hud_send(s.airspeed_m_s, s.groundspeed_m_s, int(math.degrees(s.yaw_rad) % 360),
                             int(self.controls.throttle * 100), s.alt_msl_m, -s.vel_down_m_s)
        elif name == "GPS_RAW_INT":
            cog = int(math.degrees(math.atan2(s.vel_east_m_s, s.vel_north_m_s)) % 360 * 100)
            mav.gps_raw_int_send(int(s.time_s * 1e6), M.GPS_FIX_TYPE_3D_FIX, lat, lon, int(s.alt_msl_m * 1000),
                                 80, 120, int(s.groundspeed_m_s * 100), cog, 14)
        elif name == "HOME_POSITION":
            mav.home_position_send(int(round(home.lat_deg * 1e7)), int(round(home.lon_deg * 1e7)),
                                   int(home.alt_m * 1000), 0, 0, 0, [1, 0, 0, 0], 0, 0, 0)
        elif name == "MISSION_CURRENT":
            mav.mission_current_send(min(self.ap.current, len(self.ap.mission) - 1), len(self.ap.mission))
        elif name == "EXTENDED_SYS_STATE":
            mav.extended_sys_state_send(M.MAV_VTOL_STATE_UNDEFINED, self.landed_state())
        elif name == "VIDEO_STREAM_INFORMATION" and self.video_stream:
            v = self.video_stream
            mav.video_stream_information_send(
                1, 1, v["type"], M.VIDEO_STREAM_STATUS_FLAGS_RUNNING, float(v["framerate"]),
                int(v["resolution_h"]), int(v["resolution_v"]), int(v.get("bitrate", 0)), 0, int(v["hfov"]),
                b"camera", v["uri"].encode()[:160])

    def landed_state(self) -> int:
        phase = self.ap.phase
        if phase in (Phase.ROLLOUT, Phase.LANDED):
            return M.MAV_LANDED_STATE_ON_GROUND
        if phase is Phase.TAKEOFF:
            s = self.state
            at_rest = s is not None and s.on_ground and s.airspeed_m_s < 1.0
            return M.MAV_LANDED_STATE_ON_GROUND if at_rest else M.MAV_LANDED_STATE_TAKEOFF
        if self.ap.landing_sequence or phase in (Phase.APPROACH, Phase.FINAL, Phase.FLARE):
            return M.MAV_LANDED_STATE_LANDING
        return M.MAV_LANDED_STATE_IN_AIR

    def statustext(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        self.ep.mav.statustext_send(severity, text.encode()[:50])

    def _send_events(self) -> None:
        events = self.ap.events
        while self._events_sent < len(events):
            e = events[self._events_sent]
            self._events_sent += 1
            if e.kind in ("phase", "command"):
                self.statustext(e.text if e.kind == "command" else f"phase {e.text}", M.MAV_SEVERITY_NOTICE)

    # Incoming ----------------------------------------------------------------------------------
    def _handle(self, msg) -> None:
        kind = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "HEARTBEAT":
            if src[1] == ONBOARD_COMPONENT:
                self.onboard_last_heartbeat_s = self.now_s
                self.onboard_seen = True
            return
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is not None:
            target = getattr(msg, "target_system", None)
            if target not in (None, 0, self.ep.mav.srcSystem):
                return  # for another vehicle
            try:
                handler(msg, src)
            except Exception as exc:  # noqa: BLE001 - a packet must never end the run; counted, fuzzed to zero
                self.ep.counters.handler_errors += 1
                if len(self.handler_errors) < 100:
                    self.handler_errors.append(f"{kind}: {type(exc).__name__}: {exc}"[:200])

    def _on_param_request_list(self, msg, src) -> None:
        for i, spec in enumerate(pm.SPECS):
            self._param_value(spec, i)

    def _on_param_request_read(self, msg, src) -> None:
        name = _param_name(msg.param_id)
        if 0 <= msg.param_index < len(pm.SPECS):
            self._param_value(pm.SPECS[msg.param_index], msg.param_index)
        elif name in pm.BY_NAME:
            self._param_value(pm.BY_NAME[name], pm.SPECS.index(pm.BY_NAME[name]))

    def _on_param_set(self, msg, src) -> None:
        name = _param_name(msg.param_id)
        spec = pm.BY_NAME.get(name)
        if spec is None:
            self.ep.counters.rejected_param += 1
            self.statustext(f"unknown parameter {name!r}"[:50], M.MAV_SEVERITY_WARNING)
            return
        problem = pm.check_value(spec, msg.param_value)
        if problem is None:
            self.ap.params = pm.set_value(spec, msg.param_value, self.ap.params, self.settings)
        else:  # refused: the unchanged value goes back, which is how a GCS learns the set failed
            self.ep.counters.rejected_param += 1
            self.statustext(f"refused {problem}"[:50], M.MAV_SEVERITY_WARNING)
        self._param_value(spec, pm.SPECS.index(spec))

    def _param_value(self, spec: pm.ParamSpec, index: int) -> None:
        value = pm.get(spec, self.ap.params, self.settings)
        self.ep.mav.param_value_send(spec.name.encode(), value, M.MAV_PARAM_TYPE_REAL32, len(pm.SPECS), index)

    # Mission protocol: upload ----------------------------------------------------------------
    def _mission_reject(self, peer: tuple[int, int], result: int, why: str, mission_type: int = 0) -> None:
        """Answer an upload with an error: the upload ends, the flown mission stays as it was."""
        self.ep.counters.rejected_mission += 1
        self.ep.mav.mission_ack_send(peer[0], peer[1], result, mission_type)
        if why:
            self.statustext(f"mission rejected: {why}"[:50], M.MAV_SEVERITY_WARNING)

    def _on_mission_count(self, msg, src) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        if mission_type != M.MAV_MISSION_TYPE_MISSION:
            self._mission_reject(src, M.MAV_MISSION_UNSUPPORTED, "", mission_type)
            return
        up = self._upload
        if up is not None and up.peer != src:
            self._mission_reject(src, M.MAV_MISSION_DENIED, "another upload is in progress")
            return
        if msg.count < 2:
            self._upload = None
            self._mission_reject(src, M.MAV_MISSION_INVALID, f"count {msg.count}: needs home and an item")
            return
        if msg.count > lc.MAX_MISSION_ITEMS:
            self._upload = None
            self._mission_reject(src, M.MAV_MISSION_NO_SPACE, f"count {msg.count} > {lc.MAX_MISSION_ITEMS}")
            return
        self._upload = _Upload(count=msg.count, peer=src)
        self._request_next()

    def _request_next(self) -> None:
        up = self._upload
        assert up is not None
        seq = len(up.items)
        up.last_request_s = self.now_s
        if up.use_int:
            self.ep.mav.mission_request_int_send(up.peer[0], up.peer[1], seq)
        else:
            self.ep.mav.mission_request_send(up.peer[0], up.peer[1], seq)

    def _on_mission_item_int(self, msg, src) -> None:
        self._receive_item(msg, src, 1e-7, use_int=True)

    def _on_mission_item(self, msg, src) -> None:
        self._receive_item(msg, src, 1.0, use_int=False)

    def _receive_item(self, msg, src, scale: float, use_int: bool) -> None:
        up = self._upload
        if up is None or up.peer != src:
            self.ep.counters.rejected_mission += 1  # stray: no upload from this peer; nothing to answer
            return
        mission_type = getattr(msg, "mission_type", 0)
        if mission_type != M.MAV_MISSION_TYPE_MISSION:
            self._upload = None
            self._mission_reject(src, M.MAV_MISSION_UNSUPPORTED, "", mission_type)
            return
        expected = len(up.items)
        if msg.seq < expected:  # a repeat (our request crossed it): ask again for what we need
            self._request_next()
            return
        if msg.seq != expected:
            self._upload = None
            self._mission_reject(src, M.MAV_MISSION_INVALID_SEQUENCE, f"item {msg.seq}, expected {expected}")
            return
        up.use_int = use_int
        up.retries = 0
        raw = ms.MissionItem(
            seq=msg.seq, command=msg.command, frame=msg.frame, current=msg.current, autocontinue=msg.autocontinue,
            param1=msg.param1, param2=msg.param2, param3=msg.param3, param4=msg.param4,
            lat_deg=msg.x * scale, lon_deg=msg.y * scale, alt_m=msg.z,
        )
        item, result, why = lc.check_item(raw)
        if item is None:
            self._upload = None
            self._mission_reject(src, result, f"item {msg.seq}: {why}")
            return
        up.items.append(item)
        if len(up.items) < up.count:
            self._request_next()
            return
        self._upload = None
        shape = lc.validate_mission_shape(up.items)
        if shape is not None:
            self._mission_reject(src, shape[0], shape[1])
            return
        mission = ms.Mission(tuple(up.items))
        try:
            self.ap.set_mission(mission)
        except (ms.MissionError, ValueError, ArithmeticError) as exc:
            self._mission_reject(src, M.MAV_MISSION_INVALID, str(exc))
            return
        self.ep.mav.mission_ack_send(src[0], src[1], M.MAV_MISSION_ACCEPTED)
        self.statustext(f"mission received: {len(mission)} items")

    def _on_mission_clear_all(self, msg, src) -> None:
        # The stub always flies a mission: clearing it is refused, the mission stays.
        self._mission_reject(src, M.MAV_MISSION_DENIED, "", getattr(msg, "mission_type", 0))

    def _upload_timeouts(self) -> None:
        up = self._upload
        if up is None or self.now_s - up.last_request_s < 1.0:
            return
        if up.retries >= 5:
            self._upload = None
            self._mission_reject(up.peer, M.MAV_MISSION_OPERATION_CANCELLED, "")
            return
        up.retries += 1
        self._request_next()

    # Mission protocol: download --------------------------------------------------------------
    def _on_mission_request_list(self, msg, src) -> None:
        mission_type = getattr(msg, "mission_type", 0)
        count = len(self.ap.mission) if mission_type == M.MAV_MISSION_TYPE_MISSION else 0  # no fence, no rally
        self.ep.mav.mission_count_send(src[0], src[1], count, mission_type)

    def _on_mission_request_int(self, msg, src) -> None:
        if getattr(msg, "mission_type", 0) != M.MAV_MISSION_TYPE_MISSION:
            self._mission_reject(src, M.MAV_MISSION_UNSUPPORTED, "", msg.mission_type)
            return
        self._send_item(msg.seq, src, as_int=True)

    def _on_mission_request(self, msg, src) -> None:
        if getattr(msg, "mission_type", 0) != M.MAV_MISSION_TYPE_MISSION:
            self._mission_reject(src, M.MAV_MISSION_UNSUPPORTED, "", msg.mission_type)
            return
        self._send_item(msg.seq, src, as_int=False)

    def _send_item(self, seq: int, src, as_int: bool) -> None:
        if not 0 <= seq < len(self.ap.mission):
            self._mission_reject(src, M.MAV_MISSION_INVALID_SEQUENCE, "")
            return
        it = self.ap.mission.items[seq]
        current = 1 if seq == self.ap.current else 0
        if as_int:
            self.ep.mav.mission_item_int_send(src[0], src[1], seq, it.frame, it.command, current, it.autocontinue,
                                              it.param1, it.param2, it.param3, it.param4,
                                              int(round(it.lat_deg * 1e7)), int(round(it.lon_deg * 1e7)), it.alt_m)
        else:
            self.ep.mav.mission_item_send(src[0], src[1], seq, it.frame, it.command, current, it.autocontinue,
                                          it.param1, it.param2, it.param3, it.param4, it.lat_deg, it.lon_deg, it.alt_m)

    def _on_mission_ack(self, msg, src) -> None:
        pass  # the end of a download; nothing to do

    def _on_mission_set_current(self, msg, src) -> None:
        if self.ap.set_current(msg.seq, self.now_s):
            self.ep.mav.mission_current_send(msg.seq, len(self.ap.mission))
        else:  # refused: say where we are instead (as ArduPilot does)
            self.ep.counters.rejected_mission += 1
            self.ep.mav.mission_current_send(min(self.ap.current, len(self.ap.mission) - 1), len(self.ap.mission))

    def _on_request_data_stream(self, msg, src) -> None:
        pass  # ground stations ask; our rates are set by SET_MESSAGE_INTERVAL or the config

    # Commands ----------------------------------------------------------------------------------
    def _on_command_long(self, msg, src) -> None:
        self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6,
                                    msg.param7], src, msg)

    def _on_command_int(self, msg, src) -> None:
        self._command(msg.command, [msg.param1, msg.param2, msg.param3, msg.param4, msg.x * 1e-7, msg.y * 1e-7,
                                    msg.z], src, msg)

    def _command(self, command: int, p: list[float], src, msg) -> None:
        """Every command gets exactly one COMMAND_ACK, whatever its parameters."""
        invalid = lc.validate_command(command, p)
        if invalid is not None:
            result = invalid[0]
            self.statustext(f"{ms.command_name(command)[8:]} refused: {invalid[1]}"[:50], M.MAV_SEVERITY_WARNING)
        else:
            try:
                result = self.execute_command(command, p)
            except Exception as exc:  # noqa: BLE001 - a bug, not the sender's fault: FAILED, counted
                self.ep.counters.handler_errors += 1
                if len(self.handler_errors) < 100:
                    self.handler_errors.append(f"command {command}: {type(exc).__name__}: {exc}"[:200])
                result = M.MAV_RESULT_FAILED
        if result != M.MAV_RESULT_ACCEPTED:
            self.ep.counters.rejected_command += 1
        self.ep.mav.command_ack_send(command, result, 0, 0, src[0], src[1])
        name = ms.command_name(command)
        self.commands.append(CommandRecord(round(self.now_s, 4), name, src, _RESULT_NAMES.get(result, str(result)),
                                           bool(msg.get_signed())))

    def execute_command(self, command: int, p: list[float]) -> int:
        ap = self.ap
        s = self.state
        if command == M.MAV_CMD_DO_GO_AROUND:
            ok, _ = ap.command_go_around(self.now_s)
            return M.MAV_RESULT_ACCEPTED if ok else M.MAV_RESULT_TEMPORARILY_REJECTED
        if command == M.MAV_CMD_DO_SET_MODE:
            mode = int(p[1])
            if mode == PLANE_MODES["AUTO"]:
                return M.MAV_RESULT_ACCEPTED if ap.resume(self.now_s) else M.MAV_RESULT_DENIED
            if mode == PLANE_MODES["LOITER"] and s is not None:
                return M.MAV_RESULT_ACCEPTED if ap.hold_here(s) else M.MAV_RESULT_DENIED
            return M.MAV_RESULT_UNSUPPORTED
        if command == M.MAV_CMD_MISSION_START:
            first = int(p[0]) if p[0] >= 1 else 1
            return M.MAV_RESULT_ACCEPTED if ap.set_current(first, self.now_s) else M.MAV_RESULT_DENIED
        if command == M.MAV_CMD_DO_LAND_START:
            idx = ap.mission.index_of(ms.DO_LAND_START)
            if idx is None:
                return M.MAV_RESULT_FAILED
            return M.MAV_RESULT_ACCEPTED if ap.set_current(idx, self.now_s) else M.MAV_RESULT_DENIED
        if command == M.MAV_CMD_NAV_LAND:
            if ap.phase in (Phase.FINAL, Phase.FLARE, Phase.APPROACH):
                return M.MAV_RESULT_ACCEPTED  # landing confirmed: carry on
            idx = ap.mission.index_of(ms.DO_LAND_START) or ap.mission.index_of(ms.NAV_LAND)
            if idx is None:
                return M.MAV_RESULT_FAILED
            return M.MAV_RESULT_ACCEPTED if ap.set_current(idx, self.now_s) else M.MAV_RESULT_DENIED
        if command == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = next((n for n, i in _MSG_IDS.items() if i == int(p[0])), None)
            if name is None:
                return M.MAV_RESULT_UNSUPPORTED
            # validate_command let through -1 (off), 0 (default) or an interval of at least 1 ms
            self.rates[name] = 0.0 if p[1] < 0 else (DEFAULT_RATES_HZ[name] if p[1] == 0 else 1e6 / p[1])
            self._next_due.setdefault(name, self.now_s)
            return M.MAV_RESULT_ACCEPTED
        if command == M.MAV_CMD_REQUEST_MESSAGE:
            name = next((n for n, i in _MSG_IDS.items() if i == int(p[0])), None)
            if name is None or s is None or (name == "VIDEO_STREAM_INFORMATION" and not self.video_stream):
                return M.MAV_RESULT_UNSUPPORTED
            self.send_message(name, s)
            return M.MAV_RESULT_ACCEPTED
        return M.MAV_RESULT_UNSUPPORTED

    # Faults ------------------------------------------------------------------------------------
    def _lost_link_policy(self, s: AircraftState) -> None:
        if not self.onboard_seen or self.lost_link_triggered:
            return
        if self.ap.phase not in (Phase.APPROACH, Phase.FINAL):
            return
        last = self.onboard_last_heartbeat_s or 0.0
        if self.now_s - last < self.settings.lost_link_timeout_s:
            return
        self.lost_link_triggered = True
        if self.settings.lost_link_action == pm.LOST_LINK_GO_AROUND:
            self.ap.command_go_around(self.now_s)
            self.statustext("onboard link lost: going around", M.MAV_SEVERITY_WARNING)
        else:
            self.statustext("onboard link lost: continuing on GNSS", M.MAV_SEVERITY_WARNING)


_RESULT_NAMES = {
    M.MAV_RESULT_ACCEPTED: "ACCEPTED", M.MAV_RESULT_TEMPORARILY_REJECTED: "TEMPORARILY_REJECTED",
    M.MAV_RESULT_DENIED: "DENIED", M.MAV_RESULT_UNSUPPORTED: "UNSUPPORTED", M.MAV_RESULT_FAILED: "FAILED",
}


def _param_name(raw: str | bytes) -> str:
    text = raw if isinstance(raw, str) else raw.decode("ascii", errors="replace")
    return text.split("\x00", 1)[0]


def allow_unsigned(msg_id: int) -> bool:
    """With signing on, only radio status passes unsigned; everything else must be signed."""
    return msg_id in _UNSIGNED_OK
