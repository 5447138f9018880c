"""Benchmark Multi-T-RRT* (thesis chapter 4, issue 4) side by side with per-pair planners.

Part 1 (thesis 4.5.1): on the generated worlds with the clearance cost, Multi-T-RRT* against
(a) per-pair single-tree T-RRT* (ours), (b) per-pair OMPL C++ RRTstar and BITstar with the
same Eq. 4.1 objective and the same validity checker.  Two measures per world:

* time to connect all pairs (Multi-T-RRT*: until every pair has a path; per-pair methods: the
  sum over pairs of the time to a first solution, each pair capped), with the mean pair cost
  at that moment;
* mean pair cost when every method gets the same total budget B (per-pair methods get B / P
  per pair; OMPL's planners run through ``ompl.tools.Benchmark``, whose log and Planner Arena
  database are written next to the JSON report).

Also: the worst per-pair cost difference against each baseline (Eq. 4.5), validity checks
per second, the peak resident memory of the worker process, and a cProfile of Multi-T-RRT*.

Part 2 (thesis Table 4.2): cluttered and mountain worlds, Multi-T-RRT* vs Multi-T-RRT (no
rewiring), initial solution and after 5000 nodes, mean cost and CPU time over seeded runs.

``--quick`` runs two worlds (one 300 x 300) with one seed and a short budget; the full mode
runs all 15 worlds with several seeds.  Work items run in ``--workers`` processes (``solve``
holds the GIL); each item is timed on its own.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import os
import pstats
import resource
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

METHODS = ("multi_trrt_star", "per_pair_trrt_star", "per_pair_ompl_rrtstar", "per_pair_ompl_bitstar")
QUICK_WORLDS = ("clutter25_50", "clutter25_300")

# Transition-test start temperature used for both of our planners in this benchmark.  The
# thesis value 1e-9 makes every tree spend its first ~3000 iterations heating up (rejections
# multiply H by 2**0.01); 0.1 is close to the temperature the trees settle at on these worlds.
BENCH_TEMPERATURE = 0.1
# Cost-aware refinement rounds of the final paths (planners.shortcut.refine_path, beyond the
# thesis' triplet shortcutting), used by both of our planners alike.
BENCH_REFINE_ROUNDS = 50
_OMPL_SEEDED = False


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _quiet() -> None:
    from ompl_ext.logs import set_ompl_log_level

    set_ompl_log_level("error")


def _problem(world_name: str, seed: int) -> Any:
    from ompl_ext.multigoal import make_disc_problem
    from robots.generators import generate_clutter, generate_mountain, thesis_world

    if world_name == "table42_clutter":
        world = generate_clutter(100.0, 0.25, 5, seed=1000 + seed)
    elif world_name == "table42_mountain":
        world = generate_mountain(100.0, 5, seed=1000 + seed)
    else:
        world = thesis_world(world_name, seed=seed)
    return make_disc_problem(world)


def _pair_costs(result: Any) -> list[float | None]:
    return [None if not math.isfinite(c) else float(c) for c in result.pair_costs()]


def _mean(costs: list[float | None]) -> float | None:
    finite = [c for c in costs if c is not None]
    return float(np.mean(finite)) if finite else None


# ----------------------------------------------------------------------------- our planners


def _run_ours(
    problem: Any,
    landmarks: np.ndarray,
    name: str,
    seed: int,
    budget_s: float,
    cap_s: float,
    params: dict[str, Any],
) -> dict[str, Any]:
    """Anytime run: until all pairs are connected (capped), then on to the budget."""
    from ompl import base as ob

    from ompl_ext.multigoal import make_multigoal_problem
    from planners.registry import allocate_planner

    pdef = make_multigoal_problem(problem.si, landmarks, problem.objective)
    planner = allocate_planner(name, problem.si, seed)
    planner.set_param("initial_temperature", BENCH_TEMPERATURE)
    planner.set_param("refine_rounds", BENCH_REFINE_ROUNDS)
    for key, value in params.items():
        planner.set_param(key, value)
    planner.setProblemDefinition(pdef)
    planner.setup()
    checks0 = problem.checker.checks
    started = time.perf_counter()

    def elapsed() -> float:
        return time.perf_counter() - started

    planner.set_param("stop_when_connected", True)
    planner.solve(ob.timedPlannerTerminationCondition(budget_s))
    result = planner.result()
    out: dict[str, Any] = {}
    trajectory: list[tuple[float, list[float | None]]] = []
    if result.all_connected:
        out["connect"] = (elapsed(), _pair_costs(result))
        trajectory.append(out["connect"])
        planner.set_param("stop_when_connected", False)
        # anytime: continue to the budget, recording the costs at geometric checkpoints
        checkpoint = max(elapsed(), 0.05)
        while elapsed() < budget_s:
            checkpoint = min(budget_s, checkpoint * 1.6)
            if checkpoint > elapsed():
                planner.solve(ob.timedPlannerTerminationCondition(checkpoint - elapsed()))
            trajectory.append((elapsed(), _pair_costs(planner.result())))
        out["budget"] = _pair_costs(planner.result())
    else:
        out["budget"] = _pair_costs(result)
        if elapsed() < cap_s:
            planner.solve(ob.timedPlannerTerminationCondition(cap_s - elapsed()))
        result = planner.result()
        out["connect"] = (elapsed() if result.all_connected else None, _pair_costs(result))
    out["time_s"] = elapsed()
    out["trajectory"] = trajectory
    out["checks"] = problem.checker.checks - checks0
    out["nodes"] = planner.result().nodes
    out["iterations"] = planner.iterations
    return out


def task_multi(world_name: str, seed: int, budget_s: float, cap_s: float) -> dict[str, Any]:
    _quiet()
    problem = _problem(world_name, seed)
    run = _run_ours(problem, problem.world.landmarks, "multi-trrt-star", seed, budget_s, cap_s, {})
    t_connect, costs_connect = run["connect"]
    return {
        "method": "multi_trrt_star",
        "time_all_pairs_s": t_connect,
        "connect_pair_costs": costs_connect,
        "budget_pair_costs": run["budget"],
        "anytime": [{"time_s": t, "mean_pair_cost": _mean(c), "pair_costs": c} for t, c in run["trajectory"]],
        "checks_per_s": run["checks"] / run["time_s"],
        "nodes": run["nodes"],
        "iterations": run["iterations"],
        "peak_rss_mb": _peak_rss_mb(),
    }


def task_per_pair_trrt(world_name: str, seed: int, budget_s: float, pair_cap_s: float) -> dict[str, Any]:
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
        run = _run_ours(problem, marks[[i, j]], "trrt-star", seed * 100 + k, per_pair, pair_cap_s, {})
        t, costs = run["connect"]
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
        "peak_rss_mb": _peak_rss_mb(),
    }


# ----------------------------------------------------------------------------- OMPL planners


def task_per_pair_ompl(
    world_name: str, seed: int, budget_s: float, pair_cap_s: float, planner_name: str, log_dir: str
) -> dict[str, Any]:
    """Per pair: time to a first exact solution (cost threshold inf), then a Benchmark run of B / P."""
    _quiet()
    from ompl import base as ob
    from ompl import util as ou

    from ompl_ext.benchmark import BenchmarkRequest, run_benchmark
    from ompl_ext.objectives import PathCostObjective
    from ompl_ext.spaces import path_to_array
    from planners.registry import allocate_planner

    global _OMPL_SEEDED
    if not _OMPL_SEEDED:  # OMPL accepts one seed per process, before its first random number
        ou.RNG.setSeed(seed + 1)
        _OMPL_SEEDED = True
    problem = _problem(world_name, seed)
    ws = problem.setup
    m = len(problem.world.landmarks)
    pairs = [(i, j) for i in range(m) for j in range(i + 1, m)]
    per_pair = budget_s / len(pairs)
    pair_cap = pair_cap_s
    key = {"rrtstar": "RRTstar", "bitstar": "BITstar"}[planner_name]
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
    budget_costs: list[float | None] = []
    logs: list[str] = []
    checks = 0
    spent = 0.0
    keep: list[Any] = []
    for i, j in pairs:
        ws.set_pair(i, j)
        ss = ws.setup
        ss.setOptimizationObjective(first_solution)
        planner = allocate_planner(planner_name, problem.si)
        keep.append(planner)
        ss.setPlanner(planner)
        ss.setup()
        c0 = problem.checker.checks
        started = time.perf_counter()
        ss.solve(pair_cap)
        took = time.perf_counter() - started
        spent += took
        checks += problem.checker.checks - c0
        if ss.haveExactSolutionPath():
            times.append(took)
            connect_costs.append(problem.objective.path_cost(path_to_array(ss.getSolutionPath(), problem.si)))
        else:
            times.append(None)
            connect_costs.append(None)
        # equal budget: OMPL's Benchmark, same objective and validity
        ws.set_pair(i, j)
        ss.setOptimizationObjective(problem.objective)
        log = Path(log_dir) / f"{world_name}_s{seed}_{planner_name}_pair{i}-{j}.log"

        def allocate(si: Any, name: str = planner_name) -> Any:
            return allocate_planner(name, si)

        summary = run_benchmark(ss, {key: allocate}, BenchmarkRequest(max_time_s=per_pair, runs=1), log)
        logs.append(str(log))
        row = next(iter(summary.values()))
        budget_costs.append(row.median_best_cost if row.exact else None)
    return {
        "method": f"per_pair_ompl_{planner_name}",
        "time_all_pairs_s": None if any(t is None for t in times) else float(sum(t for t in times if t is not None)),
        "connect_pair_costs": connect_costs,
        "budget_pair_costs": budget_costs,
        "pair_times_s": times,
        "checks_per_s": checks / spent if spent > 0 else None,
        "nodes": None,
        "peak_rss_mb": _peak_rss_mb(),
        "logs": logs,
    }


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
    planner.set_param("max_nodes", nodes)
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
    _quiet()
    problem = _problem(world_name, seed)
    profiler = cProfile.Profile()
    profiler.enable()
    run = _run_ours(problem, problem.world.landmarks, "multi-trrt-star", seed, seconds, seconds, {})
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


# ----------------------------------------------------------------------------- report


def _worst_diff(ours: list[float | None], base: list[float | None]) -> float | None:
    """Eq. 4.5: max over pairs of (c_ours - c_base) / c_base, where both have a path."""
    diffs = [(a - b) / b for a, b in zip(ours, base, strict=True) if a is not None and b is not None and b > 0]
    return float(max(diffs)) if diffs else None


def _common_mean_ratio(ours: list[float | None], base: list[float | None]) -> float | None:
    both = [(a, b) for a, b in zip(ours, base, strict=True) if a is not None and b is not None]
    if not both:
        return None
    return float(np.mean([a for a, _ in both]) / np.mean([b for _, b in both]))


def assemble_world(name: str, seed: int, budget_s: float, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    from robots.generators import thesis_world

    world = thesis_world(name, seed=seed)
    methods: dict[str, Any] = {}
    at_budget: dict[str, Any] = {}
    for method in METHODS:
        r = results.get(method)
        if r is None:
            continue
        connect = r["connect_pair_costs"]
        methods[method] = {
            "time_all_pairs_s": r["time_all_pairs_s"],
            "mean_pair_cost": _mean(connect),
            "pairs_connected": sum(c is not None for c in connect),
            "pairs_connected_at_budget": sum(c is not None for c in r["budget_pair_costs"]),
            "checks_per_s": r.get("checks_per_s"),
            "peak_rss_mb": r.get("peak_rss_mb"),
            "nodes": r.get("nodes"),
            "pair_costs": connect,
            "pair_costs_at_budget": r["budget_pair_costs"],
        }
        at_budget[method] = _mean(r["budget_pair_costs"])
    ours = results["multi_trrt_star"]
    ratios: dict[str, Any] = {}
    worst: dict[str, Any] = {}
    for method in METHODS[1:]:
        if method not in results:
            continue
        base = results[method]
        t_ours, t_base = ours["time_all_pairs_s"], base["time_all_pairs_s"]
        ratios[method] = {
            "time_all_pairs": t_ours / t_base if t_ours and t_base else None,
            "mean_pair_cost_at_connection": _common_mean_ratio(ours["connect_pair_costs"], base["connect_pair_costs"]),
            "mean_pair_cost_at_budget": _common_mean_ratio(ours["budget_pair_costs"], base["budget_pair_costs"]),
        }
        if method == "per_pair_trrt_star":
            ratios[method]["time_to_comparable_cost"] = None
            ratios[method]["time_to_comparable_cost_s"] = None
            target = base["connect_pair_costs"]
            if all(c is not None for c in target):
                for point in ours.get("anytime", []):
                    costs = point["pair_costs"]
                    if all(c is not None for c in costs) and np.mean(costs) <= 1.02 * np.mean(target):
                        ratios[method]["time_to_comparable_cost_s"] = point["time_s"]
                        if t_base:
                            ratios[method]["time_to_comparable_cost"] = point["time_s"] / t_base
                        break
        worst[method] = {
            "at_connection": _worst_diff(ours["connect_pair_costs"], base["connect_pair_costs"]),
            "at_budget": _worst_diff(ours["budget_pair_costs"], base["budget_pair_costs"]),
        }
    return {
        "name": name,
        "seed": seed,
        "size": float(world.extent[0]),
        "landmarks": len(world.landmarks),
        "methods": methods,
        "budget_s": budget_s,
        "mean_pair_cost_at_budget": at_budget,
        "ratios_vs": ratios,
        "worst_pair_cost_diff_vs": worst,
    }


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def print_world(entry: dict[str, Any]) -> None:
    print(f"\n== {entry['name']} (seed {entry['seed']}, {entry['landmarks']} landmarks, budget {entry['budget_s']} s)")
    header = ("method", "t_all_pairs", "cost@conn", "pairs", "cost@B", "pairs@B", "checks/s")
    widths = (24, 11, 9, 5, 8, 7, 9)
    print(" ".join(f"{h:{'>' if k else '<'}{w}}" for k, (h, w) in enumerate(zip(header, widths, strict=True))))
    for method, row in entry["methods"].items():
        print(
            f"{method:24} {_fmt(row['time_all_pairs_s']):>11} {_fmt(row['mean_pair_cost']):>9} "
            f"{row['pairs_connected']:>5} {_fmt(entry['mean_pair_cost_at_budget'][method]):>8} "
            f"{row['pairs_connected_at_budget']:>7} {_fmt(row['checks_per_s'], 0):>9}"
        )
    for method, ratio in entry["ratios_vs"].items():
        worst = entry["worst_pair_cost_diff_vs"][method]
        if "time_to_comparable_cost" in ratio:
            print(
                f"  multi reaches <= 1.02 x the per-pair T-RRT* mean cost after "
                f"{_fmt(ratio['time_to_comparable_cost_s'])} s = {_fmt(ratio['time_to_comparable_cost'], 3)} x "
                "its time to connect all pairs"
            )
        print(
            f"  multi / {method}: time {_fmt(ratio['time_all_pairs'])}, "
            f"cost@conn {_fmt(ratio['mean_pair_cost_at_connection'], 3)}"
            f", cost@B {_fmt(ratio['mean_pair_cost_at_budget'], 3)} (common pairs); worst Eq. 4.5 diff "
            f"@conn {_fmt(worst['at_connection'], 3)}, @B {_fmt(worst['at_budget'], 3)}"
        )


def summarize(worlds: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for method in METHODS[1:]:
        values: dict[str, list[float]] = {}
        for entry in worlds:
            for key, v in entry["ratios_vs"].get(method, {}).items():
                if v is not None:
                    values.setdefault(key, []).append(v)
        out[method] = {f"median_{k}": statistics.median(v) for k, v in values.items()}
    big = [w for w in worlds if w["size"] >= 300]
    targets: dict[str, Any] = {}
    if big:
        t_ratio = [w["ratios_vs"]["per_pair_trrt_star"]["time_all_pairs"] for w in big]
        c_ratio = [w["ratios_vs"]["per_pair_trrt_star"]["mean_pair_cost_at_connection"] for w in big]
        b_ratio = [w["ratios_vs"].get("per_pair_ompl_bitstar", {}).get("mean_pair_cost_at_budget") for w in big]
        b_pairs = [
            (
                w["methods"]["multi_trrt_star"]["pairs_connected_at_budget"],
                w["methods"].get("per_pair_ompl_bitstar", {}).get("pairs_connected_at_budget"),
            )
            for w in big
        ]
        m_ratio = [w["ratios_vs"]["per_pair_trrt_star"].get("time_to_comparable_cost") for w in big]
        targets = {
            "time_vs_trrt_star_at_most_0.5": [r is not None and r <= 0.5 for r in t_ratio],
            "time_to_comparable_cost_vs_trrt_star_at_most_0.5": [r is not None and r <= 0.5 for r in m_ratio],
            "time_to_comparable_cost_ratios": m_ratio,
            "cost_vs_trrt_star_within_2pct": [r is not None and r <= 1.02 for r in c_ratio],
            # also met when BITstar connected no pair at the budget and Multi-T-RRT* did
            "budget_cost_vs_bitstar_at_most_1": [
                (r is not None and r <= 1.0) or (r is None and mine > 0 and not theirs)
                for r, (mine, theirs) in zip(b_ratio, b_pairs, strict=True)
            ],
            "time_ratios": t_ratio,
            "cost_ratios": c_ratio,
            "budget_cost_ratios_vs_bitstar": b_ratio,
            "pairs_at_budget_multi_vs_bitstar": b_pairs,
        }
    out["targets_300"] = targets
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="two worlds (one 300 x 300), one seed, short budget")
    parser.add_argument("--json", dest="json_out", default="bench_multigoal.json", help="report path")
    parser.add_argument("--worlds", nargs="*", default=None, help="thesis world names (default: quick or all 15)")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per world (default: quick 1, full 3)")
    parser.add_argument("--budget", type=float, default=None, help="total budget per method and world (s)")
    parser.add_argument("--cap", type=float, default=None, help="time cap to connect all pairs (s)")
    parser.add_argument("--pair-cap", type=float, default=None, help="per-pair time cap to a first solution (s)")
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--skip-ompl", action="store_true", help="only our planners")
    parser.add_argument("--skip-table42", action="store_true")
    parser.add_argument("--table42-seeds", type=int, default=None)
    args = parser.parse_args(argv)

    from robots.generators import thesis_world_names

    quick = args.quick
    worlds = args.worlds or (list(QUICK_WORLDS) if quick else thesis_world_names())
    seeds = args.seeds or (1 if quick else 3)
    budget = args.budget or (10.0 if quick else 20.0)
    cap = args.cap or (30.0 if quick else 60.0)
    pair_cap = args.pair_cap or (5.0 if quick else 10.0)
    t42_seeds = args.table42_seeds or (2 if quick else 10)
    out_path = Path(args.json_out)
    log_dir = out_path.with_suffix("").as_posix() + "_ompl_logs"
    Path(log_dir).mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    print(
        f"bench_multigoal: {len(worlds)} worlds x {seeds} seeds, budget {budget} s, cap {cap} s, "
        f"{args.workers} workers (cpu count {os.cpu_count()})",
        flush=True,
    )

    jobs: list[tuple[str, int, str, Any]] = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for name in worlds:
            for seed in range(seeds):
                jobs.append((name, seed, "multi_trrt_star", pool.submit(task_multi, name, seed, budget, cap)))
                trrt = pool.submit(task_per_pair_trrt, name, seed, budget, cap)
                jobs.append((name, seed, "per_pair_trrt_star", trrt))
                if not args.skip_ompl:
                    for planner in ("rrtstar", "bitstar"):
                        jobs.append(
                            (
                                name,
                                seed,
                                f"per_pair_ompl_{planner}",
                                pool.submit(task_per_pair_ompl, name, seed, budget, pair_cap, planner, log_dir),
                            )
                        )
        t42_jobs = []
        if not args.skip_table42:
            for world in ("table42_clutter", "table42_mountain"):
                for seed in range(t42_seeds):
                    for planner in ("multi-trrt-star", "multi-trrt"):
                        t42_jobs.append(pool.submit(task_table42, world, seed, planner, 5000, cap))
        profile_job = pool.submit(profile_multi, worlds[-1], 0, min(budget, 10.0))
        results: dict[tuple[str, int], dict[str, dict[str, Any]]] = {}
        for name, seed, method, future in jobs:
            results.setdefault((name, seed), {})[method] = future.result()
            print(f"[{time.perf_counter() - started:7.1f} s] {name} seed {seed}: {method} done", flush=True)
        table42 = [f.result() for f in t42_jobs]
        profile = profile_job.result()

    entries = [assemble_world(name, seed, budget, res) for (name, seed), res in results.items()]
    for entry in entries:
        print_world(entry)
    summary = summarize(entries)
    print("\n== medians of ratios (Multi-T-RRT* / baseline)")
    for method, row in summary.items():
        if method != "targets_300":
            print(f"  {method}: " + ", ".join(f"{k} {_fmt(v, 3)}" for k, v in row.items()))
    print("  targets on 300 x 300:", json.dumps(summary["targets_300"]))

    t42_summary: list[dict[str, Any]] = []
    if table42:
        print("\n== Table 4.2 (mean over seeds): initial solution and after 5000 nodes")
        for world in ("table42_clutter", "table42_mountain"):
            for planner in ("multi-trrt", "multi-trrt-star"):
                rows = [r for r in table42 if r["world"] == world and r["planner"] == planner]
                if not rows:
                    continue

                def avg(key: str, rows: list[dict[str, Any]] = rows) -> float | None:
                    vals = [r[key] for r in rows if r[key] is not None]
                    return float(np.mean(vals)) if vals else None

                row = {
                    "world": world,
                    "planner": planner,
                    "runs": len(rows),
                    "initial_mean_cost": avg("initial_mean_cost"),
                    "initial_mean_tree_cost": avg("initial_mean_tree_cost"),
                    "initial_cpu_s": avg("initial_cpu_s"),
                    "final_mean_cost": avg("final_mean_cost"),
                    "final_mean_tree_cost": avg("final_mean_tree_cost"),
                    "final_cpu_s": avg("final_cpu_s"),
                }
                t42_summary.append(row)
                print(
                    f"  {world:17} {planner:16} initial {_fmt(row['initial_mean_cost'])} in "
                    f"{_fmt(row['initial_cpu_s'])} s; 5000 nodes {_fmt(row['final_mean_cost'])} in "
                    f"{_fmt(row['final_cpu_s'])} s (tree paths before shortcutting: "
                    f"{_fmt(row['initial_mean_tree_cost'])} -> {_fmt(row['final_mean_tree_cost'])})"
                )

    print(
        f"\n== profile of Multi-T-RRT* on {profile['world']} ({profile['iterations']} iterations, "
        f"{profile['seconds']:.1f} s), top by own time:"
    )
    for row in profile["top"]:
        print(f"  {row['share'] * 100:5.1f} %  {row['tottime_s']:7.3f} s  {row['calls']:>8}  {row['function']}")
    lesson = (
        "Per iteration the cost is Python call overhead around small numpy calls: nearest-neighbour "
        "queries (one per tree for connectTrees), the single-state cost-map call of the transition test "
        "and the batch edge checks; batching the insertion of one state into all trees it connects to "
        "keeps those to a few calls per accepted state."
    )
    print("  lesson:", lesson)

    db = None
    logs = [p for res in results.values() for r in res.values() for p in r.get("logs", [])]
    if logs:
        from ompl_ext.benchmark import log_to_database

        db = Path(log_dir) / "planner_arena.db"
        if db.exists():
            db.unlink()
        log_to_database(logs, db)
        print(f"\nwrote {len(logs)} OMPL benchmark logs and the Planner Arena database {db}")

    report = {
        "quick": quick,
        "budget_s": budget,
        "cap_s": cap,
        "pair_cap_s": pair_cap,
        "bench_initial_temperature": BENCH_TEMPERATURE,
        "bench_refine_rounds": BENCH_REFINE_ROUNDS,
        "worlds": entries,
        "summary": summary,
        "table_4_2": {"rows": t42_summary, "runs": table42},
        "profile": {**profile, "lesson": lesson},
        "ompl_logs": logs,
        "planner_arena_db": str(db) if db else None,
        "wall_time_s": time.perf_counter() - started,
    }
    out_path.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {out_path} ({report['wall_time_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)  # skip nanobind's leak report at interpreter exit
