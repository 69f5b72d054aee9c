"""Message signing across processes: `runway-sitl autopilot --signing-key` on UDP, and a separate
process that sends MAV_CMD_DO_GO_AROUND unsigned or signed."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SENDER = textwrap.dedent(
    """
    import os, sys, time, hashlib
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil
    port, key_file = int(sys.argv[1]), sys.argv[2]
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    if key_file != "-":
        conn.setup_signing(open(key_file, "rb").read(), sign_outgoing=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:   # ping until the vehicle answers, then wait for final
        conn.mav.heartbeat_send(6, 8, 0, 0, 4)
        m = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.5)
        if m is not None and m.relative_alt < 100_000:
            break
    for _ in range(3):
        conn.mav.command_long_send(1, 1, 191, 0, 0, 0, 0, 0, 0, 0, 0)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0)
        print("ACK", None if ack is None else ack.result, flush=True)
        if ack is not None:
            break
    """
)


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned-rejected", "signed-accepted"])
def test_signing_decides_who_may_command(signed, tmp_path, root, data_dir):
    key = tmp_path / "key.bin"
    key.write_bytes(bytes(range(1, 33)))
    port = _port()
    out = tmp_path / "run"
    bin_dir = Path(sys.executable).parent
    autopilot = subprocess.Popen(
        [str(bin_dir / "runway-sitl"), "autopilot", "flight-only", "--mavlink-port", str(port),
         "--signing-key", str(key), "--speedup", "16", "--quiet", "--out", str(out)],
        cwd=root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    sender = subprocess.run([sys.executable, "-c", SENDER, str(port), str(key) if signed else "-"],
                            capture_output=True, text=True, timeout=120)
    try:
        autopilot.wait(timeout=120)
    finally:
        if autopilot.poll() is None:
            autopilot.kill()
    r = json.loads((out / "result.json").read_text())
    cmds = r["mavlink"]["commands"]
    if signed:
        assert "ACK 0" in sender.stdout  # MAV_RESULT_ACCEPTED
        assert r["outcome"] == "go-around" and r["touchdown"] is None
        assert cmds and cmds[0]["signed"] and cmds[0]["result"] == "ACCEPTED"
    else:
        assert "ACK 0" not in sender.stdout  # nothing acknowledged: the command was never acted on
        assert r["outcome"] == "landed"
        assert cmds == []
        assert r["mavlink"]["vehicle"]["rejected_signature"] >= 3  # heartbeats and the commands
        assert r["mavlink"]["rejected"]
