"""What Multi-T-RRT* needs to reach the grid-reference optimum: its optimality at growing budgets.

Issue 11's optimality target (mean <= 1.02 and worst pair <= 1.05 of the grid reference at a
20 s budget on the 300 x 300 worlds) asks to "say what it takes".  Per (world, seed) this script
runs ONE seeded Multi-T-RRT* (direct connections, ``--refine-rounds`` refinement rounds in its
result assembly, the benchmark's start temperature) and continues it from checkpoint to
checkpoint of its process CPU time (``--budgets``, default 20 40 60 s), reading its pair costs at
each; the reference is the 16-connected grid optimum of ``planners.grid_reference`` over the same
Eq. 4.1 objective (``--reference-cells`` along the side).  The budgets are CPU seconds so that a
shared machine gives every checkpoint the same computation; the reference's build time is not
charged to the planner.

Per checkpoint: iterations, nodes, the per-pair ratios planner / reference, their mean and worst,
whether the target holds, the CPU time of the solve call (its budget, plus the result assembly,
the shortcutting and refinement of every pair, which runs after the termination condition: the
excess is what it would take to charge it), and the gap exploration's counters.
``--gap-bias B1 B2 ...`` runs one planner per value of the coverage-gap exploration
(``planners.gap_exploration``; 0: off) on the same world, seed and reference, one after the
other in the same work item, so that on and off are measured side by side in one run.
``--quick``: one small world, budgets 1 and 2 s.  The report is rewritten after every work item.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
from pathlib import Path
from typing import Any

import cloudpickle
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_output_path, write_json_atomic

from robots.parallel import add_engine_arguments, engine_options_from_args, iter_items

DEFAULT_WORLDS = ("clutter20_300", "clutter25_300", "clutter30_300", "maze1_300", "maze2_300")
QUICK_WORLDS = ("clutter25_50",)
TARGET_MEAN = 1.02
TARGET_WORST = 1.05


def run_item(item: dict[str, Any]) -> dict[str, Any]:
    """One (world, seed): the reference, then per gap bias one planner's costs at every checkpoint."""
    import bench_multigoal as bm

    from planners.grid_reference import GridReferenceOptions, grid_reference

    bm._quiet()
    problem = bm._problem(item["world"], item["seed"])
    world = problem.world
    started = time.perf_counter()
    ref = grid_reference(
        world.landmarks,
        world.low,
        world.high,
        problem.objective.segment_costs,
        bm._edges_valid(problem),
        problem.checker.is_valid_batch,
        GridReferenceOptions(cells=item["reference_cells"]),
    )
    reference_s = time.perf_counter() - started
    m = len(world.landmarks)
    upper = np.triu_indices(m, 1)
    reference = ref.costs[upper]
    variants = [
        {"gap_bias": bias, "checkpoints": _checkpoints(bm, problem, item, bias, reference)}
        for bias in item["gap_biases"]
    ]
    return {
        "world": item["world"],
        "seed": item["seed"],
        "pairs": len(reference),
        "reference_spacing": float(ref.spacing),
        "reference_time_s": reference_s,
        "checkpoints": variants[0]["checkpoints"],
        "variants": variants,
    }


