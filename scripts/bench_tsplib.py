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
best_known.txt).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tsplib", type=Path, required=True, help="folder of TSPLIB .tsp files and best_known.txt")
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--solvers", nargs="+", choices=SOLVERS, default=list(SOLVERS))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    best = read_best_known(args.tsplib / "best_known.txt")
    files = sorted(args.tsplib.glob("*.tsp"))
    names = [f.stem for f in files]
    if args.quick:
        names = [n for n in QUICK if n in names]
    else:
        names = [n for n in THESIS if n in names] + [n for n in names if n not in THESIS]
    rows: list[dict[str, object]] = []
    for name in names:
        inst = read_tsplib(args.tsplib / f"{name}.tsp")
        if inst.name not in best:
            print(f"{name}: no best known length, skipped", flush=True)
            continue
        bk = best[inst.name]
        line = [f"{name:>9} n={inst.dimension:<5}"]
        for solver in args.solvers:
            t0 = time.perf_counter()
            length, k = solve(inst, solver, args.seed)
            dt = time.perf_counter() - t0
            gap = 100.0 * (length - bk) / bk
            rows.append(
                {
                    "name": name,
                    "n": inst.dimension,
                    "best_known": bk,
                    "solver": solver,
                    "length": length,
                    "gap_pct": gap,
                    "time_s": dt,
                    "clusters": k,
                    "thesis_set": name in THESIS,
                }
            )
            line.append(f"{solver} {gap:5.2f}% {dt:6.2f}s")
        if name in THESIS_CTSP_2OPT_GAP:
            line.append(f"(thesis ctsp-2opt {THESIS_CTSP_2OPT_GAP[name]:.2f}%)")
        print("  ".join(line), flush=True)
    summary: dict[str, dict[str, float]] = {}
    for group, flag in (("thesis", True), ("others", False)):
        for solver in args.solvers:
            sel = [r for r in rows if r["solver"] == solver and r["thesis_set"] is flag]
            if not sel:
                continue
            gaps = [float(r["gap_pct"]) for r in sel]  # type: ignore[arg-type]
            times = [float(r["time_s"]) for r in sel]  # type: ignore[arg-type]
            summary[f"{group}/{solver}"] = {
                "instances": len(sel),
                "median_gap_pct": statistics.median(gaps),
                "mean_gap_pct": statistics.fmean(gaps),
                "max_gap_pct": max(gaps),
                "total_time_s": sum(times),
            }
            print(
                f"{group:>6} {solver:>9}: median gap {statistics.median(gaps):5.2f}%  mean "
                f"{statistics.fmean(gaps):5.2f}%  max {max(gaps):5.2f}%  time {sum(times):6.2f}s",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps({"instances": rows, "summary": summary}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
