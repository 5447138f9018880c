"""Summarise several bench_rtsp.py runs (seeds): per-case ratios to RoboTSP, medians, worst cases.

Reads the JSON files written by ``scripts/bench_rtsp.py --json`` (one per seed, same cases) and
prints, for every method against RoboTSP: the median over seeds of the execution-time ratio per
case, the median per cell, the worst case, and the same for the planning time; beside them the
ceiling ``lower_bound / RoboTSP`` (no method can do better than that ratio, see
``tasks.rtsp.bounds``) and the ratio the best method's sequence would reach if its detours
were free (its straight-move estimate over RoboTSP's execution).  Ratios are taken within one
run (side by side, same IK solutions) before any median, so machine load cancels as far as it
can.

Only complete plans are compared: a ``partial`` plan (a failed or unverified segment), a
``failed`` plan or an ``error`` is LEFT OUT (its case gives no ratio for that method in that
file; when RoboTSP's plan is the incomplete one, the whole case is left out of that file), never
charged as if complete.  Every left-out run is listed under ``left_out`` with its status.  Two
complete plans are compared only when they visited the same points: a point with IK solutions
that no move reached (``motion_unreached``, left out by the posture recovery of
``tasks.rtsp.recovery``) must be left out of both.

    python scripts/summarise_rtsp.py cells_s0.json cells_s1.json cells_s2.json --json summary.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_output_path, write_json_atomic

COMPARABLE_STATUSES = ("success", "sequenced")
"""Statuses of complete plans (``sequenced``: --no-motion runs, compared by estimate)."""
LOWER_BOUND = "lower_bound"
FREE_DETOURS = "free_detours"
NOT_METHODS = (LOWER_BOUND, FREE_DETOURS)


def comparable(run: dict[str, Any]) -> bool:
    """Whether a run is a complete plan that may be compared (see ``COMPARABLE_STATUSES``)."""
    return run.get("status") in COMPARABLE_STATUSES


def same_points(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two runs of a case visited the same points (a point no move reached - left
    unreached by the posture recovery, ``motion_unreached`` - is not in its plan)."""
    return sorted(a.get("motion_unreached") or []) == sorted(b.get("motion_unreached") or [])


def case_ratios(runs: list[dict[str, Any]], metric: str) -> dict[tuple[str, str, int], dict[str, float]]:
    """``{(cell, robot, points): {method: value / robotsp value}}`` for one run file.

    Runs that are not complete plans (:func:`comparable`) are left out before any ratio.
    """
    by_case: dict[tuple[str, str, int], dict[str, dict[str, Any]]] = defaultdict(dict)
    for r in runs:
        if not comparable(r):
            continue
        by_case[(r["cell"], r["robot"], int(r["points"]))][r["method"]] = r
    out: dict[tuple[str, str, int], dict[str, float]] = {}
    for case, methods in by_case.items():
        base = methods.get("robotsp", {}).get(metric)
        if not base:
            continue
        robo = methods["robotsp"]
        ratios = {
            m: float(r[metric]) / float(base)
            for m, r in methods.items()
            if r.get(metric) and m != "robotsp" and same_points(r, robo)
        }
        bound = next((r.get("lower_bound_s") for r in methods.values() if r.get("lower_bound_s")), None)
        if metric == "execution_time_s" and bound:
            ratios[LOWER_BOUND] = float(bound) / float(base)
        straight = [
            float(r["estimated_time_s"]) for m, r in methods.items() if m != "robotsp" and r.get("estimated_time_s")
        ]
        if metric == "execution_time_s" and straight:
            # the best sequence's straight-move time: its ratio if every detour were free
            ratios[FREE_DETOURS] = min(straight) / float(base)
        out[case] = ratios
    return out


