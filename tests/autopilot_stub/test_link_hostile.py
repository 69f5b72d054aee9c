"""The hostile MAVLink inputs of issue 13, each as a regression test through the real link: every
one is refused with the proper answer, counted, and leaves the autopilot flying as before."""

from __future__ import annotations

import math
from dataclasses import astuple, replace

import pytest
from link_rig import MISSION, LinkRig, M

from autopilot_stub import mission as ms
from autopilot_stub import params as pm
from autopilot_stub.guidance import Phase

NAN, INF = math.nan, math.inf


def _finite_state(rig: LinkRig) -> None:
    """No counted handler error, and nothing non-finite in the params, link settings or controls."""
    assert rig.vehicle.counters.handler_errors == 0, rig.link.handler_errors
    flat = [x for v in astuple(rig.ap.params) for x in (v if isinstance(v, tuple) else (v,))]
    assert all(math.isfinite(v) for v in flat if v is not None and not isinstance(v, str))
    assert math.isfinite(rig.link.settings.lost_link_timeout_s) and rig.link.settings.lost_link_action in (0, 1)
    assert all(math.isfinite(v) for v in astuple(rig.last_controls))
    assert all(math.isfinite(r) for r in rig.link.rates.values())


# Commands ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("as_int", [False, True], ids=["COMMAND_LONG", "COMMAND_INT"])
@pytest.mark.parametrize(("command", "params"), [
    (M.MAV_CMD_DO_SET_MODE, (1, NAN)),
    (M.MAV_CMD_DO_SET_MODE, (NAN, 12)),
    (M.MAV_CMD_DO_SET_MODE, (1, INF)),
    (M.MAV_CMD_DO_SET_MODE, (1, -12)),
    (M.MAV_CMD_DO_SET_MODE, (1, 12.5)),
    (M.MAV_CMD_SET_MESSAGE_INTERVAL, (NAN, 100_000)),
    (M.MAV_CMD_SET_MESSAGE_INTERVAL, (INF, 100_000)),
    (M.MAV_CMD_SET_MESSAGE_INTERVAL, (M.MAVLINK_MSG_ID_ATTITUDE, NAN)),
    (M.MAV_CMD_SET_MESSAGE_INTERVAL, (M.MAVLINK_MSG_ID_ATTITUDE, 1e-30)),  # a rate of 1e36 Hz
    (M.MAV_CMD_SET_MESSAGE_INTERVAL, (M.MAVLINK_MSG_ID_ATTITUDE, -INF)),
    (M.MAV_CMD_REQUEST_MESSAGE, (NAN,)),
    (M.MAV_CMD_REQUEST_MESSAGE, (INF,)),
    (M.MAV_CMD_REQUEST_MESSAGE, (-1,)),
    (M.MAV_CMD_DO_GO_AROUND, (NAN,)),
    (M.MAV_CMD_DO_GO_AROUND, (INF,)),
    (M.MAV_CMD_NAV_LAND, (NAN,)),
    (M.MAV_CMD_NAV_LAND, (0, 7)),  # precision-land mode 7 does not exist
    (M.MAV_CMD_NAV_LAND, (0, 0, 0, INF)),
    (M.MAV_CMD_MISSION_START, (NAN,)),
    (M.MAV_CMD_MISSION_START, (1e12,)),
])
def test_unusable_command_params_are_denied_acked_and_counted(command, params, as_int):
    rig = LinkRig()
    rig.step(5)
    phase, current, rates = rig.ap.phase, rig.ap.current, dict(rig.link.rates)
    if as_int and command == M.MAV_CMD_NAV_LAND and len(params) > 4:
        pytest.skip("COMMAND_INT carries lat/lon as int32: nothing non-finite to send")
    acks = rig.command(command, *params, as_int=as_int)
    assert [(a.command, a.result) for a in acks] == [(command, M.MAV_RESULT_DENIED)]
    assert rig.vehicle.counters.rejected_command == 1
    assert (rig.ap.phase, rig.ap.current) == (phase, current) and rig.link.rates == rates
    rig.step(5)
    _finite_state(rig)


