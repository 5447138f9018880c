"""Benchmark d-Cluster-RTSP (thesis 7.4.2): execution while an unknown obstacle flies through the cell.

Scenarios: ``drone`` (the thesis' setup, Fig. 7.7: the KR6 of cell A visiting task points on
planes at 50 % of its rated limits, a quadrotor-sized box, 0.3 x 0.3 x 0.1 m at 0.25 m/s, on a
seeded random walk in front of it) and ``erica`` (the ERICA pipe cell, shared data: a ball
flying in from the side, across the pipes and out; skipped with a note when the data is absent);
``control`` (not in the default set) is the drone's cell with the obstacle parked 30 m away: the
comparison's own check (d-Cluster-RTSP then executes Cluster-RTSP's plan unchanged, every ratio
should be 1 up to the OMPL planners' random draws).

Per run (seed): every event's kind and wall duration; points visited of the points reachable at
the end; collisions of the executed states with the obstacle's TRUE pose; simulated execution
time; total re-planning time; pre-execution time over Cluster-RTSP's full planning time (the same
points and seed, obstacle unknown); and the thesis's comparison: when the visits pass 20 / 50 /
80 % of the points with IK solutions, the remaining points planned from scratch by Cluster-RTSP
(from the arm's configuration then, the obstacle frozen at its pose then, motions planned and
timed) against d-Cluster-RTSP for the same points (return home excluded on both sides), by three
definitions:

* ``plan_ratio``, the thesis's own (7.4.2.2, Fig. 7.9: "snapshots" of the task and of the latest
  partial plan, solved as static problems): d-Cluster-RTSP's plan at that moment reused for those
  points, configurations the frozen obstacle blocks reassigned (Algorithm 6), its motions planned
  and timed with the same motion options in the same frozen world, over the scratch plan's
  trajectory durations;
* ``ratio``, execution only: the simulated time d-Cluster-RTSP took (its span minus the time the
  arm idled waiting for a sub-task's plan; escapes, halts, the holds for re-plans before a new
  motion and waits for a blocked point count as execution)
  over the scratch plan executed at the same control period (each segment whole periods, as the
  executor runs it: ``scratch_executed_s``; ``scratch_execution_s`` is the raw sum of durations);
  ``dynamic_breakdown_s`` splits that span by activity (:data:`tasks.rtsp.dynamic_result.ACTIVITIES`)
  and ``motion_ratio`` keeps only the segments followed to their end (the executed paths against
  the scratch plan's, without halts, stops, escapes and holds);
* ``ratio_with_idle``: the whole span over the scratch plan's wall planning time plus its
  trajectory durations.

Infeasible scenarios are not run (:mod:`tasks.rtsp.dynamic_feasibility`: an obstacle touching
the arm at home in its first 0.1 s, or an instant of its path at which none of 300 sampled arm
postures is clear of it): each rejected seed is recorded in ``rejected`` with its reason and the
scenario's next spare seed (above the requested ones) takes its slot, so every scenario keeps
its run count (``settings.seeds_run``).  ``--clock cpu`` times the computations (the holds for
plans and re-plans, the events, Cluster-RTSP's planning on both sides) by this process's CPU
time instead of the wall clock.  A hold for a re-plan before a new motion (``replan_wait``) is
execution time in ``ratio`` (session 9); only the waits for a sub-task's plan (``idle``) are not.

``--scratch-repeat`` plans every scratch problem a second time (``scratch_repeat_ratio``: the
spread of Cluster-RTSP against itself on the same problem, the floor of the ratios above).

    python scripts/bench_dynamic_rtsp.py --quick --json /tmp/dyn.json
"""

from __future__ import annotations

import argparse
import faulthandler
import logging
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_output_path, write_json_atomic

PROGRESS_POINTS = (0.2, 0.5, 0.8)


