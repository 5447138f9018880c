"""Benchmark the all-solutions analytic IK of the UR5 (Hawkins closed form) and the KR6 (OPW).

For each robot, random reachable TCP poses (FK of seeded random configurations within the
limits) are solved (1) in one vectorised batch, (2) one ``solve_ik`` call per pose, timed call
by call (median and 90th percentile: the machine may be shared, medians are the robust
figure), and (3) in one batch followed by collision filtering in a cell (UR5: the generated
``pipe`` cell, KR6: the ERICA pipe cell).  Reported per robot: poses, mean solutions per pose,
batch time per pose, single-call median / p90, solutions per second, the collision-filtered
figures, the largest FK errors of returned solutions, whether the single calls returned the
batch's solutions, and the functions that dominate a single call now (cProfile self time).
A robot whose cell needs the optional shared data (the ERICA cell) is reported as skipped, with
the reason.  The robots run through robots.parallel, one at a time by default (timings).

    python scripts/bench_ik.py --quick --json bench.json
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_output_path, write_json_atomic

from robots.parallel import add_engine_arguments, engine_options_from_args, iter_items

LESSON = """\
profile of one solve_ik call (what dominates):
  before: solve_ik was solve_ik_batch on a batch of one: ~100 numpy calls of 1-3 us fixed cost
    each on 8-row arrays, 0.3-1 ms per pose.  No single hot spot: the vectorised UR closed form
    at P = 1 (~1/3 of a UR5 call, ~130 us), FK through the per-joint Rodrigues loop (~13 %),
    pose validation run twice (det, R R^T: ~12 %), the per-joint extra-turn loop, the rotation
    error, and batch bookkeeping (setdiff1d / isin / lexsort / argsort / searchsorted).
  now: a single-pose path with per-model constants: the UR closed form in scalar math (~20 us)
    or one py-opw-kinematics reach call (~14 us), FK of all 8 branches through the chain with
    the joint placements folded in (8 numpy calls, ~13 us), then a few us per step (limits,
    errors, turns, merge in Python for the few rows); the batch path is unchanged in speed."""


def _profile_top(arm: Any, T: np.ndarray, count: int = 5) -> list[tuple[str, float]]:
    """Functions with the largest self time over single calls (cProfile; Python-heavy code is inflated)."""
    from robots.arm.ik import solve_ik

    prof = cProfile.Profile()
    prof.enable()
    for pose in T:
        solve_ik(arm, pose)
    prof.disable()
    stats: dict[Any, Any] = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in stats.values()) or 1.0
    own = sorted(
        ((v[2], k[2] if k[0] == "~" else f"{Path(k[0]).name}:{k[2]}") for k, v in stats.items()), reverse=True
    )[:count]
    return [(name, round(t / total, 3)) for t, name in own]


def _same_sets(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    if a.shape != b.shape:
        return False
    if a.shape[0] == 0:
        return True
    d = np.abs(a[:, None, :] - b[None, :, :]).max(axis=2)
    return bool(d.min(axis=1).max() < tol and d.min(axis=0).max() < tol)


def bench_robot(name: str, poses: int, seed: int, cell: str, single: int, rounds: int) -> dict[str, Any]:
    from robots.arm.cells import load_cell
    from robots.arm.ik import IKOptions, solve_ik, solve_ik_batch

    c = load_cell(cell, robot=name, points=0)
    arm = c.arm
    rng = np.random.default_rng(seed)
    Q = rng.uniform(arm.lower, arm.upper, (poses, arm.dof))
    T = arm.fk_batch(Q)
    solve_ik_batch(arm, T[:2])  # derive and cache the solver outside the timing
    solve_ik(arm, T[0])
    row: dict[str, Any] = {"robot": name, "poses": poses, "cell": c.name}
    for label, opts in (("", IKOptions()), ("no_extra_turns_", IKOptions(extra_turns=False))):
        t0 = time.perf_counter()
        results = solve_ik_batch(arm, T, opts)
        dt = time.perf_counter() - t0
        counts = np.array([r.solutions.shape[0] for r in results])
        row[f"{label}mean_solutions_per_pose"] = float(counts.mean())
        row[f"{label}mean_time_per_pose_s"] = dt / poses
        row[f"{label}solutions_per_s"] = float(counts.sum() / dt)
        if not label:
            row["batch_time_per_pose_s"] = dt / poses
            row["method"] = results[0].method
            row["max_position_error_m"] = max(r.max_position_error for r in results)
            row["max_orientation_error_rad"] = max(r.max_orientation_error for r in results)
            all_solutions = np.concatenate([r.solutions for r in results])
            batch_results = results
        print(
            f"  {name}: batch{' ' + label.rstrip('_') if label else ''}: {dt / poses * 1e6:.1f} us/pose, "
            f"{counts.mean():.1f} solutions/pose",
            flush=True,
        )
    # One call per pose, each timed on its own: on a shared machine the median is the figure.
    times = []
    for _ in range(rounds):
        for k in range(single):
            t0 = time.perf_counter()
            solve_ik(arm, T[k])
            times.append(time.perf_counter() - t0)
    per_call = np.asarray(times)
    row["single_call_calls"] = int(per_call.size)
    row["single_call_median_s"] = float(np.median(per_call))
    row["single_call_p90_s"] = float(np.percentile(per_call, 90))
    row["single_call_time_per_pose_s"] = float(per_call.mean())
    row["single_call_matches_batch"] = all(
        _same_sets(solve_ik(arm, T[k]).solutions, batch_results[k].solutions) for k in range(single)
    )
    row["single_call_profile_top"] = _profile_top(arm, T[:single])
    print(
        f"  {name}: one call per pose: median {row['single_call_median_s'] * 1e6:.1f} us, "
        f"p90 {row['single_call_p90_s'] * 1e6:.1f} us, mean {row['single_call_time_per_pose_s'] * 1e6:.1f} us "
        f"({per_call.size} calls; batch {row['batch_time_per_pose_s'] * 1e6:.1f} us/pose); "
        f"same solutions as the batch: {row['single_call_matches_batch']}",
        flush=True,
    )
    top = ", ".join(f"{fn} {share:.0%}" for fn, share in row["single_call_profile_top"])
    print(f"  {name}: single-call self time now (cProfile): {top}", flush=True)
    t0 = time.perf_counter()
    valid = c.checker.is_valid_batch(all_solutions)
    dt_check = time.perf_counter() - t0
    total = row["mean_time_per_pose_s"] * poses + dt_check
    row["collision_free_solutions_per_pose"] = float(valid.sum() / poses)
    row["with_collision_time_per_pose_s"] = total / poses
    row["with_collision_solutions_per_s"] = float(valid.sum() / total)
    row["collision_check_time_per_solution_s"] = dt_check / max(1, all_solutions.shape[0])
    print(
        f"  {name}: with collision filtering in {c.name}: {total / poses * 1e6:.1f} us/pose, "
        f"{valid.sum() / poses:.1f} free solutions/pose",
        flush=True,
    )
    return row


def run_item(item: dict[str, Any]) -> dict[str, Any]:
    """One robot (plain data in and out); a robot whose cell needs absent shared data is skipped."""
    from robots.errors import ScenarioError

    try:
        return bench_robot(item["robot"], item["poses"], item["seed"], item["cell"], item["single"], item["rounds"])
    except ScenarioError as exc:  # the ERICA cell lives in the optional shared data
        return {"robot": item["robot"], "cell": item["cell"], "skipped": str(exc)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="100 poses per robot instead of 1000")
    parser.add_argument("--poses", type=int, default=None, help="poses per robot (overrides --quick)")
    parser.add_argument("--rounds", type=int, default=None, help="timed rounds of single calls (default 5, quick 3)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    add_engine_arguments(parser)
    args = parser.parse_args(argv)
    check_output_path(args.json)
    if args.workers is None and args.scheduler is None:
        args.workers = 1  # timings: one robot at a time unless asked otherwise
    poses = args.poses or (100 if args.quick else 1000)
    single = min(poses, 200)
    rounds = args.rounds or (3 if args.quick else 5)
    items = [
        {"robot": name, "cell": cell, "poses": poses, "seed": args.seed, "single": single, "rounds": rounds}
        for name, cell in (("ur5", "pipe"), ("kr6", "erica"))
    ]
    rows: list[dict[str, Any] | None] = [None] * len(items)
    out: dict[str, Any] = {"complete": False, "robots": []}
    for index, row in iter_items(run_item, items, engine_options_from_args(args, "bench_ik robots")):
        rows[index] = row
        if "skipped" in row:
            print(f"{row['robot']}: skipped ({row['skipped']})", flush=True)
        out = {"complete": all(r is not None for r in rows), "robots": [r for r in rows if r is not None]}
        if args.json is not None:
            write_json_atomic(args.json, out)
    print(LESSON, flush=True)
    if args.json is not None:
        print(f"written {args.json}")
    else:
        json.dump(out, sys.stdout, indent=1)
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
