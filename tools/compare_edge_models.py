"""Compare two ``eval-edges`` results (the same held-out set, two models): SF ODS per row, the
difference, and whether the candidate meets the shipping rule of docs/results/edges/README.md.

    python tools/compare_edge_models.py SHIPPED/eval.json CANDIDATE/eval.json [--json OUT]

Rule: candidate ODS on the clean "all" row >= shipped - 0.01, and its mean ODS over the ``+<class>``
(augmented) rows above the shipped model's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

CLEAN_TOLERANCE = 0.01


def _ods(doc: dict, method: str) -> dict[str, float]:
    return {r["weather"]: float(r["ods_f"]) for r in doc["rows"] if r["method"] == method}


def compare(shipped: dict, candidate: dict) -> dict:
    """Rows (weather, SF ODS of each, difference, best Canny ODS) and the verdict. Both documents must
    come from the same held-out set (the sample hashes agree)."""
    sa = [s["image_sha256"] for s in shipped["samples"]]
    if sa != [s["image_sha256"] for s in candidate["samples"]]:
        raise ValueError("the two eval.json files were not scored on the same held-out crops")
    a, b = _ods(shipped, "sf"), _ods(candidate, "sf")
    canny = {w: max(v, _ods(shipped, "canny_blur")[w]) for w, v in _ods(shipped, "canny").items()}
    rows = [{"weather": w, "shipped": a[w], "candidate": b[w], "delta": round(b[w] - a[w], 4),
             "best_canny": canny[w]} for w in a]
    aug = [r for r in rows if r["weather"].startswith("+")]
    clean_ok = b["all"] >= a["all"] - CLEAN_TOLERANCE
    mean_a = sum(r["shipped"] for r in aug) / len(aug) if aug else float("nan")
    mean_b = sum(r["candidate"] for r in aug) / len(aug) if aug else float("nan")
    return {"rows": rows, "clean_all_delta": round(b["all"] - a["all"], 4), "clean_ok": clean_ok,
            "augmented_mean_shipped": round(mean_a, 4), "augmented_mean_candidate": round(mean_b, 4),
            "augmented_ok": bool(aug) and mean_b > mean_a, "ship": clean_ok and bool(aug) and mean_b > mean_a,
            "crops": len(sa)}


def markdown(result: dict) -> str:
    lines = ["| rows | SF ODS shipped | SF ODS candidate | candidate - shipped | best Canny ODS |",
             "|---|---:|---:|---:|---:|"]
    lines += [f"| {r['weather']} | {r['shipped']:.3f} | {r['candidate']:.3f} | {r['delta']:+.3f} | "
              f"{r['best_canny']:.3f} |" for r in result["rows"]]
    if result["augmented_mean_shipped"] == result["augmented_mean_shipped"]:  # not NaN
        lines.append(f"| mean of +classes | {result['augmented_mean_shipped']:.3f} | "
                     f"{result['augmented_mean_candidate']:.3f} | "
                     f"{result['augmented_mean_candidate'] - result['augmented_mean_shipped']:+.3f} | |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("shipped", type=Path)
    p.add_argument("candidate", type=Path)
    p.add_argument("--json", type=Path, default=None, help="also write the comparison here")
    a = p.parse_args(argv)
    result = compare(json.loads(a.shipped.read_text()), json.loads(a.candidate.read_text()))
    sys.stdout.write(markdown(result))
    print(f"clean all: {result['clean_all_delta']:+.3f} (ok: {result['clean_ok']}); augmented mean: "
          f"{result['augmented_mean_shipped']:.3f} -> {result['augmented_mean_candidate']:.3f}; ship: {result['ship']}")
    if a.json:
        a.json.write_text(json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