def _drone_scenario(seed: int) -> Any:
    from tasks.rtsp.dynamic_scenario import scenario_from_dict

    return scenario_from_dict(
        {
            "obstacle": {
                "model": "random_walk",
                "shape": {"type": "box", "size": [0.3, 0.3, 0.1]},
                "speed": 0.25,
                "region": {"low": [0.5, -0.6, 0.05], "high": [1.0, 0.6, 0.9]},
                "seed": seed,
                "duration_s": 900.0,
            },
            "sensing_period_s": 0.05,
        },
        "drone",
    )


def _control_scenario() -> Any:
    """The comparison's own check: the drone scenario's cell with the obstacle parked 30 m away
    (it never comes near the arm, so d-Cluster-RTSP executes Cluster-RTSP's plan unchanged and
    every ratio should be 1 up to the planners' random draws and the 8 ms control steps)."""
    from tasks.rtsp.dynamic_scenario import scenario_from_dict

    return scenario_from_dict(
        {
            "obstacle": {
                "model": "scripted",
                "shape": {"type": "box", "size": [0.3, 0.3, 0.1]},
                "speed": 0.25,
                "waypoints": [[30.0, 0.0, 0.5], [30.0, 0.5, 0.5]],
            },
            "sensing_period_s": 0.05,
        },
        "control-far",
    )


def _entering_scenario(cell: Any, seed: int) -> Any:
    """A ball crossing in front of the task points: in from one side, out at the other."""
    from tasks.rtsp.dynamic_scenario import scenario_from_dict

    rng = np.random.default_rng(seed)
    center = cell.points.mean(0)
    normal = cell.normals.mean(0)
    normal = normal / max(float(np.linalg.norm(normal)), 1e-9)
    side = np.cross(normal, [0.0, 0.0, 1.0])
    side = side / max(float(np.linalg.norm(side)), 1e-9)
    mid = center + normal * (0.15 + 0.1 * rng.random()) + np.array([0.0, 0.0, 0.1 * rng.normal()])
    waypoints = [(mid - 1.5 * side).tolist(), mid.tolist(), (mid + 1.5 * side).tolist()]
    return scenario_from_dict(
        {
            "obstacle": {
                "model": "scripted",
                "shape": {"type": "sphere", "radius": 0.1},
                "speed": 0.15,
                "waypoints": waypoints,
            },
            "sensing_period_s": 0.05,
        },
        "erica-entering",
    )


def _snapshot(run: Any) -> dict[str, Any]:
    """d-Cluster-RTSP's plan now: the remaining points in the order it would visit them (each
    remaining sub-task's queue, then its points on the unreachable list, then the rest of that
    list) and their
    assigned configurations (thesis 7.4.2.2: "the latest partial plan")."""
    from tasks.rtsp.dynamic_subtask import PENDING

    # a listed point is retried at the end of its sub-task (if that is still to come), the rest
    # at the end of the task
    order: list[int] = []
    for c in run._remaining_clusters():
        order += [p for p in run.pending.get(c, []) if run.status[p] == PENDING]
        order += [p for p in run.unreachable_now if run.labels[p] == c and p not in order]
    order += [p for p in run.unreachable_now if p not in order]
    return {"visits": len(run.visits), "order": order, "assigned": run.assigned.copy(), "labels": run.labels.copy()}


