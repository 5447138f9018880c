"""p-Cluster-RTSP against plan-then-execute Cluster-RTSP, side by side (thesis 7.3.1, Fig. 7.4).

For every cell, size and seed, in one process, one after the other:

* ``cluster-rtsp``: the whole plan (IK, sequencing, every motion), then its execution; planning
  time is wall time, completion = planning + execution;
* ``partial``: p-Cluster-RTSP (``tasks.rtsp.partial``) - the same stages up to the global cluster
  tour, then one sub-task per cluster planned by ``--planners`` worker processes and executed in
  simulated time as soon as it is verified; ``partial-chunks`` the same with sub-tasks of at most
  ``--chunk`` moves (beyond the thesis).  Pre-execution time: start of planning to the first
  motion command; idle: the arm waiting for a plan; completion = pre-execution + execution + idle.

Both sides use the same options (thesis settings, thesis IK sampling by default), the same cell
and points, the same motion planner and budget, and count their own IK; a plan with a failed or
unverified segment is ``partial`` and left out of the ratios.  The workers are started (and their
arm and checker built) before the timed run; that warm-up is reported, not charged.  The run
also checks that p-Cluster-RTSP executed Cluster-RTSP's plan: the same sequence and
configurations, and how many segments have identical trajectories (every straight move must;
an OMPL-planned one is another random draw in another process, see ``tasks.rtsp.partial``).

Per run: cell, robot, points requested and reached, method, times, k, ``home_substituted``.
Medians per cell of: pre-execution / Cluster-RTSP planning (target <= 0.35), idle time (target 0
in the median run), completion / plan-then-execute completion (target < 1 in every run).
Cases run one at a time in this process (``--serial`` implied: the partial runs start their own
worker processes and planning times are compared).
"""

from __future__ import annotations

import argparse
import faulthandler
import functools
import itertools
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_output_path, write_json_atomic

from robots.parallel import add_engine_arguments, engine_options_from_args, iter_items
from tasks.rtsp.motion import MotionOptions
from tasks.rtsp.partial import PartialOptions, SubTaskPool, cell_world, plan_partial
from tasks.rtsp.pipeline import ClusterRTSP, load_task_cell, plan_task

TARGETS = {"pre_execution_over_planning": 0.35, "median_idle_time_s": 0.0, "completion_over_plan_then_execute": 1.0}


def _same_trajectory(a: Any, b: Any) -> bool:
    if a.status != b.status or not math.isclose(a.duration_s, b.duration_s, rel_tol=0, abs_tol=1e-12):
        return False
    if a.trajectory is None or b.trajectory is None:
        return a.trajectory is b.trajectory
    t = np.linspace(0.0, b.duration_s, 25)
    return bool(np.array_equal(np.asarray(a.trajectory.sample(t)[0]), np.asarray(b.trajectory.sample(t)[0])))


def replay(model: Any, checker: Any, segments: Any, period: float) -> list[dict[str, Any]]:
    """The execution simulator over every segment at ``period``, each commanded state checked:
    the contacts (segment index, time into it) the plan would meet if executed."""
    from robots.arm.executor import ExecutionSimulator
    from tasks.rtsp.partial import _executable

    simulator = ExecutionSimulator(model, period, checker)
    contacts = []
    for index, seg in enumerate(segments):
        if seg.status == "failed" or seg.trajectory is None or not seg.duration_s > 0:
            continue
        run = simulator.run_trajectory(_executable(seg.trajectory))
        if run.collision_time is not None:
            contacts.append({"segment": index, "status": seg.status, "t_s": run.collision_time})
    return contacts


def verification_cost(planner: Any, segments: Any, period: float) -> dict[str, Any]:
    """Process CPU time (s) of one independent check of every timed segment, each way (the same
    trajectories, the same process): every state at the control period, and the session-6
    arc-length samples; and how many segments each way rejects."""
    from tasks.rtsp.motion import verify_trajectory

    opts = planner.options
    out: dict[str, Any] = {}
    for mode, control in (("control", period), ("arc", None)):
        t0 = time.process_time()
        rejected = sum(
            not verify_trajectory(
                seg.trajectory,
                planner.checker,
                planner.lower,
                planner.upper,
                planner.vel * opts.velocity_scale,
                planner.acc * opts.acceleration_scale,
                period=opts.verify_period,
                tolerance=opts.limit_tolerance,
                resolution=opts.resolution,
                control_period=control,
            )[0]
            for seg in segments
            if seg.status != "failed" and seg.trajectory is not None
        )
        out[mode] = {"cpu_s": time.process_time() - t0, "rejected": int(rejected)}
    out["control_over_arc"] = out["control"]["cpu_s"] / max(out["arc"]["cpu_s"], 1e-12)
    return out


