"""``ompl-tamp multigoal``: plan every landmark pair of a 2-D world with Multi-T-RRT*.

Prints the cost matrix, writes the paths (``--json``, the contract of issue 4) and a PNG of
the trees and the paths (``--png``).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from pathlib import Path
from typing import Any

logger = logging.getLogger(__name__)

_PLANNERS = ("multi-trrt-star", "multi-trrt")


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = subparsers.add_parser(
        "multigoal",
        help="plan paths between every pair of landmarks of a 2-D world (Multi-T-RRT*)",
        description="Plan low-cost (clearance) paths between every pair of landmarks at once.",
    )
    parser.add_argument(
        "world",
        help="a world file (.json/.yaml), a thesis world name (e.g. clutter25_300, maze1_100) "
        "or a generator kind (clutter, maze, mountain, office)",
    )
    parser.add_argument("--planner", choices=_PLANNERS, default="multi-trrt-star")
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--time", type=float, default=None, help="planning time in seconds (default 10)")
    budget.add_argument("--iterations", type=int, default=None, help="iterations of Algorithm 1 instead of a time")
    parser.add_argument("--seed", type=int, default=0, help="planner seed")
    parser.add_argument(
        "--world-seed", type=int, default=0, help="generator seed of a named world (the same world for every --seed)"
    )
    parser.add_argument("--landmarks", type=int, default=5, help="landmarks of a generated world")
    parser.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="planner parameter (repeatable)"
    )
    parser.add_argument("--until-connected", action="store_true", help="stop once every pair has a path")
    parser.add_argument("--json", dest="json_out", default=None, help="write status, cost matrix and paths here")
    parser.add_argument("--png", default=None, help="draw the trees and paths to this PNG")
    parser.add_argument(
        "--events",
        default=None,
        metavar="EVENTS.yaml",
        help="obstacles appearing during the run ({events: [{at_s | at_iteration, obstacles}]}); "
        "the trees are repaired at each event and planning continues",
    )
    parser.set_defaults(func=run)


def load_named_world(spec: str, seed: int = 0, landmarks: int = 5) -> Any:
    """A world from a file path, a thesis world name or a generator kind."""
    from ompl_tamp.errors import UnknownNameError
    from robots.generators import WORLD_KINDS, generate_world, thesis_world, thesis_world_names
    from robots.world import load_world

    path = Path(spec)
    if path.suffix.lower() in (".json", ".yaml", ".yml") or path.is_file():
        return load_world(path)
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
    from planners.registry import allocate_planner

    world = load_named_world(args.world, args.world_seed, args.landmarks)
    if world.dimension != 2:
        raise InvalidInputError(f"multigoal: expected a 2-D world, '{world.name}' has dimension {world.dimension}")
    if len(world.landmarks) < 2:
        count = len(world.landmarks)
        raise InvalidInputError(f"multigoal: world '{world.name}' has {count} landmarks, need at least 2")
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
        if args.iterations < 1:
            raise InvalidInputError(f"--iterations: expected an integer >= 1, got {args.iterations}")
        planner.set_param("max_iterations", args.iterations)
        seconds = 1e9
    else:
        seconds = 10.0 if args.time is None else float(args.time)
        if not seconds > 0:
            raise InvalidInputError(f"--time: expected a number of seconds > 0, got {seconds}")
    if args.until_connected:
        planner.set_param("stop_when_connected", True)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    started = time.perf_counter()
    event_log = None
    if events is None:
        status = planner.solve(ob.timedPlannerTerminationCondition(seconds))
    else:
        from tasks.world_events import run_with_events

        status, event_log = run_with_events(planner, problem.checker, world, events, seconds, args.iterations or 0)
    elapsed = time.perf_counter() - started
    result = planner.result()
    print(f"{world.name}: {args.planner}, {status}: {planner.last_message}")
    print(
        f"{result.iterations} iterations, {result.nodes} nodes, {elapsed:.2f} s, "
        f"{result.pairs_connected}/{len(result.pairs)} pairs connected, mean pair cost "
        f"{result.mean_pair_cost() if result.mean_pair_cost() is not None else '-'}"
    )
    print("cost matrix (Eq. 4.1):")
    print(_format_matrix(result.cost_matrix))
    if args.json_out:
        data = result.to_json()
        data["status"] = planner.last_status_name
        data["time_s"] = elapsed
        data.update(world=world.name, planner=args.planner, seed=args.seed, message=planner.last_message)
        if event_log is not None:
            data["events"] = event_log
        Path(args.json_out).write_text(json.dumps(data) + "\n", encoding="utf-8")
        print(f"wrote {args.json_out}")
    if args.png:
        out = draw_result(world, planner.tree_arrays(), result, args.png)
        print(f"wrote {out}")
    connected = result.pairs_connected == len(result.pairs)
    return 0 if connected else 1


def draw_result(world: Any, trees: list[Any], result: Any, png: str) -> Path:
    """Trees (thin, one colour each) and every pair's path over the world."""
    from robots.plot2d import draw_paths, draw_tree_edges, draw_world, new_figure, save_figure

    fig, ax = new_figure(world)
    draw_world(ax, world)
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive"]
    for k, tree in enumerate(trees):
        parents_xy, children_xy = tree.edges()
        draw_tree_edges(ax, parents_xy, children_xy, color=colours[k % len(colours)])
    paths = [states for (i, j), states in sorted(result.paths.items()) if i < j]
    draw_paths(ax, paths)
    return Path(save_figure(fig, png))