def test_nav_land_with_a_latitude_of_95_is_denied():
    rig = LinkRig()
    acks = rig.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 95.0, 0.0, 10.0)
    assert acks[0].result == M.MAV_RESULT_DENIED


def test_nav_land_as_the_onboard_computer_sends_it_is_accepted():
    """NaN yaw and landing point mean "not given" (vision/onboard.py sends them so)."""
    rig = LinkRig()
    acks = rig.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, NAN, NAN, NAN)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED and rig.vehicle.counters.rejected_command == 0
    acks = rig.command(M.MAV_CMD_NAV_LAND, 0, 0, 0, NAN, INF, NAN, NAN)
    assert acks[0].result == M.MAV_RESULT_DENIED


def test_go_around_after_hostile_commands_still_works():
    rig = LinkRig()
    for p in ((1, NAN), (1, INF)):
        rig.command(M.MAV_CMD_DO_SET_MODE, *p)
    rig.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, NAN, NAN)
    rig.command(M.MAV_CMD_DO_GO_AROUND, NAN)
    assert rig.ap.phase in (Phase.APPROACH, Phase.FINAL)
    acks = rig.command(M.MAV_CMD_DO_GO_AROUND, 0)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED and rig.ap.phase is Phase.GO_AROUND
    assert rig.vehicle.counters.rejected_command == 4


def test_valid_set_message_interval_still_sets_the_rate():
    rig = LinkRig()
    acks = rig.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 200_000)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED and rig.link.rates["ATTITUDE"] == pytest.approx(5.0)
    acks = rig.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, -1)
    assert acks[0].result == M.MAV_RESULT_ACCEPTED and rig.link.rates["ATTITUDE"] == 0.0


# Parameters --------------------------------------------------------------------------------------

def _set(rig: LinkRig, name: str, value: float):
    rig.gcs.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    return rig.of_type(rig.step(), "PARAM_VALUE")


@pytest.mark.parametrize("spec", pm.SPECS, ids=[s.name for s in pm.SPECS])
@pytest.mark.parametrize("value", [NAN, INF, -INF, 1e30, -1e30], ids=["nan", "inf", "-inf", "huge", "-huge"])
def test_param_set_refuses_non_finite_and_out_of_bounds(spec, value):
    rig = LinkRig()
    before = pm.get(spec, rig.ap.params, rig.link.settings)
    params_before = rig.ap.params
    echo = _set(rig, spec.name, value)
    assert len(echo) == 1 and echo[0].param_id == spec.name
    assert echo[0].param_value == pytest.approx(before)  # the unchanged value is the answer
    assert rig.ap.params == params_before and pm.get(spec, rig.ap.params, rig.link.settings) == before
    assert rig.vehicle.counters.rejected_param == 1
    rig.step(3)
    _finite_state(rig)


@pytest.mark.parametrize("spec", pm.SPECS, ids=[s.name for s in pm.SPECS])
def test_param_set_just_outside_the_bounds_is_refused(spec):
    rig = LinkRig()
    before = pm.get(spec, rig.ap.params, rig.link.settings)
    for v in (spec.lo - 0.5, spec.hi + 0.5):
        assert _set(rig, spec.name, v)[0].param_value == pytest.approx(before)
    assert rig.vehicle.counters.rejected_param == 2


def test_link_lost_act_must_be_0_or_1():
    rig = LinkRig()
    assert _set(rig, "LINK_LOST_ACT", 0.5)[0].param_value == 1.0
    assert _set(rig, "LINK_LOST_ACT", 0.0)[0].param_value == 0.0
    assert rig.link.settings.lost_link_action == pm.LOST_LINK_CONTINUE


