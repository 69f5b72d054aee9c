"""The autopilot's MAVLink face, driven by a pymavlink peer over the in-memory link, with JSBSim
flying the approach underneath."""

from __future__ import annotations

import os

import pytest

from autopilot_stub import mission as ms
from autopilot_stub.endpoint import Endpoint, MemoryPipe, mavlink
from autopilot_stub.guidance import Phase
from autopilot_stub.mavlink_link import AutopilotLink, allow_unsigned
from sitl.sim.flight import FlightModel
from sitl.world.setup import prepare

M = mavlink


class Rig:
    """JSBSim + autopilot + link at 50 Hz, and a ground-station endpoint on the other end."""

    def __init__(self, tmp_path, signing_key: bytes | None = None, **overrides):
        prep = prepare("flight-only", overrides)
        from autopilot_stub.autopilot import Autopilot
        from autopilot_stub.state import Controls
        from sitl.world.setup import autopilot_params

        self.prep = prep
        self.fm = FlightModel()
        fix = prep.mission.items[1]
        w = prep.world
        trim = self.fm.initialise_airborne(fix.lat_deg, fix.lon_deg, fix.alt_msl_m(w.runway.elevation_m),
                                           w.runway.elevation_m, w.runway.heading_deg, 22.0,
                                           -prep.scenario.approach.glideslope_deg, 1.0, 1)
        self.ap = Autopilot(prep.mission, autopilot_params(prep.scenario))
        self.controls = Controls(elevator=trim.elevator, throttle=trim.throttle, speedbrake=trim.speedbrake, flap=1.0)
        self.ap.engage(self.fm.state(), 2, self.controls)
        a, b = MemoryPipe.pair()
        clock = self.fm.state
        self.tlog = tmp_path / "vehicle.tlog"
        self.vehicle = Endpoint(a, 1, 1, tlog_path=self.tlog, clock=lambda: clock().time_s)
        if signing_key:
            self.vehicle.setup_signing(signing_key, allow_unsigned)
        self.link = AutopilotLink(self.vehicle, self.ap)
        self.gcs = Endpoint(b, 255, 190, clock=lambda: clock().time_s)
        self.received: list = []
        self.fm.apply(self.controls)
        self.n = 0

    def run(self, seconds: float) -> list:
        out = []
        for _ in range(int(seconds * 120)):
            if (self.n * 50) // 120 != ((self.n - 1) * 50) // 120 or self.n == 0:
                s = self.fm.state()
                self.controls = self.ap.tick(s)
                self.fm.apply(self.controls)
                self.link.update(s, self.controls)
                out.extend(self.gcs.poll())
            self.fm.step()
            self.n += 1
        self.received.extend(out)
        return out


def went_around(rig) -> bool:
    # From high up the go-around is over at once (already above the missed-approach height) and
    # the aircraft loiters; either way the phase machine passed through go-around.
    return any(e.text.endswith("-> go-around") for e in rig.ap.events)


def _types(msgs):
    return {m.get_type() for m in msgs}


def test_telemetry_identifies_as_arduplane_fixed_wing(tmp_path, data_dir):
    rig = Rig(tmp_path)
    msgs = rig.run(3.0)
    types = _types(msgs)
    for t in ("HEARTBEAT", "SYS_STATUS", "ATTITUDE", "GLOBAL_POSITION_INT", "VFR_HUD", "GPS_RAW_INT",
              "HOME_POSITION", "MISSION_CURRENT", "EXTENDED_SYS_STATE", "STATUSTEXT"):
        assert t in types, t
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert len(hb) == 3  # 1 Hz
    assert hb[0].type == M.MAV_TYPE_FIXED_WING and hb[0].autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb[0].custom_mode == 10  # AUTO
    ext = [m for m in msgs if m.get_type() == "EXTENDED_SYS_STATE"][-1]
    assert ext.landed_state == M.MAV_LANDED_STATE_LANDING
    gp = [m for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]
    assert 28 <= len(gp) <= 32  # 10 Hz
    assert gp[-1].relative_alt / 1000 == pytest.approx(rig.fm.state().alt_msl_m - rig.ap.mission.home.alt_m, abs=2)


