"""A real ground station, MAVProxy, against `runway-sitl autopilot` over UDP: it sees the vehicle,
its mode and position, uploads a QGC WPL 110 mission with `wp load`, downloads it back identical,
and sets the mode. MAVProxy is driven through its standard input, waiting for each answer."""

from __future__ import annotations

import queue
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from autopilot_stub import mission as ms


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Console:
    def __init__(self, cmd: list[str], cwd: Path) -> None:
        self.proc = subprocess.Popen(cmd, cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def send(self, text: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(text + "\n")
        self.proc.stdin.flush()

    def expect(self, needle: str, timeout_s: float = 30.0) -> str:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                continue
            self.seen.append(line)
            if needle in line:
                return line
        raise AssertionError(f"MAVProxy never printed {needle!r}; last lines:\n" + "\n".join(self.seen[-30:]))

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)


def test_mavproxy_connects_uploads_downloads_and_sets_mode(tmp_path, root, data_dir):
    port = _free_udp_port()
    bin_dir = Path(sys.executable).parent
    autopilot = subprocess.Popen(
        [str(bin_dir / "runway-sitl"), "autopilot", "flight-only", "--mavlink-port", str(port), "--quiet",
         "--out", str(tmp_path / "run"), "--set", "limits.max_sim_time_s=120"],
        cwd=root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )
    gcs = Console([sys.executable, str(bin_dir / "mavproxy.py"), f"--master=udpout:127.0.0.1:{port}",
                   f"--state-basedir={tmp_path}", f"--logfile={tmp_path / 'gcs.tlog'}"], cwd=tmp_path)
    try:
        gcs.expect("Detected vehicle 1:1")
        gcs.expect("Mode AUTO")
        gcs.send("status GLOBAL_POSITION_INT")
        pos = gcs.expect("GLOBAL_POSITION_INT {")
        lat = int(pos.split("lat : ")[1].split(",")[0]) * 1e-7
        assert lat == pytest.approx(52.84, abs=0.03)  # on final to EGFD 17, 3 km north of the threshold
        mission_file = root / "missions" / "egfd-17-circuit.waypoints"
        gcs.send(f"wp load {mission_file}")
        gcs.expect("Got MISSION_ACK: TYPE_MISSION: ACCEPTED")
        back = tmp_path / "back.waypoints"
        gcs.send(f"wp save {back}")
        gcs.expect(f"Saved 9 waypoints to {back}")
        sent, got = ms.load_mission(mission_file), ms.load_mission(back)
        assert len(sent) == len(got)
        for a, b in zip(sent.items, got.items, strict=True):
            assert (a.seq, a.frame, a.command, a.autocontinue) == (b.seq, b.frame, b.command, b.autocontinue)
            assert (a.param1, a.param2, a.param3, a.param4) == (b.param1, b.param2, b.param3, b.param4)
            assert (a.lat_deg, a.lon_deg) == (b.lat_deg, b.lon_deg)
            assert b.alt_m == pytest.approx(a.alt_m, abs=1e-4)  # float32 on the wire
        gcs.send("mode LOITER")
        gcs.expect("DO_SET_MODE: ACCEPTED")
        gcs.expect("Mode LOITER")
    finally:
        gcs.close()
        autopilot.kill()
        autopilot.wait(timeout=10)
