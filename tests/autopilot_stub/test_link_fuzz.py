"""Property-based fuzzing (Hypothesis) of every MAVLink handler of the autopilot link, through the
real encoder, pipe, decoder and autopilot. Arbitrary float32 values (NaN and infinities included),
random message sequences and mission-protocol conversations; after each: no handler error, nothing
non-finite in the autopilot's parameters, settings, rates, mission or controls, the flown mission
kept unless an upload was accepted, and exactly one COMMAND_ACK for every command addressed to us.

The default suite runs a bounded, seeded (derandomized) set; ``-m slow`` runs the long one.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import astuple

import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st
from link_rig import MISSION, LinkRig, M

from autopilot_stub import link_checks as lc
from autopilot_stub import mission as ms
from autopilot_stub import params as pm
from autopilot_stub.endpoint import Endpoint, MemoryPipe

QUICK = settings(derandomize=True, database=None, max_examples=200, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
LONG = settings(derandomize=False, database=None, max_examples=1500, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

f32 = st.floats(width=32, allow_nan=True, allow_infinity=True)
f32_edge = st.one_of(f32, st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -1.0, 1.0, 95.0, 1e30, -1e30]))
u8 = st.integers(0, 255)
u16 = st.integers(0, 65535)
i32 = st.integers(-(2**31), 2**31 - 1)
small_seq = st.one_of(st.integers(0, 10), u16)
target = st.sampled_from([0, 1, 1, 2])
mission_type = st.sampled_from([0, 0, 0, 1, 2, 255])
known_commands = [M.MAV_CMD_DO_GO_AROUND, M.MAV_CMD_NAV_LAND, M.MAV_CMD_DO_LAND_START, M.MAV_CMD_DO_SET_MODE,
                  M.MAV_CMD_MISSION_START, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_REQUEST_MESSAGE]
command_id = st.one_of(st.sampled_from(known_commands), u16)
item_command = st.one_of(st.sampled_from(sorted(ms.SUPPORTED_COMMANDS)), u16)
frame = st.one_of(st.sampled_from(sorted(ms.SUPPORTED_FRAMES)), u8)
param_name = st.one_of(st.sampled_from([s.name.encode() for s in pm.SPECS]), st.text(max_size=16).map(
    lambda t: t.encode("utf-8", "replace")[:16]))
msg_id_param = st.one_of(f32_edge, st.sampled_from([float(M.MAVLINK_MSG_ID_ATTITUDE), 269.0, 245.0, 0.0]))

# (pymavlink send method, arguments) for each message type the link handles.
OPS = st.one_of(
    st.tuples(st.just("command_long"), st.tuples(target, u8, command_id, u8, msg_id_param, f32_edge, f32_edge,
                                                 f32_edge, f32_edge, f32_edge, f32_edge)),
    st.tuples(st.just("command_int"), st.tuples(target, u8, u8, command_id, u8, u8, msg_id_param, f32_edge,
                                                f32_edge, f32_edge, i32, i32, f32_edge)),
    st.tuples(st.just("param_set"), st.tuples(target, u8, param_name, f32_edge, u8)),
    st.tuples(st.just("param_request_read"), st.tuples(target, u8, param_name, st.integers(-32768, 32767))),
    st.tuples(st.just("param_request_list"), st.tuples(target, u8)),
    st.tuples(st.just("mission_count"), st.tuples(target, u8, st.one_of(st.integers(0, 12), u16), mission_type)),
    st.tuples(st.just("mission_item_int"), st.tuples(target, u8, small_seq, frame, item_command, u8, u8, f32_edge,
                                                     f32_edge, f32_edge, f32_edge, i32, i32, f32_edge,
                                                     mission_type)),
    st.tuples(st.just("mission_item"), st.tuples(target, u8, small_seq, frame, item_command, u8, u8, f32_edge,
                                                 f32_edge, f32_edge, f32_edge, f32_edge, f32_edge, f32_edge,
                                                 mission_type)),
    st.tuples(st.just("mission_request_list"), st.tuples(target, u8, mission_type)),
    st.tuples(st.just("mission_request_int"), st.tuples(target, u8, small_seq, mission_type)),
    st.tuples(st.just("mission_request"), st.tuples(target, u8, small_seq, mission_type)),
    st.tuples(st.just("mission_ack"), st.tuples(target, u8, u8, mission_type)),
    st.tuples(st.just("mission_set_current"), st.tuples(target, u8, small_seq)),
    st.tuples(st.just("mission_clear_all"), st.tuples(target, u8, mission_type)),
    st.tuples(st.just("request_data_stream"), st.tuples(target, u8, u8, u16, u8)),
    st.tuples(st.just("heartbeat"), st.tuples(u8, u8, u8, st.integers(0, 2**32 - 1), u8)),
)
STEP = st.tuples(st.just("step"), st.one_of(st.integers(1, 3), st.just(60)))  # 60 ticks: upload timeouts


def _finite(values) -> bool:
    """Every number finite, nested tuples (the gate heights, say) included; text is not a number."""
    return all(_finite(v) if isinstance(v, tuple | list) else
               (v is None or isinstance(v, bool | str) or math.isfinite(v)) for v in values)


def check_invariants(rig: LinkRig, sent_commands: Counter, accepted_upload: bool) -> None:
    assert rig.vehicle.counters.handler_errors == 0, rig.link.handler_errors
    assert _finite(astuple(rig.ap.params))
    assert _finite((rig.link.settings.lost_link_timeout_s, rig.link.settings.lost_link_action))
    assert rig.link.settings.lost_link_action in (pm.LOST_LINK_CONTINUE, pm.LOST_LINK_GO_AROUND)
    assert _finite(rig.link.rates.values())
    assert _finite(astuple(rig.last_controls))
    mission = rig.ap.mission
    assert all(_finite(astuple(it)) for it in mission.items)
    if accepted_upload:
        ms.validate(mission)
        assert lc.validate_mission_shape(list(mission.items)) is None
    else:
        assert mission is MISSION
    acks = Counter(a.command for a in rig.of_type(rig.received, "COMMAND_ACK"))
    assert acks == sent_commands


def run_ops(ops: list) -> None:
    rig = LinkRig()
    sent: Counter = Counter()
    for name, args in ops:
        if name == "step":
            rig.step(args)
            continue
        getattr(rig.gcs.mav, f"{name}_send")(*args)
        if name in ("command_long", "command_int") and args[0] in (0, 1):
            sent[args[2] if name == "command_long" else args[3]] += 1
    rig.step(2)
    event(f"{len(ops)} ops, {sum(sent.values())} commands, {len(rig.received)} messages back")
    accepted = any(a.type == M.MAV_MISSION_ACCEPTED for a in rig.of_type(rig.received, "MISSION_ACK"))
    check_invariants(rig, sent, accepted)


SEQUENCES = st.lists(st.one_of(OPS, STEP), min_size=1, max_size=25)
test_random_message_sequences = QUICK(given(SEQUENCES)(run_ops))
test_random_message_sequences_long = pytest.mark.slow(LONG(given(SEQUENCES)(run_ops)))


# A mission upload that follows the protocol but carries arbitrary values --------------------------

ITEM_FIELDS = st.tuples(frame, item_command, f32_edge, f32_edge, f32_edge, f32_edge, f32_edge, f32_edge, f32_edge)


def _plausible(k: int):
    """A real mission item perturbed in some fields, so that uploads get deep into the checks."""
    base = MISSION.items[min(k, len(MISSION) - 1)]
    return st.tuples(
        st.one_of(st.just(base.frame), frame), st.one_of(st.just(base.command), item_command),
        *[st.one_of(st.just(v), f32_edge) for v in (base.param1, base.param2, base.param3, base.param4,
                                                    base.lat_deg, base.lon_deg, base.alt_m)],
    )


UPLOADS = st.integers(2, 9).flatmap(lambda n: st.tuples(st.just(n), st.tuples(*[
    st.one_of(_plausible(k), ITEM_FIELDS) for k in range(n)]), st.booleans()))


def run_upload(upload) -> None:
    count, fields, as_int = upload
    rig = LinkRig()
    rig.gcs.mav.mission_count_send(1, 1, count)
    ack = None
    for _ in range(3 * count + 5):
        for m in rig.step():
            if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and m.seq < count:
                fr, cmd, p1, p2, p3, p4, x, y, z = fields[m.seq]
                if as_int:
                    xi = 0 if math.isnan(x) else int(max(min(x * 1e7, 2**31 - 1), -(2**31)))
                    yi = 0 if math.isnan(y) else int(max(min(y * 1e7, 2**31 - 1), -(2**31)))
                    rig.gcs.mav.mission_item_int_send(1, 1, m.seq, fr, cmd, 0, 1, p1, p2, p3, p4, xi, yi, z)
                else:
                    rig.gcs.mav.mission_item_send(1, 1, m.seq, fr, cmd, 0, 1, p1, p2, p3, p4, x, y, z)
            if m.get_type() == "MISSION_ACK":
                ack = m
        if ack is not None:
            break
    assert ack is not None  # every upload ends with an answer
    event(f"MISSION_ACK {M.enums['MAV_MISSION_RESULT'][ack.type].name}")
    rig.step(5)  # fly a little on whatever mission is now loaded
    check_invariants(rig, Counter(), ack.type == M.MAV_MISSION_ACCEPTED)
    assert (ack.type == M.MAV_MISSION_ACCEPTED) == (rig.vehicle.counters.rejected_mission == 0)


test_protocol_uploads_with_arbitrary_values = QUICK(given(UPLOADS)(run_upload))
test_protocol_uploads_with_arbitrary_values_long = pytest.mark.slow(LONG(given(UPLOADS)(run_upload)))


# The pure checks and the decoder on their own ------------------------------------------------------

@QUICK
@given(command_id, st.lists(f32_edge, min_size=7, max_size=7))
def test_validate_command_never_raises_and_passes_only_usable_params(command, params):
    r = lc.validate_command(command, params)
    if r is None and command in lc.COMMAND_PARAMS:
        for i, bound in lc.COMMAND_PARAMS[command].items():
            assert bound.nan_ok and math.isnan(params[i]) or bound.lo <= params[i] <= bound.hi
    else:
        assert r is None or r[0] == M.MAV_RESULT_DENIED


@QUICK
@given(st.sampled_from(pm.SPECS), f32_edge)
def test_param_values_are_stored_only_when_finite_and_in_bounds(spec, value):
    settings_ = pm.LinkSettings()
    base = LinkRig().ap.params
    if pm.check_value(spec, value) is None:
        stored = pm.get(spec, pm.set_value(spec, value, base, settings_), settings_)
        assert math.isfinite(stored) and spec.lo <= stored <= spec.hi
    else:
        with pytest.raises(ValueError, match=spec.name):
            pm.set_value(spec, value, base, settings_)


@QUICK
@given(st.binary(max_size=600))
def test_decoder_survives_any_bytes(data):
    a, b = MemoryPipe.pair()
    ep = Endpoint(a, 1, 1)
    b.send(data)
    b.send(data[: len(data) // 2])
    msgs = ep.poll()
    assert len(msgs) <= ep.max_messages_per_poll and ep.counters.received == len(msgs)



@example(upload=(4, ((0, 16, 0.0, 0.0, 0.0, 0.0, 52.814462, -4.130031, 6.1),
                     (3, 22, 8.0, 0.0, 0.0, 0.0, 52.814462, -4.130031, 40.0),
                     (3, 16, 0.0, 0.0, 0.0, 0.0, 52.800311, -4.125835, 100.0),
                     (3, 20, 0.0, 0.0, 0.0, 0.0, 52.798769, -4.114833, 150.0)), False))
@settings(max_examples=1, database=None)
@given(UPLOADS)
def test_an_upload_with_rtl_is_answered(upload) -> None:
    """Found by the long fuzz run: a command the mission module flies (RTL) that the link's table
    of parameters did not know ended the upload without a MISSION_ACK."""
    run_upload(upload)
