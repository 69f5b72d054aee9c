"""Run the benchmarks and write their figures to docs/bench/.

Each module ``bench/bench_<name>.py`` exposes ``run() -> list[Figure]``. Run all with
``python -m bench`` or some with ``python -m bench flight render`` (each in a process of its own).
"""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import platform
import subprocess
import sys
import time
from pathlib import Path

import bench
from bench.common import Figure, cpu_model, pin_one_core, reference_ms, set_affinity

OUT_DIR = Path(__file__).resolve().parents[1] / "docs" / "bench"


def _modules(selected: list[str]) -> list[str]:
    names = sorted(
        m.name[len("bench_"):] for m in pkgutil.iter_modules(bench.__path__) if m.name.startswith("bench_")
    )
    if not selected:
        return names
    unknown = [s for s in selected if s not in names]
    if unknown:
        sys.exit(f"bench: unknown benchmark(s) {unknown}; available: {names}")
    return selected


def main(argv: list[str]) -> int:
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    names = _modules(argv)
    if len(names) > 1:
        # Each benchmark in a process of its own: one that pins itself to a core leaves the GL
        # driver's threads of the process on it (render's all-core figures measured half their
        # value after airport's one-core ones in the same process), and a crash stays its own.
        failed = [n for n in names if subprocess.run([sys.executable, "-m", "bench", n]).returncode != 0]
        if failed:
            print(f"bench: failed: {failed}", file=sys.stderr)
        return 1 if failed else 0
    cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    for name in names:
        # Benchmarks pin themselves to one core; the next one (and its worker processes, which
        # inherit the affinity) must start with every core again.
        if cores is not None:
            set_affinity(cores)
        module = importlib.import_module(f"bench.bench_{name}")
        ref_before = _reference()
        t0 = time.perf_counter()
        figures: list[Figure] = module.run()
        elapsed = time.perf_counter() - t0
        ref_after = _reference()
        print(f"== {name} ({elapsed:.1f} s)")
        for f in figures:
            goal = f"  (goal {f.goal})" if f.goal else ""
            print(f"  {f.name:<58} {f.value:>12.4g} {f.unit:<8}{goal}")
        cpu = cpu_model()
        print(f"  machine: {cpu}, reference workload {ref_before:.2f} ms before, {ref_after:.2f} ms after")
        record = {
            "benchmark": name,
            "machine": {"python": platform.python_version(), "cpu": platform.processor() or platform.machine(),
                        "cpu_model": cpu, "cores": os.cpu_count(),
                        # bench.common.reference_ms on one core, before and after the figures: the
                        # machine's speed while they were measured (compare figure / reference)
                        "reference_ms": [round(ref_before, 3), round(ref_after, 3)]},
            "date": time.strftime("%Y-%m-%d"),
            "figures": [f.as_dict() for f in figures],
        }
        gl = _gl_renderer()
        if gl:
            print(f"  GL device: {gl}")
            record["machine"]["gl_renderer"] = gl
        (OUT_DIR / f"{name}.json").write_text(json.dumps(record, indent=2) + "\n")
    return 0


def _reference() -> float:
    """:func:`bench.common.reference_ms` pinned to one core; the process's affinity is then what it
    was (a benchmark's all-core figures must not run pinned)."""
    cores = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    pin_one_core()
    try:
        return reference_ms()
    finally:
        if cores is not None:
            set_affinity(cores)


def _gl_renderer() -> str | None:
    """The device the process's shared renderer drew on, when a benchmark made one."""
    mod = sys.modules.get("sitl.bridges.renderer")
    r = getattr(mod, "_renderer", None) if mod is not None else None
    return getattr(r, "gl_renderer", None)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