def test_link_lost_tmo_nan_does_not_trigger_a_go_around_while_heartbeats_arrive():
    rig = LinkRig()
    _set(rig, "LINK_LOST_TMO", NAN)
    onboard = rig.gcs.__class__(rig.gcs.transport, 1, 191, clock=rig.sim_time, signing_clock=rig.unix_time)
    for _ in range(4):
        onboard.mav.heartbeat_send(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, M.MAV_STATE_ACTIVE)
        rig.step(50)
    assert rig.link.onboard_seen and not rig.link.lost_link_triggered
    assert rig.ap.phase is Phase.FINAL  # where a lost link would act; it did not
    assert rig.link.settings.lost_link_timeout_s == 5.0


def test_unknown_parameter_is_counted_and_not_answered():
    rig = LinkRig()
    assert _set(rig, "NO_SUCH_PARAM", 1.0) == []
    assert rig.vehicle.counters.rejected_param == 1


def test_a_valid_param_set_still_applies():
    rig = LinkRig()
    assert _set(rig, "LAND_APR_SPD", 24.0)[0].param_value == pytest.approx(24.0)
    assert rig.ap.params.approach_speed_m_s == pytest.approx(24.0)
    assert rig.vehicle.counters.rejected_param == 0


# Mission uploads ---------------------------------------------------------------------------------

def _items(mission: ms.Mission = MISSION) -> list[ms.MissionItem]:
    return list(mission.items)


def _same(a: ms.Mission, b: ms.Mission) -> bool:
    """The same mission, up to the float32 altitudes of the wire."""
    return len(a) == len(b) and all(
        (x.command, x.frame, round(x.lat_deg, 7), round(x.lon_deg, 7)) == (y.command, y.frame, round(y.lat_deg, 7),
                                                                            round(y.lon_deg, 7))
        and x.alt_m == pytest.approx(y.alt_m, abs=1e-4) for x, y in zip(a.items, b.items, strict=True))


def _rejected(rig: LinkRig, acks, result: int) -> None:
    assert [a.type for a in acks] == [result], [a.type for a in acks]
    assert rig.ap.mission is MISSION  # the flown mission is kept
    assert rig.vehicle.counters.rejected_mission >= 1
    rig.step(5)
    _finite_state(rig)


def test_upload_with_a_gap_in_the_sequence():
    rig = LinkRig()
    items = _items()[:3] + [replace(MISSION.items[7], seq=7)] + _items()[3:]
    acks = rig.upload(items, count=3, seqs=[0, 1, 3])  # sends seq 0, 1, then 7
    _rejected(rig, acks, M.MAV_MISSION_INVALID_SEQUENCE)


def test_upload_out_of_order():
    rig = LinkRig()
    acks = rig.upload(_items(), seqs=[0, 2, 1])
    _rejected(rig, acks, M.MAV_MISSION_INVALID_SEQUENCE)


def test_a_repeated_item_is_answered_with_the_request_again():
    rig = LinkRig()
    acks = rig.upload(_items(), seqs=[0, 1, 1, *range(2, len(MISSION))])
    assert [a.type for a in acks] == [M.MAV_MISSION_ACCEPTED]
    assert _same(rig.ap.mission, MISSION) and rig.vehicle.counters.rejected_mission == 0


@pytest.mark.parametrize(("count", "result"), [
    (0, M.MAV_MISSION_INVALID), (1, M.MAV_MISSION_INVALID), (1001, M.MAV_MISSION_NO_SPACE),
    (65535, M.MAV_MISSION_NO_SPACE),
])
def test_upload_counts_out_of_range(count, result):
    rig = LinkRig()
    rig.gcs.mav.mission_count_send(1, 1, count)
    acks = rig.of_type(rig.step(2), "MISSION_ACK")
    _rejected(rig, acks, result)
    assert not rig.of_type(rig.received, "MISSION_REQUEST_INT")


