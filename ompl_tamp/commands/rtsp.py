"""``ompl-tamp rtsp``: plan a robotic task sequence (Cluster-RTSP, RoboTSP or plain TSP) on a cell.

Examples::

    ompl-tamp rtsp C --robot kr6 --points 300 --json plan.json --png tour.png
    ompl-tamp rtsp ../shared/benchmarks/erica_pipe_cell --method robotsp --json robotsp.json
    ompl-tamp rtsp pipe --points-file my_points.csv --csv trajectory.csv --period 0.012

Exit codes: 0 every segment planned and verified, 1 some segments failed (the plan is partial),
2 bad input (unknown cell or robot, malformed point file, home in collision, nothing reachable).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

from ompl_tamp.errors import OmplTampError

__all__ = ["register", "run"]

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``rtsp`` sub-command to the ``ompl-tamp`` parser."""
    from tasks.rtsp.motion import PLANNERS
    from tasks.rtsp.sequencing import METHODS
    from tasks.rtsp.tsp import SOLVERS

    p = subparsers.add_parser(
        "rtsp",
        help="robotic task sequencing (Cluster-RTSP, thesis chapter 6)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("cell", help="generated cell name (A, B, C, D, pipe) or a scenario folder")
    p.add_argument("--robot", default=None, help="arm of a generated cell (ur5, ur10, panda, kr6)")
    p.add_argument("--points", type=int, default=None, help="number of task points (subsample / generate)")
    p.add_argument("--points-file", type=Path, default=None, help="CSV x,y,z,nx,ny,nz replacing the cell's points")
    p.add_argument("--method", choices=METHODS, default="cluster-rtsp")
    p.add_argument("--k", type=int, default=3, help="clusters of --method fixed-k")
    p.add_argument(
        "--solver",
        choices=SOLVERS,
        default=None,
        help="TSP solver (2opt: thesis, lkh: LKH-3); default 2opt, lkh for --method alternating",
    )
    p.add_argument("--metric", choices=("euclidean", "weighted", "max_time", "trapezoid"), default="euclidean")
    p.add_argument("--population", choices=("xmeans", "exact"), default="xmeans", help="Eq. 6.5 or Eq. 6.3")
    p.add_argument("--refine", action="store_true", help="layered-graph configurations for the final order")
    p.add_argument("--k-max", type=int, default=40, help="X-means K_max (K_min is 3)")
    p.add_argument("--planner", choices=PLANNERS, default="RRTConnect", help="OMPL planner of each segment")
    p.add_argument("--time-limit", type=float, default=5.0, help="planning time per segment attempt (s)")
    p.add_argument("--scale", type=float, default=0.5, help="fraction of the velocity/acceleration limits")
    p.add_argument("--no-motion", action="store_true", help="sequence only (no motion planning)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, default=None, help="write the plan as JSON")
    p.add_argument("--png", type=Path, default=None, help="write a picture of the tour")
    p.add_argument("--csv", type=Path, default=None, help="write the joint trajectory sampled every --period")
    p.add_argument("--period", type=float, default=0.012, help="control period of --csv (s; thesis 12 ms)")
    # 3-D viewer page (ompl_tamp.viewer)
    p.add_argument("--html", type=Path, default=None, help="write a 3-D viewer page of the plan (meshcat, offline)")
    from ompl_tamp.commands.view import add_viewer_arguments

    add_viewer_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ompl-tamp rtsp``; returns the exit code."""
    try:
        return _run(args)
    except OmplTampError as exc:
        print(f"ompl-tamp rtsp: error: {exc}", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    from robots.arm.cells import load_cell
    from tasks.rtsp.motion import MotionOptions
    from tasks.rtsp.pipeline import ClusterRTSP, plan
    from tasks.rtsp.points import read_points_csv

    options = ClusterRTSP(
        method=args.method,
        k=args.k,
        solver=args.solver if args.solver is not None else ("lkh" if args.method == "alternating" else "2opt"),
        metric=args.metric,
        population=args.population,
        refine=args.refine,
        k_min=min(3, args.k_max),
        k_max=args.k_max,
        plan_motion=not args.no_motion,
        motion=MotionOptions(
            planner=args.planner,
            time_limit=args.time_limit,
            velocity_scale=args.scale,
            acceleration_scale=args.scale,
        ),
        seed=args.seed,
    )
    points = normals = None
    if args.points_file is not None:
        points, normals = read_points_csv(args.points_file)
        if args.points is not None and args.points < points.shape[0]:
            keep = np.linspace(0, points.shape[0] - 1, args.points).round().astype(np.intp)
            points, normals = points[keep], normals[keep]
    cell = load_cell(args.cell, robot=args.robot, points=args.points if points is None else None, seed=args.seed)
    result = plan(cell, options, n_points=args.points if points is None else None, points=points, normals=normals)
    print(
        f"{result.method} on {getattr(cell, 'name', args.cell)} ({cell.arm.name}): status {result.status}, "
        f"{result.points_reached}/{result.points_requested} points, {result.clusters} clusters"
    )
    if result.unreachable.size:
        print(f"  unreachable points: {result.unreachable.tolist()}")
    print(f"  execution time {result.execution_time_s:.2f} s, planning time {result.planning_time_s:.2f} s")
    for stage, seconds in result.breakdown_s.items():
        print(f"    {stage:<17} {seconds:8.3f} s")
    if result.message:
        print(f"  {result.message}")
    if args.json is not None:
        from ompl_tamp.viewer import cell_spec  # the cell and robot to reload (ompl-tamp view)

        result.save_json(args.json, cell=cell_spec(args.cell, args.robot, args.points, args.seed, args.points_file))
        print(f"  plan written to {args.json}")
    if args.png is not None:
        from tasks.rtsp.plot import plot_tour

        plot_tour(result, args.png)
        print(f"  tour picture written to {args.png}")
    if args.csv is not None and result.segments:
        t, q = result.sample(args.period)
        header = "t," + ",".join(f"q{j + 1}" for j in range(q.shape[1]))
        np.savetxt(args.csv, np.column_stack([t, q]), delimiter=",", header=header, comments="", fmt="%.6f")
        print(f"  trajectory ({t.size} samples every {args.period} s) written to {args.csv}")
    if args.html is not None:
        from ompl_tamp.commands.view import viewer_options
        from ompl_tamp.viewer import scene_from_rtsp, write_html

        write_html(scene_from_rtsp(result, cell, period=1.0 / args.fps), args.html, viewer_options(args))
        print(f"  viewer page written to {args.html}")
    return 0 if result.status in ("success", "sequenced") else 1
