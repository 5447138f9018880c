"""``ompl-tamp drm``: dynamic roadmaps for arms (build offline, query online, pick-and-place).

Examples::

    ompl-tamp drm build table --robot ur5 --nodes 1500 --voxel 0.06 --out ur5_table.npz
    ompl-tamp drm query ur5_table.npz --start=0.6,-0.7,2.1,-3.0,-1.57,-2.2 \\
        --goal=-0.6,-0.64,1.79,-2.72,-1.57,-0.96 \\
        --obstacle box:0.45,0.0,-0.15,0.12,0.06,0.21 --json q.json
    ompl-tamp drm pick-place --robot ur5 --seed 3 --json run.json --gif run.gif --html run.html

``CELL`` is ``table`` (the pick-and-place table of :mod:`robots.arm.pick_place`) or a cell of
:func:`robots.arm.cells.load_cell` (A, B, C, D, pipe, erica, a scenario folder).  An obstacle
is ``box:x,y,z,sx,sy,sz`` (centre and full side lengths, m, cell frame) or ``sphere:x,y,z,r``.
Write ``--start=...`` with ``=`` when the first joint value is negative (argparse would take
``-0.6,...`` for an option).  ``query`` writes ``status``, ``path``, ``execution_time_s``,
``query_time_s``, ``breakdown_s`` (update, insert, search, smooth, parameterise, check) and
``fallback``.
Exit codes: 0 solved (or the run completed), 1 no path (the JSON says why), 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import logging
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ompl_tamp.arguments import add_command
from robots.errors import InvalidInputError

__all__ = ["parse_obstacle", "register"]

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``drm build|query|pick-place`` to the ``ompl-tamp`` parser."""
    p = add_command(
        subparsers,
        "drm",
        help="dynamic roadmaps: millisecond arm queries among moving obstacles",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="drm_command", metavar="ACTION", required=True)

    b = sub.add_parser("build", help="build a roadmap offline and store it (.npz)")
    b.add_argument("cell", help="table, A, B, C, D, pipe, erica or a scenario folder")
    b.add_argument("--robot", default="ur5", help="ur3, ur5, ur10, panda, kr6 (default ur5)")
    b.add_argument("--nodes", type=int, default=1500, help="roadmap nodes N (default 1500)")
    b.add_argument("--voxel", type=float, default=0.06, help="voxel side (m, default 0.06)")
    b.add_argument("--neighbours", type=int, default=10, help="k nearest neighbours per node (default 10)")
    b.add_argument("--reduce-wrist", action="store_true", help="sample the first three joints only")
    b.add_argument("--mapping", choices=("auto", "points", "coal"), default="auto")
    b.add_argument("--workers", type=int, default=None, help="parallel processes (default: one per core)")
    b.add_argument("--serial", action="store_true", help="no worker processes")
    b.add_argument("--seed", type=int, default=0)
    b.add_argument("--out", type=Path, required=True, help="roadmap file to write (.npz)")
    b.set_defaults(func=_run_build)

    q = sub.add_parser("query", help="answer one query on a stored roadmap")
    q.add_argument("roadmap", type=Path)
    q.add_argument("--start", nargs="+", required=True, help="start joints (rad), comma separated: --start=q1,q2,...")
    q.add_argument("--goal", nargs="+", required=True, help="goal joints (rad)")
    q.add_argument("--obstacle", action="append", default=[], help="box:x,y,z,sx,sy,sz or sphere:x,y,z,r (repeatable)")
    q.add_argument("--no-fallback", action="store_true", help="no RRT-Connect when the roadmap has no path")
    q.add_argument("--json", type=Path, default=None, help="output file (default: stdout)")
    q.set_defaults(func=_run_query)

    pp = sub.add_parser("pick-place", help="simulate the dynamic pick-and-place with a moving box")
    pp.add_argument("--robot", default="ur5", help="ur5 or kr6 (any arm name works)")
    pp.add_argument("--seed", type=int, default=0, help="seed of the pick/place jitter and the box's walk")
    pp.add_argument("--roadmap", type=Path, default=None, help="a roadmap built for `table` (default: build one)")
    pp.add_argument("--nodes", type=int, default=1000, help="nodes of the roadmap built when none is given")
    pp.add_argument("--voxel", type=float, default=0.06, help="voxel side of that roadmap (m)")
    pp.add_argument("--static", action="store_true", help="the box stands still at the table's far edge")
    pp.add_argument("--camera", type=float, default=0.045, help="camera cycle (s, default 0.045)")
    pp.add_argument("--box-speed", type=float, default=0.3, help="speed of the box (m/s)")
    pp.add_argument("--json", type=Path, default=None, help="output file (default: stdout)")
    pp.add_argument("--gif", type=Path, default=None, help="write an animation of the run (matplotlib, GIF)")
    pp.add_argument("--gif-frames", type=int, default=150, help="upper bound of the GIF's frames (default 150)")
    pp.add_argument("--html", type=Path, default=None, help="write a 3-D viewer page of the run (meshcat, offline)")
    from ompl_tamp.commands.view import add_viewer_arguments

    add_viewer_arguments(pp)
    pp.add_argument("--quiet", action="store_true", help="no progress bar while rendering")
    pp.set_defaults(func=_run_pick_place)


