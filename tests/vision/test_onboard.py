"""The onboard computer against the real autopilot stub: JSBSim flying the approach, the vehicle's
AutopilotLink on one end of an in-memory MAVLink pipe, OnboardComputer on the other."""

from __future__ import annotations

import json
import socket
import threading
import time

import numpy as np
import pytest

from autopilot_stub.autopilot import Autopilot
from autopilot_stub.endpoint import Endpoint, MemoryPipe, UdpServer, mavlink
from autopilot_stub.guidance import Phase
from autopilot_stub.mavlink_link import AutopilotLink, allow_unsigned
from autopilot_stub.state import Controls
from sitl.bridges import scenes as bridge
from sitl.bridges.references import build_reference_bank
from sitl.bridges.renderer import shared_renderer
from sitl.bridges.video import Mp4Writer
from sitl.cli import main as onboard_main
from sitl.sim.flight import FlightModel
from sitl.world.setup import autopilot_params, prepare
from vision.decision import Action, DecisionConfig
from vision.onboard import OnboardComputer, UdpTransport, parse_mavlink_url
from vision.pipeline import PipelineConfig, VisionPipeline
from vision.references import ReferenceBank
from vision.types import Intrinsics

M = mavlink
CAMERA = {"camera.width_px": 640, "camera.height_px": 360, "approach.start_distance_m": 1200}


class DropFirst:
    """A transport wrapper that loses the first ``n`` COMMAND_LONG datagrams it is asked to send."""

    def __init__(self, inner: MemoryPipe, n: int = 1) -> None:
        self.inner, self.n, self.dropped = inner, n, 0
        self._parser = M.MAVLink(None)

    def send(self, data: bytes) -> None:
        msgs = self._parser.parse_buffer(data) or []
        if self.dropped < self.n and any(m.get_type() == "COMMAND_LONG" for m in msgs):
            self.dropped += 1
            return
        self.inner.send(data)

    def receive(self) -> list[bytes]:
        return self.inner.receive()


class Rig:
    """JSBSim + autopilot + AutopilotLink at 50 Hz; the onboard computer's pipe end exposed."""

    def __init__(self, prep, signing_key: bytes | None = None, transport=None) -> None:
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
        self.vehicle_pipe, self.onboard_pipe = MemoryPipe.pair()
        self.vehicle = Endpoint(transport or self.vehicle_pipe, 1, 1, clock=lambda: self.fm.time_s)
        if signing_key:
            self.vehicle.setup_signing(signing_key, allow_unsigned)
        self.link = AutopilotLink(self.vehicle, self.ap)
        self.fm.apply(self.controls)
        self.n = 0

    def clock(self) -> float:
        return self.fm.time_s

    def run(self, seconds: float, onboard: OnboardComputer | None, camera_hz: float | None = None, render=None,
            pace: bool = False, until=None) -> None:
        """Fly ``seconds``; the onboard computer updates every autopilot tick and, with ``render``, gets
        a frame at ``camera_hz``. ``pace``: keep to the wall clock (for a peer in another thread)."""
        next_frame = self.fm.time_s
        wall0, sim0 = time.monotonic(), self.fm.time_s
        for _ in range(int(seconds * 120)):
            if pace and self.n % 12 == 0:
                ahead = (self.fm.time_s - sim0) - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
                if until is not None and until():
                    return
            if (self.n * 50) // 120 != ((self.n - 1) * 50) // 120 or self.n == 0:
                s = self.fm.state()
                self.controls = self.ap.tick(s)
                self.fm.apply(self.controls)
                self.link.update(s, self.controls)
                if onboard is not None and render is not None and camera_hz and s.time_s + 1e-9 >= next_frame:
                    next_frame += 1.0 / camera_hz
                    onboard.on_frame(render(s), s.time_s)
                if onboard is not None:
                    onboard.update(s.time_s)
            self.fm.step()
            self.n += 1


@pytest.fixture(scope="module")
def prep(data_dir):
    return prepare("flight-only", CAMERA)


@pytest.fixture(scope="module")
def intrinsics(prep) -> Intrinsics:
    ci = bridge.intrinsics_for(prep.scenario.camera)
    return Intrinsics(ci.K, np.zeros(5), ci.width, ci.height)


def _start_height(prep) -> float:
    a = prep.scenario.approach
    return (a.start_distance_m + a.aim_point_m) * np.tan(np.radians(a.glideslope_deg))