def _plan_quality(
    cell: Any, run: Any, snapshot: dict[str, Any], remaining: list[int], q_k: Any, checker: Any, motion: Any
) -> dict[str, Any]:
    """The thesis's solution-quality comparison (7.4.2.2, Fig. 7.9): d-Cluster-RTSP's plan at the
    snapshot, reused for the points ``remaining`` and repaired where the frozen obstacle blocks an
    assigned configuration (Algorithm 6 against ``checker``), its motions planned and timed from
    ``q_k`` with the same motion options as the scratch plan; the sum of its trajectory
    durations (None when a configuration or a motion cannot be found)."""
    from tasks.rtsp.motion import SegmentPlanner
    from tasks.rtsp.reassignment import population_centroids, reassign_configurations

    keep = set(remaining)
    order = [p for p in snapshot["order"] if p in keep]
    order += [p for p in remaining if p not in order]
    assigned = snapshot["assigned"][order].copy()
    valid = np.all(np.isfinite(assigned), axis=1)
    valid[valid] = np.asarray(checker.is_valid_batch(assigned[valid]), dtype=bool)
    repaired = int((~valid).sum())
    if repaired:
        ok = np.flatnonzero(valid)
        if ok.size:
            centers, counts = population_centroids(assigned[ok], np.maximum(snapshot["labels"][order][ok], 0))
        else:
            centers, counts = np.asarray(q_k, dtype=np.float64)[None, :], np.ones(1)
        bad = np.flatnonzero(~valid)
        res = reassign_configurations(
            [run.plan.ik_sets[order[i]] for i in bad], checker, centers, counts, run.plan.home, run.plan.weights
        )
        if np.any(res.choice < 0):
            return {"plan_execution_s": None, "plan_repaired": repaired, "plan_failed": "no free configuration"}
        assigned[bad] = res.configurations
    planner = SegmentPlanner(cell.arm, checker, motion)
    here = np.asarray(q_k, dtype=np.float64)
    total = 0.0
    for q in assigned:
        seg = planner.plan(here, q)
        if seg.status == "failed" or not seg.verified:
            return {"plan_execution_s": None, "plan_repaired": repaired, "plan_failed": "motion"}
        total += seg.duration_s
        here = q
    return {"plan_execution_s": total, "plan_repaired": repaired}