def test_parameters_list_read_set(tmp_path, data_dir):
    rig = Rig(tmp_path)
    rig.gcs.mav.param_request_list_send(1, 1)
    values = [m for m in rig.run(0.1) if m.get_type() == "PARAM_VALUE"]
    names = {m.param_id for m in values}
    assert {"LAND_APR_SPD", "LAND_DH", "LINK_LOST_ACT"} <= names
    assert values[0].param_count == len(values)
    rig.gcs.mav.param_set_send(1, 1, b"LAND_APR_SPD", 24.0, M.MAV_PARAM_TYPE_REAL32)
    echo = [m for m in rig.run(0.1) if m.get_type() == "PARAM_VALUE"]
    assert echo and echo[0].param_id == "LAND_APR_SPD" and echo[0].param_value == pytest.approx(24.0)
    assert rig.ap.params.approach_speed_m_s == pytest.approx(24.0)
    rig.gcs.mav.param_request_read_send(1, 1, b"LAND_DH", -1)
    read = [m for m in rig.run(0.1) if m.get_type() == "PARAM_VALUE"]
    assert read[0].param_id == "LAND_DH" and read[0].param_value == pytest.approx(30.0)


def _download(rig, as_int=True):
    rig.gcs.mav.mission_request_list_send(1, 1)
    count = next(m for m in rig.run(0.1) if m.get_type() == "MISSION_COUNT").count
    items = []
    for seq in range(count):
        (rig.gcs.mav.mission_request_int_send if as_int else rig.gcs.mav.mission_request_send)(1, 1, seq)
        want = "MISSION_ITEM_INT" if as_int else "MISSION_ITEM"
        items.append(next(m for m in rig.run(0.05) if m.get_type() == want))
    rig.gcs.mav.mission_ack_send(1, 1, M.MAV_MISSION_ACCEPTED)
    return items


def test_mission_download_both_protocols(tmp_path, data_dir):
    rig = Rig(tmp_path)
    for as_int in (True, False):
        items = _download(rig, as_int)
        assert [i.command for i in items] == [it.command for it in rig.ap.mission.items]
        lat = items[3].x * (1e-7 if as_int else 1.0)
        # MISSION_ITEM carries float32 degrees (~0.2 m here); MISSION_ITEM_INT exists for that reason.
        assert lat == pytest.approx(rig.ap.mission.items[3].lat_deg, abs=1e-7 if as_int else 5e-6)


def test_mission_upload_then_download_identical(tmp_path, root, data_dir):
    rig = Rig(tmp_path)
    mission = ms.load_mission(root / "missions" / "egfd-17-circuit.waypoints")
    rig.gcs.mav.mission_count_send(1, 1, len(mission))
    acks = []
    for _ in range(200):
        msgs = rig.run(0.02)
        for m in msgs:
            if m.get_type() == "MISSION_REQUEST_INT":
                it = mission.items[m.seq]
                rig.gcs.mav.mission_item_int_send(1, 1, it.seq, it.frame, it.command, it.current, it.autocontinue,
                                                  it.param1, it.param2, it.param3, it.param4,
                                                  int(round(it.lat_deg * 1e7)), int(round(it.lon_deg * 1e7)), it.alt_m)
            if m.get_type() == "MISSION_ACK":
                acks.append(m)
        if acks:
            break
    assert acks and acks[0].type == M.MAV_MISSION_ACCEPTED
    back = _download(rig)
    assert [(b.command, b.frame) for b in back] == [(i.command, i.frame) for i in mission.items]
    for b, i in zip(back, mission.items, strict=True):  # z is float32 on the wire
        assert (b.x, b.y, b.z, b.param1, b.param3) == (
            int(round(i.lat_deg * 1e7)), int(round(i.lon_deg * 1e7)), pytest.approx(i.alt_m, abs=1e-4),
            pytest.approx(i.param1), pytest.approx(i.param3))


def test_upload_with_unsupported_command_is_refused(tmp_path, data_dir):
    rig = Rig(tmp_path)
    before = rig.ap.mission
    rig.gcs.mav.mission_count_send(1, 1, 2)
    for _ in range(50):
        for m in rig.run(0.02):
            if m.get_type() == "MISSION_REQUEST_INT":
                cmd = M.MAV_CMD_NAV_WAYPOINT if m.seq == 0 else M.MAV_CMD_DO_SET_SERVO
                rig.gcs.mav.mission_item_int_send(1, 1, m.seq, 3, cmd, 0, 1, 0, 0, 0, 0, 528000000, -41000000, 10)
            if m.get_type() == "MISSION_ACK":
                assert m.type == M.MAV_MISSION_UNSUPPORTED
                assert rig.ap.mission is before
                return
    pytest.fail("no MISSION_ACK")