def test_lost_video_aborts_and_go_around_is_retried_until_acked(prep, intrinsics):
    """No video at all while landing: the pipeline coasts/reports lost, the decision at the decision
    height is ABORT, DO_GO_AROUND goes out, the first one is lost and the retry is acknowledged."""
    rig = Rig(prep)
    pipe = DropFirst(rig.onboard_pipe)
    dh = _start_height(prep) - 4.0  # reached ~2 s after the start
    onboard = OnboardComputer(pipe, VisionPipeline(PipelineConfig(), None, intrinsics),
                              DecisionConfig(decision_height_m=dh, window_frames=10), clock=rig.clock)
    rig.run(6.0, onboard)
    d = onboard.decision
    assert d is not None and d.action is Action.ABORT
    assert d.height_m == pytest.approx(dh, abs=0.5)
    assert any("found in 0%" in r for r in d.reasons)
    assert onboard.counters.missing_frames >= 5 and onboard.detections[-1].status.value == "lost"
    c = onboard.command
    assert c is not None and c.name == "DO_GO_AROUND" and pipe.dropped == 1
    assert len(c.sent_at_s) == 2 and c.sent_at_s[1] - c.sent_at_s[0] == pytest.approx(0.5, abs=0.03)
    assert c.accepted and onboard.done
    cmds = [x for x in rig.link.commands if x.command.endswith("GO_AROUND")]
    assert len(cmds) == 1 and cmds[0].result == "ACCEPTED" and cmds[0].source == (1, 191)
    assert any(e.text.endswith("-> go-around") for e in rig.ap.events)
    assert rig.link.onboard_seen  # our heartbeats reached the vehicle
    assert onboard.counters.heartbeats_sent >= 5 and onboard.counters.received > 100


def test_late_camera_mode_waits_for_video_but_still_aborts_at_the_decision_height(prep, intrinsics):
    rig = Rig(prep)
    dh = _start_height(prep) - 4.0
    onboard = OnboardComputer(rig.onboard_pipe, VisionPipeline(PipelineConfig(), None, intrinsics),
                              DecisionConfig(decision_height_m=dh, window_frames=10), clock=rig.clock,
                              lost_video_from="first_frame")
    rig.run(1.5, onboard)  # landing, above the decision height, no video yet: nothing to lose
    assert onboard.landing and onboard.counters.missing_frames == 0 and not onboard.detections
    rig.run(3.0, onboard)
    d = onboard.decision
    assert d is not None and d.action is Action.ABORT and d.height_m == pytest.approx(dh, abs=0.5)
    assert onboard.counters.missing_frames == 1 and "only 1 of 10 frames seen" in d.reasons
    assert onboard.acknowledged and onboard.command.name == "DO_GO_AROUND"


def test_gives_up_after_max_sends_when_the_link_drops_every_command(prep, intrinsics):
    rig = Rig(prep)
    pipe = DropFirst(rig.onboard_pipe, n=100)
    onboard = OnboardComputer(pipe, VisionPipeline(PipelineConfig(), None, intrinsics),
                              DecisionConfig(decision_height_m=_start_height(prep) - 4.0, window_frames=10),
                              clock=rig.clock, max_sends=3)
    rig.run(6.0, onboard)
    c = onboard.command
    assert c is not None and len(c.sent_at_s) == 3 and c.gave_up and not c.accepted and onboard.done
    assert not rig.link.commands and rig.ap.phase is Phase.FINAL


@pytest.fixture(scope="module")
def render(prep):
    """BGR camera frame for an aircraft state (the scenario's camera, airport and weather)."""
    sc, world = prep.scenario, prep.world
    airport = bridge.airport_for(world, sc.seed)
    weather = bridge.weather_for(sc.weather, sc.seed)
    ci = bridge.intrinsics_for(sc.camera)

    def draw(s):
        frame = shared_renderer().draw(airport, bridge.pose_for(world, s, sc.camera), ci, weather,
                                       bridge.camera_model_for(sc.camera, s), seed=1)
        return np.ascontiguousarray(frame.rgb[..., ::-1])

    return draw