def run_case(item: dict[str, Any]) -> list[dict[str, Any]]:
    """One cell, size and seed: for each verification mode, plan-then-execute, then the partial
    variants."""
    rows: list[dict[str, Any]] = []
    for mode in item["args"]["verify"]:
        rows.extend(_run_mode(item, mode))
    return rows


def _run_mode(item: dict[str, Any], mode: str) -> list[dict[str, Any]]:
    """One cell, size, seed and verification mode (``control``: every state at the control
    period; ``arc``: arc-length samples only, the session-6 check)."""
    faulthandler.enable()
    from ompl_ext.logs import set_ompl_log_level

    set_ompl_log_level("warn")
    args = argparse.Namespace(**item["args"])
    cell_name, n, seed = item["cell"], item["points"], item["seed"]
    cell, pts, nrm = load_task_cell(cell_name, robot=args.robot, n_points=n, seed=seed)
    label = Path(cell_name).name if Path(cell_name).exists() else cell_name
    part_defaults = PartialOptions()
    period = part_defaults.control_period_s
    motion = MotionOptions(time_limit=args.time_limit, control_period=period if mode == "control" else None)
    opts = ClusterRTSP(seed=seed, motion=motion, ik_sampling=args.ik_sampling)
    common = {
        "cell": label,
        "robot": cell.arm.name,
        "seed": seed,
        "points_requested": int(pts.shape[0]),
        "home_substituted": bool(cell.home_substituted),
        "ik_sampling": args.ik_sampling,
        "verify": mode,
    }
    parts = {"home": np.asarray(cell.home, dtype=np.float64), "yaw_step": cell.yaw_step, "standoff": cell.standoff}
    rows: list[dict[str, Any]] = []
    # both sides warmed up alike: this process's first time parameterisation and check (the
    # workers run the same move when they start)
    from tasks.rtsp.motion import SegmentPlanner
    from tasks.rtsp.stages import seed_ompl_once
    from tasks.rtsp.subtasks import warm_up_planner

    seed_ompl_once(seed)  # before any OMPL object: a path simplifier starts OMPL's generator
    checking = SegmentPlanner(cell.arm, cell.checker, motion)
    warm_up_planner(checking, cell.arm, cell.checker)
    t0, c0 = time.perf_counter(), time.process_time()
    serial = plan_task(cell.arm, cell.checker, pts, nrm, opts, **parts)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    serial_contacts = replay(cell.arm, cell.checker, serial.segments, period)
    base = {
        **common,
        "method": "cluster-rtsp",
        "status": serial.status,
        "points_reached": serial.points_reached,
        "k": serial.clusters,
        "planning_time_s": wall,
        # this process's CPU time (its checker threads included): less sensitive to the load
        "planning_cpu_s": cpu,
        "execution_time_s": serial.execution_time_s,
        "pre_execution_time_s": wall,
        "idle_time_s": 0.0,
        "completion_time_s": wall + serial.execution_time_s,
        "segments": serial.extra["segments"],
        "breakdown_s": dict(serial.breakdown_s),
        "collisions": len(serial_contacts),
        "contacts": serial_contacts,
        "verification_cost": verification_cost(checking, serial.segments, period),
    }
    rows.append(base)
    print(
        f"  {label} n={pts.shape[0]} seed {seed} cluster-rtsp: plan {wall:6.2f} s  exec "
        f"{serial.execution_time_s:7.2f} s  k {serial.clusters}  {serial.status} {serial.extra['segments']}  "
        f"verify {mode}: replay contacts {len(serial_contacts)}",
        flush=True,
    )
    world = functools.partial(cell_world, cell_name, args.robot, n, seed)
    with SubTaskPool(world, opts, workers=args.planners) as pool:
        warm = pool.warm()
        for method, chunk in (("partial", None), ("partial-chunks", args.chunk)):
            if method not in args.methods:
                continue
            run = plan_partial(
                cell.arm,
                cell.checker,
                pts,
                nrm,
                opts,
                pool=pool,
                partial=PartialOptions(workers=args.planners, segments_per_subtask=chunk),
                **parts,
            )
            res = run.result
            same_sequence = res.sequence.tolist() == serial.sequence.tolist() and bool(
                np.array_equal(res.configurations, serial.configurations)
            )
            pairs = list(zip(res.segments, serial.segments, strict=False))
            same = [_same_trajectory(a, b) for a, b in pairs]
            direct_same = all(s for s, (a, b) in zip(same, pairs, strict=True) if a.status == b.status == "direct")
            row = {
                **common,
                "method": method,
                "status": res.status,
                "points_reached": res.points_reached,
                "k": res.clusters,
                "planning_time_s": res.planning_time_s,
                "execution_time_s": run.execution_time_s,
                "pre_execution_time_s": run.pre_execution_time_s,
                "idle_time_s": run.idle_time_s,
                "completion_time_s": run.completion_time_s,
                "subtasks": len(run.subtasks),
                # what the first motion command waited for: the stages up to the global tour, then
                # the first sub-task's planning in its worker
                "pre_execution_breakdown_s": {
                    **{k: res.breakdown_s.get(k, 0.0) for k in ("ik", "assignment", "clustering", "tsp")},
                    "first_subtask_planning": run.subtasks[0].planning_time_s if run.subtasks else None,
                },
                "collisions": run.collisions,
                "contacts": replay(cell.arm, cell.checker, res.segments, period),
                "worker_warm_up_s": warm,
                "segments": res.extra["segments"],
                "same_sequence_as_cluster_rtsp": same_sequence,
                "same_trajectories": int(sum(same)),
                "compared_segments": len(pairs),
                "direct_segments_identical": bool(direct_same and len(res.segments) == len(serial.segments)),
                "pre_execution_over_planning": run.pre_execution_time_s / wall,
                "completion_over_plan_then_execute": run.completion_time_s / base["completion_time_s"],
            }
            rows.append(row)
            print(
                f"  {label} n={pts.shape[0]} seed {seed} {method:>14}: first motion {run.pre_execution_time_s:6.2f} s"
                f" ({row['pre_execution_over_planning']:.2f}x)  idle {run.idle_time_s:5.2f} s  completion "
                f"{run.completion_time_s:7.2f} s ({row['completion_over_plan_then_execute']:.3f}x)  same sequence "
                f"{same_sequence}, {sum(same)}/{len(pairs)} identical trajectories  {res.status}  replay contacts "
                f"{run.collisions}",
                flush=True,
            )
    return [_finite(r) for r in rows]


