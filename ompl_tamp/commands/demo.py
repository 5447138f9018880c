"""``ompl-tamp demo``: the first end-to-end 2-D job on the embedded default world.

Plans between two landmarks under the clearance objective (Eq. 4.1) with our T-RRT* (the
single-pair form of Multi-T-RRT*) or any OMPL optimizing planner by name, and writes
``summary.json``, ``path.json`` and ``demo.png`` into the ``--out`` folder.

The planner optimises for ``--time`` seconds; if the pair is not connected by then it goes on
planning (same search, in slices) until it is, or until ``--max-time`` seconds in all, so that
the demo also succeeds on a loaded machine.  ``summary.json`` records the seed, the iterations
(our planners; null for OMPL's, which do not expose them), the time and how many solve calls it
took.

Exit codes: 0 an exact path found, 1 none within --max-time (the files are still written),
2 bad input (world file, landmark index, planner name, output folder).
"""

from __future__ import annotations

import argparse
import logging
import time
from importlib import resources
from pathlib import Path

import numpy as np

from ompl_tamp.arguments import EXIT_INCOMPLETE, EXIT_OK, add_command, nonneg_int, positive_float
from ompl_tamp.errors import InvalidInputError

logger = logging.getLogger(__name__)

SUMMARY_SCHEMA = "demo_summary.schema.json"
PATH_SCHEMA = "demo_path.schema.json"


