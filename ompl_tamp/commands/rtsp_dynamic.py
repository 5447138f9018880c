"""``ompl-tamp rtsp CELL --dynamic SCENARIO.yaml``: d-Cluster-RTSP (thesis 7.3.2) on a cell.

Cluster-RTSP plans up to the cluster tour, then the plan is executed in simulated time while the
scenario's obstacle (unknown to the planner) flies through the cell; the JSON (schema
``ompl_tamp/schemas/rtsp_dynamic.schema.json``) holds the plan contract (``sequence``: the points
in the order they were visited) plus ``pre_execution_time_s``, ``idle_time_s``,
``completion_time_s``, ``events``, ``collisions``, ``visited`` and ``unreachable_at_end``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ompl_tamp.arguments import EXIT_INCOMPLETE, EXIT_OK
from ompl_tamp.errors import InvalidInputError

__all__ = ["add_gif_arguments", "check_dynamic_flags", "run_dynamic"]


def add_gif_arguments(parser: argparse.ArgumentParser) -> None:
    """``--gif`` and ``--gif-frames`` of ``rtsp --dynamic``."""
    parser.add_argument(
        "--gif",
        type=Path,
        default=None,
        help="--dynamic: write an animation (.gif, or .mp4 with ffmpeg) of the tool path, the task points by "
        "cluster and the obstacle over time",
    )
    parser.add_argument(
        "--gif-frames", type=int, default=None, help="--gif: upper bound of the animation's frames (default 120)"
    )


def check_dynamic_flags(args: argparse.Namespace) -> None:
    """Flags ``--dynamic`` does not take, and ``--gif`` without it (checked before any work)."""
    from ompl_tamp.output import check_distinct, check_output_file
    from robots.plot2d import ANIMATION_SUFFIXES, check_animation_path

    gif, frames = getattr(args, "gif", None), getattr(args, "gif_frames", None)
    if args.dynamic is None:
        for flag, value in (("--gif", gif), ("--gif-frames", frames)):
            if value is not None:
                raise InvalidInputError(f"{flag}: only with --dynamic (the animation of its execution)")
        return
    if frames is not None and gif is None:
        raise InvalidInputError("--gif-frames: only with --gif")
    if frames is not None and frames < 2:
        raise InvalidInputError(f"--gif-frames: expected an integer >= 2, got {frames}")
    path = check_output_file(gif, "--gif", suffixes=ANIMATION_SUFFIXES)
    if path is not None:
        check_animation_path(path, "--gif")
        check_distinct([("--json", args.json), ("--gif", path)])
    for flag, value in (
        ("--no-motion", args.no_motion or None),
        ("--csv", args.csv),
        ("--html", args.html),
        ("--png", args.png),
        ("--partial", getattr(args, "partial", False) or None),
        ("--plan-json", getattr(args, "plan_json", None)),
        ("--method", None if args.method == "cluster-rtsp" else args.method),
    ):
        if value is not None:
            raise InvalidInputError(f"{flag}: not available with --dynamic (d-Cluster-RTSP executes Cluster-RTSP)")


def run_dynamic(
    args: argparse.Namespace, cell: Any, options: Any, json_path: Path | None, points: Any, normals: Any
) -> int:
    """Execute d-Cluster-RTSP on ``cell`` with the scenario ``args.dynamic``; print and write the result."""
    import faulthandler

    from ompl_tamp.output import write_json
    from ompl_tamp.status import rtsp_planner_status
    from tasks.rtsp.dynamic import DynamicOptions, DynamicRTSP
    from tasks.rtsp.dynamic_scenario import load_dynamic_scenario

    faulthandler.enable()  # Ruckig and OMPL run in this process for minutes
    scenario = load_dynamic_scenario(args.dynamic)
    if points is not None:
        cell = replace(cell, points=np.asarray(points), normals=np.asarray(normals))
    reach = _cell_box(cell)
    scenario.check_fits(reach[0], reach[1])
    run = DynamicRTSP(cell, scenario, DynamicOptions(cluster=options, seed=args.seed))
    result = run.run()
    plan = run.plan
    status = "success" if result.status == "complete" and result.collisions == 0 else "partial"
    planner_status = rtsp_planner_status(status)
    print(
        f"d-cluster-rtsp on {getattr(cell, 'name', args.cell)} ({cell.arm.name}): {result.status}, "
        f"{result.visited.size}/{plan.points.shape[0]} points visited, {result.collisions} collisions, "
        f"{len(result.events)} events"
    )
    print(
        f"  pre-execution {result.pre_execution_time_s:.2f} s, execution {result.execution_time_s:.2f} s "
        f"(simulated), idle {result.idle_time_s:.2f} s, re-planning {result.replanning_time_s:.2f} s"
    )
    if result.unreachable_at_end.size:
        print(f"  unreachable at the end: {result.unreachable_at_end.tolist()}")
    if getattr(args, "gif", None) is not None:
        _write_gif(args, cell, plan, result)
    if json_path is not None:
        breakdown = dict(plan.result.breakdown_s) if plan.result is not None else {}
        breakdown["replanning"] = result.replanning_time_s
        data: dict[str, Any] = {
            "status": status,
            "planner_status": planner_status,
            "method": "d-cluster-rtsp",
            "points_requested": int(plan.points.shape[0]),
            "points_reached": int(result.visited.size),
            "unreachable": result.unreachable_at_end.tolist(),
            "sequence": result.visited.tolist(),
            "configurations": result.visit_configurations.tolist(),
            "labels": [int(result.labels[p]) for p in result.visited.tolist()],
            "execution_time_s": result.execution_time_s,
            "planning_time_s": result.pre_execution_time_s + result.replanning_time_s,
            "breakdown_s": breakdown,
            "clusters": len(plan.tour),
            "home": plan.home.tolist(),
            "cell": str(getattr(cell, "name", args.cell)),
            "robot": str(cell.arm.name),
            "seed": args.seed,
            "scenario": str(args.dynamic),
        }
        data.update(result.to_dict())
        write_json(json_path, data)
        print(f"  result written to {json_path}")
    return EXIT_OK if status == "success" else EXIT_INCOMPLETE


def _write_gif(args: argparse.Namespace, cell: Any, plan: Any, result: Any) -> None:
    import sys

    from ompl_tamp.output import atomic_path
    from tasks.rtsp.dynamic_animation import DynamicGifOptions, save_dynamic_animation

    options = DynamicGifOptions() if args.gif_frames is None else DynamicGifOptions(max_frames=args.gif_frames)
    tool = np.asarray(cell.arm.fk_batch(result.trace_q))[:, :3, 3] if result.trace_q.shape[0] else np.zeros((0, 3))
    quiet = getattr(args, "quiet", False) or not sys.stderr.isatty()
    with atomic_path(args.gif) as tmp:
        save_dynamic_animation(result, plan.points, tool, tmp, options, progress=not quiet)
    print(f"  animation written to {args.gif}")


def _cell_box(cell: Any) -> tuple[Any, Any]:
    """The cell's box (m): the task points and the arm's base grown by the arm's reach."""
    q = np.random.default_rng(0).uniform(
        np.maximum(cell.arm.lower, -np.pi), np.minimum(cell.arm.upper, np.pi), (200, cell.arm.dof)
    )
    tips = np.asarray(cell.arm.fk_batch(q))[:, :3, 3]
    pts = np.vstack([tips, np.asarray(cell.points)])
    return pts.min(0), pts.max(0)
