"""The lockstep loop: one clock for flight dynamics, autopilot and camera.

Every rate is tied to the flight-dynamics step count with integer arithmetic, so tick times are
exact and a run is reproducible bit for bit: JSBSim at 120 Hz, the autopilot at 50 Hz (a tick
whenever floor(n * 50 / 120) advances), the camera at its frame rate. Nothing here reads the wall
clock except the optional performance counters.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction

from autopilot_stub.autopilot import Autopilot
from autopilot_stub.state import AircraftState, Controls
from sitl.sim.flight import FlightModel


@dataclass(frozen=True)
class LoopConfig:
    fdm_hz: int = 120
    autopilot_hz: int = 50
    camera_hz: float | None = None
    max_sim_time_s: float = 600.0


class Stop(Exception):
    """Raised by a hook to end the run with a reason (e.g. 'landed', 'crashed')."""

    def __init__(self, reason: str, detail: str = "") -> None:
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason}: {detail}" if detail else reason)


# Hooks: called at the named rate with the current state. Any may raise Stop.
FdmHook = Callable[[FlightModel], None]
TickHook = Callable[[AircraftState, Controls], None]
FrameHook = Callable[[float, AircraftState], None]


@dataclass
class LoopStats:
    fdm_steps: int = 0
    autopilot_ticks: int = 0
    frames: int = 0
    wall_s: float = 0.0
    sim_s: float = 0.0

    @property
    def real_time_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.inf


@dataclass
class LockstepLoop:
    flight: FlightModel
    autopilot: Autopilot
    config: LoopConfig = field(default_factory=LoopConfig)
    on_fdm_step: list[FdmHook] = field(default_factory=list)
    on_tick: list[TickHook] = field(default_factory=list)
    on_frame: list[FrameHook] = field(default_factory=list)

    def run(self, controls: Controls) -> tuple[Stop, LoopStats]:
        """Run until a hook raises Stop or the sim-time limit; returns the reason and counters."""
        cfg = self.config
        fm = self.flight
        ap_ratio = Fraction(cfg.autopilot_hz, cfg.fdm_hz)
        cam_ratio = Fraction(cfg.camera_hz).limit_denominator(1000) / cfg.fdm_hz if cfg.camera_hz else None
        max_steps = int(round(cfg.max_sim_time_s * cfg.fdm_hz))
        stats = LoopStats()
        t0 = time.perf_counter()
        reason = Stop("timeout", f"no outcome within {cfg.max_sim_time_s:.0f} s of simulated time")
        last_ap = -1
        last_cam = -1
        fm.apply(controls)
        try:
            for n in range(max_steps):
                ap_index = (n * ap_ratio.numerator) // ap_ratio.denominator
                if ap_index != last_ap:
                    last_ap = ap_index
                    state = fm.state()
                    controls = self.autopilot.tick(state)
                    fm.apply(controls)
                    stats.autopilot_ticks += 1
                    for hook in self.on_tick:
                        hook(state, controls)
                if cam_ratio is not None:
                    cam_index = (n * cam_ratio.numerator) // cam_ratio.denominator
                    if cam_index != last_cam:
                        last_cam = cam_index
                        state = fm.state()
                        stats.frames += 1
                        for frame_hook in self.on_frame:
                            frame_hook(state.time_s, state)
                fm.step()
                stats.fdm_steps += 1
                for fdm_hook in self.on_fdm_step:
                    fdm_hook(fm)
        except Stop as stop:
            reason = stop
        stats.wall_s = time.perf_counter() - t0
        stats.sim_s = stats.fdm_steps / cfg.fdm_hz
        return reason, stats
