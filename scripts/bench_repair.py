"""Benchmark tree repair and local path correction (thesis 5.4.1-5.4.2) against fresh re-planning.

Per item (a thesis world and a seed): Multi-T-RRT* plans until every landmark pair is
connected, then continues with pruning at N_max = 3000 nodes (or the node count at connection
when larger) for ``--settle`` seconds.  Then a seeded event generator places 1 to 5 obstacles
(boxes and discs, 1-3 % of the world's extent) on or near the current best paths, away from
the landmarks, one event after another (the world keeps every obstacle).  For each event:

* **local path correction** (Algorithm 2) for one pair whose best path the event blocks (a
  random pair when none is blocked), the robot on its old path (a quarter of the way along):
  the pair's two trees merged, repaired over the changed regions, the robot inserted;
* **global repair** (Algorithm 3 lines 1-5) of every tree, timed with the assembly of the new
  result (the repaired cost matrix and shortcut paths): ``global_repair_s``;
* side by side, on the same changed world and validity checker, a **fresh** Multi-T-RRT* run
  (same options, pruning included, a new seed): (a) given the same time as the repair, its mean
  pair cost over the pairs both connect (``repaired_over_fresh_cost_at_equal_time``; an event
  where the fresh run connects none of them has no ratio (null) and is counted in
  ``fresh_connected_none_events``: the median is over the comparable events only); (b) continued until its
  mean pair cost over the repaired result's connected pairs is <= the repaired one
  (``fresh_time_to_same_cost_s``: its expansion time, not counting its result assembly, which
  favours the fresh run; capped by ``--fresh-cap``, a capped event is flagged);
* whether a way exists at all, independently of the trees: a dense-grid BFS on the changed
  world (``planners.grid_reference.grid_connectivity``, ``--grid-cells`` along the largest
  extent, the landmarks and the robot's configuration), so a pair left without a path is either
  ``no_way_exists`` (expected) or ``repair_failed``, and a failed local correction is either
  without a way or ``local_correction_failed_with_way``;
* every returned path (the repaired result's and the local correction's) is checked by an
  independent dense check against the changed world (analytic signed distance of every
  obstacle, samples at extent / 4000): ``invalid_paths``; and the tree invariant
  (``Forest.invariant_violations``) after every event: ``invariant_violations``.

Targets (issue 12): local correction median <= 50 ms and p95 <= 180 ms; global repair median
<= 0.3 x the time a fresh run needs to reach the same mean pair cost; repaired mean pair cost
<= 1.03 x a fresh run's at equal time (median); zero invalid paths; zero invariant violations.

``--baseline-repair``: the repair as it was before issue 12's quality work (rewire queue within
the neighbour radius, no bridges, no rooted rewiring, no re-growth, no growth in the local
correction, which merges only the pair's two trees), for a side-by-side run.  ``--quick``: 20
events (2 worlds x 2 seeds x 5 events).  Items run in parallel processes through
``robots.parallel`` (Dask), or in this process with ``--serial``.  The JSON is rewritten after
every item; every item also writes its events so far after each event to
``JSON.partial/WORLD_seedS.json`` (with ``--serial`` the JSON itself is rewritten after every
event), and ``--assemble`` rewrites the JSON from the finished items and those partial files
(a run stopped at a deadline keeps every event it finished).

``--clock cpu`` (the default): every budget and every measured duration is this process's CPU
time (``time.process_time``): the planning phases (connection, settling, between events, the
fresh runs), the planner's repair budgets (``repair_clock = "cpu"``: the re-growth's
``regrow_time_s``, the local correction's ``correction_grow_time_s``) and the times compared
(``global_repair_s``, ``local_correction_s``, the fresh run's time to the same cost).  On a
shared machine a wall-clock budget buys whatever share of the cores the other jobs leave, so
which corrections fail would depend on the load, not on the algorithm.  ``--clock wall``: the
wall-clock budgets and times of sessions 5-8.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from robots.clocks import CLOCKS

TEMPERATURE = 0.1
WORLDS = ("clutter25_100", "maze1_100", "clutter25_300", "maze1_300")
QUICK_WORLDS = ("clutter25_100", "maze1_100")


BASELINE_REPAIR = {
    "orphan_radius_factor": 1.0,
    "orphan_bridge_steps": 0.0,
    "regrow_time_s": 0.0,
    "correction_grow_time_s": 0.0,
    "correction_merge_all_trees": False,
}
"""``--baseline-repair``: the repair before issue 12's quality work (rewire queue within the
neighbour radius only, no bridges or rooted rewiring, no re-growth; a local correction over the
pair's two trees only, without growth)."""


