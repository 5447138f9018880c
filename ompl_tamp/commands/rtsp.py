"""``ompl-tamp rtsp``: plan a robotic task sequence (Cluster-RTSP, RoboTSP or plain TSP) on a cell.

Examples::

    ompl-tamp rtsp C --robot kr6 --points 300 --json plan.json --png tour.png
    ompl-tamp rtsp ../shared/benchmarks/erica_pipe_cell --method robotsp --json robotsp.json
    ompl-tamp rtsp pipe --points-file my_points.csv --csv trajectory.csv --period 0.012

A progress bar (IK of the task points, then the motion-planning segments) goes to stderr when it
is a terminal, unless ``--quiet``.  The JSON (schema ``ompl_tamp/schemas/rtsp.schema.json``)
holds the plan contract (``status``: success / partial / sequenced) and ``planner_status`` in
OMPL's vocabulary (EXACT_SOLUTION, APPROXIMATE_SOLUTION).

Exit codes: 0 every segment planned and verified (or, with --no-motion, the sequence found),
1 some segments failed (the plan is partial; the files are still written), 2 bad input (unknown
cell or robot, malformed point file, home in collision, nothing reachable, a flag the chosen
method does not take, an output path that cannot be written).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ompl_tamp.arguments import (
    EXIT_BAD_INPUT,
    EXIT_INCOMPLETE,
    EXIT_OK,
    add_command,
    fraction,
    nonneg_int,
    positive_float,
    positive_int,
    progress_bar,
)
from ompl_tamp.errors import InvalidInputError, OmplTampError, ScenarioError

__all__ = ["register", "run"]

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``rtsp`` sub-command to the ``ompl-tamp`` parser."""
    from tasks.rtsp.clustered_tsp import CLUSTER_ORDERS
    from tasks.rtsp.motion import PLANNERS
    from tasks.rtsp.sequencing import METHODS
    from tasks.rtsp.tsp import SOLVERS

    p = add_command(
        subparsers,
        "rtsp",
        help="robotic task sequencing (Cluster-RTSP, thesis chapter 6)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("cell", help="generated cell name (A, B, C, D, pipe) or a scenario folder")
    p.add_argument("--robot", default=None, help="arm of a generated cell (ur5, ur10, panda, kr6)")
    p.add_argument("--points", type=positive_int, default=None, help="number of task points (subsample / generate)")
    p.add_argument("--points-file", type=Path, default=None, help="CSV x,y,z,nx,ny,nz replacing the cell's points")
    p.add_argument("--method", choices=METHODS, default="cluster-rtsp")
    p.add_argument("--k", type=positive_int, default=None, help="clusters of --method fixed-k (default 3)")
    p.add_argument(
        "--solver",
        choices=SOLVERS,
        default=None,
        help="TSP solver (2opt: thesis, lkh: LKH-3); default 2opt, lkh for --method alternating",
    )
    p.add_argument("--metric", choices=("euclidean", "weighted", "max_time", "trapezoid"), default="euclidean")
    p.add_argument(
        "--cluster-order",
        choices=CLUSTER_ORDERS,
        default="closest-pair",
        help="how the clustered TSP orders the clusters: closest-pair distances (thesis) or the whole "
        "tour's length (ours; with --metric trapezoid this is the benchmarks' cluster-rtsp-t)",
    )
    p.add_argument("--population", choices=("xmeans", "exact"), default="xmeans", help="Eq. 6.5 or Eq. 6.3")
    p.add_argument("--refine", action="store_true", help="layered-graph configurations for the final order")
    p.add_argument("--k-max", type=positive_int, default=40, help="X-means K_max (K_min is 3)")
    p.add_argument(
        "--planner", choices=PLANNERS, default=None, help="OMPL planner of each segment (default RRTConnect)"
    )
    p.add_argument(
        "--time-limit", type=positive_float, default=None, help="planning time per segment attempt (s, default 5)"
    )
    p.add_argument("--scale", type=fraction, default=0.5, help="fraction of the velocity/acceleration limits")
    p.add_argument("--no-motion", action="store_true", help="sequence only (no motion planning)")
    p.add_argument(
        "--ik-sampling",
        choices=("extended", "thesis"),
        default="extended",
        help="IK solutions per pose: the closed form's branches plus extra joint turns (ours) or the "
        "thesis's 8 branches at their principal values",
    )
    p.add_argument(
        "--home-fallback",
        action="store_true",
        help="when the home collides, start from the nearest free configuration (recorded as home_substituted)",
    )
    p.add_argument("--plan-json", type=Path, default=None, help="write every stage of the plan (RTSPPlan JSON)")
    p.add_argument(
        "--partial",
        action="store_true",
        help="p-Cluster-RTSP (thesis 7.3.1): execute each cluster as soon as it is planned and verified "
        "(simulated execution; the JSON adds pre_execution_time_s, idle_time_s, completion_time_s)",
    )
    p.add_argument("--workers", type=positive_int, default=None, help="planning processes of --partial (default 2)")
    p.add_argument(
        "--subtask-segments",
        type=positive_int,
        default=None,
        help="--partial: sub-tasks of at most this many moves (default: one per cluster, as the thesis)",
    )
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed (>= 0)")
    p.add_argument(
        "--dynamic",
        type=Path,
        default=None,
        metavar="SCENARIO.yaml",
        help="d-Cluster-RTSP: execute while the scenario's obstacle flies through the cell (thesis 7.3.2)",
    )
    from ompl_tamp.commands.rtsp_dynamic import add_gif_arguments

    add_gif_arguments(p)  # --gif, --gif-frames of --dynamic
    p.add_argument("--json", type=Path, default=None, help="write the plan as JSON")
    p.add_argument("--png", type=Path, default=None, help="write a picture of the tour")
    p.add_argument("--csv", type=Path, default=None, help="write the joint trajectory sampled every --period")
    p.add_argument(
        "--period", type=positive_float, default=None, help="control period of --csv (s; default 0.012, thesis 12 ms)"
    )
    # 3-D viewer page (ompl_tamp.viewer)
    p.add_argument("--html", type=Path, default=None, help="write a 3-D viewer page of the plan (meshcat, offline)")
    from ompl_tamp.commands.view import add_viewer_arguments

    add_viewer_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ompl-tamp rtsp``; returns the exit code (2 with one error line for a user mistake,
    also when called directly rather than through ``ompl-tamp``)."""
    try:
        return _run(args)
    except OmplTampError as exc:
        print(f"ompl-tamp rtsp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def _run(args: argparse.Namespace) -> int:
    from ompl_tamp.output import IMAGE_SUFFIXES, atomic_path, check_distinct, check_output_file, write_json
    from ompl_tamp.status import rtsp_planner_status
    from tasks.rtsp.motion import MotionOptions
    from tasks.rtsp.pipeline import ClusterRTSP, load_task_cell, plan_stages
    from tasks.rtsp.points import even_subset, read_points_csv

    # every check before any work: flags the run would ignore, output paths, then the inputs
    if args.k is not None and args.method != "fixed-k":
        raise InvalidInputError(f"--k: only used by --method fixed-k (got --method {args.method}); drop --k")
    if args.no_motion:
        for flag, value in (("--csv", args.csv), ("--planner", args.planner), ("--time-limit", args.time_limit)):
            if value is not None:
                raise InvalidInputError(f"{flag}: needs motion planning, which --no-motion turns off")
    from ompl_tamp.commands.rtsp_dynamic import check_dynamic_flags

    check_dynamic_flags(args)  # --dynamic's flags, and --gif without it
    for flag, value in (("--workers", args.workers), ("--subtask-segments", args.subtask_segments)):
        if value is not None and not args.partial:
            raise InvalidInputError(f"{flag}: only used with --partial")
    if args.partial:
        if args.no_motion:
            raise InvalidInputError("--partial: executes motions, which --no-motion turns off")
        if args.method not in ("cluster-rtsp", "fixed-k", "tsp"):
            raise InvalidInputError(
                f"--partial: needs a method with clusters (cluster-rtsp, fixed-k, tsp), got {args.method}"
            )
        if args.refine:
            raise InvalidInputError("--partial: plans each cluster on its own; --refine re-plans across clusters")
    if args.period is not None and args.csv is None:
        raise InvalidInputError("--period: only used with --csv (the trajectory file)")
    json_path = check_output_file(args.json, "--json", suffixes=(".json",))
    png_path = check_output_file(args.png, "--png", suffixes=IMAGE_SUFFIXES)
    csv_path = check_output_file(args.csv, "--csv", suffixes=(".csv", ".txt"))
    html_path = check_output_file(args.html, "--html", suffixes=(".html", ".htm"))
    plan_json_path = check_output_file(args.plan_json, "--plan-json", suffixes=(".json",))
    check_distinct(
        [
            ("--json", json_path),
            ("--png", png_path),
            ("--csv", csv_path),
            ("--html", html_path),
            ("--plan-json", plan_json_path),
        ]
    )
    period = 0.012 if args.period is None else args.period

    options = ClusterRTSP(
        method=args.method,
        k=3 if args.k is None else args.k,
        solver=args.solver if args.solver is not None else ("lkh" if args.method == "alternating" else "2opt"),
        metric=args.metric,
        cluster_order=args.cluster_order,
        population=args.population,
        refine=args.refine,
        k_min=min(3, args.k_max),
        k_max=args.k_max,
        plan_motion=not args.no_motion,
        ik_sampling=args.ik_sampling,
        motion=MotionOptions(
            planner=args.planner if args.planner is not None else "RRTConnect",
            time_limit=args.time_limit if args.time_limit is not None else 5.0,
            velocity_scale=args.scale,
            acceleration_scale=args.scale,
        ),
        seed=args.seed,
    )
    points = normals = None
    if args.points_file is not None:
        points, normals = read_points_csv(args.points_file)
        if args.points is not None and args.points < points.shape[0]:
            keep = even_subset(points, args.points)
            points, normals = points[keep], normals[keep]
    try:
        cell, cell_points, cell_normals = load_task_cell(
            args.cell,
            robot=args.robot,
            n_points=args.points if points is None else None,
            seed=args.seed,
            home_fallback=args.home_fallback,
        )
    except UnicodeDecodeError as exc:
        # a scenario file that is not text (cell.json, a CSV): name the file, not the codec
        raise ScenarioError(
            f"{args.cell}: expected UTF-8 text files, found bytes that are not ({exc.reason})"
        ) from None

    if args.dynamic is not None:
        from ompl_tamp.commands.rtsp_dynamic import run_dynamic

        if points is None or normals is None:
            points, normals = cell_points, cell_normals
        return run_dynamic(args, cell, options, json_path, points, normals)
    bars: dict[str, object] = {}
    labels = {
        "ik": ("IK", "point"),
        "motion_planning": ("motion planning", "segment"),
        "subtasks": ("clusters executed", "cluster"),
    }

    def progress(stage: str, done: int, total: int) -> None:
        bar = bars.get(stage)
        if bar is None:
            for other in bars.values():
                other.close()  # type: ignore[attr-defined]
            desc, unit = labels.get(stage, (stage, "it"))
            bar = bars[stage] = progress_bar(args, total=total, desc=desc, unit=unit)
        bar.n = done  # type: ignore[attr-defined]
        bar.refresh()  # type: ignore[attr-defined]

    if points is None or normals is None:
        points, normals = cell_points, cell_normals
    partial_keys: dict[str, object] = {}
    t_start = time.perf_counter()
    try:
        if args.partial:
            staged, result, partial_keys = _run_partial(args, cell, points, normals, options, progress)
        else:
            staged = plan_stages(
                cell.arm,
                cell.checker,
                points,
                normals,
                options,
                home=np.asarray(cell.home, dtype=np.float64),
                yaw_step=float(cell.yaw_step),
                standoff=float(cell.standoff),
                progress=progress,
            )
            result = staged.to_result(time.perf_counter() - t_start)
    finally:
        for bar in bars.values():
            bar.close()  # type: ignore[attr-defined]
    result.extra["home_substituted"] = bool(cell.home_substituted)
    planner_status = rtsp_planner_status(result.status)
    print(
        f"{result.method} on {getattr(cell, 'name', args.cell)} ({cell.arm.name}): status {result.status} "
        f"({planner_status}), {result.points_reached}/{result.points_requested} points, {result.clusters} clusters"
    )
    if result.unreachable.size:
        print(f"  unreachable points: {result.unreachable.tolist()}")
    print(f"  execution time {result.execution_time_s:.2f} s, planning time {result.planning_time_s:.2f} s")
    if partial_keys:
        print(
            f"  partial: first motion after {partial_keys['pre_execution_time_s']:.2f} s, idle "
            f"{partial_keys['idle_time_s']:.2f} s, task done after {partial_keys['completion_time_s']:.2f} s"
        )
    for stage, seconds in result.breakdown_s.items():
        print(f"    {stage:<17} {seconds:8.3f} s")
    if result.message:
        print(f"  {result.message}")
    if json_path is not None:
        from ompl_tamp.viewer import cell_spec  # the cell and robot to reload (ompl-tamp view)

        data = result.to_dict()
        data["planner_status"] = planner_status
        data["home_substituted"] = bool(cell.home_substituted)  # True only with --home-fallback
        data.update(partial_keys)
        data.update(cell=str(getattr(cell, "name", args.cell)), robot=str(cell.arm.name), seed=args.seed)
        data["cell_spec"] = cell_spec(args.cell, args.robot, args.points, args.seed, args.points_file)
        write_json(json_path, data)
        print(f"  plan written to {json_path}")
    if plan_json_path is not None:
        with atomic_path(plan_json_path) as tmp:
            staged.save_json(tmp)
        print(f"  every stage of the plan written to {plan_json_path}")
    if png_path is not None:
        from tasks.rtsp.plot import plot_tour

        with atomic_path(png_path) as tmp:
            plot_tour(result, tmp)
        print(f"  tour picture written to {png_path}")
    if csv_path is not None:
        t, q = result.sample(period)
        header = "t," + ",".join(f"q{j + 1}" for j in range(q.shape[1]))
        with atomic_path(csv_path) as tmp:
            np.savetxt(tmp, np.column_stack([t, q]), delimiter=",", header=header, comments="", fmt="%.6f")
        print(f"  trajectory ({t.size} samples every {period} s) written to {csv_path}")
    if html_path is not None:
        from ompl_tamp.commands.view import viewer_options
        from ompl_tamp.viewer import scene_from_rtsp, write_html

        with atomic_path(html_path) as tmp:
            write_html(scene_from_rtsp(result, cell, period=1.0 / args.fps), tmp, viewer_options(args))
        print(f"  viewer page written to {html_path}")
    return EXIT_OK if result.status in ("success", "sequenced") else EXIT_INCOMPLETE


def _run_partial(
    args: argparse.Namespace, cell: Any, points: Any, normals: Any, options: Any, progress: Any
) -> tuple[Any, Any, dict[str, object]]:
    """p-Cluster-RTSP through ``tasks.rtsp.partial`` (workers started before planning starts)."""
    import functools

    from tasks.rtsp.partial import PartialOptions, SubTaskPool, cell_world, plan_partial

    workers = 2 if args.workers is None else args.workers
    world = functools.partial(cell_world, args.cell, args.robot, args.points, args.seed, args.home_fallback)
    with SubTaskPool(world, options, workers=workers) as pool:
        warm = pool.warm()
        log.info("%d planning workers ready in %.1f s", workers, warm)
        run = plan_partial(
            cell.arm,
            cell.checker,
            points,
            normals,
            options,
            pool=pool,
            partial=PartialOptions(workers=workers, segments_per_subtask=args.subtask_segments),
            home=np.asarray(cell.home, dtype=np.float64),
            yaw_step=float(cell.yaw_step),
            standoff=float(cell.standoff),
            progress=progress,
        )
    keys: dict[str, object] = {
        "pre_execution_time_s": run.pre_execution_time_s,
        "idle_time_s": run.idle_time_s,
        "completion_time_s": run.completion_time_s,
        "subtasks": [s.to_dict() for s in run.subtasks],
        "collisions": run.collisions,
        "worker_warm_up_s": warm,
    }
    return run.plan, run.result, keys