def test_go_around_command_is_acked_and_flown(tmp_path, data_dir):
    rig = Rig(tmp_path)
    rig.run(1.0)
    rig.gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_GO_AROUND, 0, 100, 0, 0, 0, 0, 0, 0)
    acks = [m for m in rig.run(0.1) if m.get_type() == "COMMAND_ACK"]
    assert acks[0].command == M.MAV_CMD_DO_GO_AROUND and acks[0].result == M.MAV_RESULT_ACCEPTED
    assert went_around(rig)
    rig.gcs.mav.command_long_send(1, 1, 12345, 0, 0, 0, 0, 0, 0, 0, 0)
    acks = [m for m in rig.run(0.1) if m.get_type() == "COMMAND_ACK"]
    assert acks[0].result == M.MAV_RESULT_UNSUPPORTED
    texts = [m.text for m in rig.received if m.get_type() == "STATUSTEXT"]
    assert any("go-around" in t for t in texts)


def test_set_mode_loiter_and_back_to_auto(tmp_path, data_dir):
    rig = Rig(tmp_path)
    rig.gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 12, 0, 0, 0, 0, 0)
    rig.run(1.1)
    hb = [m for m in rig.received if m.get_type() == "HEARTBEAT"][-1]
    assert hb.custom_mode == 12 and rig.ap.phase is Phase.LOITER
    rig.gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 10, 0, 0, 0, 0, 0)
    rig.run(1.1)
    assert [m for m in rig.received if m.get_type() == "HEARTBEAT"][-1].custom_mode == 10


def test_garbage_and_truncated_packets_are_counted_not_fatal(tmp_path, data_dir):
    rig = Rig(tmp_path)
    good = rig.gcs.mav.command_long_encode(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 12, 0, 0, 0, 0, 0).pack(rig.gcs.mav)
    pipe = rig.gcs.transport
    pipe.send(os.urandom(300))
    pipe.send(good[:-5])  # truncated
    pipe.send(b"\xfd" + os.urandom(40))  # looks like MAVLink 2, is not
    rig.run(0.1)
    assert rig.vehicle.counters.bad_packets >= 2
    pipe.send(good)
    rig.run(0.1)
    assert rig.ap.phase is Phase.LOITER  # the good command still works after the garbage


def test_signing_rejects_unsigned_and_wrong_key(tmp_path, data_dir):
    key = bytes(range(32))
    rig = Rig(tmp_path, signing_key=key)
    rig.run(0.5)
    rig.gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_GO_AROUND, 0, 100, 0, 0, 0, 0, 0, 0)  # unsigned
    rig.run(0.2)
    assert rig.ap.phase is Phase.FINAL and rig.vehicle.counters.rejected_signature >= 1
    rig.gcs.setup_signing(bytes(32))  # the wrong key
    rig.gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_GO_AROUND, 0, 100, 0, 0, 0, 0, 0, 0)
    rig.run(0.2)
    assert rig.ap.phase is Phase.FINAL and rig.vehicle.counters.rejected_signature >= 2
    rig.gcs.setup_signing(key)
    rig.gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_GO_AROUND, 0, 100, 0, 0, 0, 0, 0, 0)
    rig.run(0.2)
    assert went_around(rig)
    assert rig.link.commands[-1].signed and rig.link.commands[-1].result == "ACCEPTED"


def test_tlog_reads_back_with_pymavlink(tmp_path, data_dir):
    from pymavlink import mavutil

    rig = Rig(tmp_path)
    rig.run(2.0)
    rig.gcs.mav.command_long_send(1, 1, M.MAV_CMD_DO_GO_AROUND, 0, 100, 0, 0, 0, 0, 0, 0)
    rig.run(0.5)
    rig.vehicle.close()
    log = mavutil.mavlink_connection(str(rig.tlog))
    seen = []
    while (m := log.recv_match()) is not None:
        seen.append(m.get_type())
    assert "HEARTBEAT" in seen and "COMMAND_LONG" in seen and "COMMAND_ACK" in seen


def test_lost_onboard_link_goes_around(tmp_path, data_dir):
    rig = Rig(tmp_path)
    onboard = Endpoint(rig.gcs.transport, 1, 191)
    for _ in range(3):
        onboard.mav.heartbeat_send(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
        rig.run(1.0)
    assert rig.ap.phase is Phase.FINAL
    rig.run(6.0)  # silence longer than LINK_LOST_TMO (5 s)
    assert rig.link.lost_link_triggered and went_around(rig)