def load_named_cell(name: str, robot: str) -> Any:
    """``table`` or a :func:`robots.arm.cells.load_cell` name; (cell, workspace or None)."""
    if name.lower() == "table":
        from robots.arm.pick_place import table_cell

        cell, low, high = table_cell(robot)
        return cell, (low, high)
    from robots.arm.cells import load_cell

    return load_cell(name, robot=robot), None


def parse_obstacle(text: str, index: int = 0) -> Any:
    """An obstacle from ``box:x,y,z,sx,sy,sz`` or ``sphere:x,y,z,r``."""
    from robots.world import Box, Obstacle, Sphere, pose_from_xyz_rpy

    kind, _, rest = text.partition(":")
    try:
        values = [float(v) for v in re.split(r"[,\s]+", rest.strip()) if v]
    except ValueError:
        raise InvalidInputError(f"obstacle '{text}': expected numbers after '{kind}:'") from None
    if kind == "box" and len(values) == 6:
        if min(values[3:]) <= 0:
            raise InvalidInputError(f"obstacle '{text}': side lengths must be > 0")
        half = (values[3] / 2, values[4] / 2, values[5] / 2)
        return Obstacle(f"obstacle_{index}", Box(half), pose_from_xyz_rpy(values[:3]))
    if kind == "sphere" and len(values) == 4:
        if values[3] <= 0:
            raise InvalidInputError(f"obstacle '{text}': radius must be > 0")
        return Obstacle(f"obstacle_{index}", Sphere(values[3]), pose_from_xyz_rpy(values[:3]))
    raise InvalidInputError(f"obstacle '{text}': expected box:x,y,z,sx,sy,sz or sphere:x,y,z,r")


def _joints(parts: list[str], dof: int, what: str) -> Any:
    try:
        values = [float(v) for v in re.split(r"[,\s]+", " ".join(parts).strip()) if v]
    except ValueError:
        raise InvalidInputError(f"--{what}: expected {dof} numbers, got '{' '.join(parts)}'") from None
    if len(values) != dof:
        raise InvalidInputError(f"--{what}: expected {dof} joint values, got {len(values)}")
    return np.asarray(values, dtype=np.float64)


def _write(data: dict[str, Any], target: Path | None) -> None:
    from ompl_tamp.output import write_json

    if target is None:
        print(json.dumps(data, indent=2))
    else:
        write_json(target, data)  # atomic: an interrupted write leaves the previous file intact


def _check_json(args: argparse.Namespace) -> None:
    """Reject an unwritable --json before any work starts."""
    from ompl_tamp.output import check_output_file

    check_output_file(args.json, "--json", suffixes=(".json",))


