"""TSPLIB benchmark of the Cluster-RTSP TSP solvers (thesis 6.3.1, Table 6.1).

Solvers, side by side on every instance:
  2opt       nearest neighbour + plain 2-opt over all cities (the thesis's TSP solver);
  ctsp-2opt  the clustered TSP of Cluster-RTSP with 2-opt: X-means clusters of the cities
             (K_min 3, K_max 40), city 1 as the home cluster (CTSP-2-Opt of Table 6.1);
  lkh        LKH-3 through elkai (one run);
  ctsp-lkh   the clustered TSP with LKH-3 at both levels.
Reports the percentage above the best known tour and the time, the thesis's seven instances
(eil51, st70, pr107, pr152, rat195, kroA200, pcb442) and the others of the folder separately.
Instances and best known lengths are read in place from --tsplib DIR (TSPLIB files +
best_known.txt; default $OMPL_TAMP_SHARED/benchmarks/tsplib).  Every instance x solver is one
work item through robots.parallel (one at a time by default: times), the JSON is rewritten
after every item, and ``--markdown`` prints the table of docs/rtsp.md.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_output_path, write_json_atomic

from robots.parallel import add_engine_arguments, engine_options_from_args, iter_items
from tasks.rtsp.clustered_tsp import clustered_tour
from tasks.rtsp.tsp import path_length, solve_path
from tasks.rtsp.tsplib import TsplibInstance, read_best_known, read_tsplib
from tasks.rtsp.xmeans import XMeansOptions, xmeans

THESIS = ("eil51", "st70", "pr107", "pr152", "rat195", "kroA200", "pcb442")
THESIS_CTSP_2OPT_GAP = {  # Table 6.1, CTSP-2-Opt error (%)
    "eil51": 4.20,
    "st70": 4.72,
    "pr107": 3.17,
    "pr152": 3.57,
    "rat195": 10.71,
    "kroA200": 10.92,
    "pcb442": 14.80,
}
SOLVERS = ("2opt", "ctsp-2opt", "lkh", "ctsp-lkh")
QUICK = ("eil51", "st70", "pr107", "kroA200")


def solve(inst: TsplibInstance, solver: str, seed: int) -> tuple[float, int]:
    """Closed tour length (TSPLIB integer distances) and cluster count of ``solver`` on ``inst``."""
    d = inst.distances
    base = solver.removeprefix("ctsp-")
    if not solver.startswith("ctsp-"):
        tour = solve_path(d, start=0, end=0, solver=base, seed=seed)
        return path_length(d, tour), 1
    if inst.coords is None:
        raise SystemExit(f"{inst.name}: clustered solvers need coordinates")
    clusters = xmeans(inst.coords[1:], XMeansOptions(k_min=3, k_max=40, seed=seed))
    labels = np.concatenate(([-1], clusters.labels))
    ct = clustered_tour(d, labels, home=0, solver=base, seed=seed)
    return ct.length, clusters.k


def run_item(item: dict[str, Any]) -> dict[str, Any]:
    """One instance x solver (plain data in and out)."""
    inst = read_tsplib(Path(item["path"]))
    t0 = time.perf_counter()
    length, k = solve(inst, item["solver"], item["seed"])
    dt = time.perf_counter() - t0
    bk = item["best_known"]
    return {
        "name": item["name"],
        "n": inst.dimension,
        "best_known": bk,
        "solver": item["solver"],
        "length": length,
        "gap_pct": 100.0 * (length - bk) / bk,
        "time_s": dt,
        "clusters": k,
        "thesis_set": item["name"] in THESIS,
        "seed": item["seed"],
    }


def summarise(rows: list[dict[str, Any]], solvers: list[str]) -> dict[str, dict[str, float]]:
    summary: dict[str, dict[str, float]] = {}
    for group, flag in (("thesis", True), ("others", False)):
        for solver in solvers:
            sel = [r for r in rows if r["solver"] == solver and r["thesis_set"] is flag]
            if not sel:
                continue
            gaps = [float(r["gap_pct"]) for r in sel]
            times = [float(r["time_s"]) for r in sel]
            summary[f"{group}/{solver}"] = {
                "instances": len(sel),
                "median_gap_pct": statistics.median(gaps),
                "mean_gap_pct": statistics.fmean(gaps),
                "max_gap_pct": max(gaps),
                "total_time_s": sum(times),
            }
    return summary


def markdown(rows: list[dict[str, Any]], solvers: list[str]) -> str:
    """The docs/rtsp.md table: gap (%) per instance and solver, the thesis's CTSP-2-Opt beside it."""
    by = {(r["name"], r["solver"]): r for r in rows}
    names = [n for n in THESIS if any(k[0] == n for k in by)]
    others = sorted({r["name"] for r in rows} - set(THESIS))
    lines = [
        "| instance | n | " + " | ".join(solvers) + " | thesis CTSP-2-Opt |",
        "|---|---|" + "---|" * len(solvers) + "---|",
    ]
    for name in names:
        n = next(r["n"] for r in rows if r["name"] == name)
        cells = [f"{by[(name, s)]['gap_pct']:.2f}" if (name, s) in by else "-" for s in solvers]
        thesis = THESIS_CTSP_2OPT_GAP.get(name)
        thesis_text = f"{thesis:.2f}" if thesis is not None else "-"
        lines.append(f"| {name} | {n} | " + " | ".join(cells) + f" | {thesis_text} |")
    for label, group in (
        (f"median (thesis {len(names)})", names),
        (f"median (other {len(others)}: {', '.join(others)})", others),
    ):
        if not group:
            continue
        cells = []
        for s in solvers:
            gaps = [by[(n, s)]["gap_pct"] for n in group if (n, s) in by]
            cells.append(f"{statistics.median(gaps):.2f}" if gaps else "-")
        lines.append(f"| {label} | | " + " | ".join(cells) + " | |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    default_dir = (
        Path(os.environ["OMPL_TAMP_SHARED"]) / "benchmarks" / "tsplib" if os.environ.get("OMPL_TAMP_SHARED") else None
    )
    ap.add_argument(
        "--tsplib",
        type=Path,
        default=default_dir,
        help="folder of TSPLIB .tsp files and best_known.txt (default: $OMPL_TAMP_SHARED/benchmarks/tsplib)",
    )
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--solvers", nargs="+", choices=SOLVERS, default=list(SOLVERS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--markdown", action="store_true", help="also print the docs/rtsp.md table")
    add_engine_arguments(ap)
    args = ap.parse_args(argv)
    check_output_path(args.json)
    if args.tsplib is None or not (args.tsplib / "best_known.txt").is_file():
        ap.error(
            f"--tsplib: expected a folder with TSPLIB .tsp files and best_known.txt, got {args.tsplib} "
            "(the TSPLIB data is optional shared data: pass --tsplib DIR or set OMPL_TAMP_SHARED)"
        )
    if args.workers is None and args.scheduler is None:
        args.workers = 1  # times: one solve at a time unless asked otherwise
    best = read_best_known(args.tsplib / "best_known.txt")
    files = sorted(args.tsplib.glob("*.tsp"))
    names = [f.stem for f in files]
    if args.quick:
        names = [n for n in QUICK if n in names]
    else:
        names = [n for n in THESIS if n in names] + [n for n in names if n not in THESIS]
    items: list[dict[str, Any]] = []
    for name in names:
        inst = read_tsplib(args.tsplib / f"{name}.tsp")
        if inst.name not in best:
            print(f"{name}: no best known length, left out", flush=True)
            continue
        for solver in args.solvers:
            items.append(
                {
                    "name": name,
                    "path": str(args.tsplib / f"{name}.tsp"),
                    "best_known": best[inst.name],
                    "solver": solver,
                    "seed": args.seed,
                }
            )
    rows: list[dict[str, Any] | None] = [None] * len(items)
    for index, row in iter_items(run_item, items, engine_options_from_args(args, "bench_tsplib solves")):
        rows[index] = row
        thesis = THESIS_CTSP_2OPT_GAP.get(row["name"]) if row["solver"] == "ctsp-2opt" else None
        print(
            f"{row['name']:>9} n={row['n']:<5} {row['solver']:>9} {row['gap_pct']:5.2f}% {row['time_s']:6.2f}s"
            + (f"  (thesis ctsp-2opt {thesis:.2f}%)" if thesis is not None else ""),
            flush=True,
        )
        if args.json:
            done = [r for r in rows if r is not None]
            write_json_atomic(
                args.json,
                {"complete": len(done) == len(rows), "instances": done, "summary": summarise(done, args.solvers)},
            )
    done = [r for r in rows if r is not None]
    summary = summarise(done, args.solvers)
    for key, row in summary.items():
        group, solver = key.split("/")
        print(
            f"{group:>6} {solver:>9}: median gap {row['median_gap_pct']:5.2f}%  mean "
            f"{row['mean_gap_pct']:5.2f}%  max {row['max_gap_pct']:5.2f}%  time {row['total_time_s']:6.2f}s",
            flush=True,
        )
    if args.markdown:
        print(markdown(done, args.solvers))
    return 0


if __name__ == "__main__":
    sys.exit(main())
