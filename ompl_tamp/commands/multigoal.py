"""``ompl-tamp multigoal``: plan every landmark pair of a 2-D world with Multi-T-RRT*.

Prints the cost matrix, writes the paths (``--json``, the contract of issue 4; schema
``ompl_tamp/schemas/multigoal.schema.json``), a picture of the trees and the paths
(``--png``, one colour per tree and per pair, with a legend) and an animation of the trees
growing and the pair paths improving (``--gif OUT.gif``, or ``OUT.mp4`` where ffmpeg is
installed; with ``--events`` the obstacles appear and the trees are repaired).  The animation
keeps at most ``--frames`` snapshots taken while planning (default 40), so its size does not
grow with the budget; rendering shows a progress bar.  A progress bar (iterations,
pairs connected) goes to stderr when it is a terminal, unless ``--quiet``.

Exit codes: 0 every landmark pair connected, 1 some pair not connected within the budget (the
files are still written), 2 bad input (world file or name, a landmark in an obstacle, a flag,
an output path).
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from pathlib import Path
from typing import Any

from ompl_tamp.arguments import (
    EXIT_INCOMPLETE,
    EXIT_OK,
    add_command,
    nonneg_int,
    positive_float,
    positive_int,
    progress_bar,
)

logger = logging.getLogger(__name__)

_PLANNERS = ("multi-trrt-star", "multi-trrt")
WORLD_SUFFIXES = (".json", ".yaml", ".yml")


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = add_command(
        subparsers,
        "multigoal",
        help="plan paths between every pair of landmarks of a 2-D world (Multi-T-RRT*)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "world",
        help="a world file (.json/.yaml), a thesis world name (e.g. clutter25_300, maze1_100) "
        "or a generator kind (clutter, maze, mountain, office)",
    )
    parser.add_argument("--planner", choices=_PLANNERS, default="multi-trrt-star")
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--time", type=positive_float, default=None, help="planning time in seconds (default 10)")
    budget.add_argument(
        "--iterations", type=positive_int, default=None, help="iterations of Algorithm 1 instead of a time"
    )
    parser.add_argument("--seed", type=nonneg_int, default=0, help="planner seed (>= 0)")
    parser.add_argument(
        "--world-seed",
        type=nonneg_int,
        default=None,
        help="generator seed of a named world (default 0; the same world for every --seed)",
    )
    parser.add_argument(
        "--landmarks", type=nonneg_int, default=None, help="landmarks of a named or generated world (default 5)"
    )
    parser.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="planner parameter (repeatable)"
    )
    parser.add_argument("--until-connected", action="store_true", help="stop once every pair has a path")
    parser.add_argument("--json", dest="json_out", default=None, help="write status, cost matrix and paths here")
    parser.add_argument("--png", default=None, help="draw the trees and paths to this image (PNG, SVG, PDF, ...)")
    parser.add_argument(
        "--events",
        default=None,
        metavar="EVENTS.yaml",
        help="obstacles appearing during the run ({events: [{at_s | at_iteration, obstacles}]}); "
        "the trees are repaired at each event and planning continues",
    )
    parser.add_argument(
        "--gif",
        default=None,
        metavar="OUT.gif",
        help="write an animation of the run here (.gif, or .mp4 where ffmpeg is installed)",
    )
    parser.add_argument(
        "--frames",
        type=positive_int,
        default=None,
        help="snapshots the animation keeps, events and the final frame included (2..1000, default 40)",
    )
    parser.add_argument("--fps", type=positive_int, default=None, help="animation frames per second (default 5)")
    parser.add_argument(
        "--frame-dpi", type=positive_int, default=None, help="animation resolution (30..300 dpi, default 80)"
    )
    parser.set_defaults(func=run)


def _frame_options(args: argparse.Namespace) -> Any:
    """The animation options (None without ``--gif``; its flags without it are an error)."""
    from ompl_tamp.errors import InvalidInputError
    from tasks.multigoal_animation import FrameOptions

    given = [flag for flag, value in (("--frames", args.frames), ("--fps", args.fps), ("--frame-dpi", args.frame_dpi))
             if value is not None]  # fmt: skip
    if args.gif is None:
        if given:
            raise InvalidInputError(f"{given[0]}: only with --gif (the animation it sets up)")
        return None
    defaults = FrameOptions()
    try:
        return FrameOptions(
            max_frames=defaults.max_frames if args.frames is None else args.frames,
            fps=defaults.fps if args.fps is None else args.fps,
            dpi=defaults.dpi if args.frame_dpi is None else args.frame_dpi,
        )
    except InvalidInputError as exc:
        flag = {"frames": "--frames", "fps": "--fps", "frame dpi": "--frame-dpi"}[str(exc).split(":")[0]]
        raise InvalidInputError(f"{flag}: {str(exc).split(': ', 1)[1]}") from None


def _is_world_file(spec: str) -> bool:
    path = Path(spec)
    return path.suffix.lower() in WORLD_SUFFIXES or path.is_file()


def load_named_world(spec: str, seed: int = 0, landmarks: int = 5) -> Any:
    """A world from a file path, a thesis world name or a generator kind."""
    from ompl_tamp.errors import UnknownNameError
    from robots.generators import WORLD_KINDS, generate_world, thesis_world, thesis_world_names
    from robots.world_file import load_world

    if _is_world_file(spec):
        return load_world(Path(spec))
    if spec in thesis_world_names():
        return thesis_world(spec, landmarks=landmarks, seed=seed)
    if spec in WORLD_KINDS:
        return generate_world(spec, landmarks=landmarks, seed=seed)
    raise UnknownNameError("world (file, thesis world or kind)", spec, [*thesis_world_names(), *WORLD_KINDS])


def _format_matrix(matrix: Any) -> str:
    rows = []
    for row in matrix:
        rows.append(" ".join(f"{'-':>9}" if not math.isfinite(c) else f"{c:9.3f}" for c in row))
    return "\n".join(rows)


def run(args: argparse.Namespace) -> int:
    from ompl import base as ob

    from ompl_ext.multigoal import make_disc_problem
    from ompl_tamp.errors import InvalidInputError
    from ompl_tamp.output import IMAGE_SUFFIXES, check_distinct, check_output_file, save_figure, write_json
    from planners.registry import allocate_planner
    from robots.disc_robot import check_landmarks_clear
    from robots.plot2d import ANIMATION_SUFFIXES, check_animation_path

    # every check before any work: flags, output paths, the world and its landmarks, parameters
    if _is_world_file(args.world):
        for flag, value in (("--landmarks", args.landmarks), ("--world-seed", args.world_seed)):
            if value is not None:
                raise InvalidInputError(
                    f"{flag}: only for a named or generated world; '{args.world}' is a world file (edit the file)"
                )
    json_out = check_output_file(args.json_out, "--json", suffixes=(".json",))
    png = check_output_file(args.png, "--png", suffixes=IMAGE_SUFFIXES)
    gif = check_output_file(args.gif, "--gif", suffixes=ANIMATION_SUFFIXES)
    if gif is not None:
        check_animation_path(gif, "--gif")
    frame_options = _frame_options(args)
    check_distinct([("--json", json_out), ("--png", png), ("--gif", gif)])
    world = load_named_world(
        args.world, 0 if args.world_seed is None else args.world_seed, 5 if args.landmarks is None else args.landmarks
    )
    if world.dimension != 2:
        raise InvalidInputError(f"multigoal: expected a 2-D world, '{world.name}' has dimension {world.dimension}")
    if len(world.landmarks) < 2:
        count = len(world.landmarks)
        raise InvalidInputError(f"multigoal: world '{world.name}' has {count} landmarks, need at least 2")
    check_landmarks_clear(world, args.world)
    events = None
    if args.events:
        from tasks.world_events import load_events

        events = load_events(args.events, world)
    problem = make_disc_problem(world)
    planner = allocate_planner(args.planner, problem.si, args.seed)
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep:
            raise InvalidInputError(f"--param: expected NAME=VALUE, got '{item}'")
        planner.set_param(name.strip(), value.strip())
    if args.iterations is not None:
        planner.set_param("max_iterations", args.iterations)
        seconds = math.inf
    else:
        seconds = 10.0 if args.time is None else float(args.time)
    if args.until_connected:
        planner.set_param("stop_when_connected", True)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()

    total_pairs = len(world.landmarks) * (len(world.landmarks) - 1) // 2
    pairs_fn = getattr(planner, "_progress_fns", {}).get("pairs connected INTEGER")
    bar = progress_bar(
        args,
        total=args.iterations if args.iterations is not None else round(seconds, 1),
        desc=f"{args.planner} on {world.name}",
        unit="it",
        seconds=args.iterations is None,
    )
    recorder = None
    if frame_options is not None:
        from tasks.multigoal_animation import FrameRecorder

        recorder = FrameRecorder(
            planner, frame_options, seconds, args.iterations, events=len(events) if events is not None else 0
        )
    started = time.perf_counter()
    if recorder is not None:
        recorder.start()
    event_log = None
    if events is not None:
        from tasks.world_events import run_with_events

        bar.close()  # the event loop reports each event in the log instead
        status, event_log = run_with_events(
            planner, problem.checker, world, events, seconds, args.iterations or 0, recorder=recorder
        )
    else:

        def stop() -> bool:
            # called by the planner every 16 iterations (cheap): the time budget, and the progress bar
            elapsed = time.perf_counter() - started
            if not bar.disable:
                bar.n = int(planner.iterations) if args.iterations is not None else round(min(elapsed, seconds), 1)
                postfix = {"pairs": f"{pairs_fn()}/{total_pairs}"} if pairs_fn is not None else {}
                if args.iterations is None:
                    postfix["iterations"] = str(planner.iterations)
                bar.set_postfix(postfix, refresh=False)
                bar.refresh()
            if recorder is not None:
                recorder.poll()
            return elapsed >= seconds

        ptc = ob.PlannerTerminationCondition(stop)
        try:
            status = planner.solve(ptc)
        finally:
            bar.close()
        del ptc
    elapsed = time.perf_counter() - started
    status_name = planner.last_status_name
    if status_name in ("INVALID_START", "INVALID_GOAL"):
        # the landmarks were checked above: this is a planner-side rejection, still a bad input
        raise InvalidInputError(f"multigoal: {args.planner} rejected the problem: {planner.last_message}")
    if status_name == "CRASH":  # a bug, not a user mistake: show it as one
        raise RuntimeError(f"{args.planner} crashed: {planner.last_message}")
    result = planner.result()
    print(f"{world.name}: {args.planner}, {status_name} ({status}): {planner.last_message}")
    mean_cost = result.mean_pair_cost()
    print(
        f"{result.iterations} iterations, {result.nodes} nodes, {elapsed:.2f} s, "
        f"{result.pairs_connected}/{len(result.pairs)} pairs connected, mean pair cost "
        f"{'-' if mean_cost is None else f'{mean_cost:.3f}'}"
    )
    print("cost matrix (Eq. 4.1):")
    print(_format_matrix(result.cost_matrix))
    connected = len(result.pairs) == total_pairs and result.pairs_connected == total_pairs
    if json_out is not None:
        data = result.to_json()
        data["status"] = status_name
        data["planner_status"] = status_name
        data["time_s"] = elapsed
        data.update(
            world=world.name,
            planner=args.planner,
            seed=args.seed,
            message=planner.last_message,
            landmark_names=list(world.landmark_names),
            pairs_connected=int(result.pairs_connected),
            pairs_total=int(total_pairs),
            mean_pair_cost=mean_cost,
        )
        if event_log is not None:
            data["events"] = event_log
        write_json(json_out, data, indent=None)
        print(f"wrote {json_out}")
    known_events = tuple(o for event in events for o in event.obstacles) if events is not None else ()
    if png is not None:
        fig = draw_result(world, planner, result, known_events)
        save_figure(fig, png, dpi=120, bbox_inches="tight")
        print(f"wrote {png}")
    if gif is not None and recorder is not None:
        from ompl_tamp.arguments import progress_enabled
        from ompl_tamp.output import atomic_path
        from tasks.multigoal_animation import save_multigoal_animation

        recorder.finish(result)
        logger.info(
            "animation: %d snapshots took %.3f s of %.3f s planning",
            len(recorder.frames),
            recorder.capture_time_s,
            elapsed,
        )
        with atomic_path(gif) as tmp:
            save_multigoal_animation(
                world, recorder.frames, tmp, total_pairs, frame_options, progress_enabled(args), suffix=gif.suffix
            )
        print(f"wrote {gif} ({len(recorder.frames)} frames; capturing them took {recorder.capture_time_s:.2f} s)")
    return EXIT_OK if connected else EXIT_INCOMPLETE


def draw_result(world: Any, planner: Any, result: Any, known_obstacles: tuple[Any, ...] = ()) -> Any:
    """The trees of ``planner`` and every pair's returned path of ``result`` with a legend (the
    drawing of :func:`tasks.multigoal_animation.draw_multigoal_frame`, the animation's last
    frame); returns the figure."""
    from robots.plot2d import new_figure
    from tasks.multigoal_animation import draw_multigoal_frame, frame_from_result

    fig, ax = new_figure(world)
    draw_multigoal_frame(ax, world, frame_from_result(planner, result, known_obstacles), len(result.pairs))
    return fig