def _run_build(args: argparse.Namespace) -> int:
    from ompl_tamp.output import check_output_file
    from robots.arm.roadmap import RoadmapOptions, build_roadmap
    from robots.arm.roadmap_store import save_roadmap
    from robots.parallel import EngineOptions

    check_output_file(args.out, "--out", suffixes=(".npz",))
    cell, workspace = load_named_cell(args.cell, args.robot)
    options = RoadmapOptions(
        nodes=args.nodes,
        voxel_size=args.voxel,
        neighbours=args.neighbours,
        reduce_wrist=args.reduce_wrist,
        mapping=args.mapping,
        seed=args.seed,
        workspace_low=None if workspace is None else workspace[0],
        workspace_high=None if workspace is None else workspace[1],
    )
    engine = EngineOptions(serial=args.serial, workers=args.workers, description="DRM voxel mapping")
    roadmap = build_roadmap(cell, options, engine, robot=args.robot)
    roadmap.metadata["cell_source"] = args.cell
    size = save_roadmap(roadmap, args.out)
    stats = roadmap.metadata["stats"]
    print(
        f"{args.out}: {len(roadmap.nodes)} nodes, {len(roadmap.edges)} edges, {roadmap.grid.count} voxels "
        f"({stats['mapping']} mapping), built in {stats['build_time_s']:.1f} s, {size / 1e6:.1f} MB"
    )
    return 0


def _run_query(args: argparse.Namespace) -> int:
    from ompl_ext.arm import make_arm_space_information
    from ompl_tamp.status import drm_planner_status
    from planners.drm import BREAKDOWN_KEYS, DRM, DrmOptions
    from robots.arm.collision import ArmCollisionChecker, CollisionOptions
    from robots.arm.roadmap_store import load_roadmap

    _check_json(args)
    roadmap = load_roadmap(args.roadmap)
    meta = roadmap.metadata
    if "cell_source" not in meta:
        raise InvalidInputError(f"{args.roadmap}: no cell recorded; build it with `ompl-tamp drm build`")
    cell, _ = load_named_cell(meta["cell_source"], meta["robot_source"])
    roadmap.check_compatible(cell.arm, cell.obstacles, meta["cell_source"])
    arm = cell.arm
    start = _joints(args.start, arm.dof, "start")
    goal = _joints(args.goal, arm.dof, "goal")
    obstacles = [parse_obstacle(text, k) for k, text in enumerate(args.obstacle)]
    full = ArmCollisionChecker(arm, (*cell.obstacles, *obstacles))
    dynamic = ArmCollisionChecker(arm, obstacles, CollisionOptions(self_collision=False)) if obstacles else None
    si = make_arm_space_information(arm, full)
    options = DrmOptions(
        velocity_limits=tuple(arm.velocity_limits),
        acceleration_limits=tuple(arm.acceleration_limits),
        fallback=not args.no_fallback,
    )
    planner = DRM(si, roadmap, options)
    planner.set_obstacles(obstacles, dynamic_checker=dynamic)
    result = planner.plan(start, goal)
    breakdown = {key: result.breakdown_s.get(key, 0.0) for key in (*BREAKDOWN_KEYS, "check")}
    _write(
        {
            "status": result.status,
            "planner_status": drm_planner_status(result.status),
            "path": result.path.tolist(),
            "execution_time_s": result.execution_time_s,
            "query_time_s": result.query_time_s,
            "breakdown_s": breakdown,
            "fallback": result.fallback,
            "message": result.message,
        },
        args.json,
    )
    if not result.ok:
        print(f"ompl-tamp drm query: {result.status}: {result.message}", file=sys.stderr)
    return 0 if result.ok else 1


