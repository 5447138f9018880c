"""Benchmark the all-solutions analytic IK of the UR5 (Hawkins closed form) and the KR6 (OPW).

For each robot, random reachable TCP poses (FK of seeded random configurations within the
limits) are solved (1) in one vectorised batch, (2) one call per pose, and (3) in one batch
followed by collision filtering in a cell (UR5: the generated ``pipe`` cell, KR6: the ERICA
pipe cell).  Reported per robot: poses, mean solutions per pose, mean time per pose, solutions
per second, the collision-filtered figures and the largest FK errors of returned solutions.

    python scripts/bench_ik.py --quick --json bench.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np


def bench_robot(name: str, poses: int, seed: int, cell: str, single: int) -> dict[str, Any]:
    from robots.arm.cells import load_cell
    from robots.arm.ik import IKOptions, solve_ik, solve_ik_batch

    c = load_cell(cell, robot=name, points=0)
    arm = c.arm
    rng = np.random.default_rng(seed)
    Q = rng.uniform(arm.lower, arm.upper, (poses, arm.dof))
    T = arm.fk_batch(Q)
    solve_ik_batch(arm, T[:2])  # derive and cache the solver outside the timing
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
            row["method"] = results[0].method
            row["max_position_error_m"] = max(r.max_position_error for r in results)
            row["max_orientation_error_rad"] = max(r.max_orientation_error for r in results)
            all_solutions = np.concatenate([r.solutions for r in results])
        print(
            f"  {name}: batch{' ' + label.rstrip('_') if label else ''}: {dt / poses * 1e6:.1f} us/pose, "
            f"{counts.mean():.1f} solutions/pose",
            flush=True,
        )
    t0 = time.perf_counter()
    for k in range(single):
        solve_ik(arm, T[k])
    row["single_call_time_per_pose_s"] = (time.perf_counter() - t0) / single
    print(f"  {name}: one call per pose: {row['single_call_time_per_pose_s'] * 1e6:.1f} us/pose", flush=True)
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="100 poses per robot instead of 1000")
    parser.add_argument("--poses", type=int, default=None, help="poses per robot (overrides --quick)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    args = parser.parse_args(argv)
    poses = args.poses or (100 if args.quick else 1000)
    single = min(poses, 100)
    rows = []
    for name, cell in (("ur5", "pipe"), ("kr6", "erica")):
        print(f"{name}: {poses} poses", flush=True)
        rows.append(bench_robot(name, poses, args.seed, cell, single))
    out = {"robots": rows}
    if args.json is not None:
        args.json.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
        print(f"written {args.json}")
    else:
        json.dump(out, sys.stdout, indent=1)
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