def test_runway_in_view_lands_with_nav_land_confirmed_and_signed(prep, intrinsics, bank_dir, render):
    """Rendered frames from the flown pose: the runway is found, offset and heading are within
    limits, the decision is LAND, and MAV_CMD_NAV_LAND is sent signed and accepted on final."""
    key = bytes(range(32))
    rig = Rig(prep, signing_key=key)
    sc = prep.scenario
    bank = ReferenceBank.load(bank_dir)
    cfg = PipelineConfig(mount_pitch_deg=-sc.camera.pitch_deg)
    dh = _start_height(prep) - 6.0
    onboard = OnboardComputer(rig.onboard_pipe, VisionPipeline(cfg, bank, intrinsics),
                              DecisionConfig(decision_height_m=dh, window_frames=10), clock=rig.clock)
    onboard.setup_signing(key)
    rig.run(4.5, onboard, camera_hz=10.0, render=render)
    d = onboard.decision
    assert d is not None, onboard.summary()
    assert d.action is Action.LAND, d.reasons
    assert d.found_fraction >= 0.8 and abs(d.lateral_offset_m) < 5 and abs(d.heading_error_deg) < 5
    assert onboard.command.name == "NAV_LAND" and onboard.command.accepted
    rec = rig.link.commands[-1]
    assert rec.command.endswith("NAV_LAND") and rec.result == "ACCEPTED" and rec.signed
    assert rig.ap.phase is Phase.FINAL  # landing confirmed: carry on
    assert onboard.counters.named_values_sent >= 8 and onboard.counters.rejected_signature == 0
    assert rig.vehicle.counters.rejected_signature == 0


def test_video_lost_mid_approach_coasts_then_lost_then_aborts(prep, intrinsics, bank_dir, render):
    """Frames for 1.5 s, then none: after the video timeout the pipeline coasts on its prediction,
    then reports LOST; the decision at the decision height is ABORT."""
    rig = Rig(prep)
    cfg = PipelineConfig(mount_pitch_deg=-prep.scenario.camera.pitch_deg, coast_frames=5)
    onboard = OnboardComputer(rig.onboard_pipe, VisionPipeline(cfg, ReferenceBank.load(bank_dir), intrinsics),
                              DecisionConfig(decision_height_m=_start_height(prep) - 7.0, window_frames=10),
                              clock=rig.clock, video_timeout_s=0.5)
    rig.run(1.5, onboard, camera_hz=10.0, render=render)
    with_video = len(onboard.detections)
    assert with_video >= 14 and onboard.detections[-1].found and onboard.decision is None
    rig.run(3.0, onboard)
    after = [d.status.value for d in onboard.detections[with_video:]]
    assert after[:4] == ["coasting"] * 4 and "lost" in after, after
    assert onboard.video_lost and onboard.counters.missing_frames == len(after)
    d = onboard.decision
    assert d is not None and d.action is Action.ABORT and any("found in" in r for r in d.reasons)
    assert onboard.acknowledged and onboard.command.name == "DO_GO_AROUND"


def test_udp_transport_round_trip_and_url_errors():
    for bad in ("tcp:127.0.0.1:5760", "udpout:127.0.0.1", "udpout:127.0.0.1:0", "udpout::14550"):
        with pytest.raises(ValueError, match="udpout|port"):
            parse_mavlink_url(bad)
    server = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    server.bind(("127.0.0.1", 0))
    port = server.getsockname()[1]
    t = UdpTransport(f"udpout:127.0.0.1:{port}")
    try:
        t.send(b"hello")
        data, addr = server.recvfrom(100)
        assert data == b"hello"
        server.sendto(b"answer", addr)
        got: list[bytes] = []
        for _ in range(100):
            got += t.receive()
            if got:
                break
            time.sleep(0.01)
        assert got == [b"answer"]
    finally:
        t.close()
        server.close()


@pytest.fixture(scope="module")
def bank_dir(prep, tmp_path_factory):
    cache = tmp_path_factory.mktemp("banks")
    build_reference_bank(prep, count=12, cache_dir=cache)
    return next(cache.iterdir())


