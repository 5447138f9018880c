"""``ompl-tamp tour``: a simulated DA-TPP tour with dynamic re-planning (thesis 5.3.3, Table 5.2).

The disc robot visits every landmark of a 2-D world and returns to the base (landmark 0); it
senses obstacles it did not know (world-file entries marked ``hidden: true``, or the
``obstacles`` of ``--unknown FILE``) with a range sensor and re-plans.  Writes the key
performance indicators (``--json``) and an animation (``--gif``: a GIF, or an MP4 where ffmpeg
is installed; at most ``--frames`` frames, default 80, a progress bar while rendering).
"""

from __future__ import annotations

import argparse
import logging
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

from ompl_tamp.arguments import add_command

logger = logging.getLogger(__name__)

OFFICE_NAME = "office-fig5.12"


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = add_command(
        subparsers,
        "tour",
        help="simulate a tour of every landmark with sensing and dynamic re-planning (DA-TPP)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("world", help=f"a world file, '{OFFICE_NAME}' (built in), a thesis world name or a kind")
    parser.add_argument("--unknown", default=None, metavar="OBSTACLES.yaml", help="obstacles unknown to the planner")
    parser.add_argument("--engine", default="auto", help="task-planning engine (auto, held-karp, lkh, lama, lpg, ...)")
    parser.add_argument("--eta-a", type=float, default=0.95, help="anytime bound of Eq. 5.1 (0 < A <= 1)")
    parser.add_argument("--eta-d", type=float, default=1.05, help="dynamic bound of Eq. 5.2 (D >= 1)")
    parser.add_argument("--speed", type=float, default=0.15, help="robot speed (world units per second)")
    parser.add_argument("--sensor-range", type=float, default=0.0, help="sensor range (0: the world's)")
    parser.add_argument("--fov", type=float, default=240.0, help="sensor field of view (degrees)")
    parser.add_argument(
        "--motion",
        choices=("auto", "repair", "scratch"),
        default="auto",
        help="motion layer: repair the trees (needs the tree repair operations), re-plan from "
        "scratch, or auto (repair when available; the JSON records which)",
    )
    parser.add_argument(
        "--policy",
        choices=("da-tpp", "from-scratch"),
        default="da-tpp",
        help="from-scratch: every event is a global re-plan, robot stopped (baseline (a))",
    )
    parser.add_argument(
        "--wait-budget",
        type=float,
        default=0.5,
        help="deadline of a global re-plan while the robot stands still (s; TourOptions.wait_budget_s)",
    )
    parser.add_argument(
        "--replan-deadline",
        type=float,
        default=0.5,
        help="longest deadline of a global re-plan while the robot drives on (s; the virtual landmark "
        "is placed at most this far ahead; TourOptions.replan_deadline_s)",
    )
    parser.add_argument("--no-anytime", action="store_true", help="no tree expansion between events")
    parser.add_argument("--no-hindsight", action="store_true", help="skip the plan made knowing every obstacle")
    parser.add_argument("--connect-time", type=float, default=60.0, help="time cap of a Multi-T-RRT* (re-)plan (s)")
    parser.add_argument("--seed", type=int, default=0, help="planner seed")
    parser.add_argument("--world-seed", type=int, default=0, help="seed of a built-in or generated world")
    parser.add_argument("--landmarks", type=int, default=8, help="landmarks of a built-in or generated world")
    parser.add_argument("--json", dest="json_out", required=True, help="write the KPIs here")
    parser.add_argument(
        "--gif", default=None, metavar="ANIMATION.gif", help="write an animation here (.gif, or .mp4 with ffmpeg)"
    )
    parser.add_argument(
        "--frames", type=int, default=None, help="frames of the animation at most (2..1000, default 80; with --gif)"
    )
    parser.add_argument("--fps", type=int, default=None, help="animation frames per second (1..60, default 8)")
    parser.set_defaults(func=run)


def load_unknown(path: str, world: Any) -> tuple[Any, ...]:
    """The obstacles of an ``--unknown`` file (mapping with one field, ``obstacles``), all hidden."""
    import yaml

    from ompl_tamp.errors import WorldFileError
    from robots.world_file import world_from_dict

    file_path = Path(path)
    if not file_path.is_file():
        raise WorldFileError(path, "<file>", "an existing obstacle file")
    try:
        data = yaml.safe_load(file_path.read_text(encoding="utf-8"))  # YAML reads JSON too
    except yaml.YAMLError as exc:
        raise WorldFileError(path, "<syntax>", f"valid YAML or JSON: {exc}") from None
    if not isinstance(data, dict):
        raise WorldFileError(path, "<root>", "a mapping with an 'obstacles' list", data)
    for key in data:
        if key != "obstacles":
            raise WorldFileError(path, str(key), "only the field 'obstacles'", key)
    spec = {
        "dimension": world.dimension,
        "bounds": {"low": world.low.tolist(), "high": world.high.tolist()},
        "obstacles": data.get("obstacles", []),
    }
    parsed = world_from_dict(spec, path, file_path.parent)
    taken = {o.name for o in world.obstacles}
    clash = [o.name for o in parsed.obstacles if o.name in taken]
    if clash:
        raise WorldFileError(path, "obstacles", "names not used by the world's obstacles", clash[0])
    return tuple(replace(o, hidden=True) for o in parsed.obstacles)


def _world(args: argparse.Namespace) -> Any:
    from ompl_tamp.commands.multigoal import load_named_world
    from robots.office_world import office_world

    if args.world == OFFICE_NAME:
        return office_world(args.world_seed, landmarks=args.landmarks)
    return load_named_world(args.world, args.world_seed, args.landmarks)


def run(args: argparse.Namespace) -> int:
    from ompl_tamp.errors import InvalidInputError
    from ompl_tamp.output import check_distinct, check_output_file, write_json
    from tasks.tpp.motion import MotionOptions
    from tasks.tpp.repairing import make_motion_layer
    from tasks.tpp.tour import TourOptions, hindsight_length, run_tour

    # every output path checked before any work (a long tour never ends in a lost result)
    json_path = check_output_file(args.json_out, "--json", suffixes=(".json",))
    from robots.plot2d import ANIMATION_SUFFIXES, check_animation_path

    gif_path = check_output_file(args.gif, "--gif", suffixes=ANIMATION_SUFFIXES)
    if gif_path is not None:
        check_animation_path(gif_path, "--gif")
    check_distinct([("--json", json_path), ("--gif", gif_path)])
    for flag, value, low, high in (("--frames", args.frames, 2, 1000), ("--fps", args.fps, 1, 60)):
        if value is not None and gif_path is None:
            raise InvalidInputError(f"{flag}: only with --gif (the animation it sets up)")
        if value is not None and not low <= value <= high:
            raise InvalidInputError(f"{flag}: expected an integer in {low}..{high}, got {value}")
    for flag, seconds, zero_allowed in (
        ("--wait-budget", args.wait_budget, True),
        ("--replan-deadline", args.replan_deadline, False),
    ):
        if not (math.isfinite(seconds) and (seconds >= 0 if zero_allowed else seconds > 0)):
            bound = ">= 0" if zero_allowed else "> 0"
            raise InvalidInputError(f"{flag}: expected a finite time {bound} s, got {seconds}")
    assert json_path is not None  # --json is required by the parser
    world = _world(args)
    if args.unknown:
        world = replace(world, obstacles=tuple(world.obstacles) + load_unknown(args.unknown, world))
    if len(world.landmarks) < 2:
        raise InvalidInputError(
            f"tour: world '{world.name}' has no base and tasks (needs landmark 0 and at least one more)"
        )
    options = TourOptions(
        engine=args.engine,
        eta_a=args.eta_a,
        eta_d=args.eta_d,
        speed=args.speed,
        sensor_range=args.sensor_range,
        fov_deg=args.fov,
        policy=args.policy,
        anytime=not args.no_anytime,
        wait_budget_s=args.wait_budget,
        replan_deadline_s=args.replan_deadline,
        seed=args.seed,
    )
    motion_options = MotionOptions(connect_time_s=args.connect_time, range=0.025 * float(max(world.extent)))
    motion, layer_name = make_motion_layer(args.motion, world, args.seed, motion_options)
    result = run_tour(world, motion, options, frames=bool(args.gif))
    if not args.no_hindsight:
        result.hindsight_length = hindsight_length(world, args.seed, motion_options, args.engine)
    data = result.to_json()
    data.update(world=world.name, motion_layer=layer_name, policy=args.policy, engine=args.engine, seed=args.seed)
    data.update(wait_budget_s=options.wait_budget_s, replan_deadline_s=options.replan_deadline_s)
    ok = result.status == "COMPLETED" and result.collisions == 0 and not math.isnan(result.executed_length)
    # OMPL's vocabulary: a completed collision-free tour is exact, an incomplete one approximate
    data["planner_status"] = "EXACT_SOLUTION" if ok else "APPROXIMATE_SOLUTION"
    write_json(json_path, data, indent=None)
    hind = f"{result.hindsight_length:.2f}" if result.hindsight_length is not None else "-"
    print(
        f"{world.name}: {result.status}, visited {result.executed_order}, executed length "
        f"{result.executed_length:.2f} (initial plan {result.initial_length:.2f}, hindsight {hind}), "
        f"{result.local_corrections} local corrections, {result.global_replans} global re-plans, "
        f"{result.collisions} collisions [{layer_name} motion layer]"
    )
    print(f"wrote {args.json_out}")
    if gif_path is not None:
        from ompl_tamp.arguments import progress_enabled
        from ompl_tamp.output import atomic_path
        from tasks.tpp.animation import save_tour_animation

        with atomic_path(gif_path) as tmp:
            save_tour_animation(
                world,
                result,
                tmp,
                max_frames=80 if args.frames is None else args.frames,
                fps=8 if args.fps is None else args.fps,
                progress=progress_enabled(args),
                suffix=gif_path.suffix,
            )
        print(f"wrote {gif_path}")
    return 0 if ok else 1
