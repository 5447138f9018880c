"""ERICA pipe cell: which task points the KR6 reaches, and which contacts remove the others (IK only).

Runs the collision-free IK of every task point of the ERICA cell (optional shared data) under
several settings and, for the headline setting, explains every unreachable point:

* settings: the thesis author's example code (Cuebong/Cluster-RTSP ``clusterRTSP.py``: stand-off
  1 mm, yaw step pi/3, the cell's joint limits, ikfast's 8 branches - ``THESIS_IK``), the same with
  our extra turns of a6, and the cell.json defaults the project used so far (stand-off 1e-6 m,
  pi/6, extra turns);
* models: the cell's own URDF and meshes, and the built-in ``kr6`` (primitive geometry) on the
  same mount;
* per unreachable point, every IK candidate's colliding pairs, grouped as robot part (``tool``,
  ``wrist`` = links 4-6, ``arm`` = links 1-3, ``base``) against obstacle (pedestal, frame, base
  plate, pipes, panels) or ``self``; a point is *removed by* a group when some candidate collides
  only through that group (lifting it would make the point reachable), and the statistics count
  points per group and candidates per pair;
* modelling checks: a 5 mm shorter tool, a 2 mm inflated / deflated geometry (security margin),
  no self-collision, to see how much each assumption costs.

    python scripts/erica_reachability.py --json /work/notes/erica_reachability.json
    python scripts/erica_reachability.py --quick     # every 4th point
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_json_file

from ompl_tamp.output import write_json
from robots.arm.cells import load_cell
from robots.arm.collision import ArmCollisionChecker, CollisionOptions
from robots.arm.ik import THESIS_IK, IKOptions, get_solver, solve_task_points
from robots.arm.targets import poses_for_targets

AUTHOR_STANDOFF = 1e-3
AUTHOR_YAW_STEP = math.pi / 3


def _part(name: str) -> str:
    if name.startswith("obstacle:"):
        return name.removeprefix("obstacle:")
    base = name.rsplit("_", 1)[0] if name[-1].isdigit() and name.count("_") >= 2 else name
    for key, part in (("tool", "tool"), ("link_4", "wrist"), ("link_5", "wrist"), ("link_6", "wrist")):
        if key in base:
            return part
    for key in ("link_1", "link_2", "link_3"):
        if key in base:
            return "arm"
    return "base"


def _group(a: str, b: str) -> str:
    pa, pb = _part(a), _part(b)
    robot = {"tool", "wrist", "arm", "base"}
    if pa in robot and pb in robot:
        return "self"
    if pa in robot:
        return f"{pa}-{pb}"
    return f"{pb}-{pa}"


def _mesh_variant_row(cell: Any, checker: Any, label: str, off: float, yaw: float, ik: Any, n: int) -> dict[str, Any]:
    """One row of the author-settings variants on the ERICA meshes (also printed)."""
    reached, sols, seconds = _reached(cell, checker, off, yaw, ik)
    print(f"{'author, ' + label:40s} {'ERICA URDF meshes':24s} reached {int(reached.sum()):4d} / {n}")
    return {
        "setting": f"author, {label}",
        "model": "ERICA URDF meshes",
        "points": n,
        "reached": int(reached.sum()),
        "ik_solutions": sols,
        "seconds": seconds,
    }


def _reached(cell: Any, checker: Any, standoff: float, yaw: float, ik: IKOptions) -> tuple[np.ndarray, int, float]:
    t0 = time.perf_counter()
    sets = solve_task_points(cell.arm, checker, cell.points, cell.normals, yaw, standoff, ik)
    sizes = np.array([s.shape[0] for s in sets])
    return sizes > 0, int(sizes.sum()), time.perf_counter() - t0


def explain(cell: Any, standoff: float, yaw: float, ik: IKOptions) -> dict[str, Any]:
    """Contact statistics of the points without a collision-free solution."""
    free_sets = solve_task_points(cell.arm, cell.checker, cell.points, cell.normals, yaw, standoff, ik)
    all_sets = solve_task_points(cell.arm, None, cell.points, cell.normals, yaw, standoff, ik)
    lost = [i for i, s in enumerate(free_sets) if s.shape[0] == 0]
    no_ik = [i for i in lost if all_sets[i].shape[0] == 0]
    # out of reach: no branch of the closed form exists at any yaw sample (before the limits)
    poses = poses_for_targets(cell.points, cell.normals, yaw, standoff)
    raw = get_solver(cell.arm).solve(poses.reshape(-1, 4, 4)).reshape(poses.shape[0], -1, cell.arm.dof)
    out_of_reach = [i for i in no_ik if not np.isfinite(raw[i]).all(axis=1).any()]
    removed_by: Counter[str] = Counter()
    only_group: Counter[str] = Counter()
    pair_candidates: Counter[str] = Counter()
    per_point: list[dict[str, Any]] = []
    for i in lost:
        groups_per_candidate = []
        for q in all_sets[i]:
            pairs = cell.checker.colliding_pairs(q)
            groups = {_group(a, b) for a, b in pairs}
            if not pairs and not cell.checker.is_valid(q):
                groups = {"limits"}
            groups_per_candidate.append(groups)
            pair_candidates.update(groups)
        singles = {next(iter(g)) for g in groups_per_candidate if len(g) == 1}
        removed_by.update(singles)
        everywhere = set.intersection(*groups_per_candidate) if groups_per_candidate else set()
        only_group.update(everywhere)
        per_point.append(
            {
                "point": i,
                "candidates": len(groups_per_candidate),
                "single_cause": sorted(singles),
                "in_every_candidate": sorted(everywhere),
            }
        )
    return {
        "unreachable": len(lost),
        "without_any_ik_solution": len(no_ik),
        "out_of_reach": len(out_of_reach),
        "only_outside_joint_limits": len(no_ik) - len(out_of_reach),
        "points_removed_by_group_alone": dict(removed_by.most_common()),
        "points_where_group_hits_every_candidate": dict(only_group.most_common()),
        "candidates_per_group": dict(pair_candidates.most_common()),
        "points": per_point,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="every 4th task point")
    parser.add_argument("--every", type=int, default=None, help="every N-th task point only (--quick: 4)")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    check_json_file(args.json)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, stream=sys.stderr)
    cell = load_cell("erica")
    every = args.every or (4 if args.quick else 1)
    if every < 1:
        parser.error(f"--every: expected an integer >= 1, got {every}")
    if every > 1:
        cell = replace(cell, points=cell.points[::every], normals=cell.normals[::every])
    n = cell.points.shape[0]
    builtin = load_cell("erica", robot="kr6")
    builtin = replace(builtin, points=cell.points, normals=cell.normals)
    settings = {
        "author (1 mm, pi/3, 8 branches)": (AUTHOR_STANDOFF, AUTHOR_YAW_STEP, THESIS_IK),
        "author + extra a6 turns": (AUTHOR_STANDOFF, AUTHOR_YAW_STEP, IKOptions()),
        "cell.json (1e-6 m, pi/6, extra turns)": (cell.standoff, cell.yaw_step, IKOptions()),
        "1 mm, pi/6, 8 branches": (AUTHOR_STANDOFF, math.pi / 6, THESIS_IK),
    }
    rows: list[dict[str, Any]] = []
    for label, (off, yaw, ik) in settings.items():
        for model_name, c in (("ERICA URDF meshes", cell), ("built-in kr6 primitives", builtin)):
            reached, sols, seconds = _reached(c, c.checker, off, yaw, ik)
            rows.append(
                {
                    "setting": label,
                    "model": model_name,
                    "points": n,
                    "reached": int(reached.sum()),
                    "ik_solutions": sols,
                    "seconds": seconds,
                }
            )
            print(
                f"{label:38s} {model_name:24s} reached {int(reached.sum()):4d}/{n} ({sols} solutions, {seconds:.1f} s)"
            )
    off, yaw, ik = settings["author (1 mm, pi/3, 8 branches)"]
    variants = {
        "tool 5 mm shorter": CollisionOptions(tool_contact_tolerance=6e-3),
        "no tool shortening": CollisionOptions(tool_contact_tolerance=0.0),
        "2 mm padding": CollisionOptions(security_margin=2e-3),
        "no self-collision": CollisionOptions(self_collision=False),
    }
    for label, options in variants.items():
        checker = ArmCollisionChecker(cell.arm, cell.obstacles, options)
        rows.append(_mesh_variant_row(cell, checker, label, off, yaw, ik, n))
    for label, obstacle_names in (
        ("without the panels", ("back_panel", "left_panel", "right_panel", "front_panel")),
        ("without pedestal and base plate", ("robot_pedestal", "base_plate")),
    ):
        kept = [o for o in cell.obstacles if o.name not in obstacle_names]
        checker = ArmCollisionChecker(cell.arm, kept)
        rows.append(_mesh_variant_row(cell, checker, label, off, yaw, ik, n))
    stats = explain(cell, off, yaw, ik)
    print(
        f"\nunreachable with the author's settings: {stats['unreachable']} "
        f"({stats['without_any_ik_solution']} without any IK solution in the limits: {stats['out_of_reach']} out of "
        f"reach, {stats['only_outside_joint_limits']} only outside the joint limits)"
    )
    print("points a single contact group removes (lifting it frees some candidate):")
    for group, count in stats["points_removed_by_group_alone"].items():
        print(f"  {group:28s} {count}")
    print("points where a group hits every candidate:")
    for group, count in stats["points_where_group_hits_every_candidate"].items():
        print(f"  {group:28s} {count}")
    if args.json:
        write_json(args.json, {"rows": rows, "contacts": stats})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
