"""Cells A-D against the thesis's Tables 6.2 and 6.4: reached points, IK sets, X-means k (IK only).

For every cell and size (Table 6.4: 224, 328, 561, 763, 919, 1402, 1844 task points; the same
points in every cell, seed ``--seed``) the built-in KR6 R900's collision-free IK solutions are
computed with the thesis's sampling (``--ik thesis``: 8 branches x pi/6 yaw, no extra turns of a6;
``--ik extended``: our extra turns) and reported next to the thesis's numbers:

* reached points and fraction, the thesis's fraction, the gap in percentage points (target <= 3);
* collision-free IK solutions per reached point and its ratio to cell A's (target in D <= 0.8;
  Table 6.2 gives 0.77), the thesis's solutions per reached point;
* cell C: the share of the upper half of the points (z above the median) that have an elbow-up
  solution in A and none in C (the bar "prevents the robot from reaching the majority of task
  points in the upper half ... using an elbow-up configuration");
* whether the home is collision-free (it must be: no substitute);
* the k that X-means chooses on the assigned configurations (Algorithm 5 with the pipeline's
  defaults) for each BIC reading of ``--bic`` (``eq6.7``: Eq. 6.6-6.9 as written; ``author``: the
  thesis author's example code, sum of distances and farthest-point splits; ``author-pc`` and
  ``dist-2means-pc``: the same variance with pyclustering's per-cluster penalty), beside Table 6.4's.

``--tours`` also sequences every case (no motion planning) with Cluster-RTSP (thesis settings)
and RoboTSP on the same IK sets and reports where their tours differ: the straight-move time
estimate (the trapezoid duration of every move under the motion stage's scaled limits, what the
executed plans reach when the moves are free), the elbow-branch changes along the tour, the
moves that swing joint 1 by more than 90 deg (shoulder-branch changes), the moves between
clusters, and the longest moves.

``--pose-update`` also times the arm collision checker's obstacle pose update (in place) against a
rebuilt broadphase pool on cell D.  No motion planning is run.

    python scripts/measure_cells.py --json /work/notes/cells_measure.json
    python scripts/measure_cells.py --quick          # 224 and 561 points only
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_json_file

from ompl_tamp.output import write_json
from robots.arm.cells import elbow_up, load_cell
from robots.arm.collision import ArmCollisionChecker
from robots.arm.ik import THESIS_IK, IKOptions, solve_task_points
from tasks.rtsp.assignment import AssignmentOptions, assign_configurations
from tasks.rtsp.motion import MotionOptions
from tasks.rtsp.pipeline import joint_weights
from tasks.rtsp.xmeans import XMeansOptions, xmeans

SIZES = (224, 328, 561, 763, 919, 1402, 1844)
# Table 6.4: points reached and k per cell and size; Table 6.2: total valid IK solutions.
THESIS_REACHED = {
    "A": (224, 328, 561, 763, 919, 1402, 1844),
    "B": (214, 314, 531, 721, 885, 1331, 1772),
    "C": (180, 261, 444, 605, 723, 1117, 1459),
    "D": (128, 201, 342, 448, 554, 846, 1095),
}
THESIS_K = {
    "A": (3, 3, 3, 3, 3, 5, 8),
    "B": (3, 3, 3, 3, 3, 8, 8),
    "C": (3, 3, 4, 4, 4, 4, 5),
    "D": (3, 3, 5, 3, 4, 3, 4),
}
THESIS_IK_SOLUTIONS = {
    "A": (11206, 16452, 28462, 38648, 46650, 70993, 94128),
    "B": (10830, 15832, 27230, 37154, 44944, 68141, 90588),
    "C": (8324, 12206, 21056, 28840, 34246, 52360, 69619),  # 763 points: "98,840" in the OCR
    "D": (4954, 8118, 13632, 18087, 21624, 32668, 44145),
}
BIC_READINGS: dict[str, XMeansOptions] = {
    "eq6.7": XMeansOptions(variance="eq6.7", split="2means", penalty="total"),
    "author": XMeansOptions(variance="distance_sum", split="farthest", penalty="total"),
    "author-pc": XMeansOptions(variance="distance_sum", split="farthest", penalty="per_cluster"),
    "dist-2means-pc": XMeansOptions(variance="distance_sum", split="2means", penalty="per_cluster"),
}


def _progress(items: list[Any], quiet: bool, desc: str) -> Any:
    if quiet or not sys.stderr.isatty():
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, file=sys.stderr)


def _k_values(
    sets: list[np.ndarray], home: np.ndarray, weights: np.ndarray, readings: list[str], seed: int
) -> dict[str, int]:
    """X-means k on the assigned configurations for each BIC reading (the assignment's own
    clustering uses the same reading, as the pipeline would)."""
    out = {}
    for name in readings:
        base = BIC_READINGS[name]
        assign_x = replace(AssignmentOptions().xmeans, variance=base.variance, split=base.split, penalty=base.penalty)
        assigned = assign_configurations(sets, home, weights, AssignmentOptions(xmeans=assign_x, seed=seed))
        out[name] = xmeans(assigned.configurations, replace(base, seed=seed)).k
    return out


def measure(
    cells: list[str], sizes: list[int], ik: IKOptions, readings: list[str], seed: int, quiet: bool
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for n in _progress(list(sizes), quiet, "sizes"):
        base_sets: list[np.ndarray] | None = None
        base_per_point = math.nan
        for name in cells:
            cell = load_cell(name, points=n, seed=seed)  # raises when the home collides
            t0 = time.perf_counter()
            sets = solve_task_points(
                cell.arm, cell.checker, cell.points, cell.normals, cell.yaw_step, cell.standoff, ik
            )
            ik_time = time.perf_counter() - t0
            sizes_ = np.array([s.shape[0] for s in sets])
            reached = sizes_ > 0
            per_point = float(sizes_[reached].mean()) if reached.any() else 0.0
            if name == "A":
                base_sets, base_per_point = sets, per_point
            i = SIZES.index(n) if n in SIZES else None
            row: dict[str, Any] = {
                "cell": name,
                "robot": cell.arm.name,
                "points": n,
                "reached": int(reached.sum()),
                "reached_fraction": float(reached.mean()),
                "ik_solutions": int(sizes_.sum()),
                "solutions_per_reached": per_point,
                "solutions_per_reached_vs_A": per_point / base_per_point if base_sets is not None else None,
                "home_free": bool(cell.checker.is_valid(cell.home)),
                "home_substituted": cell.home_substituted,
                "ik_time_s": ik_time,
            }
            if i is not None:
                t_reached = THESIS_REACHED[name][i]
                row["thesis_reached"] = t_reached
                row["thesis_fraction"] = t_reached / n
                row["gap_points"] = 100.0 * (row["reached_fraction"] - t_reached / n)
                row["thesis_solutions_per_reached"] = THESIS_IK_SOLUTIONS[name][i] / t_reached
                row["thesis_k"] = THESIS_K[name][i]
            if name == "C" and base_sets is not None:
                upper = cell.points[:, 2] > np.median(cell.points[:, 2])
                had = np.array([s.shape[0] > 0 and bool(elbow_up(cell.arm, s).any()) for s in base_sets])
                has = np.array([s.shape[0] > 0 and bool(elbow_up(cell.arm, s).any()) for s in sets])
                row["upper_elbow_up_excluded"] = float((had & upper & ~has).sum() / max(1, (had & upper).sum()))
            if readings:
                kept = [s for s in sets if s.shape[0]]
                row["k"] = _k_values(kept, cell.home, joint_weights(cell.arm), readings, seed)
            rows.append(row)
            logging.getLogger(__name__).info("%s %d: %s", name, n, row)
    return rows


def _move_durations(path: np.ndarray, vel: np.ndarray, acc: np.ndarray) -> np.ndarray:
    """Rest-to-rest time-optimal durations (s) of the straight joint moves along ``path`` (the
    ``"trapezoid"`` metric of ``tasks.rtsp.metrics``, per move)."""
    from tasks.rtsp.metrics import configuration_distances

    return np.array(
        [
            float(
                configuration_distances(
                    path[i], path[i + 1], metric="trapezoid", velocity_limits=vel, acceleration_limits=acc
                )[0, 0]
            )
            for i in range(len(path) - 1)
        ]
    )


def tour_rows(cells: list[str], sizes: list[int], ik: IKOptions, seed: int) -> list[dict[str, Any]]:
    """Cluster-RTSP (thesis settings) and RoboTSP sequenced on the same IK sets, no motion: where
    the tours differ (see the module doc)."""
    from tasks.rtsp.options import ClusterRTSP
    from tasks.rtsp.pipeline import plan_task

    motion = MotionOptions()
    rows: list[dict[str, Any]] = []
    for n in sizes:
        for name in cells:
            cell = load_cell(name, points=n, seed=seed)
            sets = solve_task_points(
                cell.arm, cell.checker, cell.points, cell.normals, cell.yaw_step, cell.standoff, ik
            )
            vel = np.asarray(cell.arm.velocity_limits) * motion.velocity_scale
            acc = np.asarray(cell.arm.acceleration_limits) * motion.acceleration_scale
            for method in ("cluster-rtsp", "robotsp"):
                opts = ClusterRTSP(method=method, plan_motion=False, seed=seed, ik_sampling="thesis")
                res = plan_task(
                    cell.arm,
                    cell.checker,
                    cell.points,
                    cell.normals,
                    opts,
                    home=cell.home,
                    yaw_step=cell.yaw_step,
                    standoff=cell.standoff,
                    ik=lambda *_a, _sets=sets, **_k: _sets,
                )
                path = res.path_configurations()
                moves = _move_durations(path, vel, acc)
                up = elbow_up(cell.arm, path)
                labels = np.concatenate([[-1], res.labels, [-1]])
                inter = labels[1:] != labels[:-1]
                longest = np.sort(moves)[::-1][:10]
                rows.append(
                    {
                        "cell": name,
                        "points": n,
                        "method": method,
                        "k": res.clusters,
                        "visited": int(res.sequence.shape[0]),
                        "estimate_s": float(moves.sum()),
                        "elbow_up_share": float(up[1:-1].mean()),
                        "elbow_switches": int((up[1:] != up[:-1]).sum()),
                        "switch_moves_s": float(moves[up[1:] != up[:-1]].sum()),
                        # moves that swing joint 1 by more than 90 deg: a change of shoulder branch
                        "shoulder_swings": int((np.abs(np.diff(path[:, 0])) > math.pi / 2).sum()),
                        "shoulder_swing_moves_s": float(moves[np.abs(np.diff(path[:, 0])) > math.pi / 2].sum()),
                        "inter_cluster_moves": int(inter.sum()),
                        "inter_cluster_s": float(moves[inter].sum()),
                        "longest_10_s": [float(v) for v in longest],
                    }
                )
                logging.getLogger(__name__).info("tours %s", rows[-1])
    return rows


def _tours_markdown(rows: list[dict[str, Any]]) -> str:
    head = (
        "| cell | n | method | k | visited | est (s) | vs RoboTSP | elbow-up share | elbow switches | "
        "switch moves (s) | joint-1 swings > 90 deg (moves, s) | inter-cluster (s, moves) | 5 longest moves (s) |"
    )
    lines = [head, "|" + "---|" * 13]
    base = {(r["cell"], r["points"]): r["estimate_s"] for r in rows if r["method"] == "robotsp"}
    for r in rows:
        lines.append(
            f"| {r['cell']} | {r['points']} | {r['method']} | {r['k']} | {r['visited']} | {r['estimate_s']:.1f} | "
            f"{r['estimate_s'] / base[(r['cell'], r['points'])]:.3f} | {r['elbow_up_share']:.2f} | "
            f"{r['elbow_switches']} | {r['switch_moves_s']:.1f} | {r['shoulder_swings']}, "
            f"{r['shoulder_swing_moves_s']:.1f} | {r['inter_cluster_s']:.1f}, "
            f"{r['inter_cluster_moves']} | {' '.join(f'{v:.2f}' for v in r['longest_10_s'][:5])} |"
        )
    return "\n".join(lines)


def pose_update_timing(repeats: int) -> dict[str, float]:
    """Per-update time of ``set_obstacle_pose`` (in place) and of a rebuilt pool, cell D."""
    cell = load_cell("D", points=4)
    checker = ArmCollisionChecker(cell.arm, cell.obstacles)
    q = cell.home[None, :].repeat(8, axis=0)
    checker.is_valid_batch(q)  # builds the pool
    ob = cell.obstacles[-1]
    poses = [ob.pose.copy() for _ in range(repeats)]
    for k, pose in enumerate(poses):
        pose[:3, 3] += 0.001 * (k % 7)
    t0 = time.perf_counter()
    for pose in poses:
        checker.set_obstacle_pose(ob.name, pose)
        checker.is_valid(cell.home)
    in_place = (time.perf_counter() - t0) / repeats
    t0 = time.perf_counter()
    for pose in poses[: max(1, repeats // 10)]:
        checker.set_obstacle_pose(ob.name, pose)
        checker._pool = None  # what the update did before: the next query rebuilds the pool
        checker.is_valid(cell.home)
    rebuilt = (time.perf_counter() - t0) / max(1, repeats // 10)
    return {
        "update_and_query_in_place_s": in_place,
        "update_and_query_rebuilt_pool_s": rebuilt,
        "ratio": rebuilt / in_place,
    }


def _markdown(rows: list[dict[str, Any]], readings: list[str]) -> str:
    columns = ["cell", "n", "reached", "%", "thesis %", "gap (pts)", "IK sols / reached", "vs A"]
    columns += ["thesis sols / reached", "C upper elbow-up excluded", "k thesis", *(f"k {r}" for r in readings)]
    head = "| " + " | ".join(columns) + " |"
    lines = [head, "|" + "---|" * len(columns)]
    for r in rows:
        ks = " | ".join(str(r.get("k", {}).get(name, "")) for name in readings)
        lines.append(
            f"| {r['cell']} | {r['points']} | {r['reached']} | {100 * r['reached_fraction']:.1f} | "
            f"{100 * r.get('thesis_fraction', math.nan):.1f} | {r.get('gap_points', math.nan):+.1f} | "
            f"{r['solutions_per_reached']:.1f} | {r['solutions_per_reached_vs_A']:.2f} | "
            f"{r.get('thesis_solutions_per_reached', math.nan):.1f} | "
            f"{'' if 'upper_elbow_up_excluded' not in r else format(r['upper_elbow_up_excluded'], '.2f')} | "
            f"{r.get('thesis_k', '')} | {ks} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cells", nargs="+", default=["A", "B", "C", "D"], choices=["A", "B", "C", "D"])
    parser.add_argument("--sizes", nargs="+", type=int, default=list(SIZES))
    parser.add_argument("--ik", choices=["thesis", "extended"], default="thesis")
    parser.add_argument(
        "--bic",
        nargs="*",
        default=list(BIC_READINGS),
        choices=list(BIC_READINGS),
        help="BIC readings whose X-means k is reported (none: skip the assignment)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--pose-update", action="store_true", help="also time the obstacle pose update")
    parser.add_argument(
        "--tours", action="store_true", help="also sequence Cluster-RTSP and RoboTSP (no motion) and compare the tours"
    )
    parser.add_argument("--quick", action="store_true", help="224 and 561 points only")
    parser.add_argument("--json", type=Path, help="write the rows as JSON here")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    check_json_file(args.json)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, stream=sys.stderr)
    cells = list(args.cells)
    if "A" not in cells:
        cells.insert(0, "A")  # the reference of the per-point ratios and of C's elbow-up test
    sizes = [224, 561] if args.quick else args.sizes
    ik = THESIS_IK if args.ik == "thesis" else IKOptions()
    rows = measure(cells, sizes, ik, list(args.bic), args.seed, args.quiet)
    out: dict[str, Any] = {"ik": args.ik, "seed": args.seed, "rows": rows}
    if args.pose_update:
        out["pose_update"] = pose_update_timing(200)
    print(_markdown(rows, list(args.bic)))
    if args.tours:
        out["tours"] = tour_rows(list(args.cells), sizes, ik, args.seed)
        print()
        print(_tours_markdown(out["tours"]))
    if "pose_update" in out:
        p = out["pose_update"]
        print(
            f"\nobstacle pose update + one query: {1e3 * p['update_and_query_in_place_s']:.3f} ms in place, "
            f"{1e3 * p['update_and_query_rebuilt_pool_s']:.1f} ms with a rebuilt pool ({p['ratio']:.0f}x)"
        )
    if args.json:
        write_json(args.json, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