@pytest.mark.parametrize(("index", "change", "result"), [
    (0, {"lat_deg": 95.0}, M.MAV_MISSION_INVALID_PARAM5_X),  # home at latitude 95
    (0, {"lon_deg": -181.0}, M.MAV_MISSION_INVALID_PARAM6_Y),
    (0, {"alt_m": NAN}, M.MAV_MISSION_INVALID_PARAM7),
    (0, {"alt_m": INF}, M.MAV_MISSION_INVALID_PARAM7),
    (3, {"alt_m": 1e9}, M.MAV_MISSION_INVALID_PARAM7),
    (3, {"alt_m": -INF}, M.MAV_MISSION_INVALID_PARAM7),
    (4, {"param3": NAN}, M.MAV_MISSION_INVALID_PARAM3),  # a NaN loiter radius
    (4, {"param1": INF}, M.MAV_MISSION_INVALID_PARAM1),
    (8, {"param1": NAN}, M.MAV_MISSION_INVALID_PARAM1),
    (2, {"param4": INF}, M.MAV_MISSION_INVALID_PARAM4),
    (2, {"frame": 12}, M.MAV_MISSION_UNSUPPORTED_FRAME),
    (2, {"frame": ms.FRAME_MISSION}, M.MAV_MISSION_UNSUPPORTED_FRAME),  # a NAV item without a position
    (2, {"command": M.MAV_CMD_DO_SET_SERVO}, M.MAV_MISSION_UNSUPPORTED),  # not flown by this stub
    (2, {"command": 60000}, M.MAV_MISSION_UNSUPPORTED),
])
def test_upload_with_an_unusable_item(index, change, result):
    rig = LinkRig()
    items = _items()
    items[index] = replace(items[index], **change)
    acks = rig.upload(items, as_int=False)  # MISSION_ITEM: float coordinates can carry NaN
    _rejected(rig, acks, result)


def _with(*extra: ms.MissionItem) -> list[ms.MissionItem]:
    return [*_items()[:6], *extra, *_items()[6:]]


def _jump(target: float, repeat: float, seq: int = 6) -> ms.MissionItem:
    return ms.MissionItem(seq=seq, command=ms.DO_JUMP, frame=ms.FRAME_MISSION, param1=target, param2=repeat)


@pytest.mark.parametrize(("jump", "result"), [
    (_jump(NAN, 1), M.MAV_MISSION_INVALID_PARAM1),
    (_jump(2, NAN), M.MAV_MISSION_INVALID_PARAM2),
    (_jump(INF, 1), M.MAV_MISSION_INVALID_PARAM1),
    (_jump(2, 1e9), M.MAV_MISSION_INVALID_PARAM2),
    (_jump(2.5, 1), M.MAV_MISSION_INVALID_PARAM1),
    (_jump(40, 1), M.MAV_MISSION_INVALID_PARAM1),  # not an item of this mission
    (_jump(0, 1), M.MAV_MISSION_INVALID_PARAM1),  # home
    (_jump(6, 1), M.MAV_MISSION_INVALID_PARAM1),  # itself
])
def test_upload_with_a_bad_do_jump(jump, result):
    rig = LinkRig()
    items = [replace(it, seq=i) for i, it in enumerate(_with(jump))]
    _rejected(rig, rig.upload(items, as_int=False), result)


def test_upload_with_a_do_jump_loop_without_nav_items():
    rig = LinkRig()
    items = _items()[:6] + [
        ms.MissionItem(seq=6, command=ms.DO_LAND_START, frame=ms.FRAME_MISSION), _jump(6, -1, seq=7),
    ] + [replace(it, seq=i + 8) for i, it in enumerate(_items()[6:])]
    _rejected(rig, rig.upload(items), M.MAV_MISSION_INVALID)


def test_upload_of_home_plus_only_do_items():
    rig = LinkRig()
    items = [MISSION.home, ms.MissionItem(seq=1, command=ms.DO_CHANGE_SPEED, frame=ms.FRAME_MISSION, param2=20)]
    _rejected(rig, rig.upload(items), M.MAV_MISSION_INVALID)
    rig2 = LinkRig()
    items.append(ms.MissionItem(seq=2, command=ms.DO_LAND_START, frame=ms.FRAME_MISSION))
    _rejected(rig2, rig2.upload(items), M.MAV_MISSION_INVALID)


