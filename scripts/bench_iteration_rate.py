"""Multi-T-RRT* iterations per CPU-second: this source tree against a baseline tree, same worlds and seeds.

Per (world, seed) and per side, a fresh process (``PYTHONPATH`` = that side's tree) builds the
benchmark problem of ``bench_multigoal`` (the thesis world, the clearance cost of Eq. 4.1, the
benchmark start temperature, direct connections, ``--refine-rounds`` in the result assembly),
runs a short warm-up solve on a throwaway planner (imports, and on the compiled side loading or
JIT-compiling its kernels: reported as ``warmup_cpu_s``), then one seeded solve for ``--budget``
CPU-seconds of its own process.  Reported: iterations, nodes, iterations per CPU-second, and the
ratio this tree / baseline per (world, seed) and its median.  The sides alternate item by item,
so a shared machine loads both alike; the clock is process CPU time.

Iterations per second grow slower as the trees grow (more neighbours, a higher acceptance of the
transition test), so the fair speed-up is at equal work: this tree then runs exactly the
baseline's iteration count with the same seed (``equal_iterations``: both CPU times, their ratio)
and both forests are compared: node positions and cost-to-root bit for bit
(``same_states_and_costs``), the per-pair tree costs, and how many parents differ
(``parents_differing``: ties between equal-cost parents, which the two spatial indexes may break
differently).

The lesson of the profile that led to the compiled kernels is printed and kept in the JSON
(``profile_lesson``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_json_file, write_json_atomic

REPO = Path(__file__).resolve().parent.parent
DEFAULT_WORLDS = ("clutter20_300", "clutter25_300", "clutter30_300")
PROFILE_LESSON = (
    "py-spy on clutter25_300 (seed 1, 60 000 iterations, baseline b23732a): about a fifth of the time in "
    "SpatialIndex.nearest, almost all of it the fixed cost of one cKDTree.query per call (13-16 us) and "
    "the numpy calls around it; a sixth in DistanceGrid.interpolate for the one new state's clearance "
    "cost; a seventh in edge checks whose sample points and grid verdicts were a dozen numpy calls on "
    "1-30 points.  The arithmetic was never the cost: per-call overhead on tiny arrays was.  Compiled "
    "kernels (Numba) for the kd-tree, the subtree cost shift of a rewire, the grid lookups and the "
    "segment samples remove it and compute the same numbers (same operations, same order)."
)

_WORKER = r"""
import hashlib, json, sys, time
import numpy as np
import bench_multigoal as bm
from ompl import base as ob

spec = json.loads(sys.argv[1])
bm._quiet()
problem = bm._problem(spec["world"], spec["seed"])
marks = problem.world.landmarks

def planner_for(seed):
    p, pdef = bm._allocate_ours(problem, marks, "multi-trrt-star", seed, graph_paths=False,
                                refine_rounds=spec["refine"])
    return p, pdef

started = time.process_time()
warm, warm_pdef = planner_for(spec["seed"] + 1000)
warm.set_param("max_iterations", 300)
warm.solve(ob.PlannerTerminationCondition(lambda: False))
warmup = time.process_time() - started
out = {"warmup_cpu_s": warmup}
planner, pdef = planner_for(spec["seed"])
t0 = time.process_time()
if spec["mode"] == "rate":
    deadline = t0 + spec["budget"]
    planner.solve(ob.PlannerTerminationCondition(lambda: time.process_time() >= deadline))
else:
    planner.set_param("max_iterations", spec["iterations"])
    planner.solve(ob.PlannerTerminationCondition(lambda: False))
spent = time.process_time() - t0
f = planner.forest
alive = f.alive.copy()
h = hashlib.sha1()
h.update(f.positions[alive].tobytes()); h.update(f.costs[alive].tobytes())
res = planner.result()
m = len(res.tree_costs)
out.update(iterations=int(planner.iterations), nodes=int(f.node_count), cpu_s=spent,
           iterations_per_cpu_s=planner.iterations / spent,
           states_costs_sha1=h.hexdigest(), parents=f.parents[alive].tolist(),
           pair_tree_costs=[float(c) if np.isfinite(c) else None
                            for c in res.tree_costs[np.triu_indices(m, 1)]])