def _scratch_remaining(
    cell: Any,
    run: Any,
    result: Any,
    k: int,
    cluster_options: Any,
    snapshot: dict[str, Any] | None = None,
    repeats: bool = False,
    clock: str = "wall",
) -> dict[str, Any] | None:
    """Cluster-RTSP from the arm's configuration at the k-th visit for the points visited after it,
    the obstacle frozen at its pose then; against the simulated time d-Cluster-RTSP took, and
    (with the ``snapshot`` of its plan then) against that plan repaired and timed in the same
    frozen world (:func:`_plan_quality`)."""
    from robots.arm.collision import ArmCollisionChecker
    from robots.arm.executor import executed_duration
    from robots.errors import OmplTampError
    from tasks.rtsp.pipeline import plan_task

    visited = result.visited.tolist()
    remaining = visited[k:]
    if len(remaining) < 2:
        return None
    t_k = float(result.visit_times_s[k - 1])
    q_k = result.visit_configurations[k - 1]
    span = float(result.visit_times_s[-1]) - t_k
    # what that span was spent on (tasks.rtsp.dynamic_result.ACTIVITIES): the segments followed
    # to their end are what the scratch plan's durations compare with; the rest is the reaction
    # to the moving obstacle (halts, stops, escapes, holds, the holds for re-plans before a new
    # motion) and the idle time waiting for a sub-task's plan
    from tasks.rtsp.dynamic_result import ACTIVITIES

    acts = result.visit_activity_s
    breakdown = {a: float(acts[-1, i] - acts[k - 1, i]) for i, a in enumerate(ACTIVITIES)} if acts.size else {}
    # execution only: the span minus the idle waits for a sub-task's plan (the planning the
    # scratch side does before its execution); a hold for a re-plan before a new motion is the
    # obstacle's cost and is charged (session 9; until session 8 every wait was subtracted)
    idle = breakdown.get("idle", 0.0)
    executed = span - idle
    motion_only = breakdown.get("motion_planned", 0.0) + breakdown.get("motion_replanned", 0.0)
    frozen = run.scenario.obstacle
    from dataclasses import replace

    still = replace(frozen, trajectory=None, hidden=False, pose=run._true_pose(t_k))
    checker = ArmCollisionChecker(cell.arm, (*cell.obstacles, still))
    sets = [run.plan.ik_sets[p] for p in remaining]

    def ik(model: Any, chk: Any, points: Any, normals: Any, **_kw: Any) -> list[Any]:
        return [s[np.asarray(chk.is_valid_batch(s), dtype=bool)] if s.shape[0] else s for s in sets]

    now = _clock_fn(clock)
    t0 = now()
    try:
        plan = plan_task(
            cell.arm, checker, run.plan.points[remaining], run.plan.normals[remaining], cluster_options, home=q_k, ik=ik
        )
    except OmplTampError as exc:
        return {"progress_visits": k, "error": str(exc)}
    scratch_planning = now() - t0
    segs = [s for s in plan.segments if s.status != "failed"]
    scratch = float(sum(s.duration_s for s in plan.segments[:-1] if s.status != "failed"))
    # the scratch plan executed at d-Cluster-RTSP's control period (each segment whole periods,
    # as the executor runs it): the time definition of the executed side
    period = run.options.control_period_s
    scratch_executed = float(
        sum(executed_duration(s.duration_s, period) for s in plan.segments[:-1] if s.status != "failed")
    )
    complete = scratch > 0 and plan.points_reached == len(remaining)
    repeat: dict[str, Any] = {}
    if repeats:
        # the same scratch problem planned again (other random draws of the OMPL planners): the
        # spread of Cluster-RTSP against itself, the floor of every ratio here
        again = plan_task(
            cell.arm, checker, run.plan.points[remaining], run.plan.normals[remaining], cluster_options, home=q_k, ik=ik
        )
        second = float(sum(s.duration_s for s in again.segments[:-1] if s.status != "failed"))
        ok = complete and second > 0 and again.points_reached == len(remaining)
        repeat = {"scratch_repeat_execution_s": second, "scratch_repeat_ratio": second / scratch if ok else None}
    quality: dict[str, Any] = {}
    if snapshot is not None:
        quality = _plan_quality(cell, run, snapshot, remaining, q_k, checker, cluster_options.motion)
        pe = quality["plan_execution_s"]
        quality["plan_ratio"] = pe / scratch if complete and pe is not None else None
    return {
        **quality,
        "progress_visits": k,
        "remaining_points": len(remaining),
        "scratch_points": int(plan.points_reached),
        "scratch_execution_s": scratch,
        "dynamic_execution_s": executed,
        "dynamic_idle_s": idle,
        "dynamic_replan_wait_s": breakdown.get("replan_wait", 0.0),
        "scratch_planning_s": scratch_planning,
        # execution only: simulated time minus the time the arm idled waiting for a plan,
        # against the scratch plan's trajectory durations
        "scratch_executed_s": scratch_executed,
        "ratio": executed / scratch_executed if complete else None,
        "dynamic_breakdown_s": breakdown,
        # the segments followed to their end only (no halts, stops, escapes, holds, idle): the
        # executed paths' quality against the scratch plan's
        "motion_ratio": motion_only / scratch_executed if complete and breakdown else None,
        **repeat,
        # execution + idle: the whole span, against the scratch plan's wall planning time (the
        # arm idles while it is computed) plus its trajectory durations
        "ratio_with_idle": span / (scratch + scratch_planning) if complete else None,
        "scratch_failed_segments": len(plan.segments) - len(segs),
    }


def _build(name: str, seed: int, points: int) -> tuple[Any, Any]:
    """The cell and the scenario of one run."""
    from robots.arm.cells import load_cell

    if name == "drone":
        return load_cell("A", points=points, seed=seed), _drone_scenario(seed)
    if name == "control":
        return load_cell("A", points=points, seed=seed), _control_scenario()
    cell = load_cell("erica", points=points, seed=seed)
    return cell, _entering_scenario(cell, seed)


def _feasibility(cell: Any, scenario: Any) -> Any:
    """:func:`tasks.rtsp.dynamic_feasibility.check_scenario` on the run's cell (its default options)."""
    from tasks.rtsp.dynamic_feasibility import check_scenario

    return check_scenario(cell.arm, cell.checker, tuple(cell.obstacles), cell.home, scenario)


def _clock_fn(clock: str) -> Any:
    return time.process_time if clock == "cpu" else time.perf_counter


