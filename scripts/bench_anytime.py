"""Anytime task planning: the eta_a sweep of thesis 5.5.1 (Fig. 5.8-5.9).

For each seed the base planner makes an initial plan (Multi-T-RRT* until every pair is
connected: deterministic for a seed, so every eta_a value starts from the same plan, as in the
thesis), then the trees keep expanding for a fixed wall-clock budget in slices; after every
slice Eq. 5.1 decides whether the remaining tasks are re-planned.  Task-planning time is part
of the budget (the thesis's trade-off: more queries, less expansion).  Reported per eta_a: plan
cost after the budget and number of task re-plans (median, quartiles over the seeds), and the
plan cost over time of every run.

Tree pruning (N_max = 3000 in the thesis) comes with the tree repair issue: ``--max-nodes``
is passed to Multi-T-RRT* as ``max_nodes``; on a planner without pruning that option ends the
expansion, so the default is 0 (no pruning) and the JSON says which was used.
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

faulthandler.enable()

ETAS = (0.80, 0.85, 0.90, 0.93, 0.95, 0.97)


def run_trial(item: dict[str, Any]) -> dict[str, Any]:
    """One (seed, eta_a) trial; module level so that Dask workers can run it."""
    from ompl_ext.logs import set_ompl_log_level
    from robots.generators import thesis_world
    from tasks.tpp.anytime import AnytimeOptions, AnytimeTaskPlanner
    from tasks.tpp.motion import MotionOptions, ScratchMotionLayer

    set_ompl_log_level("error")
    world = thesis_world(item["world"], landmarks=item["landmarks"], seed=item["world_seed"])
    motion = ScratchMotionLayer(world, item["seed"], MotionOptions(connect_time_s=600.0, max_nodes=item["max_nodes"]))
    started = time.perf_counter()
    result = motion.plan()
    initial_s = time.perf_counter() - started
    planner = AnytimeTaskPlanner(motion, AnytimeOptions(eta_a=item["eta_a"], engine=item["engine"], seed=item["seed"]))
    initial = planner.query(result)
    clock = time.perf_counter()
    while time.perf_counter() - clock < item["budget_s"]:
        planner.improve(item["slice_s"])
    return {
        **item,
        "initial_planning_s": initial_s,
        "initial_cost": initial.cost,
        "final_cost": planner.plan.cost,
        "replans": planner.replans,
        "task_time_s": planner.task_time_total_s,
        "nodes": motion.nodes,
        "curve": [[round(h.time_s, 3), h.cost] for h in planner.history],
    }


def _quartiles(values: list[float]) -> dict[str, float]:
    if len(values) < 2:
        return {"median": values[0], "q1": values[0], "q3": values[0]}
    q = statistics.quantiles(values, n=4)
    return {"median": statistics.median(values), "q1": q[0], "q3": q[2]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="2 seeds, eta_a 0.8 and 0.97, 1 s budget")
    parser.add_argument("--json", default=None, help="write the results here")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per eta_a (default 20)")
    parser.add_argument("--budget", type=float, default=None, help="anytime budget per run (s; default 6)")
    parser.add_argument("--etas", type=float, nargs="*", default=None, help="eta_a values (default: the thesis's six)")
    parser.add_argument("--slice", type=float, default=0.25, help="expansion between Eq. 5.1 checks (s)")
    parser.add_argument("--world", default="clutter20_50", help="thesis world name")
    parser.add_argument("--landmarks", type=int, default=7, help="landmarks (base included)")
    parser.add_argument("--engine", default="auto", help="task-planning engine")
    parser.add_argument("--max-nodes", type=int, default=0, help="Multi-T-RRT* max_nodes (pruning N_max; see above)")
    parser.add_argument("--workers", type=int, default=None, help="Dask worker processes (default: one per core)")
    parser.add_argument("--serial", action="store_true", help="run in this process")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    from robots.parallel import EngineOptions, map_items

    seeds = args.seeds or (2 if args.quick else 20)
    etas = tuple(args.etas) if args.etas else (0.80, 0.97) if args.quick else ETAS
    budget = args.budget or (1.0 if args.quick else 6.0)
    items = [
        {
            "world": args.world,
            "landmarks": args.landmarks,
            "world_seed": 1,
            "seed": s,
            "eta_a": eta,
            "budget_s": budget,
            "slice_s": args.slice,
            "engine": args.engine,
            "max_nodes": args.max_nodes,
        }
        for s in range(1, seeds + 1)
        for eta in etas
    ]
    progress = False if args.quiet else None
    runs = map_items(
        run_trial,
        items,
        EngineOptions(workers=args.workers, serial=args.serial, progress=progress, description="anytime trials"),
    )
    summary = {}
    for eta in etas:
        mine = [r for r in runs if r["eta_a"] == eta]
        summary[f"{eta:.2f}"] = {
            "final_cost": _quartiles([r["final_cost"] for r in mine]),
            "initial_cost": _quartiles([r["initial_cost"] for r in mine]),
            "replans": _quartiles([float(r["replans"]) for r in mine]),
            "task_time_s": _quartiles([r["task_time_s"] for r in mine]),
        }
    out = {
        "budget_s": budget,
        "pruning": f"max_nodes={args.max_nodes}" if args.max_nodes else "none",
        "machine": {"cpus": os.cpu_count(), "note": "shared machine"},
        "summary": summary,
        "runs": runs,
    }
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    print(f"{'eta_a':>6} {'final cost (median [q1, q3])':>32} {'re-plans (median [q1, q3])':>28}")
    for eta, s in summary.items():
        fc, rp = s["final_cost"], s["replans"]
        cost = f"{fc['median']:>14.3f} [{fc['q1']:.3f}, {fc['q3']:.3f}]"
        print(f"{eta:>6} {cost} {rp['median']:>12.1f} [{rp['q1']:.1f}, {rp['q3']:.1f}]")
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)