def _finite(row: dict[str, Any]) -> dict[str, Any]:
    """NaN (nothing executed) as None: the report is strict JSON."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}


def _median_or_none(values: list[Any]) -> float | None:
    known = [v for v in values if v is not None]
    return statistics.median(known) if known else None


def comparable(row: dict[str, Any]) -> bool:
    """Complete plans only: every segment planned and verified."""
    return row.get("status") == "success"


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per cell and partial method: medians of the ratios, the median idle time, the worst
    completion ratio, and whether each target is met (complete plans of both sides only)."""

    def key(r: dict[str, Any]) -> tuple[Any, ...]:
        return (r["cell"], r["points_requested"], r["seed"], r.get("verify", "arc"))

    base = {key(r): r for r in rows if r["method"] == "cluster-rtsp"}
    out: dict[str, Any] = {}
    verification: dict[str, Any] = {}
    for mode in sorted({r.get("verify", "arc") for r in rows}):
        for cell in sorted({r["cell"] for r in rows}):
            sides = [r for r in rows if r["cell"] == cell and r.get("verify", "arc") == mode]
            if not sides:
                continue
            verification[f"{mode}:{cell}"] = {
                "runs": len(sides),
                "replay_contacts": {
                    m: sum(r.get("collisions") or 0 for r in sides if r["method"] == m)
                    for m in sorted({r["method"] for r in sides})
                },
                "cluster_rtsp_planning_time_s": statistics.median(
                    [r["planning_time_s"] for r in sides if r["method"] == "cluster-rtsp"]
                ),
                "cluster_rtsp_planning_cpu_s": _median_or_none(
                    [r.get("planning_cpu_s") for r in sides if r["method"] == "cluster-rtsp"]
                ),
                "cluster_rtsp_parameterisation_s": statistics.median(
                    [r["breakdown_s"].get("parameterisation", 0.0) for r in sides if r["method"] == "cluster-rtsp"]
                ),
                # one check of every segment of the plan each way, process CPU time, same trajectories
                "verification_control_over_arc_cpu": statistics.median(
                    [
                        r["verification_cost"]["control_over_arc"]
                        for r in sides
                        if r["method"] == "cluster-rtsp" and "verification_cost" in r
                    ]
                ),
            }
    for method, mode, cell in itertools.product(
        sorted({r["method"] for r in rows} - {"cluster-rtsp"}),
        sorted({r.get("verify", "arc") for r in rows}),
        sorted({r["cell"] for r in rows}),
    ):
        sel = [
            r
            for r in rows
            if r["method"] == method
            and r["cell"] == cell
            and r.get("verify", "arc") == mode
            and comparable(r)
            and comparable(base.get(key(r), {}))
        ]
        if not sel:
            continue
        pre = [r["pre_execution_over_planning"] for r in sel]
        comp = [r["completion_over_plan_then_execute"] for r in sel]
        idle = [r["idle_time_s"] for r in sel]
        out[f"{method}:{cell}" + ("" if mode == "control" else f":verify-{mode}")] = {
            "runs": len(sel),
            "pre_execution_over_planning": statistics.median(pre),
            "idle_time_s": statistics.median(idle),
            "idle_time_max_s": max(idle),
            "completion_over_plan_then_execute": statistics.median(comp),
            "completion_over_plan_then_execute_worst": max(comp),
            "same_sequence_all": all(r["same_sequence_as_cluster_rtsp"] for r in sel),
            "direct_segments_identical_all": all(r["direct_segments_identical"] for r in sel),
            "collisions": sum(r["collisions"] for r in sel),
            "meets": {
                "pre_execution": statistics.median(pre) <= TARGETS["pre_execution_over_planning"],
                "zero_idle_median": statistics.median(idle) <= 1e-9,
                "completion_every_run": max(comp) < TARGETS["completion_over_plan_then_execute"],
            },
        }
    return {"medians": out, "verification": verification, "targets": TARGETS}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", nargs="*", default=["C", "D"], help="generated cells (thesis Fig. 6.3)")
    ap.add_argument("--robot", default="kr6")
    ap.add_argument("--points", nargs="+", type=int, default=[224])
    ap.add_argument("--erica", type=Path, default=None, help="ERICA pipe cell folder (read in place)")
    ap.add_argument("--erica-points", nargs="+", type=int, default=[425], help="even subsets of the pipe cell")
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2, 3])
    ap.add_argument(
        "--methods", nargs="+", choices=("partial", "partial-chunks"), default=["partial", "partial-chunks"]
    )
    ap.add_argument("--planners", type=int, default=2, help="sub-task worker processes")
    ap.add_argument("--chunk", type=int, default=4, help="moves per sub-task of partial-chunks")
    ap.add_argument(
        "--verify",
        nargs="+",
        choices=("control", "arc"),
        default=["control"],
        help="trajectory verification of both sides: every state at the control period (default), or the "
        "session-6 arc-length samples (to measure the cost; runs once per mode)",
    )
    ap.add_argument("--ik-sampling", choices=("thesis", "extended"), default="thesis")
    ap.add_argument("--time-limit", type=float, default=5.0, help="planning time per segment attempt (s)")
    ap.add_argument("--quick", action="store_true", help="cells C and D at 60 points, one seed")
    ap.add_argument("--json", type=Path, default=None)
    add_engine_arguments(ap)
    args = ap.parse_args(argv)
    check_output_path(args.json)
    if args.planners < 1 or args.chunk < 1:
        ap.error("--planners and --chunk must be >= 1")
    args.serial = args.scheduler is None  # partial runs start their own processes: one case at a time here
    faulthandler.enable()
    if args.quick:
        args.points, args.seeds, args.erica_points = [60], args.seeds[:1], [120]
    cases = [(c, n, s) for c in args.cells for n in args.points for s in args.seeds]
    if args.erica is not None:
        cases += [(str(args.erica), n, s) for n in args.erica_points for s in args.seeds]
    items = [{"cell": c, "points": n, "seed": s, "args": vars(args)} for c, n, s in cases]
    done: dict[int, list[dict[str, Any]]] = {}
    for index, rows in iter_items(run_case, items, engine_options_from_args(args, "bench_partial_rtsp cases")):
        done[index] = rows
        if args.json is not None:
            all_rows = [r for k in sorted(done) for r in done[k]]
            write_json_atomic(args.json, {"runs": all_rows, "summary": summarise(all_rows), "complete": False})
    all_rows = [r for k in sorted(done) for r in done[k]]
    summary = summarise(all_rows)
    for key, med in summary["medians"].items():
        print(
            f"median {key}: pre-execution {med['pre_execution_over_planning']:.3f}x planning, idle "
            f"{med['idle_time_s']:.2f} s (max {med['idle_time_max_s']:.2f}), completion "
            f"{med['completion_over_plan_then_execute']:.3f}x "
            f"(worst {med['completion_over_plan_then_execute_worst']:.3f}), meets {med['meets']}",
            flush=True,
        )
    if args.json is not None:
        write_json_atomic(args.json, {"runs": all_rows, "summary": summary, "complete": True})
    return 0


if __name__ == "__main__":
    sys.exit(main())
