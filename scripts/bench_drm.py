"""Benchmark dynamic roadmaps (DRM) against OMPL's RRT-Connect from scratch and a PRM grown once.

One table cell (robots.arm.pick_place), one roadmap built offline (build time and memory
reported), then the same random start/goal pairs (tool inside the task workspace) with the same
random box obstacles answered by

- ``drm``: roadmap update + start/goal insertion + A* + shortcutting + dense check + TOPP-RA;
- ``rrtconnect``: OMPL's RRT-Connect from scratch, simplified by OMPL's PathSimplifier in the
  rest of its budget (``--budget`` s in all), then the same TOPP-RA;
- ``prm``: OMPL's PRM grown once for the static cell (``--prm-grow`` s, not counted), each query
  solved with the current obstacles (its stored edges are not re-checked: a path through an
  obstacle fails the check below), simplified and parameterised like RRT-Connect.

All methods share the collision checker (coal through pinocchio, 0.02 rad edge resolution), the
budget and the success rule: an exact path whose polyline passes an independent 0.01 rad check
against the cell and the obstacles, and whose timed trajectory passes it too.  Then the
pick-and-place runs (``--runs`` seeds): reaction times (camera cycle excluded and reported
separately), collisions, completion times.  Query times are wall-clock (``*_ms``) and the
process's CPU time (``*_cpu_ms``: on a machine shared with other jobs the wall time stretches, the
CPU time much less; every method's budget is still wall time, as OMPL's termination conditions
are); the pick-and-place charges its computations in CPU time (``PickPlaceOptions.clock``).
Quote ratios from one run.
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import logging
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

faulthandler.enable()

PROFILE_LESSON = (
    "Session 6 (cProfile of 12 UR5 queries, 1000-node roadmap): 64 % of the query time went to sampling "
    "TOPP-RA's spline and checking the samples; sampled at the acceptance check's 0.01 rad the same queries "
    "took 1.14 s instead of 3.06 s; the voxel update's CSR lookup went from ~15 ms to 0.5 ms CPU with a bitmap. "
    "Session 7: the queries that fell back had start and goal in different components of the valid roadmap, and "
    "not because of the boxes: the UR5 roadmap was split without any obstacle (23 components at 3000 nodes, two "
    "of 249 and 92 nodes with the shoulder over the top), so the build now joins its static components by "
    "RRT-Connect motions (robots.arm.roadmap_connect), and a query whose sides are apart bridges them online "
    "(straight connections, then an RRT-Connect rooted at every node of both sides) before the fallback. "
    "In a hard query the Python A* ran 7 times (~8 ms each; once per blocked lazy connection): it is skipped "
    "when cached component labels show the sides apart, and after two blocked connections the rest are checked "
    "in one batch. Tried and dropped: a dense check restricted to edges within one voxel of the obstacles (the "
    "extra voxel lookup cost the easy queries more than it saved). "
    "Session 9 (cProfile of the 30 UR5 queries, s9_drm_query_profile.py): the first query paid 0.4 s CPU loading "
    "the Numba edge-sampling kernel (now loaded at DRM setup); the rest is collision checking (all_valid / "
    "is_valid_batch: the dense 0.005 rad checks of shortcuts, roadmap edges and the TOPP-RA spline) in the "
    "queries with long paths (40-120 ms CPU), the bridging RRT-Connect in the 3 bridged ones, and RRT-Connect's "
    "1 s wall budget in the one fallback (357 ms CPU on the loaded machine). In the pick-and-place the KR6's "
    "per-size box checkers (~40 ms each with their broadphase pool) were 0.7 s of every simulated second: one "
    "checker per kind is now resized in place (~0.1 ms), and the unused TOPP-RA of each re-plan is skipped"
)


def _progress(total: int, desc: str, quiet: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, disable=quiet or not sys.stderr.isatty(), file=sys.stderr)


def _random_box(rng: np.random.Generator, low: np.ndarray, high: np.ndarray, index: int) -> Any:
    from robots.world import Box, Obstacle, pose_from_xyz_rpy

    side = rng.uniform(0.08, 0.2, 3)
    centre = rng.uniform(low, high)
    return Obstacle(f"obstacle_{index}", Box(tuple(side / 2)), pose_from_xyz_rpy(tuple(centre)))


def _make_queries(scene: Any, count: int, seed: int) -> list[dict[str, Any]]:
    """Start/goal pairs in the task workspace, valid with their 1-2 random boxes."""
    from robots.arm.collision import ArmCollisionChecker
    from robots.arm.roadmap import RoadmapOptions, sample_task_configurations

    rng = np.random.default_rng(seed)
    cell = scene.cell
    opts = RoadmapOptions(nodes=2, workspace_low=scene.workspace_low, workspace_high=scene.workspace_high)
    low, high = np.asarray(scene.workspace_low), np.asarray(scene.workspace_high)
    queries: list[dict[str, Any]] = []
    while len(queries) < count:
        pair, _ = sample_task_configurations(cell, 2, opts, rng)
        boxes = [_random_box(rng, low, high, k) for k in range(int(rng.integers(1, 3)))]
        checker = ArmCollisionChecker(cell.arm, (*cell.obstacles, *boxes))
        if np.all(checker.is_valid_batch(pair)) and np.linalg.norm(pair[0] - pair[1]) > 0.5:
            queries.append({"start": pair[0], "goal": pair[1], "boxes": boxes})
    return queries


def _independent_ok(cell: Any, boxes: list[Any], path: np.ndarray, trajectory: Any) -> bool:
    from ompl_ext.validity import check_edges
    from robots.arm.collision import ArmCollisionChecker

    checker = ArmCollisionChecker(cell.arm, (*cell.obstacles, *boxes))
    if not bool(np.all(check_edges(checker, path[:-1], path[1:], 0.01))):
        return False
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    Q = trajectory.sample(np.linspace(0.0, trajectory.duration, max(2, math.ceil(length / 0.01))))[0]
    return bool(np.all(checker.is_valid_batch(Q)))


def _ompl_query(planner: Any, si: Any, start: np.ndarray, goal: np.ndarray, budget: float) -> np.ndarray | None:
    from ompl_ext.ompl_planners import solve_simplified

    return solve_simplified(planner, si, start, goal, budget)


def _stats(times: list[float], ok: list[bool], exec_times: list[float | None], cpu: list[float]) -> dict[str, Any]:
    t = np.asarray(times) * 1000.0
    c = np.asarray(cpu) * 1000.0
    ex = [e for e, good in zip(exec_times, ok, strict=True) if good and e is not None]
    return {
        "median_ms": float(np.median(t)) if t.size else None,
        "p95_ms": float(np.percentile(t, 95)) if t.size else None,
        "median_cpu_ms": float(np.median(c)) if c.size else None,
        "p95_cpu_ms": float(np.percentile(c, 95)) if c.size else None,
        "success_rate": float(np.mean(ok)) if ok else None,
        "median_execution_time_s": float(np.median(ex)) if ex else None,
        "solved": int(np.sum(ok)),
    }


def _partial(args: argparse.Namespace, data: dict[str, Any]) -> None:
    if args.json is not None:
        args.json.write_text(json.dumps(data, indent=2) + "\n")


def run(args: argparse.Namespace) -> dict[str, Any]:
    from ompl import geometric as og

    from ompl_ext.arm import make_arm_space_information
    from ompl_ext.switchable import SwitchableChecker
    from planners.drm import BREAKDOWN_KEYS, DRM, DrmOptions
    from planners.drm_postprocess import parameterise_path
    from robots.arm.collision import ArmCollisionChecker, CollisionOptions
    from robots.arm.pick_place import load_pick_place_scene
    from robots.arm.roadmap import RoadmapOptions, build_roadmap
    from robots.parallel import EngineOptions

    scene = load_pick_place_scene(args.robot, seed=0)
    cell, arm = scene.cell, scene.cell.arm
    options = RoadmapOptions(
        nodes=args.nodes,
        voxel_size=args.voxel,
        neighbours=args.neighbours,
        workspace_low=scene.workspace_low,
        workspace_high=scene.workspace_high,
        seed=args.seed,
    )
    t0 = time.perf_counter()
    if args.roadmap is not None and args.roadmap.is_file():
        from robots.arm.roadmap_store import load_roadmap

        roadmap = load_roadmap(args.roadmap, arm, cell.obstacles, cell.name)  # build stats from its metadata
    else:
        engine = EngineOptions(workers=args.workers, progress=not args.quiet, description="DRM build")
        roadmap = build_roadmap(cell, options, engine, args.robot)
        if args.roadmap is not None:
            from robots.arm.roadmap_store import save_roadmap

            save_roadmap(roadmap, args.roadmap)
    build_wall = time.perf_counter() - t0
    stats = roadmap.metadata["stats"]
    logging.info("roadmap: %s", {k: v for k, v in stats.items() if k != "mapping_measured"})

    if args.pick_place_only:
        head: dict[str, Any] = {
            "robot": args.robot,
            "nodes": len(roadmap.nodes),
            "edges": len(roadmap.edges),
            "voxel_m": float(roadmap.grid.size),
            "build_time_s": float(stats["build_time_s"]),
            "roadmap_bytes": int(stats["roadmap_bytes"]),
            "queries": 0,
            "methods": None,
            "note": "--pick-place-only: no query comparison in this run",
            "machine": {"python": platform.python_version(), "cores": __import__("os").cpu_count(), "shared": True},
        }
        return {**head, "pick_place": _pick_place_runs(args, roadmap, head)}

    queries = _make_queries(scene, args.queries, args.seed + 1)
    switch = SwitchableChecker(cell.checker)
    si = make_arm_space_information(arm, switch)
    res = 0.02
    vel, acc = tuple(arm.velocity_limits), tuple(arm.acceleration_limits)
    drm = DRM(si, roadmap, DrmOptions(velocity_limits=vel, acceleration_limits=acc, fallback_time=args.budget))
    prm = og.PRM(si)
    from ompl import base as ob

    from ompl_ext.spaces import array_to_state

    # grow the PRM once on the static cell (not counted in query times)
    dummy = ob.ProblemDefinition(si)
    s0, g0 = array_to_state(si, queries[0]["start"]), array_to_state(si, queries[0]["goal"])
    dummy.setStartAndGoalStates(s0, g0)
    prm.setProblemDefinition(dummy)
    prm.setup()
    prm.growRoadmap(args.prm_grow)
    prm_milestones = int(prm.milestoneCount())

    records: dict[str, dict[str, list[Any]]] = {
        m: {"t": [], "ok": [], "ex": [], "cpu": []} for m in ("drm", "rrtconnect", "prm")
    }
    breakdown: dict[str, list[float]] = {k: [] for k in (*BREAKDOWN_KEYS, "check")}
    fallbacks = bridged = 0
    bar = _progress(len(queries), "queries", args.quiet)
    for q in queries:
        full = ArmCollisionChecker(arm, (*cell.obstacles, *q["boxes"]))
        dyn = ArmCollisionChecker(arm, q["boxes"], CollisionOptions(self_collision=False))
        for checker in (full, dyn):  # build the broadphase pools before any timing
            checker.is_valid_batch(np.repeat(q["start"][None], 2, axis=0))
        switch.switch(full)
        # DRM
        c0 = time.process_time()
        drm.set_obstacles(q["boxes"], dynamic_checker=dyn)
        result = drm.query(q["start"], q["goal"])
        records["drm"]["cpu"].append(time.process_time() - c0)
        ok = result.ok and _independent_ok(cell, q["boxes"], result.path, result.trajectory)
        records["drm"]["t"].append(result.query_time_s)
        records["drm"]["ok"].append(ok)
        records["drm"]["ex"].append(result.execution_time_s)
        fallbacks += int(result.fallback)
        bridged += int(result.bridges > 0)
        for key in breakdown:
            breakdown[key].append(result.breakdown_s.get(key, 0.0))
        # RRT-Connect from scratch and the PRM grown once: same budget, post-processing, check
        for name in ("rrtconnect", "prm"):
            planner = og.RRTConnect(si) if name == "rrtconnect" else prm
            if name == "rrtconnect":
                planner.setup()
            t0, c0 = time.perf_counter(), time.process_time()
            path = _ompl_query(planner, si, q["start"], q["goal"], args.budget)
            traj = None
            if path is not None:
                traj = parameterise_path(path, full, res, vel, acc)
            elapsed = time.perf_counter() - t0
            records[name]["cpu"].append(time.process_time() - c0)
            if name == "prm":
                prm.clearQuery()
            good = path is not None and _independent_ok(cell, q["boxes"], path, traj)
            records[name]["t"].append(elapsed)
            records[name]["ok"].append(good)
            records[name]["ex"].append(None if traj is None else float(traj.duration))
        bar.update(1)
        if args.json is not None:  # the queries so far (a run that cannot finish still reports)
            so_far = {name: _stats(r["t"], r["ok"], r["ex"], r["cpu"]) for name, r in records.items()}
            _partial(args, {"robot": args.robot, "queries_done": len(records["drm"]["t"]), "methods": so_far})
    bar.close()

    methods = {name: _stats(r["t"], r["ok"], r["ex"], r["cpu"]) for name, r in records.items()}
    rrt_ok = np.asarray(records["rrtconnect"]["ok"])
    drm_ok = np.asarray(records["drm"]["ok"])
    both = rrt_ok & drm_ok
    ratios = [
        d / r
        for d, r, good in zip(records["drm"]["ex"], records["rrtconnect"]["ex"], both, strict=True)
        if good and d and r
    ]
    methods["drm"]["fallbacks"] = fallbacks
    methods["drm"]["bridged_queries"] = bridged
    comparison = {
        "drm_success_on_rrtconnect_solved": float(drm_ok[rrt_ok].mean()) if rrt_ok.any() else None,
        "median_execution_ratio_drm_over_rrtconnect": float(np.median(ratios)) if ratios else None,
        "median_query_time_ratio_rrtconnect_over_drm": (
            methods["rrtconnect"]["median_ms"] / methods["drm"]["median_ms"] if methods["drm"]["median_ms"] else None
        ),
        "median_cpu_time_ratio_rrtconnect_over_drm": (
            methods["rrtconnect"]["median_cpu_ms"] / methods["drm"]["median_cpu_ms"]
            if methods["drm"]["median_cpu_ms"]
            else None
        ),
    }

    med = {k: float(np.median(v) * 1000.0) for k, v in breakdown.items()}
    p95 = {k: float(np.percentile(v, 95) * 1000.0) for k, v in breakdown.items()}
    profile_note = (
        f"median query: {max(med, key=med.__getitem__)} dominates ({max(med.values()):.1f} ms); "
        f"p95: {max(p95, key=p95.__getitem__)} ({max(p95.values()):.1f} ms); "
        f"{fallbacks}/{len(queries)} queries fell back to RRT-Connect (the valid roadmap had no path: "
        "its search time is the fallback's)"
    )
    head = {
        "robot": args.robot,
        "nodes": len(roadmap.nodes),
        "edges": len(roadmap.edges),
        "voxel_m": float(roadmap.grid.size),
        "voxels": int(roadmap.grid.count),
        "build_time_s": float(stats["build_time_s"]),
        "build_wall_s": build_wall,
        "build_breakdown_s": {k: stats[k] for k in ("sample_s", "edges_s", "mapping_s")},
        "mapping": stats["mapping"],
        "mapping_measured": stats["mapping_measured"],
        "roadmap_bytes": int(stats["roadmap_bytes"]),
        "peak_rss_bytes": int(stats["peak_rss_bytes"]),
        "build_workers": int(stats["workers"]),
        "queries": len(queries),
        "budget_s": args.budget,
        "prm_milestones": prm_milestones,
        "methods": methods,
        "comparison": comparison,
        "breakdown_ms": med,
        "breakdown_p95_ms": p95,
        "profile_note": profile_note,
        "profile_lesson": PROFILE_LESSON,
        "machine": {"python": platform.python_version(), "cores": __import__("os").cpu_count(), "shared": True},
    }
    _partial(args, {**head, "pick_place": {"runs": 0, "partial": True}})
    return {**head, "pick_place": _pick_place_runs(args, roadmap, head)}


def _pick_place_runs(args: argparse.Namespace, roadmap: Any, head: dict[str, Any]) -> dict[str, Any]:
    """The seeded pick-and-place runs (seeds 0..runs-1), partial results every 10 runs."""
    from robots.arm.pick_place import load_pick_place_scene
    from tasks.drm_pick_place import PickPlaceOptions, run_pick_place

    reactions: list[float] = []
    compute: list[float] = []
    completions: list[float] = []
    collisions = runs_with_collisions = stopped_collisions = replans = escapes = unescaped = late_starts = 0
    pending_collisions = late_collisions = late_searches = late_taken = 0
    per_run: list[dict[str, Any]] = []
    statuses: dict[str, int] = {}
    collision_seeds: list[int] = []
    unfinished_seeds: list[int] = []
    pp_options = PickPlaceOptions(camera_period=args.camera)

    def _pp(done: int) -> dict[str, Any]:
        return {
            "runs": done,
            "statuses": dict(statuses),
            "replans": replans,
            "median_reaction_ms": float(np.median(reactions)) if reactions else None,
            "p95_reaction_ms": float(np.percentile(reactions, 95)) if reactions else None,
            "median_compute_ms": float(np.median(compute)) if compute else None,
            "camera_cycle_ms": 1000.0 * args.camera,
            "collisions": collisions,
            "collisions_while_stopped": stopped_collisions,
            "escapes": escapes,
            "unescaped_cycles": unescaped,
            "late_starts": late_starts,
            "late_searches": late_searches,
            "late_taken": late_taken,
            "late_start_policy": pp_options.late_start,
            "collisions_while_pending": pending_collisions,
            "collisions_on_late_paths": late_collisions,
            "delay_aware": pp_options.delay_aware,
            "runs_with_collisions": runs_with_collisions,
            "collision_seeds": list(collision_seeds),
            "unfinished_seeds": list(unfinished_seeds),
            "median_completion_s": float(np.median(completions)) if completions else None,
            "box_speed_m_s": args.box_speed,
            "per_run": list(per_run),
        }

    seeds = list(range(args.runs)) if args.seeds is None else args.seeds
    bar = _progress(len(seeds), "pick-and-place", args.quiet)
    for done, seed in enumerate(seeds, start=1):
        pp_scene = load_pick_place_scene(args.robot, seed=seed, box_speed=args.box_speed)
        out = run_pick_place(pp_scene, roadmap, pp_options)
        reactions.extend(out.reaction_ms)
        compute.extend(out.compute_ms)
        collisions += out.collisions
        stopped_collisions += out.collisions_while_stopped
        runs_with_collisions += int(out.collisions > 0)
        if out.collisions:
            collision_seeds.append(seed)
        if out.status != "done":
            unfinished_seeds.append(seed)
        replans += out.replans
        escapes += out.escapes
        unescaped += out.unescaped
        late_starts += out.late_starts
        late_searches += out.late_searches
        late_taken += out.late_taken
        pending_collisions += out.collisions_while_pending
        late_collisions += out.collisions_on_late_paths
        per_run.append(
            {
                "seed": seed,
                "status": out.status,
                "collisions": out.collisions,
                "replans": out.replans,
                "late_starts": out.late_starts,
                "late_searches": out.late_searches,
                "late_taken": out.late_taken,
                "collisions_while_pending": out.collisions_while_pending,
                "completion_time_s": out.completion_time_s,
            }
        )
        statuses[out.status] = statuses.get(out.status, 0) + 1
        if out.status == "done":
            completions.append(out.completion_time_s)
        bar.update(1)
        if done % max(1, args.partial_every) == 0:
            _partial(args, {**head, "pick_place": _pp(done)})
    bar.close()
    return _pp(len(seeds))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robot", default="ur5", help="ur5 or kr6 (default ur5)")
    ap.add_argument("--nodes", type=int, default=1000)
    ap.add_argument("--voxel", type=float, default=0.06, help="voxel side (m)")
    ap.add_argument("--neighbours", type=int, default=10)
    ap.add_argument("--queries", type=int, default=100)
    ap.add_argument("--runs", type=int, default=100, help="pick-and-place runs (seeds 0..runs-1)")
    ap.add_argument("--seeds", type=lambda text: [int(s) for s in text.split(",")], help="pick-and-place seeds: 30,34")
    ap.add_argument("--budget", type=float, default=1.0, help="per-query budget of every method (s)")
    ap.add_argument("--prm-grow", type=float, default=10.0, help="PRM growth on the static cell (s)")
    ap.add_argument("--camera", type=float, default=0.045, help="camera cycle (s)")
    ap.add_argument("--box-speed", type=float, default=0.3, help="pick-and-place box speed (m/s)")
    ap.add_argument("--workers", type=int, default=None, help="build processes (default: one per core)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--roadmap", type=Path, default=None, help="reuse this roadmap file, or save the one built there")
    ap.add_argument("--quick", action="store_true", help="tiny roadmap, 10 queries, 3 runs")
    ap.add_argument("--pick-place-only", action="store_true", help="skip the query comparison")
    ap.add_argument("--partial-every", type=int, default=10, help="write the JSON so far every N pick-place runs")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    args = ap.parse_args()
    if args.quick:
        args.nodes, args.voxel, args.queries, args.runs, args.prm_grow = 200, 0.1, 10, 3, 2.0
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO, format="%(levelname)s %(message)s")
    from ompl_ext.logs import set_ompl_log_level

    set_ompl_log_level("error")
    out = run(args)
    text = json.dumps(out, indent=2)
    if args.json is not None:
        args.json.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.stdout.flush()
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    import os

    os._exit(code)