def _one_run(
    name: str,
    seed: int,
    points: int,
    recluster_share: float | None = None,
    repeats: bool = False,
    clock: str = "wall",
    built: tuple[Any, Any] | None = None,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    from tasks.rtsp.dynamic import DynamicOptions, DynamicRTSP
    from tasks.rtsp.pipeline import ClusterRTSP, plan_task

    cluster = ClusterRTSP(seed=seed)
    cell, scenario = built if built is not None else _build(name, seed, points)
    now = _clock_fn(clock)
    t0 = now()
    full = plan_task(
        cell.arm,
        cell.checker,
        cell.points,
        cell.normals,
        cluster,
        home=cell.home,
        yaw_step=cell.yaw_step,
        standoff=cell.standoff,
    )
    full_planning = now() - t0
    wall = time.perf_counter()
    options = DynamicOptions(cluster=cluster, seed=seed, recluster_share=recluster_share, clock=clock, **(extra or {}))
    run = DynamicRTSP(cell, scenario, options)
    # the plan is captured as the visits pass 20 / 50 / 80 % of the points with IK solutions
    expected = int(np.count_nonzero(run.plan.has_ik))
    due = [(frac, max(1, math.ceil(frac * expected))) for frac in PROGRESS_POINTS]
    snapshots: list[tuple[float, dict[str, Any]]] = []
    while not run.finished:
        run.step(0.1)
        while due and len(run.visits) >= due[0][1]:
            snapshots.append((due.pop(0)[0], _snapshot(run)))
    result = run.result()
    wall = time.perf_counter() - wall
    events: dict[str, list[float]] = {}
    for e in result.events:
        events.setdefault(e.kind, []).append(e.duration_s)
    comparisons = []
    n_visited = result.visited.size
    for frac, snap in snapshots:
        k = snap["visits"]
        if k < n_visited:
            comparisons.append(
                {"progress": frac, **(_scratch_remaining(cell, run, result, k, cluster, snap, repeats, clock) or {})}
            )
    return {
        "scenario": name,
        "seed": seed,
        "recluster_share": recluster_share,
        "clock": clock,
        "options": dict(extra or {}),
        "points": int(cell.points.shape[0]),
        "visited": int(n_visited),
        "reachable": int(result.reachable_at_end.size),
        "unreachable_at_end": result.unreachable_at_end.tolist(),
        "collisions": int(result.collisions),
        "execution_time_s": result.execution_time_s,
        "pre_execution_time_s": result.pre_execution_time_s,
        "full_planning_time_s": full_planning,
        "full_execution_time_s": full.execution_time_s,
        "idle_time_s": result.idle_time_s,
        "replanning_time_s": result.replanning_time_s,
        "completion_time_s": result.completion_time_s,
        "wall_time_s": wall,
        "events": {k: {"count": len(v), "durations_s": v} for k, v in events.items()},
        "activity_s": dict(result.activity_s),
        "remaining_vs_scratch": comparisons,
    }


def _share(text: str) -> float | None:
    if text.lower() == "none":
        return None
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected 'none' or a share > 0, got {text}")
    return value


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The medians of the issue's keys over every run (and the worst ratio)."""

    def durations(kind: str) -> list[float]:
        return [d for r in runs for d in r["events"].get(kind, {}).get("durations_s", [])]

    ratios = [c["ratio"] for r in runs for c in r["remaining_vs_scratch"] if c.get("ratio") is not None]
    plan_ratios = [c["plan_ratio"] for r in runs for c in r["remaining_vs_scratch"] if c.get("plan_ratio") is not None]
    repeat = [
        c["scratch_repeat_ratio"] for r in runs for c in r["remaining_vs_scratch"] if c.get("scratch_repeat_ratio")
    ]
    with_idle = [
        c["ratio_with_idle"] for r in runs for c in r["remaining_vs_scratch"] if c.get("ratio_with_idle") is not None
    ]
    replans = durations("subtask_replan")
    motion_ratios = [
        c["motion_ratio"] for r in runs for c in r["remaining_vs_scratch"] if c.get("motion_ratio") is not None
    ]
    # the executed time of every compared window, summed per activity, as shares of the total
    totals: dict[str, float] = {}
    for r in runs:
        for c in r["remaining_vs_scratch"]:
            if c.get("ratio") is None:
                continue
            for a, v in c.get("dynamic_breakdown_s", {}).items():
                totals[a] = totals.get(a, 0.0) + v
    whole = sum(totals.values())
    return {
        "pre_execution_over_planning": _median([r["pre_execution_time_s"] / r["full_planning_time_s"] for r in runs]),
        "idle_time_s": _median([r["idle_time_s"] for r in runs]),
        "reassignment_s": _median(durations("reassignment")),
        "subtask_replan_s": _median(replans),
        "subtask_replan_p95_s": float(np.percentile(replans, 95)) if replans else None,
        "subtask_plan_s": _median(durations("subtask_plan")),
        "trajectory_replan_s": _median(durations("trajectory_replan")),
        "escape_s": _median(durations("escape") + durations("escape_failed")),
        "remaining_over_scratch": _median(ratios),
        "remaining_over_scratch_worst": max(ratios) if ratios else None,
        # the thesis's comparison (7.4.2.2): d-Cluster-RTSP's plan at the snapshot, repaired and
        # timed with the obstacle frozen, over Cluster-RTSP from scratch in the same world
        "remaining_motion_over_scratch": _median(motion_ratios),
        "remaining_motion_over_scratch_worst": max(motion_ratios) if motion_ratios else None,
        "executed_time_shares": {a: v / whole for a, v in totals.items()} if whole > 0 else {},
        # Cluster-RTSP against itself on the same scratch problems (--scratch-repeat)
        "scratch_repeat_ratio": _median(repeat),
        "scratch_repeat_spread": _median([abs(math.log(x)) for x in repeat]),
        "scratch_repeat_worst": max(repeat, key=lambda x: abs(math.log(x))) if repeat else None,
        "plan_over_scratch": _median(plan_ratios),
        "plan_over_scratch_worst": max(plan_ratios) if plan_ratios else None,
        "plan_comparisons": len(plan_ratios),
        "remaining_over_scratch_with_idle": _median(with_idle),
        "remaining_over_scratch_with_idle_worst": max(with_idle) if with_idle else None,
        "collisions": int(sum(r["collisions"] for r in runs)),
        "runs_with_collisions": int(sum(r["collisions"] > 0 for r in runs)),
        "visited_over_reachable": _median([r["visited"] / max(r["reachable"], 1) for r in runs]),
        "runs_all_reachable_visited": int(sum(r["visited"] >= r["reachable"] for r in runs)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="3 runs per scenario")
    parser.add_argument("--runs", type=int, default=20, help="seeded runs per scenario (default 20)")
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="these seeds instead of 0..runs-1")
    parser.add_argument("--points", type=int, default=30, help="task points per run (default 30)")
    parser.add_argument("--scenarios", nargs="+", default=["drone", "erica"], choices=["drone", "erica", "control"])
    parser.add_argument(
        "--recluster-share",
        nargs="+",
        type=_share,
        default=[None],
        help="periodic re-clustering settings run side by side on every seed ('none': off; a share > 0: "
        "re-cluster when that share of the later points changed assignment); default: off",
    )
    parser.add_argument(
        "--scratch-repeat",
        action="store_true",
        help="plan every scratch problem twice: the spread of Cluster-RTSP against itself (the noise floor)",
    )
    parser.add_argument(
        "--clock",
        choices=["wall", "cpu"],
        default="wall",
        help="time the computations (the holds for plans and re-plans, the events, Cluster-RTSP's "
        "planning on both sides) by the wall clock or by this process's CPU time (default wall)",
    )
    parser.add_argument(
        "--halt-lead",
        type=float,
        default=None,
        help="DynamicOptions.halt_lead_s: halt a segment for a blocked rest only when the blocked part "
        "is that close (s, beyond a sensing period and the stop); default: anywhere on the rest",
    )
    parser.add_argument("--json", type=Path, default=None, help="write the report as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    check_output_path(args.json)
    faulthandler.enable()
    logging.getLogger("tasks.rtsp.dynamic").setLevel(logging.ERROR)
    from ompl_ext.logs import set_ompl_log_level
    from robots.shared_data import locate_dataset

    set_ompl_log_level("none")
    runs_per = 3 if args.quick else args.runs
    seeds = list(range(runs_per)) if args.seeds is None else list(dict.fromkeys(args.seeds))
    scenarios = list(args.scenarios)
    notes = []
    if "erica" in scenarios and locate_dataset("erica_pipe_cell") is None:
        scenarios.remove("erica")
        notes.append("erica skipped: the shared erica_pipe_cell data is absent")
    shares = list(dict.fromkeys(args.recluster_share))
    # seed-major: a run cut short still has every scenario and setting on its first seeds
    items = [(slot, name, share) for slot in range(len(seeds)) for name in scenarios for share in shares]
    from tqdm import tqdm

    bar = tqdm(items, desc="dynamic runs", unit="run", disable=args.quiet or not sys.stderr.isatty(), file=sys.stderr)
    runs: list[dict[str, Any]] = []
    report: dict[str, Any] = {}
    # infeasible scenarios (tasks.rtsp.dynamic_feasibility) are not run: each is recorded with its
    # reason and its slot gets the scenario's next spare seed, so every scenario keeps its count
    rejected: list[dict[str, Any]] = []
    drawn: dict[tuple[int, str], tuple[int, Any]] = {}
    spare = {name: max(seeds) + 1 for name in scenarios}
    seeds_run: dict[str, list[int]] = {name: [] for name in scenarios}
    for slot, name, share in bar:
        if (slot, name) not in drawn:
            seed = seeds[slot]
            while True:
                built = _build(name, seed, args.points)
                verdict = _feasibility(*built)
                if verdict.feasible:
                    break
                rejected.append({"scenario": name, "seed": seed, "slot": slot, **verdict.to_dict()})
                while spare[name] in seeds:
                    spare[name] += 1
                seed, spare[name] = spare[name], spare[name] + 1
            drawn[(slot, name)] = (seed, verdict)
            seeds_run[name].append(seed)
        else:
            built = None
        seed, verdict = drawn[(slot, name)]
        extra = {} if args.halt_lead is None else {"halt_lead_s": args.halt_lead}
        record = _one_run(name, seed, args.points, share, args.scratch_repeat, args.clock, built, extra)
        record["feasibility"] = verdict.to_dict()
        runs.append(record)
        # the control scenario checks the comparison itself: in per_scenario only, never in the
        # medians of the task scenarios
        tasks_runs = [r for r in runs if r["scenario"] != "control"]
        first = [r for r in runs if r["recluster_share"] == shares[0]]
        report = {
            "runs": runs,
            # the first setting's runs (default: re-clustering off); every setting in per_setting
            "medians": summarise([r for r in first if r["scenario"] != "control"]),
            "per_setting": {str(v): summarise([r for r in tasks_runs if r["recluster_share"] == v]) for v in shares},
            "per_scenario": {
                s: summarise([r for r in first if r["scenario"] == s])
                for s in scenarios
                if any(r["scenario"] == s for r in first)
            },
            # scenarios the generator produced that no guard could run without a collision
            "rejected": rejected,
            "rejected_per_scenario": {s: sum(r["scenario"] == s for r in rejected) for s in scenarios},
            "settings": {
                "runs_per_scenario": len(seeds),
                "seeds": seeds,
                "seeds_run": seeds_run,
                "clock": args.clock,
                "points": args.points,
                "scenarios": scenarios,
                "recluster_share": shares,
                "scratch_repeat": args.scratch_repeat,
            },
            "notes": notes,
        }
        if args.json is not None:
            write_json_atomic(args.json, report)
    med = report.get("medians", {})
    for key, value in med.items():
        print(f"{key:32} {value}")
    for note in notes:
        print(note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
