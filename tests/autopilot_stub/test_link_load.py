"""The link under load: a bounded peer table with expiry, per-peer token buckets, and a bound on
the work per autopilot tick, so that floods cannot put the autopilot's clock behind. Clocks are
injected; the bounds are asserted as counts of work done, never as wall-clock times."""

from __future__ import annotations

import socket

import pytest
from link_rig import LinkRig, M

from autopilot_stub.endpoint import MAX_MESSAGES_PER_POLL, PeerTable, UdpServer


def test_twenty_thousand_source_ports_fill_the_table_and_no_more():
    table = PeerTable(max_peers=16, timeout_s=15.0)
    gcs = ("10.0.0.1", 14550)
    assert table.admit(gcs, 0.0)
    admitted = sum(table.admit(("10.0.0.2", 1024 + i), 0.0 + i * 1.5e-5) for i in range(20_000))
    assert admitted == 15 and len(table) == 16
    assert table.stats.peers_rejected == 20_000 - 15
    assert table.admit(gcs, 0.5)  # the ground station keeps its place: a new port cannot push it out


def test_silent_peers_expire_and_make_room():
    table = PeerTable(max_peers=2, timeout_s=10.0)
    assert table.admit(("a", 1), 0.0) and table.admit(("b", 1), 5.0)
    assert not table.admit(("c", 1), 9.0)
    assert table.admit(("c", 1), 10.5)  # "a" was silent 10 s: expired
    assert table.addresses == [("b", 1), ("c", 1)] and table.stats.peers_expired == 1
    table.expire(100.0)
    assert len(table) == 0 and table.stats.peers_expired == 3


def test_a_flood_from_one_peer_is_held_to_its_rate():
    table = PeerTable(rate_hz=200.0, burst=400)
    peer = ("10.0.0.9", 5000)
    # 10,000 datagrams in one second, spread evenly: the burst, then 200 a second.
    passed = sum(table.admit(peer, i * 1e-4) for i in range(10_000))
    assert 400 + 190 <= passed <= 400 + 201
    assert table.stats.rate_limited == 10_000 - passed
    quiet = sum(table.admit(peer, 10.0 + i * 0.1) for i in range(50))  # then 10 a second: all pass
    assert quiet == 50


def test_peer_table_arguments_are_checked():
    with pytest.raises(ValueError, match="positive"):
        PeerTable(max_peers=0)
    with pytest.raises(ValueError, match="positive"):
        PeerTable(rate_hz=float("nan"))


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_udp_server_bounds_peers_and_reads_per_call():
    clock = _Clock()
    server = UdpServer("127.0.0.1", 0, PeerTable(max_peers=4, timeout_s=15.0), clock=clock,
                       max_datagrams_per_receive=64)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(10)]
    try:
        for s in socks:
            s.sendto(b"x", server.address)
        got = []
        for _ in range(5):
            got.extend(server.receive())
        assert len(got) == 4 and len(server.peers) == 4 and server.stats.peers_rejected == 6
        for _ in range(300):
            socks[0].sendto(b"y", server.address)
        first = server.receive()
        assert len(first) == 64  # the rest waits in the socket buffer for later calls
        while server.receive():
            pass
        clock.t = 20.0  # everyone silent for 20 s
        server.receive()
        assert server.peers == [] and server.stats.peers_expired == 4
    finally:
        for s in socks:
            s.close()
        server.close()


def test_a_port_in_use_is_an_error():
    first = UdpServer("127.0.0.1", 0)
    try:
        with pytest.raises(OSError):
            UdpServer("127.0.0.1", first.address[1])
    finally:
        first.close()


def test_a_flood_is_cut_at_the_per_tick_bound_and_the_link_still_answers():
    rig = LinkRig()
    hb = rig.gcs.mav.heartbeat_encode(6, 8, 0, 0, 4).pack(rig.gcs.mav)
    for _ in range(5000):
        rig.gcs.transport.send(hb)
    rig.step()
    c = rig.vehicle.counters
    assert c.received == MAX_MESSAGES_PER_POLL and c.dropped_overload == 5000 - MAX_MESSAGES_PER_POLL
    # One datagram stuffed with many packets is cut at the bound too.
    rig.gcs.transport.send(hb * 1000)
    rig.step()
    assert c.received == 2 * MAX_MESSAGES_PER_POLL and c.dropped_overload == 5000 - MAX_MESSAGES_PER_POLL + 1
    acks = rig.command(M.MAV_CMD_DO_GO_AROUND, 0)
    assert acks and acks[0].result == M.MAV_RESULT_ACCEPTED


def test_counters_are_plain_ints_for_result_json():
    rig = LinkRig()
    rig.command(M.MAV_CMD_DO_SET_MODE, 1, float("nan"))
    d = rig.vehicle.counters.__dict__
    assert all(type(v) is int for v in d.values())
    for name in ("dropped_overload", "rate_limited", "peers_rejected", "peers_expired", "rejected_command",
                 "rejected_param", "rejected_mission", "rejected_replay", "handler_errors"):
        assert name in d
    assert d["rejected_command"] == 1