def test_a_good_upload_after_a_bad_one_is_accepted():
    rig = LinkRig()
    bad = _items()
    bad[0] = replace(bad[0], lat_deg=95.0)
    _rejected(rig, rig.upload(bad), M.MAV_MISSION_INVALID_PARAM5_X)
    acks = rig.upload(_items())
    assert [a.type for a in acks] == [M.MAV_MISSION_ACCEPTED] and _same(rig.ap.mission, MISSION)


def test_nan_in_unused_fields_is_stored_as_zero():
    """MAVLink's "unused" NaN (yaw of a waypoint, the position of a DO item) is accepted and stored
    as 0: nothing non-finite enters the mission."""
    rig = LinkRig()
    items = _items()
    items[2] = replace(items[2], param4=NAN)
    items[6] = replace(items[6], lat_deg=NAN, lon_deg=NAN, alt_m=NAN, param1=NAN)
    acks = rig.upload(items, as_int=False)
    assert [a.type for a in acks] == [M.MAV_MISSION_ACCEPTED]
    assert all(math.isfinite(v) for it in rig.ap.mission.items for v in astuple(it))
    assert rig.ap.mission.items[2].param4 == 0.0 and rig.ap.mission.items[6].lat_deg == 0.0


def test_items_from_another_peer_do_not_disturb_an_upload():
    rig = LinkRig()
    other = rig.gcs.__class__(rig.gcs.transport, 250, 190, clock=rig.sim_time, signing_clock=rig.unix_time)
    rig.gcs.mav.mission_count_send(1, 1, len(MISSION))
    rig.step()
    other.mav.mission_count_send(1, 1, 3)  # a second uploader: denied
    it = MISSION.items[5]
    other.mav.mission_item_int_send(1, 1, 0, it.frame, it.command, 0, 1, 0, 0, 0, 0, 0, 0, 0)  # stray item
    acks = rig.of_type(rig.step(), "MISSION_ACK")
    assert [(a.type, a.target_system) for a in acks] == [(M.MAV_MISSION_DENIED, 250)]
    assert rig.vehicle.counters.rejected_mission == 2
    # the first upload carries on
    acks = rig.upload(_items())
    assert [a.type for a in acks] == [M.MAV_MISSION_ACCEPTED]


def test_mission_clear_all_is_refused_and_the_mission_kept():
    rig = LinkRig()
    rig.gcs.mav.mission_clear_all_send(1, 1)
    acks = rig.of_type(rig.step(), "MISSION_ACK")
    _rejected(rig, acks, M.MAV_MISSION_DENIED)


def test_mission_download_of_other_types_is_empty_and_out_of_range_is_refused():
    rig = LinkRig()
    rig.gcs.mav.mission_request_list_send(1, 1, M.MAV_MISSION_TYPE_FENCE)
    counts = rig.of_type(rig.step(), "MISSION_COUNT")
    assert [(c.count, c.mission_type) for c in counts] == [(0, M.MAV_MISSION_TYPE_FENCE)]
    rig.gcs.mav.mission_request_int_send(1, 1, 9999)
    acks = rig.of_type(rig.step(), "MISSION_ACK")
    assert [a.type for a in acks] == [M.MAV_MISSION_INVALID_SEQUENCE]
    rig.gcs.mav.mission_set_current_send(1, 1, 9999)
    cur = rig.of_type(rig.step(), "MISSION_CURRENT")
    assert cur and cur[0].seq == rig.ap.current


def test_garbage_datagrams_never_reach_a_handler_error():
    import random

    rig = LinkRig()
    rnd = random.Random(13)
    for _ in range(200):
        rig.gcs.transport.send(bytes(rnd.getrandbits(8) for _ in range(rnd.randint(0, 300))))
        rig.gcs.transport.send(b"\xfd" + bytes(rnd.getrandbits(8) for _ in range(rnd.randint(0, 60))))
    rig.step(3)
    assert rig.vehicle.counters.bad_packets > 0
    _finite_state(rig)