def test_onboard_process_over_udp_aborts_without_runway_and_is_acknowledged(prep, bank_dir, tmp_path, capsys):
    """``runway-sitl onboard`` in a thread against the autopilot on a UDP port, paced to the wall
    clock: the video (a file of blank frames, then nothing) never shows the runway, so at the
    decision height it commands the go-around; the vehicle accepts it and the process exits 0."""
    video = tmp_path / "blank.mp4"
    with Mp4Writer(video, 640, 360, 10.0) as w:
        for k in range(10):
            w.write(np.full((360, 640, 3), 120, np.uint8), k / 10)
    server = UdpServer("127.0.0.1", 0)
    rig = Rig(prep, transport=server)
    dh = _start_height(prep) - 5.0  # ~2 s after the start
    out = tmp_path / "onboard"
    result: dict = {}

    def run():
        result["rc"] = onboard_main(["onboard", "--mavlink", f"udpout:127.0.0.1:{server.address[1]}",
                                     "--video", str(video), "--references", str(bank_dir), "--size", "640x360",
                                     "--decision-height", f"{dh:.2f}", "--window", "10", "--timeout", "20",
                                     "--out", str(out)])

    t = threading.Thread(target=run)
    t.start()
    deadline = time.monotonic() + 15
    while not rig.link.onboard_seen and t.is_alive() and time.monotonic() < deadline:  # the process starts up
        rig.link.update(rig.fm.state(), rig.controls)
        time.sleep(0.02)
    assert rig.link.onboard_seen
    rig.run(8.0, None, pace=True, until=lambda: not t.is_alive())
    t.join(timeout=10)
    rig.vehicle.close()
    printed = capsys.readouterr().out
    assert result.get("rc") == 0, printed
    assert "onboard: ABORT at" in printed and "DO_GO_AROUND ACCEPTED after 1 send(s)" in printed, printed
    assert any(e.text.endswith("-> go-around") for e in rig.ap.events)  # it stayed until the go-around
    cmds = [c for c in rig.link.commands if c.command.endswith("GO_AROUND")]
    assert len(cmds) == 1 and cmds[0].source == (1, 191) and cmds[0].result == "ACCEPTED"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["decision"]["action"] == "abort" and summary["found"] == 0 and summary["detections"] >= 3
    assert summary["decision"]["height_m"] == pytest.approx(dh, abs=1.0)


@pytest.mark.parametrize("case", ["mavlink", "bank", "video", "size", "intrinsics", "queue", "redetect",
                                  "redetect_every", "confidence", "heading", "upscale", "width"])
def test_onboard_bad_input_is_one_line_exit_2(case, bank_dir, tmp_path, capsys):
    base = {"--mavlink": "udpout:127.0.0.1:14999", "--video": str(tmp_path / "v.sdp"),
            "--references": str(bank_dir), "--size": "640x360"}
    (tmp_path / "v.sdp").write_text("v=0\n")
    (tmp_path / "k.json").write_text(json.dumps({"K": [[500, 0, 320], [0, 500, 180], [0, 0, 1]], "dist": [0] * 5}))
    change = {"mavlink": {"--mavlink": "tcp:127.0.0.1:5760"}, "bank": {"--references": str(tmp_path / "nobank")},
              "video": {"--video": str(tmp_path / "missing.sdp")}, "size": {"--size": "640x480"},
              "intrinsics": {"--intrinsics": str(tmp_path / "k.json"), "--size": None},
              "queue": {"--video-queue": "0"}, "redetect": {"--redetect-after-decision": "0"},
              "redetect_every": {"--redetect-every": "0"}, "confidence": {"--min-confidence": "1.5"},
              "heading": {"--max-heading": "nan"}, "upscale": {"--edge-max-upscale": "0.5"},
              "width": {"--runway-width": "-3"}}[case]
    args = {**base, **change}
    argv = ["onboard", *[x for k, v in args.items() if v is not None for x in (k, v)], "--timeout", "1"]
    rc = onboard_main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and err.startswith("runway-sitl: error: "), err
    expected = {"mavlink": "expected udpout:HOST:PORT", "bank": "does not exist", "video": "not found",
                "size": "not 640x480", "intrinsics": "give the image size with --size",
                "queue": "--video-queue: 0: must be >= 1",
                "redetect": "--redetect-after-decision: 0: must be >= 1",
                "redetect_every": "--redetect-every: 0: must be >= 1",
                "confidence": "--min-confidence: 1.5: must be in [0, 1]",
                "heading": "--max-heading: nan: must be in [0, 45]",
                "upscale": "--edge-max-upscale: 0.5: must be in [1, 4]",
                "width": "--runway-width: -3.0: must be in [1, 1000]"}[case]
    assert expected in err, err


def test_onboard_imports_no_other_room():
    import subprocess
    import sys

    code = ("import sys, vision.onboard; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('sitl', 'scenes', 'autopilot_stub')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