def summarise(files: list[Path]) -> dict[str, Any]:
    """Medians over the files (seeds) per case, then per cell; the worst case per method."""
    result: dict[str, Any] = {"files": [str(f) for f in files], "compared_statuses": list(COMPARABLE_STATUSES)}
    # planning times are wall clock unless the run used bench_rtsp.py --clock cpu (older runs: wall)
    result["planning_clock"] = sorted(
        {str(r.get("planning_clock", "wall")) for f in files for r in json.loads(f.read_text())["runs"]}
    )
    result["left_out"] = [
        {
            "file": str(f),
            "cell": r.get("cell"),
            "robot": r.get("robot"),
            "points": r.get("points"),
            "method": r.get("method"),
            "status": r.get("status"),
        }
        for f in files
        for r in json.loads(f.read_text())["runs"]
        if not comparable(r)
    ]
    for metric in ("execution_time_s", "planning_time_s"):
        per_case: dict[tuple[str, str, int], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        for f in files:
            runs = json.loads(f.read_text())["runs"]
            for case, ratios in case_ratios(runs, metric).items():
                for method, value in ratios.items():
                    per_case[case][method].append(value)
        cases: list[dict[str, Any]] = []
        for (cell, robot, n), methods in sorted(per_case.items()):
            cases.append(
                {
                    "cell": cell,
                    "robot": robot,
                    "points": n,
                    "median": {m: statistics.median(v) for m, v in methods.items()},
                    "min": {m: min(v) for m, v in methods.items()},
                    "max": {m: max(v) for m, v in methods.items()},
                    "seeds": {m: len(v) for m, v in methods.items()},
                }
            )
        cells: dict[str, dict[str, float]] = {}
        for cell in sorted({c["cell"] for c in cases}):
            sel = [c for c in cases if c["cell"] == cell]
            names = sorted({m for c in sel for m in c["median"]})
            cells[cell] = {m: statistics.median(c["median"][m] for c in sel if m in c["median"]) for m in names}
        worst: dict[str, dict[str, Any]] = {}
        for c in cases:
            for m, v in c["median"].items():
                if m in NOT_METHODS:
                    continue
                if m not in worst or v > worst[m]["ratio"]:
                    worst[m] = {"ratio": v, "cell": c["cell"], "robot": c["robot"], "points": c["points"]}
        result[metric] = {"cases": cases, "cells": cells, "worst": worst}
    baseline: dict[tuple[str, str, int], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for f in files:
        for r in json.loads(f.read_text())["runs"]:
            if r.get("method") == "robotsp" and comparable(r):
                for key in ("execution_time_s", "planning_time_s", "points_reached"):
                    if r.get(key) is not None:
                        baseline[(r["cell"], r["robot"], int(r["points"]))][key].append(float(r[key]))
    result["robotsp"] = [
        {"cell": c, "robot": rb, "points": n, **{k: statistics.median(v) for k, v in vals.items()}}
        for (c, rb, n), vals in sorted(baseline.items())
    ]
    return result


def markdown(summary: dict[str, Any]) -> str:
    """The per-case table of ``summary`` in Markdown: RoboTSP's own median times, then each
    method's median ratio (range over the seeds), the ceiling, the best sequence's ratio if its
    detours were free (its straight-move time estimate over RoboTSP's execution), and the
    planning-time ratios."""
    ex = {(c["cell"], c["robot"], c["points"]): c for c in summary["execution_time_s"]["cases"]}
    pl = {(c["cell"], c["robot"], c["points"]): c for c in summary["planning_time_s"]["cases"]}
    methods = sorted({m for c in ex.values() for m in c["median"] if m not in NOT_METHODS})

    def cell_text(c: dict[str, Any] | None, m: str) -> str:
        if c is None or m not in c["median"]:
            return "-"
        if c["seeds"][m] == 1:
            return f"{c['median'][m]:.3f}"
        return f"{c['median'][m]:.3f} ({c['min'][m]:.2f}-{c['max'][m]:.2f})"

    head = ["cell", "robot", "n", "reached", "RoboTSP exec (s)", *methods, "ceiling", "free detours"]
    head.append("RoboTSP plan (s)")
    head += [f"plan {m}" for m in methods]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for base in summary["robotsp"]:
        key = (base["cell"], base["robot"], base["points"])
        row = [base["cell"], base["robot"], str(base["points"]), f"{base.get('points_reached', float('nan')):.0f}"]
        row.append(f"{base.get('execution_time_s', float('nan')):.1f}")
        row += [cell_text(ex.get(key), m) for m in methods]
        row.append(cell_text(ex.get(key), LOWER_BOUND))
        row.append(cell_text(ex.get(key), FREE_DETOURS))
        row.append(f"{base.get('planning_time_s', float('nan')):.1f}")
        row += [cell_text(pl.get(key), m) for m in methods]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="+", type=Path, help="bench_rtsp.py JSON files (one per seed)")
    ap.add_argument("--quick", action="store_true", help="print the per-cell medians only")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--markdown", action="store_true", help="also print the per-case table in Markdown")
    args = ap.parse_args(argv)
    check_output_path(args.json)
    missing = [str(f) for f in args.files if not f.is_file()]
    if missing:
        print(f"error: no such file: {', '.join(missing)}", file=sys.stderr)
        return 2
    summary = summarise(args.files)
    clocks = summary["planning_clock"]
    print(f"planning clock: {', '.join(clocks) or '-'}")
    if len(clocks) > 1:
        print("warning: the runs used different planning clocks; each ratio is within one run", file=sys.stderr)
    for metric in ("execution_time_s", "planning_time_s"):
        block = summary[metric]
        print(f"== {metric}: ratio to RoboTSP (per case: median [min-max] over the runs holding it)")
        if not args.quick:
            for c in block["cases"]:
                text = "  ".join(
                    f"{m} {v:.3f} [{c['min'][m]:.3f}-{c['max'][m]:.3f}]" for m, v in sorted(c["median"].items())
                )
                print(f"  {c['cell']:>16} {c['robot']:>5} {c['points']:>5}: {text}")
        for cell, med in block["cells"].items():
            print(f"  median {cell:>16}: " + "  ".join(f"{m} {v:.3f}" for m, v in med.items()))
        for m, w in sorted(block["worst"].items()):
            print(f"  worst {m}: {w['ratio']:.3f} ({w['cell']} {w['robot']} {w['points']})")
    if summary["left_out"]:
        print(f"left out (not complete plans, never compared as if complete): {len(summary['left_out'])} runs")
        for r in summary["left_out"]:
            print(f"  {r['file']}: {r['cell']} {r['robot']} {r['points']} {r['method']} ({r['status']})")
    if args.markdown:
        print(markdown(summary))
    if args.json is not None:
        write_json_atomic(args.json, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