def _ptc(seconds: float, clock: str) -> Any:
    """A termination condition ``seconds`` from now, in CPU time of this process or wall time."""
    from ompl import base as ob

    if clock == "wall":
        return ob.timedPlannerTerminationCondition(seconds)
    deadline = time.process_time() + seconds
    return ob.PlannerTerminationCondition(lambda: time.process_time() >= deadline)


def _solve(planner: Any, seconds: float, clock: str) -> float:
    """``planner.solve`` for ``seconds`` of ``clock``; returns the seconds (of ``clock``) it took."""
    now = CLOCKS[clock]
    started = now()
    planner.solve(_ptc(seconds, clock))
    return now() - started


def _make_planner(
    problem: Any, seed: int, n_max: int, overrides: dict[str, Any] | None = None, clock: str = "cpu"
) -> Any:
    from planners.multi_trrt_star import MultiTrrtStar

    planner = MultiTrrtStar(problem.si, seed=seed)
    planner.set_param("initial_temperature", TEMPERATURE)
    planner.set_param("max_nodes", n_max)
    planner.set_param("repair_clock", clock)
    for name, value in (overrides or {}).items():
        planner.set_param(name, value)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    return planner


def _event_obstacles(rng: np.random.Generator, world: Any, result: Any, count: int, known: list[Any]) -> list[Any]:
    """``count`` obstacles on or near current best paths, clear of every landmark."""
    from robots.world_file import world_from_dict

    extent = float(np.max(world.high - world.low))
    pairs = [p for p in result.pairs if result.path(*p) is not None]
    specs: list[dict[str, Any]] = []
    for _ in range(50 * count):
        if len(specs) == count or not pairs:
            break
        i, j = pairs[int(rng.integers(len(pairs)))]
        path = result.path(i, j)
        seg = int(rng.integers(len(path) - 1))
        center = path[seg] + rng.random() * (path[seg + 1] - path[seg])
        size = extent * rng.uniform(0.01, 0.03)
        center = center + rng.normal(0.0, size / 3.0, 2)
        reach = size * 0.75 + world.robot_radius + extent * 0.01
        if np.min(np.linalg.norm(world.landmarks - center, axis=1)) <= reach:
            continue
        if np.any(center - size < world.low) or np.any(center + size > world.high):
            continue
        name = f"event{len(known) + len(specs)}"
        if rng.random() < 0.5:
            specs.append(
                {"name": name, "type": "box", "center": center.tolist(), "size": [size, size * rng.uniform(0.5, 1.5)]}
            )
        else:
            specs.append({"name": name, "type": "circle", "center": center.tolist(), "radius": size / 2.0})
    bounds = {"low": world.low.tolist(), "high": world.high.tolist()}
    return list(world_from_dict({"bounds": bounds, "obstacles": specs}).obstacles)


def _common_mean(a: Any, b: Any, pairs: list[tuple[int, int]]) -> tuple[float | None, float | None, int]:
    both = [p for p in pairs if math.isfinite(a.cost_matrix[p]) and math.isfinite(b.cost_matrix[p])]
    if not both:
        return None, None, 0
    return (
        float(np.mean([a.cost_matrix[p] for p in both])),
        float(np.mean([b.cost_matrix[p] for p in both])),
        len(both),
    )