def _checkpoints(bm: Any, problem: Any, item: dict[str, Any], gap_bias: float, reference: np.ndarray) -> list[Any]:
    """One seeded planner continued from budget to budget; its pair costs / the reference at each."""
    world = problem.world
    m = len(world.landmarks)
    upper = np.triu_indices(m, 1)
    planner, _pdef = bm._allocate_ours(
        problem, world.landmarks, "multi-trrt-star", item["seed"], graph_paths=False, refine_rounds=item["refine"]
    )
    planner.set_param("gap_bias", gap_bias)
    planner.set_param("gap_candidates", item["gap_candidates"])
    checkpoints = []
    spent = 0.0
    for budget in item["budgets"]:
        solve_started = time.process_time()
        planner.solve(bm._termination("cpu", budget - spent))
        solve_cpu_s = time.process_time() - solve_started
        spent = budget
        result = planner.result()
        gaps = planner.gap_explorer
        costs = result.cost_matrix[upper]
        ratios = [float(c / r) if np.isfinite(c) and r > 0 else None for c, r in zip(costs, reference, strict=True)]
        known = [v for v in ratios if v is not None]
        complete = len(known) == len(ratios)
        mean = float(np.mean(known)) if known else None
        worst = float(max(known)) if known else None
        checkpoints.append(
            {
                "cpu_s": budget,
                "iterations": int(planner.iterations),
                "nodes": int(result.nodes),
                "solve_cpu_s": solve_cpu_s,
                "gap_samples": gaps.samples if gaps is not None else 0,
                "gap_expanded": gaps.expanded if gaps is not None else 0,
                "ratios": ratios,
                "mean": mean,
                "worst": worst,
                "complete": complete,
                "target_met": bool(complete and mean is not None and worst is not None)
                and mean <= TARGET_MEAN  # type: ignore[operator]
                and worst <= TARGET_WORST,  # type: ignore[operator]
            }
        )
    return checkpoints


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="one small world, one seed, budgets 1 and 2 s")
    parser.add_argument("--json", dest="json_out", type=Path, default=Path("bench_optimality_budget.json"))
    parser.add_argument("--worlds", nargs="*", default=None, help="thesis world names (default: the 300 x 300 ones)")
    parser.add_argument("--seeds", type=int, nargs="*", default=None, help="world seeds (default 0 1 2; quick 0)")
    parser.add_argument("--budgets", type=float, nargs="*", default=None, help="CPU-second checkpoints, ascending")
    parser.add_argument("--refine-rounds", type=int, default=30, help="refine_path rounds in the result assembly")
    parser.add_argument(
        "--gap-bias",
        type=float,
        nargs="*",
        default=None,
        help="coverage-gap exploration probabilities, one planner each, side by side (default: 0 = off)",
    )
    parser.add_argument("--gap-candidates", type=int, default=8, help="candidates per gap sample (planner option)")
    parser.add_argument("--reference-cells", type=int, default=None, help="grid cells along the side (600; quick 150)")
    add_engine_arguments(parser)
    args = parser.parse_args(argv)
    check_output_path(args.json_out)
    from robots.generators import thesis_world_names

    known = thesis_world_names()
    worlds = args.worlds or list(QUICK_WORLDS if args.quick else DEFAULT_WORLDS)
    unknown = [w for w in worlds if w not in known]
    if unknown:
        parser.error(f"--worlds: unknown world(s) {', '.join(unknown)}; expected names from {', '.join(known)}")
    seeds = args.seeds if args.seeds is not None else ([0] if args.quick else [0, 1, 2])
    budgets = args.budgets or ([1.0, 2.0] if args.quick else [20.0, 40.0, 60.0])
    if any(b <= 0 for b in budgets) or any(b >= c for b, c in itertools.pairwise(budgets)):
        parser.error(f"--budgets: expected ascending CPU seconds > 0, got {budgets}")
    if args.refine_rounds < 0:
        parser.error(f"--refine-rounds: expected an integer >= 0, got {args.refine_rounds}")
    gap_biases = args.gap_bias if args.gap_bias else [0.0]
    if any(not 0.0 <= b <= 1.0 for b in gap_biases):
        parser.error(f"--gap-bias: expected probabilities in [0, 1], got {gap_biases}")
    if args.gap_candidates < 1:
        parser.error(f"--gap-candidates: expected an integer >= 1, got {args.gap_candidates}")
    cells = args.reference_cells or (150 if args.quick else 600)
    items = [
        {
            "world": w,
            "seed": s,
            "budgets": budgets,
            "refine": args.refine_rounds,
            "reference_cells": cells,
            "gap_biases": gap_biases,
            "gap_candidates": args.gap_candidates,
        }
        for w in worlds
        for s in seeds
    ]
    import bench_multigoal

    cloudpickle.register_pickle_by_value(bench_multigoal)
    report: dict[str, Any] = {
        "worlds": worlds,
        "seeds": seeds,
        "budgets_cpu_s": budgets,
        "refine_rounds": args.refine_rounds,
        "reference_cells": cells,
        "gap_biases": gap_biases,
        "gap_candidates": args.gap_candidates,
        "targets": {"mean_at_most": TARGET_MEAN, "worst_at_most": TARGET_WORST},
        "clock": "process CPU time of the work item",
        "cpu_count": os.cpu_count(),
        "runs": [],
    }
    for _, row in iter_items(run_item, items, engine_options_from_args(args, "optimality budgets")):
        report["runs"].append(row)
        report["runs"].sort(key=lambda r: (worlds.index(r["world"]), r["seed"]))
        report["met_at"] = {
            str(b): sum(r["checkpoints"][k]["target_met"] for r in report["runs"]) for k, b in enumerate(budgets)
        }
        report["met_at_by_gap_bias"] = {
            str(g): {
                str(b): sum(r["variants"][v]["checkpoints"][k]["target_met"] for r in report["runs"])
                for k, b in enumerate(budgets)
            }
            for v, g in enumerate(gap_biases)
        }
        write_json_atomic(args.json_out, report)
        if not args.quiet:
            for variant in row["variants"]:
                line = ", ".join(
                    f"{c['cpu_s']:g} s: {c['mean']:.3f}/{c['worst']:.3f}" for c in variant["checkpoints"] if c["mean"]
                )
                label = f"{row['world']} seed {row['seed']} gap {variant['gap_bias']:g}"
                print(f"{label}: mean/worst {line}", file=sys.stderr)
    print(
        f"target met (of {len(items)}) at each budget, per gap bias: {report.get('met_at_by_gap_bias')}; "
        f"wrote {args.json_out}"
    )
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)  # skip nanobind's leak report at interpreter exit
