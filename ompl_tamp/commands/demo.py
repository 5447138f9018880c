"""``ompl-tamp demo``: the first end-to-end 2-D job on the embedded default world.

Plans between two landmarks under the clearance objective (Eq. 4.1) with our T-RRT* (the
single-pair form of Multi-T-RRT*) or any OMPL optimizing planner by name, and writes
``summary.json``, ``path.json`` and ``demo.png``.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from importlib import resources
from pathlib import Path

import numpy as np

from ompl_tamp.errors import InvalidInputError

logger = logging.getLogger(__name__)


def default_world_path() -> Path:
    """Path of the embedded default world file."""
    return Path(str(resources.files("ompl_tamp") / "data" / "default_world.json"))


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = subparsers.add_parser("demo", help="plan between two landmarks of a 2-D world and draw the result")
    parser.add_argument("--out", default="ompl_tamp_demo", help="output folder (created)")
    parser.add_argument("--world", default=None, help="world file (default: the embedded default world)")
    parser.add_argument(
        "--planner",
        default="trrt-star",
        help="one of our planners (trrt-star, the default; multi-trrt-star) or an OMPL geometric planner "
        "by name (BITstar, RRTstar, ...)",
    )
    parser.add_argument("--time", type=float, default=2.0, help="planning time (s)")
    parser.add_argument("--start", type=int, default=0, help="start landmark index")
    parser.add_argument("--goal", type=int, default=1, help="goal landmark index")
    parser.add_argument("--seed", type=int, default=1)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ompl_ext.logs import seed_ompl
    from ompl_ext.ompl_planners import make_ompl_planner
    from ompl_ext.spaces import path_to_array
    from ompl_ext.world_setup import setup_for_world
    from robots.plot2d import draw_paths, draw_world, new_figure, save_figure
    from robots.world import load_world

    if not args.time > 0:
        raise InvalidInputError(f"--time: expected a number > 0, got {args.time}")
    world_file = Path(args.world) if args.world else default_world_path()
    world = load_world(world_file)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seed_ompl(args.seed)
    problem = setup_for_world(world)
    problem.set_pair(args.start, args.goal)
    from planners.registry import MULTIGOAL_PLANNERS, allocate_planner

    ours = set(MULTIGOAL_PLANNERS) | {"trrt-star"}
    if args.planner in ours:
        planner = allocate_planner(args.planner, problem.si, args.seed)
    else:
        planner = make_ompl_planner(args.planner, problem.si)
    problem.setup.setPlanner(planner)
    # BITstar warns that informed sampling lacks a cost-to-go function: our objective's
    # costToGo is a Python override, which its C++ check cannot see.  Set up quietly.
    from ompl import util as ou

    previous = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_ERROR)
    problem.setup.setup()
    ou.setLogLevel(previous)
    print(
        f"planning {world.landmark_names[args.start]} -> {world.landmark_names[args.goal]} in '{world.name}' "
        f"with {planner.getName()} for {args.time:g} s ...",
        flush=True,
    )
    started = time.perf_counter()
    status = problem.setup.solve(args.time)
    elapsed = time.perf_counter() - started
    status_text = status.asString()
    exact = problem.setup.haveExactSolutionPath()
    summary: dict[str, object] = {
        "status": status_text,
        "exact": bool(exact),
        "planner": planner.getName(),
        "world": world.name,
        "world_file": str(world_file),
        "start": world.landmarks[args.start].tolist(),
        "goal": world.landmarks[args.goal].tolist(),
        "time_s": elapsed,
        "path_cost": None,
        "path_length": None,
        "path_states": 0,
        "cost": {
            "kind": type(problem.cost_map).__name__,
            "w_c": problem.objective.cost_weight,
            "w_l": problem.objective.length_weight,
        },
    }
    states = np.zeros((0, 2))
    if problem.setup.haveSolutionPath():
        path = problem.setup.getSolutionPath()
        states = path_to_array(path, problem.si)
        summary["path_cost"] = problem.objective.path_cost(states)
        summary["path_length"] = float(np.sum(np.linalg.norm(np.diff(states, axis=0), axis=1)))
        summary["path_states"] = len(states)
        summary["path_valid"] = bool(problem.checker.is_valid_batch(states).all())
    (out / "path.json").write_text(json.dumps({"states": states.tolist()}, indent=1) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    fig, ax = new_figure(world)
    draw_world(ax, world)
    draw_paths(ax, [states], colors=["tab:green"])
    cost_text = f"{summary['path_cost']:.2f}" if summary["path_cost"] is not None else "none"
    ax.set_title(f"{world.name}: {planner.getName()} {status_text.lower()}, cost {cost_text}")
    save_figure(fig, out / "demo.png")
    print(
        f"{status_text}: cost {cost_text}, length "
        f"{summary['path_length'] if summary['path_length'] is None else round(float(summary['path_length']), 2)}; "  # type: ignore[arg-type]
        f"wrote {out / 'summary.json'}, {out / 'path.json'}, {out / 'demo.png'}"
    )
    return 0 if exact else 1