def _fresh(
    problem: Any, seed: int, n_max: int, equal_s: float, target: Any, cap_s: float, item: dict[str, Any]
) -> dict[str, Any]:
    clock = item["clock"]
    planner = _make_planner(problem, seed, n_max, item.get("overrides"), clock)
    spent = _solve(planner, equal_s, clock)
    at_equal = planner.result()
    pairs = [p for p in target.pairs if math.isfinite(target.cost_matrix[p])]
    repaired_mean, fresh_mean, common = _common_mean(target, at_equal, pairs)
    out: dict[str, Any] = {
        "equal_time_s": spent,
        "equal_time_pairs_connected": at_equal.pairs_connected,
        "equal_time_common_pairs": common,
        # None: the fresh run connected none of the repaired pairs in that time (no ratio)
        "repaired_over_fresh_cost_at_equal_time": (
            (repaired_mean / fresh_mean) if repaired_mean is not None and fresh_mean else None
        ),
    }
    goal = float(np.mean([target.cost_matrix[p] for p in pairs])) if pairs else math.inf
    reached = None
    while spent < cap_s:
        result = planner.result()
        if all(math.isfinite(result.cost_matrix[p]) for p in pairs):
            mean = float(np.mean([result.cost_matrix[p] for p in pairs]))
            if mean <= goal * (1.0 + 1e-9):
                reached = spent
                break
        step = min(max(0.1, 0.1 * spent), cap_s - spent)
        spent += _solve(planner, max(step, 0.01), clock)
    out["fresh_time_to_same_cost_s"] = reached if reached is not None else spent
    out["fresh_reached_same_cost"] = reached is not None
    return out


def run_item(item: dict[str, Any], on_event: Callable[[dict[str, Any]], object] | None = None) -> dict[str, Any]:
    """One world and seed: plan, then the item's events one after another (``on_event`` is
    called with the item's record so far after each event)."""
    import faulthandler

    from ompl_ext.logs import set_ompl_log_level
    from ompl_ext.multigoal import make_disc_problem
    from ompl_ext.validity import check_edges
    from planners.grid_reference import grid_connectivity
    from robots.generators import thesis_world
    from tasks.world_events import count_invalid_paths, obstacle_region

    faulthandler.enable()
    set_ompl_log_level("error")
    world = thesis_world(item["world"], seed=0)
    problem = make_disc_problem(world)
    rng = np.random.default_rng(10_000 + item["seed"])
    clock = item["clock"]
    now = CLOCKS[clock]
    planner = _make_planner(problem, item["seed"], 0, item.get("overrides"), clock)
    planner.set_param("stop_when_connected", True)
    started = now()
    _solve(planner, item["connect_cap_s"], clock)
    planner.set_param("stop_when_connected", False)
    out: dict[str, Any] = {"world": item["world"], "seed": item["seed"], "clock": clock, "events": []}
    if not planner.result().all_connected:
        out["error"] = f"not every pair connected within {item['connect_cap_s']} s"
        out["complete"] = True
        return out
    n_max = max(3000, planner.forest.node_count)
    planner.set_param("max_nodes", n_max)
    _solve(planner, item["settle_s"], clock)
    out.update(initial_time_s=now() - started, n_max=n_max, nodes=planner.forest.node_count)
    spacing = float(np.max(world.high - world.low)) / 4000.0
    known: list[Any] = []
    for k in range(item["events"]):
        before = planner.result()
        obstacles = _event_obstacles(rng, world, before, int(rng.integers(1, 6)), known)
        if not obstacles:
            continue
        known += obstacles
        problem.checker.add_obstacles(obstacles)
        regions = np.stack(
            [obstacle_region(o, problem.checker.radius, problem.checker.grid_spacing) for o in obstacles]
        )
        all_obstacles = list(problem.checker.obstacles)
        # the pair to correct: one whose old path the event blocks (else a random one)
        blocked = [
            p
            for p in before.pairs
            if before.path(*p) is not None
            and count_invalid_paths(world.low, world.high, obstacles, world.robot_radius, {p: before.path(*p)}, spacing)
        ]
        candidates = blocked or [p for p in before.pairs if before.path(*p) is not None]
        i, j = candidates[int(rng.integers(len(candidates)))]
        old = before.path(i, j)
        robot = None
        for frac in (0.25, 0.2, 0.3, 0.15, 0.35, 0.1, 0.4, 0.05):
            q = old[min(len(old) - 1, max(1, int(frac * (len(old) - 1))))]
            if bool(problem.checker.is_valid_batch(q[None])[0]) and np.linalg.norm(q - old[-1]) > 1e-9:
                robot = q
                break
        record: dict[str, Any] = {
            "event": k,
            "obstacles": len(obstacles),
            "pair": [i, j],
            "blocked_pairs": len(blocked),
        }
        # the independent answer to "does a way exist?": a dense-grid BFS on the changed world
        # (the landmarks and the robot's configuration), same checker, h = extent / grid_cells
        marks = world.landmarks if robot is None else np.vstack([world.landmarks, robot[None]])
        grid = grid_connectivity(
            marks,
            world.low,
            world.high,
            problem.checker.is_valid_batch,
            lambda a, b: check_edges(problem.checker, a, b, spacing),
            item["grid_cells"],
        )
        record["grid_spacing"] = grid.spacing
        record["grid_time_s"] = grid.build_time_s
        if robot is not None:
            correction = planner.local_path_correction(i, j, robot, regions=regions, old_path=old)
            record.update(
                local_way_exists=bool(grid.joined[len(world.landmarks), j]),
                local_grown_nodes=correction.grown_nodes,
                local_correction_s=correction.time_s,
                local_status=correction.status,
                local_new_cost=correction.new_cost,
                local_old_cost=correction.old_cost,
                local_merged_nodes=correction.merged_nodes,
                local_invalid=count_invalid_paths(
                    world.low, world.high, all_obstacles, world.robot_radius, {(0, 1): correction.path}, spacing
                )
                if len(correction.path)
                else 0,
            )
        t0 = now()
        report = planner.repair(regions)
        repaired = planner.result()
        global_s = now() - t0
        violations = planner.invariant_violations()
        m = len(world.landmarks)
        missing = [(a, b) for a in range(m) for b in range(a + 1, m) if not math.isfinite(repaired.cost_matrix[a, b])]
        record.update(
            disconnected_pairs=len(missing),
            disconnected_no_way=sum(1 for a, b in missing if not grid.joined[a, b]),
            disconnected_repair_failed=sum(1 for a, b in missing if grid.joined[a, b]),
            regrowth_pairs=len(report.regrowth_pairs),
            regrowth_reconnected=len(report.regrowth_reconnected),
            regrowth_iterations=report.regrowth_iterations,
            regrowth_s=report.regrowth_time_s,
            orphans_left=report.orphans_left,
        )
        record.update(
            global_repair_s=global_s,
            repair_only_s=report.time_s,
            invalidated_nodes=report.invalidated_nodes,
            orphans=report.orphans,
            reconnected_orphans=report.reconnected_orphans,
            removed_nodes=report.removed_nodes,
            dropped_connections=report.dropped_connections,
            invalid_pairs=len(report.invalid_pairs),
            checked_edges=report.checked_edges,
            pairs_connected=repaired.pairs_connected,
            mean_pair_cost=repaired.mean_pair_cost(),
            invalid_paths=count_invalid_paths(
                world.low, world.high, all_obstacles, world.robot_radius, repaired.paths, spacing
            ),
            invariant_violations=violations,
            nodes=planner.forest.node_count,
        )
        record.update(
            _fresh(problem, 7919 * (item["seed"] + 1) + k, n_max, global_s, repaired, item["fresh_cap_s"], item)
        )
        out["events"].append(record)
        if on_event is not None:
            on_event(out)
        if item.get("partial_path"):  # a worker process: its events so far, for a run cut short
            _write_json(Path(item["partial_path"]), out)
        # planning continues between events (anytime), as in a run
        _solve(planner, item["between_s"], clock)
    out["complete"] = True
    return out


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data) + "\n", encoding="utf-8")
    tmp.replace(path)


