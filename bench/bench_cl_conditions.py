"""Closed loop in fog and at night: does a clear approach land with the RoI options on?

Lockstep runs of ``cl-clear-6deg`` (EGFD 17, 6 deg from 1.5 km) at 480x270 with the scenario's
weather set by ``--weather`` (JSON of ``--set`` keys) and one run per variant (JSON: label -> keys):

    python -m bench.bench_cl_conditions --weather '{"weather.visibility_m": 1200}' \\
        --variants '{"base": {}, "clahe": {"vision.contrast": "clahe"},
                     "clahe+fog bank": {"vision.contrast": "clahe", "vision.bank_conditions": ["clear", "fog"]}}'

Prints the outcome, the decision and its reasons, and the frames with the runway found. About
1-2 minutes a run on one core.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from bench.common import Figure

SMALL = {"camera.width_px": 480, "camera.height_px": 270}


def fly_variants(weather: dict, variants: dict[str, dict]) -> list[dict]:
    from sitl.sim.closed_loop import fly
    from sitl.world.setup import prepare

    out = []
    for name, keys in variants.items():
        t = time.perf_counter()
        prep = prepare("cl-clear-6deg", {**SMALL, **weather, **keys, "expect.outcome": "any", "expect.decision": None})
        r = fly(prep).result.model_dump(mode="json")
        v = r.get("vision") or {}
        d = v.get("decision") or {}
        out.append({"variant": name, "outcome": r["outcome"], "decision": d.get("action"), "reasons": d.get("reasons"),
                    "found": v.get("found"), "frames": v.get("frames_processed"),
                    "seconds": round(time.perf_counter() - t)})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench_cl_conditions", description=__doc__.split("\n\n")[0])
    ap.add_argument("--weather", default='{"weather.visibility_m": 1200}')
    ap.add_argument("--variants", default='{"base": {}, "clahe+fog bank": {"vision.contrast": "clahe", '
                    '"vision.bank_conditions": ["clear", "fog"]}}')
    args = ap.parse_args(argv)
    for row in fly_variants(json.loads(args.weather), json.loads(args.variants)):
        print(json.dumps(row))
    return 0


def run() -> list[Figure]:
    rows = fly_variants({"weather.visibility_m": 1200}, {"base": {}, "clahe+fog bank": {
        "vision.contrast": "clahe", "vision.bank_conditions": ["clear", "fog"]}})
    rows += fly_variants({"weather.night": True}, {"base night": {}, "lights": {"vision.lights": True}})
    return [Figure(f"cl-clear-6deg {r['variant']}", float(r["outcome"] == "landed"), "landed",
                   note=f"{r['decision']}, {r['found']}/{r['frames']} found") for r in rows]


if __name__ == "__main__":
    sys.exit(main())