print("RESULT " + json.dumps(out))
"""


def _run_side(tree: Path, spec: dict[str, Any]) -> dict[str, Any]:
    env = dict(os.environ)
    env["PYTHONPATH"] = f"{tree}{os.pathsep}{tree / 'scripts'}"
    proc = subprocess.run(
        [sys.executable, "-c", _WORKER, json.dumps(spec)],
        cwd=str(tree),
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return dict(json.loads(line[len("RESULT ") :]))
    tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
    raise RuntimeError(f"worker in {tree} failed (exit {proc.returncode}): {' | '.join(tail)}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="one world, one seed, 3 CPU-s")
    parser.add_argument("--json", dest="json_out", type=Path, default=Path("bench_iteration_rate.json"))
    parser.add_argument("--baseline", type=Path, required=True, help="source tree of the baseline commit")
    parser.add_argument("--worlds", nargs="*", default=None, help="thesis world names (default: the clutter 300s)")
    parser.add_argument("--seeds", type=int, nargs="*", default=None, help="world seeds (default 0 1 2)")
    parser.add_argument("--budget", type=float, default=None, help="CPU seconds per rate run (default 20)")
    parser.add_argument("--refine-rounds", type=int, default=30, help="refine_path rounds in the result assembly")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    args = parser.parse_args(argv)
    check_json_file(args.json_out)
    baseline = args.baseline.resolve()
    if not (baseline / "planners" / "multi_trrt_star.py").is_file():
        parser.error(f"--baseline: expected a source tree with planners/multi_trrt_star.py, got {baseline}")
    worlds = args.worlds or (["clutter25_300"] if args.quick else list(DEFAULT_WORLDS))
    seeds = args.seeds if args.seeds is not None else ([1] if args.quick else [0, 1, 2])
    budget = args.budget or (3.0 if args.quick else 20.0)
    if budget <= 0:
        parser.error(f"--budget: expected CPU seconds > 0, got {budget}")
    sides = {"this": REPO, "baseline": baseline}
    report: dict[str, Any] = {
        "this_tree": str(REPO),
        "baseline_tree": str(baseline),
        "budget_cpu_s": budget,
        "refine_rounds": args.refine_rounds,
        "clock": "process CPU time of each side's own process",
        "profile_lesson": PROFILE_LESSON,
        "cpu_count": os.cpu_count(),
        "load_average_at_start": list(os.getloadavg()),
        "runs": [],
    }
    if not args.quiet:
        print(PROFILE_LESSON, file=sys.stderr)
    for world in worlds:
        for seed in seeds:
            row: dict[str, Any] = {"world": world, "seed": seed}
            base = {"world": world, "seed": seed, "refine": args.refine_rounds}
            for name, tree in sides.items():
                row[name] = _run_side(tree, {**base, "mode": "rate", "budget": budget})
            row["rate_ratio"] = row["this"]["iterations_per_cpu_s"] / row["baseline"]["iterations_per_cpu_s"]
            # equal work: this tree runs exactly the baseline's iterations with the same seed
            b = row["baseline"]
            a = _run_side(REPO, {**base, "mode": "check", "iterations": b["iterations"]})
            same_parents = len(a["parents"]) == len(b["parents"])
            differing = sum(x != y for x, y in zip(a["parents"], b["parents"], strict=False)) if same_parents else None
            row["equal_iterations"] = {
                "iterations": b["iterations"],
                "cpu_s": {"this": a["cpu_s"], "baseline": b["cpu_s"]},
                "speedup": b["cpu_s"] / a["cpu_s"],
                "same_states_and_costs": a["states_costs_sha1"] == b["states_costs_sha1"],
                "parents_differing": differing,
                "same_pair_tree_costs": a["pair_tree_costs"] == b["pair_tree_costs"],
            }
            for side in ("this", "baseline"):
                for key in ("parents", "states_costs_sha1"):
                    row[side].pop(key, None)
            report["runs"].append(row)
            ratios = [r["rate_ratio"] for r in report["runs"]]
            report["median_rate_ratio"] = statistics.median(ratios)
            report["rate_ratio_range"] = [min(ratios), max(ratios)]
            speedups = [r["equal_iterations"]["speedup"] for r in report["runs"]]
            report["median_speedup_at_equal_iterations"] = statistics.median(speedups)
            report["speedup_range"] = [min(speedups), max(speedups)]
            report["all_same_states_and_costs"] = all(
                r["equal_iterations"]["same_states_and_costs"] for r in report["runs"]
            )
            report["load_average_at_end"] = list(os.getloadavg())
            write_json_atomic(args.json_out, report)
            if not args.quiet:
                eq = row["equal_iterations"]
                print(
                    f"{world} seed {seed}: {row['this']['iterations']} vs {row['baseline']['iterations']} iterations "
                    f"in {budget:g} CPU-s; the baseline's {eq['iterations']} in {eq['cpu_s']['this']:.1f} vs "
                    f"{eq['cpu_s']['baseline']:.1f} CPU-s (x{eq['speedup']:.2f}), same states and costs: "
                    f"{eq['same_states_and_costs']}",
                    file=sys.stderr,
                )
    print(
        f"median speed-up at equal iterations: {report['median_speedup_at_equal_iterations']:.2f}; median "
        f"iterations/CPU-s ratio in the budget: {report['median_rate_ratio']:.2f}; wrote {args.json_out}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
