"""Benchmark Multi-T-RRT* (thesis chapter 4, issue 4) side by side with per-pair planners, under equal rules.

Part 1 (thesis 4.5.1): on the generated worlds with the clearance cost, Multi-T-RRT* against
(a) per-pair single-tree T-RRT* (ours), (b) per-pair OMPL C++ RRTstar and BITstar with the
same Eq. 4.1 objective and the same validity checker, and (c) a reference optimum per pair
(Dijkstra on a fine 16-connected grid over the same objective, planners.grid_reference).

Equal rules (issue 11):

* success = every landmark pair has its OWN path.  For Multi-T-RRT* the headline
  ``time_all_pairs_s`` / ``mean_pair_cost`` is the DIRECT measure: every pair's two trees are
  joined by a direct tree-to-tree connection (Alg. 1 lines 22-23; the planner runs with
  ``graph_paths=False``), as a per-pair planner must solve each pair.  The graph-path measure
  (a pair counts once its trees are joined through other trees; m - 1 joins suffice) is
  reported next to it as ``time_all_pairs_graph_s`` / ``mean_pair_cost_graph``, measured on
  a second planner with the same seed and ``graph_paths=True`` (the search is identical, only
  the stopping rule and the path extraction differ);
* the same post-processing on every side: each final path gets the thesis' cost-aware triplet
  shortcutting (Alg. 1 line 28, planners.shortcut.shortcut_path) and nothing else: our
  planners run with ``refine_rounds = 0`` and OMPL's solution paths are shortcut by the same
  function after their solve (their raw costs are reported as well);
* the same budget: time to connect all pairs (per-pair methods: the sum over pairs of the
  time to a first solution plus its post-processing, each pair capped), and the mean pair cost
  at a total budget B (per-pair methods get B / P per pair);
* OMPL is seeded per case (ompl_ext.benchmark.reseed_ompl before every pair's solve), so a
  case's result does not depend on the cases run before it in the same worker process; our
  planners own their seeded generators.  Peak memory is measured per work item
  (robots.parallel.peak_memory: VmHWM after resetting it through /proc/self/clear_refs).

Also: the worst per-pair cost difference against each baseline (Eq. 4.5), optimality ratios
(planner / reference per pair, at the budget), validity checks per second and a cProfile of
Multi-T-RRT*.

Part 2 (thesis Table 4.2): cluttered and mountain worlds, Multi-T-RRT* vs Multi-T-RRT (no
rewiring), initial solution (direct connections) and after 5000 nodes.

``--quick`` runs two worlds (one 300 x 300) with one seed and a short budget.  Work items run
through robots.parallel (a local Dask cluster, ``--scheduler ADDRESS`` for an existing one,
``--serial`` in this process); the JSON report is rewritten after every finished item.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import io
import math
import os
import sys
import time
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cloudpickle
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_output_path, write_json_atomic
from _multigoal_report import (
    LESSON,
    _fmt,
    _mean,
    _world,
    _world_size,
    build_report,
    known_order,
    markdown_tables,
    print_world,
    summarize,
)

# Work items run in Dask workers that cannot import this folder's modules by name: ship the
# report helpers the items use (_world, _mean) by value, as the script's own functions are.
cloudpickle.register_pickle_by_value(sys.modules["_multigoal_report"])

QUICK_WORLDS = ("clutter25_50", "clutter25_300")

# Transition-test start temperature used for both of our planners in this benchmark.  The
# thesis value 1e-9 makes every tree spend its first ~3000 iterations heating up (rejections
# multiply H by 2**0.01); 0.1 is close to the temperature the trees settle at on these worlds.
BENCH_TEMPERATURE = 0.1
# Equal post-processing (--post-processing): "shortcut" (default, the thesis's): every side's
# final paths get the triplet shortcutting of Alg. 1 line 28 only (ours run with refine_rounds
# = 0); "refine": every side's final paths are shortcut and then refined by the same
# planners.shortcut.refine_path rounds (ours inside the planner, within its budget; OMPL's after
# their solve, the time counted as theirs) - what it takes to reach the grid reference (issue 11).
BENCH_REFINE_ROUNDS = 30
POST_PROCESSING = {
    "shortcut": (
        "every method's final paths get the thesis' cost-aware triplet shortcutting (Alg. 1 line 28, "
        "planners.shortcut.shortcut_path, random_rounds = 0) and nothing else: our planners run with "
        "refine_rounds = 0, OMPL's solution paths are shortcut by the same function after their solve"
    ),
    "refine": (
        "every method's final paths get the thesis' triplet shortcutting and then {rounds} rounds of "
        "planners.shortcut.refine_path (the same function and options on every side): our planners run "
        "with refine_rounds = {rounds} (inside their budget), OMPL's solution paths are shortcut and refined "
        "after their solve, the time counted as theirs"
    ),
}
MEMORY_METHOD = "peak resident set per work item: VmHWM after resetting it via /proc/self/clear_refs"
# Grid reference: cells along the largest extent (h = extent / cells); the half-resolution
# grid is computed as well and their difference is reported as the discretisation error.
REFERENCE_CELLS = 1000


def _quiet() -> None:
    import faulthandler

    from ompl_ext.logs import set_ompl_log_level

    faulthandler.enable()
    set_ompl_log_level("error")


def _problem(world_name: str, seed: int) -> Any:
    from ompl_ext.multigoal import make_disc_problem

    return make_disc_problem(_world(world_name, seed))


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _pair_costs(result: Any) -> list[float | None]:
    return [_finite(c) for c in result.pair_costs()]


def _tree_pair_costs(result: Any) -> list[float | None]:
    """Pair costs before shortcutting (the raw tree paths), in ``result.pairs`` order."""
    if result.tree_costs is None:
        return [None for _ in result.pairs]
    return [_finite(result.tree_costs[i, j]) for i, j in result.pairs]


def _case_seed(world_name: str, *parts: int) -> int:
    from ompl_ext.benchmark import case_seed

    return case_seed(zlib.crc32(world_name.encode()), *parts)


def _edges_valid(problem: Any) -> Any:
    from ompl_ext.validity import check_edges

    def edges_valid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return check_edges(problem.checker, a, b, problem.resolution)

    return edges_valid


CLOCKS = ("wall", "cpu")


def _clock(kind: str) -> Any:
    """The budget clock: wall time (the thesis's) or this process's CPU time (a shared machine)."""
    return time.perf_counter if kind == "wall" else time.process_time


def _termination(kind: str, seconds: float) -> Any:
    """A termination condition ``seconds`` from now on the ``kind`` clock."""
    from ompl import base as ob

    if kind == "wall":
        return ob.timedPlannerTerminationCondition(seconds)
    deadline = time.process_time() + seconds
    return ob.PlannerTerminationCondition(lambda: time.process_time() >= deadline)


def _post_process(problem: Any, states: np.ndarray, seed: int, refine_rounds: int = 0) -> tuple[float, float]:
    """The equal post-processing of a solution path: (raw cost, post-processed cost).

    Shortcut (thesis Alg. 1 line 28), then, with ``refine_rounds``, the refinement our planners
    apply in their result assembly (planners.result_assembly: the same function and options).
    """
    from planners.shortcut import RefineOptions, ShortcutOptions, refine_path, shortcut_path

    raw = problem.objective.path_cost(states)
    if len(states) < 3:
        return raw, raw
    edges_valid = _edges_valid(problem)
    short = shortcut_path(states, problem.objective.segment_costs, edges_valid, ShortcutOptions(seed=seed))
    states, cost = (short.states, short.cost) if short.cost < raw else (states, raw)
    if refine_rounds:
        # max_segment = the step our planners refine with (planners.multi_trrt_star._geometry: extent / 100)
        step = float(np.max(problem.world.high - problem.world.low)) / 100.0
        refined = refine_path(
            states, problem.objective.segment_costs, edges_valid, RefineOptions(refine_rounds, step, seed=seed)
        )
        cost = min(cost, refined.cost)
    return raw, cost


# ----------------------------------------------------------------------------- our planners


_OUR_OPTIONS: dict[str, Any] = {}
"""Planner options of the running work item given to both of our planners (``--gap-bias``)."""


@contextlib.contextmanager
def _our_options(**options: Any) -> Iterator[None]:
    """Give ``options`` to every planner of ours allocated within (one work item), then forget them."""
    _OUR_OPTIONS.clear()
    _OUR_OPTIONS.update(options)
    try:
        yield
    finally:
        _OUR_OPTIONS.clear()


def _allocate_ours(
    problem: Any, landmarks: np.ndarray, name: str, seed: int, graph_paths: bool, refine_rounds: int = 0
) -> tuple[Any, Any]:
    from ompl_ext.multigoal import make_multigoal_problem
    from planners.registry import allocate_planner

    pdef = make_multigoal_problem(problem.si, landmarks, problem.objective)
    planner = allocate_planner(name, problem.si, seed)
    planner.set_param("initial_temperature", BENCH_TEMPERATURE)
    planner.set_param("refine_rounds", refine_rounds)
    planner.set_param("graph_paths", graph_paths)
    for option, value in _OUR_OPTIONS.items():
        planner.set_param(option, value)
    planner.setProblemDefinition(pdef)
    planner.setup()
    return planner, pdef  # the caller keeps both: OMPL holds the problem definition by pointer


def _run_ours(
    problem: Any,
    landmarks: np.ndarray,
    name: str,
    seed: int,
    budget_s: float,
    cap_s: float,
    refine_rounds: int = 0,
    clock: str = "wall",
) -> dict[str, Any]:
    """Anytime run with direct connections: until all pairs are connected (capped), then on to the budget."""
    planner, _pdef = _allocate_ours(problem, landmarks, name, seed, graph_paths=False, refine_rounds=refine_rounds)
    checks0 = problem.checker.checks
    now = _clock(clock)
    started = now()

    def elapsed() -> float:
        return now() - started

    planner.set_param("stop_when_connected", True)
    planner.solve(_termination(clock, budget_s))
    result = planner.result()
    out: dict[str, Any] = {}
    trajectory: list[tuple[float, list[float | None]]] = []
    tree_trajectory: list[tuple[float, list[float | None]]] = []
    if result.all_connected:
        out["connect"] = (elapsed(), _pair_costs(result), planner.iterations)
        trajectory.append(out["connect"][:2])
        tree_trajectory.append((out["connect"][0], _tree_pair_costs(result)))
        planner.set_param("stop_when_connected", False)
        # anytime: continue to the budget, recording the costs at geometric checkpoints
        checkpoint = max(elapsed(), 0.05)
        while elapsed() < budget_s:
            checkpoint = min(budget_s, checkpoint * 1.6)
            if checkpoint > elapsed():
                planner.solve(_termination(clock, checkpoint - elapsed()))
            trajectory.append((elapsed(), _pair_costs(planner.result())))
            tree_trajectory.append((trajectory[-1][0], _tree_pair_costs(planner.result())))
        out["budget"] = _pair_costs(planner.result())
        out["budget_tree"] = _tree_pair_costs(planner.result())
    else:
        out["budget"] = _pair_costs(result)
        out["budget_tree"] = _tree_pair_costs(result)
        if elapsed() < cap_s:
            planner.solve(_termination(clock, cap_s - elapsed()))
        result = planner.result()
        out["connect"] = (elapsed() if result.all_connected else None, _pair_costs(result), planner.iterations)
    out["time_s"] = elapsed()
    if name == "multi-trrt-star":
        # the same trees read with graph paths (the planner's default: a pair's best path may run
        # through other trees, thesis 4.4) - no further search, only the path extraction differs
        planner.set_param("graph_paths", True)
        out["budget_graph"] = _pair_costs(planner.result())
    out["trajectory"] = trajectory
    out["tree_trajectory"] = tree_trajectory
    out["checks"] = problem.checker.checks - checks0
    out["nodes"] = planner.result().nodes
    out["iterations"] = planner.iterations
    # every pair's direct connection, read from the planner's public accessor (None: none yet)
    m = len(landmarks)
    out["direct_pairs"] = sum(planner.pair_tree_path(i, j) is not None for i in range(m) for j in range(i + 1, m))
    return out


def _run_graph_measure(problem: Any, seed: int, cap_s: float, clock: str = "wall") -> dict[str, Any]:
    """The graph-path measure: the same seeded search with graph paths, until all pairs are joined."""
    planner, _pdef = _allocate_ours(problem, problem.world.landmarks, "multi-trrt-star", seed, graph_paths=True)
    planner.set_param("stop_when_connected", True)
    now = _clock(clock)
    started = now()
    planner.solve(_termination(clock, cap_s))
    took = now() - started
    result = planner.result()
    return {
        "time_s": took if result.all_connected else None,
        "pair_costs": _pair_costs(result),
        "iterations": planner.iterations,
    }


def task_multi(
    world_name: str, seed: int, budget_s: float, cap_s: float, refine_rounds: int = 0, clock: str = "wall"
) -> dict[str, Any]:
    _quiet()
    problem = _problem(world_name, seed)
    run = _run_ours(problem, problem.world.landmarks, "multi-trrt-star", seed, budget_s, cap_s, refine_rounds, clock)
    graph = _run_graph_measure(problem, seed, cap_s, clock)
    t_connect, costs_connect, iterations_connect = run["connect"]
    return {
        "method": "multi_trrt_star",
        "time_all_pairs_s": t_connect,
        "connect_pair_costs": costs_connect,
        "iterations_at_connection": iterations_connect,
        "time_all_pairs_graph_s": graph["time_s"],
        "connect_pair_costs_graph": graph["pair_costs"],
        "iterations_at_connection_graph": graph["iterations"],
        "direct_pairs_at_end": run["direct_pairs"],
        "budget_pair_costs": run["budget"],
        "budget_pair_tree_costs": run["budget_tree"],
        "budget_pair_costs_graph": run["budget_graph"],
        "anytime": [{"time_s": t, "mean_pair_cost": _mean(c), "pair_costs": c} for t, c in run["trajectory"]],
        "anytime_tree": [{"time_s": t, "pair_costs": c} for t, c in run["tree_trajectory"]],
        "checks_per_s": run["checks"] / run["time_s"] if run["time_s"] > 0 else None,
        "nodes": run["nodes"],
        "iterations": run["iterations"],
    }


def task_per_pair_trrt(
    world_name: str, seed: int, budget_s: float, pair_cap_s: float, refine_rounds: int = 0, clock: str = "wall"
) -> dict[str, Any]:
    _quiet()
    problem = _problem(world_name, seed)
    marks = problem.world.landmarks
    m = len(marks)
    pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]
    per_pair = budget_s / len(pairs)
    times: list[float | None] = []
    connect_costs: list[float | None] = []
    budget_costs: list[float | None] = []
    checks = 0
    spent = 0.0
    nodes = 0
    for k, (i, j) in enumerate(pairs):
        run = _run_ours(problem, marks[[i, j]], "trrt-star", seed * 100 + k, per_pair, pair_cap_s, refine_rounds, clock)
        t, costs, _ = run["connect"]
        times.append(t)
        connect_costs.append(costs[0])
        budget_costs.append(run["budget"][0])
        checks += run["checks"]
        spent += run["time_s"]
        nodes += run["nodes"]
    return {
        "method": "per_pair_trrt_star",
        "time_all_pairs_s": None if any(t is None for t in times) else float(sum(t for t in times if t is not None)),
        "connect_pair_costs": connect_costs,
        "budget_pair_costs": budget_costs,
        "pair_times_s": times,
        "checks_per_s": checks / spent if spent > 0 else None,
        "nodes": nodes,
    }


# ----------------------------------------------------------------------------- OMPL planners


def task_per_pair_ompl(
    world_name: str,
    seed: int,
    budget_s: float,
    pair_cap_s: float,
    planner_name: str,
    refine_rounds: int = 0,
    clock: str = "wall",
) -> dict[str, Any]:
    """Per pair: time to a first exact solution (cost threshold inf), then a solve of B / P.

    OMPL is reseeded before each of the two solves of each pair (the case's own seed).
    """
    _quiet()
    from ompl import base as ob

    from ompl_ext.benchmark import reseed_ompl
    from ompl_ext.objectives import PathCostObjective
    from ompl_ext.spaces import path_to_array
    from planners.registry import allocate_planner

    problem = _problem(world_name, seed)
    ws = problem.setup
    m = len(problem.world.landmarks)
    pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]
    per_pair = budget_s / len(pairs)
    planner_index = {"rrtstar": 1, "bitstar": 2}[planner_name]
    first_solution = PathCostObjective(
        problem.si,
        problem.cost_map,
        problem.objective.cost_weight,
        problem.objective.length_weight,
        problem.objective.resolution,
    )
    first_solution.setCostThreshold(ob.Cost(math.inf))  # any solution satisfies: stop at the first
    times: list[float | None] = []
    connect_costs: list[float | None] = []
    connect_raw: list[float | None] = []
    budget_costs: list[float | None] = []
    budget_raw: list[float | None] = []
    checks = 0
    spent = 0.0
    keep: list[Any] = []
    for k, (i, j) in enumerate(pairs):
        for phase in ("connect", "budget"):
            ws.set_pair(i, j)
            ss = ws.setup
            ss.setOptimizationObjective(first_solution if phase == "connect" else problem.objective)
            reseed_ompl(_case_seed(world_name, seed, k, planner_index, phase == "budget"))
            planner = allocate_planner(planner_name, problem.si)
            keep.append(planner)
            ss.setPlanner(planner)
            ss.setup()
            c0 = problem.checker.checks
            now = _clock(clock)
            started = now()
            ss.solve(_termination(clock, pair_cap_s if phase == "connect" else per_pair))
            raw = short = None
            if ss.haveExactSolutionPath():
                states = path_to_array(ss.getSolutionPath(), problem.si)
                raw, short = _post_process(problem, states, 31 * i + j, refine_rounds)
            took = now() - started  # the post-processing counts, as it does for ours
            checks += problem.checker.checks - c0
            spent += took
            if phase == "connect":
                times.append(took if short is not None else None)
                connect_costs.append(short)
                connect_raw.append(raw)
            else:
                budget_costs.append(short)
                budget_raw.append(raw)
    return {
        "method": f"per_pair_ompl_{planner_name}",
        "time_all_pairs_s": None if any(t is None for t in times) else float(sum(t for t in times if t is not None)),
        "connect_pair_costs": connect_costs,
        "connect_pair_costs_raw": connect_raw,
        "budget_pair_costs": budget_costs,
        "budget_pair_costs_raw": budget_raw,
        "pair_times_s": times,
        "checks_per_s": checks / spent if spent > 0 else None,
        "nodes": None,
    }


# ----------------------------------------------------------------------------- Planner Arena


def arena_experiment(world_name: str, seed: int, i: int, j: int) -> str:
    """The Planner Arena experiment of one landmark pair (no spaces: OMPL's log format)."""
    return f"{world_name}_s{seed}_pair_{i}-{j}"


def task_arena(world_name: str, seed: int, budget_s: float, log_dir: str, with_ompl: bool) -> dict[str, Any]:
    """Per pair, one ``ompl.tools.Benchmark`` experiment: per-pair T-RRT* (ours, a Python
    ``ob.Planner``) and OMPL's RRTstar and BITstar, one run each of B / P seconds, raw paths
    (no post-processing on any side).  Writes one OMPL log per pair; the database is built
    from all logs by the main process (Multi-T-RRT*'s runs are added there)."""
    _quiet()
    from ompl_ext.benchmark import BenchmarkRequest, run_benchmark
    from planners.registry import allocate_planner

    problem = _problem(world_name, seed)
    ws = problem.setup
    m = len(problem.world.landmarks)
    pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]
    per_pair = budget_s / len(pairs)
    logs: list[str] = []
    python_costs: dict[str, list[float | None]] = {}
    for k, (i, j) in enumerate(pairs):

        def ours(si: Any, k: int = k) -> Any:
            planner = allocate_planner("trrt-star", si, seed * 100 + k)
            planner.set_param("initial_temperature", BENCH_TEMPERATURE)
            planner.set_param("refine_rounds", 0)
            planner.set_param("shortcut", False)  # raw paths, as OMPL's (Benchmark's simplify is off)
            for option, value in _OUR_OPTIONS.items():
                planner.set_param(option, value)
            return planner

        planners: dict[str, Any] = {"trrt-star": ours}
        if with_ompl:
            planners["rrtstar"] = lambda si: allocate_planner("rrtstar", si)
            planners["bitstar"] = lambda si: allocate_planner("bitstar", si)
        ws.set_pair(i, j)
        ss = ws.setup
        ss.setOptimizationObjective(problem.objective)
        name = arena_experiment(world_name, seed, i, j)
        log = Path(log_dir) / f"{name}.log"
        request = BenchmarkRequest(max_time_s=per_pair, runs=1, seed=_case_seed(world_name, seed, k, 7))
        costs: dict[str, list[float | None]] = {}
        run_benchmark(ss, planners, request, log, experiment=name, convert=False, solution_costs=costs)
        logs.append(str(log))
        # our planner's run costs (OMPL's Benchmark reads best cost from progress properties,
        # which a Python planner cannot declare): written into the database afterwards
        python_costs[name] = costs.get("trrt-star", [])
    return {
        "method": "arena",
        "logs": logs,
        "pairs": [list(p) for p in pairs],
        "per_pair_s": per_pair,
        "trrt_star_costs": python_costs,
    }


MULTI_ARENA_NAME = "geometric_multi-trrt-star"


def write_arena_database(
    db_path: Path, items: list[dict[str, Any]], done: dict[int, dict[str, Any]], budget_s: float
) -> dict[str, Any]:
    """The Planner Arena database of the arena items' logs, with Multi-T-RRT*'s per-pair results
    added to each pair's experiment (one run per pair: its raw tree path at the budget).  Written
    to a temporary file, then moved over ``db_path``."""
    import sqlite3
    import tempfile

    from ompl_ext.benchmark import ARENA_TABLES, ExternalRun, add_external_runs, log_to_database, set_run_costs

    logs = [log for index, r in sorted(done.items()) if items[index]["kind"] == "arena" and "logs" in r
            for log in r["logs"]]  # fmt: skip
    if not logs:
        return {"path": None, "experiments": 0, "reason": "no arena runs finished"}
    fd, tmp_name = tempfile.mkstemp(prefix=f".{db_path.name}.", suffix=".tmp.db", dir=str(db_path.resolve().parent))
    os.close(fd)
    tmp = Path(tmp_name)
    tmp.unlink()  # readBenchmarkLog creates the database
    try:
        log_to_database(logs, tmp)
        for index, r in sorted(done.items()):
            if items[index]["kind"] == "arena" and "trrt_star_costs" in r:
                for experiment, costs in r["trrt_star_costs"].items():
                    set_run_costs(tmp, experiment, "geometric_trrt-star", costs)
        added = 0
        for index, r in sorted(done.items()):
            item = items[index]
            if item["kind"] != "multi_trrt_star" or "error" in r:
                continue
            count = len(r["budget_pair_tree_costs"])
            m = round((1 + math.sqrt(1 + 8 * count)) / 2)  # count = m (m - 1) / 2 pairs
            pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]
            share = budget_s / len(pairs)
            settings = {
                "shared_planning_time_s": budget_s,
                "pairs": len(pairs),
                "time_column": f"the per-pair share B / P = {share:.4g} s of the shared planning time B = {budget_s} s "
                "(one search plans all P pairs at once); progress times are scaled by 1 / P as well",
                "cost_column": "the pair's raw tree path (no shortcutting), the Eq. 4.1 objective of the experiment",
                "initial_temperature": BENCH_TEMPERATURE,
                "refine_rounds": 0,
                "graph_paths": 0,
                "seed": item["seed"],
            }
            for k, (i, j) in enumerate(pairs):
                progress = tuple(
                    (point["time_s"] / len(pairs), point["pair_costs"][k]) for point in r.get("anytime_tree", [])
                )
                run = ExternalRun(
                    time_s=share,
                    best_cost=r["budget_pair_tree_costs"][k],
                    iterations=r.get("iterations"),
                    graph_states=r.get("nodes"),
                    memory_mb=r.get("peak_rss_mb"),
                    progress=progress,
                )
                experiment = arena_experiment(item["world"], item["seed"], i, j)
                try:
                    added += add_external_runs(tmp, experiment, MULTI_ARENA_NAME, settings, [run])
                except Exception as exc:  # an arena item of this world failed: its experiment is missing
                    print(f"Planner Arena: {experiment}: {exc}", file=sys.stderr)
        connection = sqlite3.connect(str(tmp))
        try:
            tables = sorted(r[0] for r in connection.execute("SELECT name FROM sqlite_master WHERE type='table'"))
            experiments = connection.execute("SELECT COUNT(*) FROM experiments").fetchone()[0]
            planners = sorted({r[0] for r in connection.execute("SELECT name FROM plannerConfigs")})
        finally:
            connection.close()
        missing = [t for t in ARENA_TABLES if t not in tables]
        if missing:
            raise RuntimeError(f"Planner Arena database without the tables {missing}")
        os.replace(tmp, db_path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return {
        "path": str(db_path),
        "experiments": int(experiments),
        "planners": planners,
        "multi_trrt_star_runs": added,
        "rules": "one experiment per (world, seed, pair); per-pair planners through ompl.tools.Benchmark, one run "
        "of B / P s each, raw paths (simplify off, our shortcutting off); Multi-T-RRT*: one run per pair from its "
        f"shared search of B s, time = B / P, cost = the raw tree path at B (planner '{MULTI_ARENA_NAME}')",
    }


# ----------------------------------------------------------------------------- reference


def task_reference(world_name: str, seed: int, cells: int) -> dict[str, Any]:
    """Reference optimum per pair: the grid at ``cells`` and at ``cells / 2`` (discretisation)."""
    _quiet()
    from planners.grid_reference import GridReferenceOptions, grid_reference

    problem = _problem(world_name, seed)
    world = problem.world
    out: dict[str, Any] = {}
    for key, n in (("fine", cells), ("coarse", cells // 2)):
        ref = grid_reference(
            world.landmarks,
            world.low,
            world.high,
            problem.objective.segment_costs,
            _edges_valid(problem),
            problem.checker.is_valid_batch,
            GridReferenceOptions(cells=n),
        )
        out[key] = {
            "pair_costs": [_finite(c) for c in ref.pair_costs()],
            "pair_grid_costs": [_finite(c) for c in ref.grid_costs[np.triu_indices(len(ref.costs), 1)]],
            "spacing": ref.spacing,
            "nodes": ref.nodes,
            "edges": ref.edges,
            "build_time_s": ref.build_time_s,
        }
    return {"method": "grid_reference", "connectivity": 16, **out}


# ----------------------------------------------------------------------------- Table 4.2


def _mean_tree(result: Any) -> float | None:
    """Mean pair cost of the tree paths (before shortcutting): where rewiring shows."""
    m = result.landmark_count
    costs = result.tree_costs[np.triu_indices(m, 1)]
    return float(np.mean(costs)) if np.all(np.isfinite(costs)) else None


def task_table42(world_name: str, seed: int, planner_name: str, nodes: int, cap_s: float) -> dict[str, Any]:
    _quiet()
    from ompl import base as ob

    from planners.registry import allocate_planner

    problem = _problem(world_name, seed)
    planner = allocate_planner(planner_name, problem.si, seed)
    planner.set_param("initial_temperature", BENCH_TEMPERATURE)
    planner.set_param("graph_paths", False)
    if world_name.endswith("mountain"):
        planner.set_param("temperature_rate", 0.008)  # thesis 4.4 simulation 2
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    cpu0 = time.process_time()
    planner.set_param("stop_when_connected", True)
    planner.solve(ob.timedPlannerTerminationCondition(cap_s))
    initial = planner.result()
    initial_cpu = time.process_time() - cpu0
    initial_nodes = initial.nodes
    planner.set_param("stop_when_connected", False)
    planner.set_param("stop_at_nodes", nodes)
    planner.solve(ob.timedPlannerTerminationCondition(cap_s))
    final = planner.result()
    return {
        "world": world_name,
        "seed": seed,
        "planner": planner_name,
        "initial_mean_cost": initial.mean_pair_cost() if initial.all_connected else None,
        "initial_mean_tree_cost": _mean_tree(initial),
        "initial_cpu_s": initial_cpu,
        "initial_nodes": initial_nodes,
        "final_mean_cost": final.mean_pair_cost() if final.all_connected else None,
        "final_mean_tree_cost": _mean_tree(final),
        "final_cpu_s": time.process_time() - cpu0,
        "final_nodes": final.nodes,
    }


# ----------------------------------------------------------------------------- profile


def profile_multi(world_name: str, seed: int, seconds: float) -> dict[str, Any]:
    import pstats

    _quiet()
    problem = _problem(world_name, seed)
    profiler = cProfile.Profile()
    profiler.enable()
    run = _run_ours(problem, problem.world.landmarks, "multi-trrt-star", seed, seconds, seconds)
    profiler.disable()
    stream = io.StringIO()
    stats = pstats.Stats(profiler, stream=stream)
    stats.sort_stats("tottime")
    total = sum(v[2] for v in stats.stats.values())  # type: ignore[attr-defined]
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:12]  # type: ignore[attr-defined]
    top = [
        {
            "function": f"{Path(file).name}:{line}({fn})",
            "calls": int(v[1]),
            "tottime_s": round(float(v[2]), 3),
            "share": round(float(v[2]) / total, 3) if total else None,
        }
        for (file, line, fn), v in rows
    ]
    return {"world": world_name, "seconds": run["time_s"], "iterations": run["iterations"], "top": top}


# ----------------------------------------------------------------------------- items


def run_item(item: dict[str, Any]) -> dict[str, Any]:
    """One work item (plain data in, plain data out), with its peak memory."""

    try:
        return _run_item(item)
    except Exception as exc:  # a campaign records a failed item and goes on; the report lists it
        import traceback

        return {"kind": item["kind"], "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}


def _run_item(item: dict[str, Any]) -> dict[str, Any]:
    from robots.parallel import peak_memory

    kind = item["kind"]
    clock = item.get("clock", "wall")
    with peak_memory() as memory, _our_options(gap_bias=item.get("gap_bias", 0.0)):
        if kind == "multi_trrt_star":
            out = task_multi(
                item["world"], item["seed"], item["budget"], item["cap"], item.get("refine_rounds", 0), clock
            )
        elif kind == "per_pair_trrt_star":
            out = task_per_pair_trrt(
                item["world"], item["seed"], item["budget"], item["cap"], item.get("refine_rounds", 0), clock
            )
        elif kind.startswith("per_pair_ompl_"):
            planner = kind.removeprefix("per_pair_ompl_")
            out = task_per_pair_ompl(
                item["world"],
                item["seed"],
                item["budget"],
                item["pair_cap"],
                planner,
                item.get("refine_rounds", 0),
                clock,
            )
        elif kind == "arena":
            out = task_arena(item["world"], item["seed"], item["budget"], item["log_dir"], item["with_ompl"])
        elif kind == "reference":
            out = task_reference(item["world"], item["seed"], item["cells"])
        elif kind == "table42":
            out = task_table42(item["world"], item["seed"], item["planner"], item["nodes"], item["cap"])
        elif kind == "profile":
            out = profile_multi(item["world"], item["seed"], item["seconds"])
        else:
            raise ValueError(f"unknown work item kind {kind!r}")
    out["peak_rss_mb"] = memory["peak_rss_mb"]
    out["peak_rss_delta_mb"] = memory["delta_mb"]
    out["memory_method"] = memory["method"]
    return out


def build_items(
    args: argparse.Namespace,
    worlds: list[str],
    seeds: list[int],
    budget: float,
    cap: float,
    pair_cap: float,
    t42_seeds: int,
    arena_dir: Path | None = None,
) -> list[dict[str, Any]]:
    items: list[dict[str, Any]] = []
    for name in worlds:
        for seed in seeds:
            base = {
                "world": name,
                "seed": seed,
                "budget": budget,
                "cap": cap,
                "pair_cap": pair_cap,
                "refine_rounds": args.refine_rounds if args.post_processing == "refine" else 0,
                "clock": args.clock,
                "gap_bias": args.gap_bias,
            }
            items.append({**base, "kind": "multi_trrt_star"})
            items.append({**base, "kind": "per_pair_trrt_star"})
            if not args.skip_ompl:
                items.append({**base, "kind": "per_pair_ompl_rrtstar"})
                items.append({**base, "kind": "per_pair_ompl_bitstar"})
            if not args.skip_reference:
                items.append({"world": name, "seed": seed, "kind": "reference", "cells": args.reference_cells})
            if arena_dir is not None:
                items.append({**base, "kind": "arena", "log_dir": str(arena_dir), "with_ompl": not args.skip_ompl})
    if not args.skip_table42:
        for world in ("table42_clutter", "table42_mountain"):
            for seed in range(t42_seeds):
                for planner in ("multi-trrt-star", "multi-trrt"):
                    items.append(
                        {"kind": "table42", "world": world, "seed": seed, "planner": planner, "nodes": 5000, "cap": cap}
                    )
    if not args.skip_profile:
        items.append({"kind": "profile", "world": worlds[-1], "seed": 0, "seconds": min(budget, 10.0)})
    # world by world, the 300 x 300 worlds (where the targets are) first, so that an interrupted
    # campaign still has complete worlds; Table 4.2 and the profile last
    size_rank = {name: -_world_size(name) for name in worlds}
    kind_rank = {
        "per_pair_trrt_star": 0,
        "per_pair_ompl_rrtstar": 1,
        "per_pair_ompl_bitstar": 2,
        "multi_trrt_star": 3,
        "reference": 4,
        "arena": 4.5,
        "table42": 5,
        "profile": 6,
    }
    items.sort(
        key=lambda it: (
            it["kind"] in ("table42", "profile"),
            size_rank.get(it["world"], 0),
            worlds.index(it["world"]) if it["world"] in worlds else 0,
            it["seed"],
            kind_rank[it["kind"]],
        )
    )
    return items


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="two worlds (one 300 x 300), one seed, short budget")
    parser.add_argument("--json", dest="json_out", type=Path, default=Path("bench_multigoal.json"), help="report path")
    parser.add_argument("--worlds", nargs="*", default=None, help="thesis world names (default: quick or all 15)")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per world (default: quick 1, full 3)")
    parser.add_argument("--first-seed", type=int, default=0, help="seeds are first-seed .. first-seed + seeds - 1")
    parser.add_argument("--budget", type=float, default=None, help="total budget per method and world (s)")
    parser.add_argument("--cap", type=float, default=None, help="time cap to connect all pairs (s)")
    parser.add_argument("--pair-cap", type=float, default=None, help="per-pair time cap to a first solution (s)")
    parser.add_argument(
        "--reference-cells", type=int, default=REFERENCE_CELLS, help="grid reference: cells along the largest extent"
    )
    parser.add_argument(
        "--post-processing",
        choices=sorted(POST_PROCESSING),
        default="shortcut",
        help="the same post-processing of every method's final paths: the thesis' shortcutting only "
        "(default) or shortcutting plus --refine-rounds rounds of refine_path",
    )
    parser.add_argument(
        "--refine-rounds",
        type=int,
        default=BENCH_REFINE_ROUNDS,
        help="refine_path rounds with --post-processing refine",
    )
    parser.add_argument(
        "--clock",
        choices=CLOCKS,
        default="wall",
        help="the clock of every budget, cap and measured time: wall (default, the thesis's) or each work "
        "item's process CPU time (on a shared machine every method then gets the same computation)",
    )
    parser.add_argument(
        "--gap-bias",
        type=float,
        default=0.0,
        help="coverage-gap exploration probability of our planners (Multi-T-RRT* and per-pair T-RRT*, the same "
        "planner option gap_bias; default 0: off, the thesis's sampling)",
    )
    parser.add_argument("--skip-ompl", action="store_true", help="only our planners")
    parser.add_argument("--skip-reference", action="store_true", help="no grid reference optimum")
    parser.add_argument(
        "--arena-db",
        type=Path,
        default=None,
        metavar="DB",
        help="Planner Arena database (default: the --json path with .db; its OMPL logs in DB_logs/)",
    )
    parser.add_argument("--skip-arena", action="store_true", help="no Planner Arena database")
    parser.add_argument("--skip-table42", action="store_true")
    parser.add_argument("--skip-profile", action="store_true")
    parser.add_argument("--table42-seeds", type=int, default=None)
    from robots.parallel import add_engine_arguments, engine_options_from_args, iter_items

    parser.add_argument(
        "--markdown-from",
        type=Path,
        nargs="+",
        default=None,
        metavar="REPORT",
        help="print the Markdown tables of one or more reports (their worlds merged, summary recomputed); no run",
    )
    add_engine_arguments(parser)
    args = parser.parse_args(argv)
    if args.markdown_from is not None:
        import json

        reports = [json.loads(path.read_text()) for path in args.markdown_from]
        merged = {**reports[0], "worlds_done": [w for r in reports for w in r["worlds_done"]]}
        merged["worlds_done"].sort(key=lambda w: (-w["size"], known_order(w["name"]), w["seed"]))
        merged["summary"] = summarize(merged["worlds_done"])
        print(markdown_tables(merged))
        print()
        print(json.dumps(merged["summary"], indent=1))
        return 0
    check_output_path(args.json_out)

    from robots.generators import thesis_world_names

    known = thesis_world_names()
    worlds = args.worlds or (list(QUICK_WORLDS) if args.quick else known)
    unknown = [w for w in worlds if w not in known]
    if unknown:
        parser.error(f"--worlds: unknown world(s) {', '.join(unknown)}; expected names from {', '.join(known)}")
    seeds = list(range(args.first_seed, args.first_seed + (args.seeds or (1 if args.quick else 3))))
    budget = args.budget or (10.0 if args.quick else 20.0)
    cap = args.cap or (30.0 if args.quick else 60.0)
    pair_cap = args.pair_cap or (5.0 if args.quick else 10.0)
    t42_seeds = args.table42_seeds or (2 if args.quick else 10)
    if args.refine_rounds < 1:
        parser.error(f"--refine-rounds: expected an integer >= 1, got {args.refine_rounds}")
    refine_rounds = args.refine_rounds if args.post_processing == "refine" else 0
    if not 0.0 <= args.gap_bias <= 1.0:
        parser.error(f"--gap-bias: expected a probability in [0, 1], got {args.gap_bias}")
    arena_db = None if args.skip_arena else (args.arena_db or args.json_out.with_suffix(".db"))
    arena_dir = None
    if arena_db is not None:
        check_output_path(arena_db, "--arena-db")
        if arena_db.suffix.lower() != ".db" or arena_db.resolve() == args.json_out.resolve():
            parser.error(f"--arena-db: expected a .db file other than the --json report, got {arena_db}")
        arena_dir = arena_db.with_name(f"{arena_db.stem}_logs")
        arena_dir.mkdir(exist_ok=True)
    items = build_items(args, worlds, seeds, budget, cap, pair_cap, t42_seeds, arena_dir)
    options = engine_options_from_args(args, "bench_multigoal items")
    config = {
        "quick": bool(args.quick),
        "worlds": worlds,
        "seeds": seeds,
        "budget_s": budget,
        "cap_s": cap,
        "pair_cap_s": pair_cap,
        "bench_initial_temperature": BENCH_TEMPERATURE,
        "bench_refine_rounds": refine_rounds,
        "gap_bias": args.gap_bias,
        "post_processing_mode": args.post_processing,
        "clock": args.clock,
        "post_processing": POST_PROCESSING[args.post_processing].format(rounds=refine_rounds),
        "success_rule": "direct: every pair has its own direct tree-to-tree connection (graph_paths=False); "
        "the graph-path measure is reported as *_graph",
        "ompl_seeding": "per case: ompl_ext.benchmark.reseed_ompl before every pair's solve",
        "memory_method": MEMORY_METHOD,
        "reference_method": f"Dijkstra on a 16-connected grid of {args.reference_cells} cells along the largest "
        "extent over the Eq. 4.1 objective (planners.grid_reference), paths shortcut; the half-resolution "
        "grid gives the discretisation change",
        "engine": {"scheduler": args.scheduler, "workers": options.worker_count(), "serial": bool(args.serial)},
        "planner_arena_db": str(arena_db) if arena_db is not None else None,
        "cpu_count": os.cpu_count(),
    }
    started = time.perf_counter()
    where = "this process" if args.serial else args.scheduler or f"{options.worker_count()} local workers"
    print(
        f"bench_multigoal: {len(worlds)} worlds x {len(seeds)} seeds, budget {budget} s, cap {cap} s, "
        f"{len(items)} work items on {where} (cpu count {os.cpu_count()})",
        flush=True,
    )
    done: dict[int, dict[str, Any]] = {}
    for index, result in iter_items(run_item, items, options):
        done[index] = result
        item = items[index]
        state = f"FAILED ({result['error']})" if "error" in result else "done"
        print(
            f"[{time.perf_counter() - started:7.1f} s] {item['kind']} {item['world']} seed {item['seed']} {state}",
            flush=True,
        )
        write_json_atomic(args.json_out, build_report(config, items, done, started))
    report = build_report(config, items, done, started)
    if arena_db is not None:
        report["planner_arena"] = write_arena_database(arena_db, items, done, budget)
        arena = report["planner_arena"]
        print(
            f"Planner Arena database {arena['path']}: {arena['experiments']} experiments, planners "
            f"{', '.join(arena.get('planners', []))} (open it at plannerarena.org or with ompl's plannerarena)"
        )
    for entry in report["worlds_done"]:
        print_world(entry)
    summary = report["summary"]
    print("\n== medians of ratios (Multi-T-RRT* / baseline)")
    for method, row in summary.items():
        if method not in ("targets_300", "optimality"):
            print(f"  {method}: " + ", ".join(f"{k} {_fmt(v, 3)}" for k, v in row.items()))
    print("  optimality (planner / grid reference at the budget):", summary["optimality"])
    print("  targets on 300 x 300:", summary["targets_300"])
    for row in report["table_4_2"]["rows"]:
        print(
            f"  Table 4.2 {row['world']:17} {row['planner']:16} initial {_fmt(row['initial_mean_cost'])} in "
            f"{_fmt(row['initial_cpu_s'])} s; 5000 nodes {_fmt(row['final_mean_cost'])} in "
            f"{_fmt(row['final_cpu_s'])} s"
        )
    profile = report["profile"]
    if profile:
        print(
            f"\n== profile of Multi-T-RRT* on {profile['world']} ({profile['iterations']} iterations), top by own time:"
        )
        for row in profile["top"]:
            print(f"  {row['share'] * 100:5.1f} %  {row['tottime_s']:7.3f} s  {row['calls']:>8}  {row['function']}")
        print("  lesson:", LESSON)
    write_json_atomic(args.json_out, report)
    print(f"wrote {args.json_out} ({report['wall_time_s']:.0f} s)")
    if report["failed_items"]:
        print(f"{len(report['failed_items'])} work items failed (listed in the report)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)  # skip nanobind's leak report at interpreter exit