def default_world_path() -> Path:
    """Path of the embedded default world file."""
    return Path(str(resources.files("ompl_tamp") / "data" / "default_world.json"))


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = add_command(
        subparsers,
        "demo",
        help="plan between two landmarks of a 2-D world and draw the result",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", default="ompl_tamp_demo", help="output folder (created)")
    parser.add_argument("--world", default=None, help="world file (default: the embedded default world)")
    parser.add_argument(
        "--planner",
        default="trrt-star",
        help="one of our planners (trrt-star, the default; multi-trrt-star) or an OMPL geometric planner "
        "by name (BITstar, RRTstar, ...)",
    )
    parser.add_argument("--time", type=positive_float, default=2.0, help="optimisation time (s, default 2)")
    parser.add_argument(
        "--max-time",
        type=positive_float,
        default=30.0,
        help="go on planning until the pair is connected, at most this long in all (s, default 30)",
    )
    parser.add_argument("--start", type=nonneg_int, default=0, help="start landmark index")
    parser.add_argument("--goal", type=nonneg_int, default=1, help="goal landmark index")
    parser.add_argument("--seed", type=nonneg_int, default=1, help="seed (>= 0)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ompl_ext.logs import seed_ompl
    from ompl_ext.ompl_planners import make_ompl_planner
    from ompl_ext.spaces import path_to_array
    from ompl_ext.world_setup import setup_for_world
    from ompl_tamp.output import check_output_folder, save_figure, write_json
    from planners.registry import MULTIGOAL_PLANNERS, allocate_planner
    from robots.disc_robot import check_landmarks_clear
    from robots.plot2d import draw_paths, draw_world, new_figure
    from robots.world_file import load_world

    # every check before any work: inputs, then the output folder
    if args.max_time < args.time:
        raise InvalidInputError(f"--max-time: expected at least --time ({args.time:g} s), got {args.max_time:g}")
    out = check_output_folder(args.out, "--out")
    world_file = Path(args.world) if args.world else default_world_path()
    world = load_world(world_file)
    if world.dimension != 2:
        raise InvalidInputError(f"--world: expected a 2-D world, '{world.name}' has dimension {world.dimension}")
    count = len(world.landmarks)
    for flag, index in (("--start", args.start), ("--goal", args.goal)):
        if index >= count:
            raise InvalidInputError(f"{flag}: expected a landmark index 0..{count - 1} of '{world.name}', got {index}")
    if args.start == args.goal:
        raise InvalidInputError(f"--goal: expected a landmark other than the start ({args.start})")
    check_landmarks_clear(world, str(world_file))
    ours = set(MULTIGOAL_PLANNERS) | {"trrt-star"}
    problem = setup_for_world(world)
    if args.planner in ours:
        planner = allocate_planner(args.planner, problem.si, args.seed)
    else:
        planner = make_ompl_planner(args.planner, problem.si)
    out.mkdir(parents=True, exist_ok=True)

    seed_ompl(args.seed)
    problem.set_pair(args.start, args.goal)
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
        f"with {planner.getName()} for {args.time:g} s (until connected, at most {args.max_time:g} s) ...",
        flush=True,
    )
    started = time.perf_counter()
    status = problem.setup.solve(args.time)
    solve_calls = 1
    # not connected yet (a loaded machine): the same search goes on in slices, up to the cap
    slice_s = max(0.25, args.time / 2)
    while not problem.setup.haveExactSolutionPath():
        left = args.max_time - (time.perf_counter() - started)
        if left <= 0.01:
            break
        status = problem.setup.solve(min(slice_s, left))
        solve_calls += 1
    elapsed = time.perf_counter() - started
    status_name = _status_name(status)
    exact = bool(problem.setup.haveExactSolutionPath())
    summary: dict[str, object] = {
        "status": status_name,
        "planner_status": status_name,
        "exact": exact,
        "planner": planner.getName(),
        "world": world.name,
        "world_file": str(world_file),
        "start": world.landmarks[args.start].tolist(),
        "goal": world.landmarks[args.goal].tolist(),
        "start_index": args.start,
        "goal_index": args.goal,
        "seed": args.seed,
        # OMPL refuses a new seed once its RNG has started (a second run in one process): the
        # seed it actually uses, so a run can be reproduced
        "ompl_seed": int(ou.RNG.getSeed()),
        "time_s": elapsed,
        "time_budget_s": args.time,
        "max_time_s": args.max_time,
        "solve_calls": solve_calls,
        "iterations": int(planner.iterations) if hasattr(planner, "iterations") else None,
        "path_cost": None,
        "path_length": None,
        "path_states": 0,
        "path_valid": None,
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
    write_json(out / "path.json", {"states": states.tolist()})
    write_json(out / "summary.json", summary, indent=2)
    fig, ax = new_figure(world)
    draw_world(ax, world)
    draw_paths(ax, [states], colors=["tab:green"])
    start_xy, goal_xy = world.landmarks[args.start], world.landmarks[args.goal]
    ax.scatter([start_xy[0]], [start_xy[1]], s=170, marker="^", c="tab:green", edgecolors="k", zorder=7, label="start")
    ax.scatter([goal_xy[0]], [goal_xy[1]], s=240, marker="*", c="tab:red", edgecolors="k", zorder=7, label="goal")
    ax.plot([], [], "-", color="tab:green", linewidth=1.8, label="path" if len(states) else "no path")
    ax.scatter([], [], s=60, c="tab:orange", edgecolors="k", label="other landmarks")
    ax.scatter([], [], s=60, marker="s", c="0.35", label="obstacles")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)
    cost_text = f"{summary['path_cost']:.2f}" if summary["path_cost"] is not None else "none"
    ax.set_title(f"{world.name}: {planner.getName()} {status_name}, cost {cost_text}, {elapsed:.1f} s", fontsize=10)
    fig.tight_layout()
    save_figure(fig, out / "demo.png")
    length = summary["path_length"]
    length_text = "none" if length is None else f"{float(length):.2f}"  # type: ignore[arg-type]
    print(
        f"{status_name}: cost {cost_text}, length {length_text}, {elapsed:.1f} s in {solve_calls} solve call(s); "
        f"wrote {out / 'summary.json'}, {out / 'path.json'}, {out / 'demo.png'}"
    )
    return EXIT_OK if exact else EXIT_INCOMPLETE


def _status_name(status: object) -> str:
    """OMPL's ``PlannerStatus`` name (``EXACT_SOLUTION``, ``TIMEOUT``, ...) of a solve result."""
    from ompl_tamp.status import status_name

    return status_name(status)