def _run_pick_place(args: argparse.Namespace) -> int:
    from ompl_tamp.output import check_distinct, check_output_file
    from robots.arm.pick_place import load_pick_place_scene
    from robots.arm.roadmap import RoadmapOptions, build_roadmap
    from robots.arm.roadmap_store import load_roadmap
    from tasks.drm_pick_place import PickPlaceOptions, run_pick_place

    _check_json(args)
    gif_path = check_output_file(args.gif, "--gif", suffixes=(".gif",))
    html_path = check_output_file(args.html, "--html", suffixes=(".html", ".htm"))
    check_distinct([("--json", args.json), ("--gif", gif_path), ("--html", html_path)])
    if gif_path is not None:
        from tasks.drm_animation import GifOptions

        gif_options = GifOptions(max_frames=args.gif_frames)
    scene = load_pick_place_scene(args.robot, seed=args.seed, static=args.static, box_speed=args.box_speed)
    if args.roadmap is not None:
        roadmap = load_roadmap(args.roadmap, scene.cell.arm, scene.cell.obstacles, scene.cell.name)
    else:
        options = RoadmapOptions(
            nodes=args.nodes,
            voxel_size=args.voxel,
            workspace_low=scene.workspace_low,
            workspace_high=scene.workspace_high,
        )
        t0 = time.perf_counter()
        roadmap = build_roadmap(scene.cell, options, robot=args.robot)
        log.info("roadmap built in %.1f s", time.perf_counter() - t0)
    keep = gif_path is not None or html_path is not None
    result = run_pick_place(scene, roadmap, PickPlaceOptions(camera_period=args.camera), keep_states=keep)
    if gif_path is not None:
        _write_gif(scene, result, gif_path, gif_options, args.quiet)
    if html_path is not None:
        _write_html(scene, result, html_path, args)
    data = {
        "robot": args.robot,
        "seed": args.seed,
        "camera_cycle_ms": 1000.0 * args.camera,
        "median_reaction_ms": float(np.median(result.reaction_ms)) if result.reaction_ms else None,
        **result.to_json(),
    }
    _write(data, args.json)
    return 0 if result.status == "done" else 1


def _write_gif(scene: Any, result: Any, path: Path, options: Any, quiet: bool) -> None:
    from tqdm import tqdm

    from ompl_tamp.output import atomic_path
    from tasks.drm_animation import frame_indices, save_pick_place_gif

    total = len(frame_indices(result.times, options))
    with (
        tqdm(total=total, desc="GIF frames", disable=quiet or not sys.stderr.isatty(), file=sys.stderr) as bar,
        atomic_path(path) as tmp,
    ):
        save_pick_place_gif(scene, result, tmp, options, progress=bar.update)
    log.info("animation written to %s", path)


def pick_place_scene_3d(scene: Any, result: Any, fps: float) -> Any:
    """The viewer's :class:`~ompl_tamp.viewer.ArmScene` of a pick-and-place run (states kept):
    the arm, the table and the box moving along its trajectory in sync."""
    from ompl_tamp.viewer import ArmScene

    times = np.asarray(result.times)
    steps = max(1, int(np.ceil(times[-1] * fps)))
    t = np.linspace(0.0, float(times[-1]), steps + 1)
    q = np.stack([np.interp(t, times, result.positions[:, j]) for j in range(result.positions.shape[1])], axis=1)
    points = np.stack([scene.cell.arm.fk(c)[:3, 3] for c in (scene.pick, scene.place)])
    return ArmScene(
        arm=scene.cell.arm,
        obstacles=(*scene.cell.obstacles, scene.box),
        times=t,
        configurations=q,
        points=points,
        point_clusters=np.array([0, 1]),
        visit_order=np.array([0, 1]),
        title=f"DRM pick-and-place, {scene.cell.arm.name}",
        notes=(
            f"status {result.status}: {result.replans} re-plans, {result.escapes} escapes, "
            f"{result.collisions} states in collision (checked against the box at its true position)",
        ),
    )


def _write_html(scene: Any, result: Any, path: Path, args: argparse.Namespace) -> None:
    from ompl_tamp.commands.view import viewer_options
    from ompl_tamp.output import atomic_path
    from ompl_tamp.viewer import write_html

    with atomic_path(path) as tmp:
        write_html(pick_place_scene_3d(scene, result, args.fps), tmp, viewer_options(args))
    log.info("viewer page written to %s", path)