def _partial_path(json_out: str, item: dict[str, Any]) -> str:
    return str(Path(json_out + ".partial") / f"{item['world']}_seed{item['seed']}.json")


def _partials(json_out: str | None, items: list[dict[str, Any]], done: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The events so far of the items still running in worker processes (their partial files)."""
    if not json_out:
        return []
    finished = {(r["world"], r["seed"]) for r in done}
    out = []
    for item in items:
        path = Path(_partial_path(json_out, item))
        if (item["world"], item["seed"]) not in finished and path.exists():
            try:
                out.append(json.loads(path.read_text(encoding="utf-8")))
            except json.JSONDecodeError:  # pragma: no cover - replaced atomically, never half-written
                continue
    return out


def _pct(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    events = [e for r in runs for e in r.get("events", [])]
    local = [e["local_correction_s"] for e in events if "local_correction_s" in e]
    repair = [e["global_repair_s"] for e in events]
    fresh_t = [e["fresh_time_to_same_cost_s"] for e in events]
    repair_ratio = [
        e["global_repair_s"] / e["fresh_time_to_same_cost_s"] for e in events if e["fresh_time_to_same_cost_s"] > 0
    ]
    cost_ratio = [
        e["repaired_over_fresh_cost_at_equal_time"]
        for e in events
        if e["repaired_over_fresh_cost_at_equal_time"] is not None
    ]
    with_robot = [e for e in events if "local_status" in e]
    return {
        "events": len(events),
        "local_correction_s": {"median": _pct(local, 50), "p95": _pct(local, 95), "n": len(local)},
        "local_correction_found_path": sum(1 for e in with_robot if e["local_status"] == "EXACT_SOLUTION"),
        "local_correction_no_way": sum(1 for e in with_robot if not e["local_way_exists"]),
        "local_correction_failed_with_way": sum(
            1 for e in with_robot if e["local_way_exists"] and e["local_status"] != "EXACT_SOLUTION"
        ),
        "local_correction_grown": sum(1 for e in with_robot if e["local_grown_nodes"] > 0),
        "global_repair_s": {"median": _pct(repair, 50), "p95": _pct(repair, 95)},
        "fresh_time_to_same_cost_s": {
            "median": _pct(fresh_t, 50),
            "capped_events": sum(1 for e in events if not e["fresh_reached_same_cost"]),
        },
        "global_repair_over_fresh_time_to_same_cost": {"median": _pct(repair_ratio, 50)},
        "repaired_over_fresh_cost_at_equal_time": {
            "median": _pct(cost_ratio, 50),
            "comparable_events": len(cost_ratio),
            "fresh_connected_none_events": sum(1 for e in events if e["equal_time_common_pairs"] == 0),
        },
        "invalid_paths": sum(e["invalid_paths"] + e.get("local_invalid", 0) for e in events),
        "invariant_violations": sum(len(e["invariant_violations"]) for e in events),
        "pairs_disconnected_after_repair": sum(1 for e in events if e["disconnected_pairs"] > 0),
        "disconnected_pairs": {
            "total": sum(e["disconnected_pairs"] for e in events),
            "no_way_exists": sum(e["disconnected_no_way"] for e in events),
            "repair_failed": sum(e["disconnected_repair_failed"] for e in events),
            "events_with_repair_failure": sum(1 for e in events if e["disconnected_repair_failed"] > 0),
        },
        "regrowth_s": {
            "median": _pct([e["regrowth_s"] for e in events], 50),
            "p95": _pct([e["regrowth_s"] for e in events], 95),
        },
        "per_event": [{"world": r["world"], "seed": r["seed"], **e} for r in runs for e in r.get("events", [])],
        "items": [{k: v for k, v in r.items() if k != "events"} for r in runs],
    }


def targets(s: dict[str, Any]) -> dict[str, Any]:
    def le(value: float | None, bound: float) -> bool | None:
        return None if value is None else value <= bound  # None: not measurable in this run

    return {
        "local_correction_median_le_50ms": le(s["local_correction_s"]["median"], 0.05),
        "local_correction_p95_le_180ms": le(s["local_correction_s"]["p95"], 0.18),
        "global_repair_le_0.3x_fresh_time_to_same_cost": le(
            s["global_repair_over_fresh_time_to_same_cost"]["median"], 0.3
        ),
        "repaired_cost_le_1.03x_fresh_at_equal_time": le(s["repaired_over_fresh_cost_at_equal_time"]["median"], 1.03),
        "zero_invalid_paths": s["invalid_paths"] == 0,
        "zero_invariant_violations": s["invariant_violations"] == 0,
        "no_repair_failure_where_a_way_exists": s["disconnected_pairs"]["repair_failed"] == 0,
        "no_local_correction_failure_where_a_way_exists": s["local_correction_failed_with_way"] == 0,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="20 events: 2 worlds x 2 seeds x 5 events")
    parser.add_argument("--json", dest="json_out", default=None, help="write the report here")
    parser.add_argument("--worlds", nargs="+", default=None, help=f"thesis worlds (default {' '.join(WORLDS)})")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per world (default 5, quick 2)")
    parser.add_argument("--events", type=int, default=None, help="events per item (default 10, quick 5)")
    parser.add_argument("--settle", type=float, default=5.0, help="seconds of pruned planning after connection")
    parser.add_argument("--between", type=float, default=1.0, help="seconds of planning between events")
    parser.add_argument("--connect-cap", type=float, default=120.0, help="seconds to connect every pair")
    parser.add_argument("--fresh-cap", type=float, default=60.0, help="seconds cap of a fresh run")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    parser.add_argument("--grid-cells", type=int, default=800, help="cells of the dense-grid way check")
    parser.add_argument(
        "--baseline-repair",
        action="store_true",
        help="the repair before issue 12's work: " + ", ".join(f"{k}={v}" for k, v in BASELINE_REPAIR.items()),
    )
    parser.add_argument(
        "--clock",
        choices=sorted(CLOCKS),
        default="cpu",
        help="clock of every budget and measured time: cpu (this process's CPU time, default) or wall",
    )
    parser.add_argument("--serial", action="store_true", help="run in this process")
    parser.add_argument(
        "--assemble",
        action="store_true",
        help="only rewrite --json from the finished items and the partial files of a run that was stopped",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    from robots.parallel import EngineOptions, iter_items

    logging.basicConfig(level=logging.WARNING)
    worlds = args.worlds or list(QUICK_WORLDS if args.quick else WORLDS)
    seeds = args.seeds if args.seeds is not None else (2 if args.quick else 5)
    per_item = args.events if args.events is not None else (5 if args.quick else 10)
    items = [
        {
            "world": w,
            "seed": s,
            "events": per_item,
            "settle_s": args.settle,
            "between_s": args.between,
            "connect_cap_s": args.connect_cap,
            "fresh_cap_s": args.fresh_cap if not args.quick else min(args.fresh_cap, 30.0),
            "grid_cells": args.grid_cells,
            "overrides": dict(BASELINE_REPAIR) if args.baseline_repair else {},
            "clock": args.clock,
        }
        for s in range(seeds)
        for w in worlds
    ]
    engine = EngineOptions(
        workers=args.workers, serial=args.serial, progress=False if args.quiet else None, description="items"
    )
    started = time.perf_counter()
    runs: list[dict[str, Any]] = []
    report: dict[str, Any] = {}

    if args.json_out:
        Path(args.json_out + ".partial").mkdir(parents=True, exist_ok=True)
        for item in items:
            item["partial_path"] = _partial_path(args.json_out, item)
    previous: dict[str, Any] = {}
    if args.assemble:
        if not args.json_out:
            parser.error("--assemble needs --json")
        previous = json.loads(Path(args.json_out).read_text(encoding="utf-8"))
        # the finished items (their events are in per_event); the others come from their partial files
        runs = [dict(r, events=[]) for r in previous.get("items", []) if r.get("complete")]
        for r in runs:
            r["events"] = [
                {k: v for k, v in e.items() if k not in ("world", "seed")}
                for e in previous["per_event"]
                if e["world"] == r["world"] and e["seed"] == r["seed"]
            ]

    def write(done: list[dict[str, Any]], partial: dict[str, Any] | None = None) -> dict[str, Any]:
        running = [partial] if partial is not None else _partials(args.json_out, items, done)
        current = done + running
        out = summarise(current)
        out.update(
            quick=args.quick,
            clock=args.clock,
            items_done=len(done),
            items_planned=len(items),
            items_in_progress=[{"world": r["world"], "seed": r["seed"], "events": len(r["events"])} for r in running],
            wall_s=(time.perf_counter() - started) if not args.assemble else previous.get("wall_s"),
            cpu_s=time.process_time() if not args.assemble else previous.get("cpu_s"),
            assembled=bool(args.assemble),
            machine="2 cores shared with other processes",
            baseline_repair=args.baseline_repair,
            errors=[r for r in done if "error" in r],
        )
        out["targets"] = targets(out)
        if args.json_out:
            _write_json(Path(args.json_out), out)
        return out

    if args.assemble:
        report = write(runs)
        print(json.dumps({k: v for k, v in report.items() if k not in ("per_event", "items")}, indent=1, default=str))
        return 0

    # serial: the JSON after every event as well (a run stopped at a deadline keeps its events)
    func = functools.partial(run_item, on_event=lambda partial: write(runs, partial)) if args.serial else run_item
    for _, run in iter_items(func, items, engine):
        runs.append(run)
        report = write(runs)
    brief = {k: v for k, v in report.items() if k not in ("per_event", "items")}
    print(json.dumps(brief, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
