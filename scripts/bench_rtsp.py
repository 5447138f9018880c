"""RTSP benchmark: Cluster-RTSP vs RoboTSP vs plain TSP (k = 1), side by side (thesis 6.3.4, 6.4).

For every cell, robot and point count the collision-free IK solutions are computed once and
shared by the methods (each method's planning time includes that IK time, as each would have
to compute it); every method then assigns, sequences, plans every segment with OMPL and
time-parameterises it with TOPP-RA (50% of the limits).  Reported per run: execution time (sum
of trajectory durations), planning time, points reached, clusters; per case the ratios
Cluster-RTSP / RoboTSP, and medians per cell.

Methods: cluster-rtsp (the thesis's settings), cluster-rtsp-t (the thesis's stages and 2-opt with
the exact straight-move duration as the clustered TSP's distance and the clusters ordered by the
whole tour's length), cluster-rtsp+ (with the exact straight-move duration as TSP metric,
collision-aware tour re-solves, the layered-graph refinement of the configurations for the final
order, Eq. 6.3 in closed form and the whole-tour cluster order), robotsp, tsp (k = 1, thesis
settings).

A plan with a failed (or unverified) segment is ``partial``: it is left out of every ratio, not
compared as if complete, and listed under ``summary.left_out``.  A move that cannot be planned is
first recovered the same way for every method (``tasks.rtsp.recovery``: other postures of its
point from where the arm is, the rest of the tour re-planned by the method's own stages; a failed
move home is tried again from the arm's earlier configurations, ``tasks.rtsp.home_recovery``,
recorded under ``posture_recovery.home``); a point no posture reaches is left unreached
(``motion_unreached``), and two plans are compared only when they left out the same points.
Cases are work items through robots.parallel (one at a time by default: planning times are
compared); the JSON is rewritten after every case.

Cells: the generated environments A-D (thesis Fig. 6.3) with the chosen robots, and the ERICA
pipe cell given by --erica DIR (its own KR6; subsets of 425, 645, 948 and all 1113 points, drawn
evenly over the pipes by ``tasks.rtsp.points.even_subset``, no seed).  IK: the thesis's sampling
(``--ik-sampling thesis``, the default: 8 branches per yaw sample) or ours (``extended``).  Every
run records ``home_substituted`` (false unless --home-fallback replaced a colliding home).

Clocks (``--clock``): ``wall`` (default) times planning by the wall clock; ``cpu`` by the process
CPU time (:func:`cpu_seconds`: every thread of the process - the batch collision queries use
several - plus its child processes, live or ended), so planning ratios stay honest on a loaded
machine, where the wall clock also counts the time other jobs held the cores.  Both are recorded
in every row (``planning_wall_s``, ``planning_cpu_s``); ``planning_time_s`` is the chosen one
(``planning_clock``).  The same clock measures the motion planners' time budgets
(``MotionOptions.clock``, recorded as ``budget_clock``): with ``cpu`` every OMPL query, path
simplification and shortcut pass gets the same CPU seconds whatever the machine's load, so the
methods of one run meet the same budget and the number of failed moves no longer follows the load.
"""

from __future__ import annotations

import argparse
import faulthandler
import math
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_output_path, write_json_atomic

from robots.parallel import add_engine_arguments, engine_options_from_args, iter_items
from tasks.rtsp.motion_options import PLANNERS, MotionOptions
from tasks.rtsp.pipeline import ClusterRTSP, plan_task
from tasks.rtsp.result import RTSPResult
from tasks.rtsp.tsp import SOLVERS

METHODS = ("cluster-rtsp", "cluster-rtsp-t", "cluster-rtsp-t-lkh", "cluster-rtsp+", "robotsp", "tsp", "alternating")
VARIANTS: dict[str, dict[str, Any]] = {
    # the thesis's algorithm with its settings (Table 6.3)
    "cluster-rtsp": {"method": "cluster-rtsp"},
    # the thesis's stages and solver (Algorithm 5, X-means, the free CTSP with 2-opt) with two
    # changes of ours (session 9): the CTSP's distances are the straight moves' durations
    # (Euclidean radians in the thesis) and the clusters are ordered by the whole tour's length
    # (by closest-pair distances in the thesis)
    "cluster-rtsp-t": {"method": "cluster-rtsp", "metric": "trapezoid", "cluster_order": "tour"},
    # cluster-rtsp-t with both levels of the clustered TSP (the cluster order and the paths inside
    # the clusters) solved by LKH (elkai) instead of the thesis's 2-opt (session 9b); the method's
    # solver is fixed here, whatever --solver says
    "cluster-rtsp-t-lkh": {"method": "cluster-rtsp", "metric": "trapezoid", "cluster_order": "tour", "solver": "lkh"},
    # ours on top: exact-duration TSP metric, layered-graph refinement for the order, Eq. 6.3 closed form
    "cluster-rtsp+": {
        "method": "cluster-rtsp",
        "metric": "trapezoid",
        "refine": True,
        "population": "exact",
        "edge_rounds": 3,
        "cluster_order": "tour",  # session 9 (before: the thesis's closest-pair order)
    },
    "robotsp": {"method": "robotsp"},
    "tsp": {"method": "tsp"},
    # not in the thesis: RoboTSP's start, then joint-space LKH tours alternated with the
    # layered-graph configuration choice, blocked straight moves made dearer
    "alternating": {"method": "alternating", "solver": "lkh"},
}


CLOCKS = ("wall", "cpu")


def cpu_seconds() -> float:
    """CPU time (s) used so far by this process (all its threads, user and system) and its
    children: the ended ones the process waited for (``os.times``) and the live ones
    (``psutil``, recursively), so planning that spawns processes is charged for them."""
    import psutil

    t = os.times()
    total = t.user + t.system + t.children_user + t.children_system
    for child in psutil.Process().children(recursive=True):
        try:
            c = child.cpu_times()
        except psutil.Error:  # ended between the listing and the query: os.times has it once waited
            continue
        total += c.user + c.system
    return total


def _cases(args: argparse.Namespace) -> list[tuple[str, str | None, int | None]]:
    cases: list[tuple[str, str | None, int | None]] = []
    for cell in args.cells:
        for robot in args.robots:
            for n in args.points:
                cases.append((cell, robot, n))
    if args.erica is not None:
        for n in args.erica_points:
            cases.append((str(args.erica), None, None if n == 0 else n))
    return cases


def _load(cell: str, robot: str | None, n: int | None, seed: int, home_fallback: bool = False) -> Any:
    """The cell and its points: generated cells at size ``n``, a folder's even subset of ``n``
    (``tasks.rtsp.points.even_subset``: the thesis's pipe-cell sets, no seed)."""
    from tasks.rtsp.pipeline import load_task_cell

    return load_task_cell(cell, robot=robot, n_points=n, seed=seed, home_fallback=home_fallback)


def _lower_bound(cell: Any, sets: list[Any], args: argparse.Namespace) -> float | None:
    """The execution-time lower bound of ``tasks.rtsp.bounds`` for this case (no plan, whatever its
    order, configurations or detours, can be faster), with the limits the trajectories may use:
    scaled as TOPP-RA's and inflated by the tolerance of the independent check."""
    from tasks.rtsp.bounds import execution_lower_bound

    reached = [np.asarray(s, dtype=np.float64) for s in sets if np.shape(s)[0] > 0]
    if not reached:
        return None
    motion = MotionOptions()
    slack = 1.0 + motion.limit_tolerance
    vel = np.asarray(cell.arm.velocity_limits, dtype=np.float64) * motion.velocity_scale * slack
    acc = np.asarray(cell.arm.acceleration_limits, dtype=np.float64) * motion.acceleration_scale * slack
    t0 = time.perf_counter()
    result = execution_lower_bound(reached, np.asarray(cell.home, dtype=np.float64), vel, acc)
    print(
        f"  execution lower bound {result.total_s:.2f} s (entry {result.entry_s:.2f}, degree {result.degree_s:.2f}; "
        f"{time.perf_counter() - t0:.1f} s to compute)",
        flush=True,
    )
    return result.total_s


def run_item(item: dict[str, Any]) -> list[dict[str, Any]]:
    """One case (plain data in and out); a case that fails as a whole is one ``error`` row."""
    faulthandler.enable()
    from ompl_ext.logs import set_ompl_log_level

    set_ompl_log_level("warn")
    args = argparse.Namespace(**item["args"])
    try:
        return run_case(item["cell"], item["robot"], item["points"], args)
    except Exception as exc:  # a benchmark reports every case, failed or not
        print(f"  case failed: {exc}", flush=True)
        label = Path(item["cell"]).name
        return [
            {
                "cell": label,
                "robot": item["robot"] or "",
                "points": item["points"] or 0,
                "points_requested": item["points"] or 0,
                "method": method,
                "status": "error",
                "message": str(exc),
                # unknown when the case failed before loading with a fallback asked for
                "home_substituted": None if getattr(args, "home_fallback", False) else False,
            }
            for method in args.methods
        ]


def run_case(cell_name: str, robot: str | None, n: int | None, args: argparse.Namespace) -> list[dict[str, Any]]:
    """All methods on one case; returns one row per method."""
    from robots.arm.ik import THESIS_IK, solve_task_points

    cell, pts, nrm = _load(cell_name, robot, n, args.seed, getattr(args, "home_fallback", False))
    sampling = getattr(args, "ik_sampling", "thesis")
    clock = getattr(args, "clock", "wall")
    t0, c0 = time.perf_counter(), cpu_seconds()
    sets = solve_task_points(
        cell.arm,
        cell.checker,
        pts,
        nrm,
        yaw_step=cell.yaw_step,
        standoff=cell.standoff,
        options=THESIS_IK if sampling == "thesis" else None,
    )
    t_ik, cpu_ik = time.perf_counter() - t0, cpu_seconds() - c0
    bound = _lower_bound(cell, sets, args)

    def cached(*_a: Any, **_k: Any) -> list[Any]:
        return sets

    label = Path(cell_name).name if Path(cell_name).exists() else cell_name
    rows = []
    motion = MotionOptions(
        planner=args.planner,
        time_limit=args.time_limit,
        first_time_limit=args.first_time_limit,
        simplify_time=args.simplify_time,
        shortcut_iterations=args.shortcut_iterations,
        clock=clock,
    )
    for method in args.methods:
        settings: dict[str, Any] = {"solver": args.solver, "metric": args.metric, "population": args.population}
        settings.update(VARIANTS[method])
        opts = ClusterRTSP(
            plan_motion=not args.no_motion, motion=motion, seed=args.seed, ik_sampling=sampling, **settings
        )
        c0 = cpu_seconds()
        try:
            res: RTSPResult = plan_task(
                cell.arm,
                cell.checker,
                pts,
                nrm,
                opts,
                home=np.asarray(cell.home, dtype=np.float64),
                yaw_step=float(cell.yaw_step),
                standoff=float(cell.standoff),
                ik=cached,
            )
            cpu_plan = cpu_seconds() - c0
        except Exception as exc:  # a benchmark reports every case, failed or not
            print(f"  {label} {method}: error {exc}", flush=True)
            rows.append(
                {
                    "cell": label,
                    "robot": cell.arm.name,
                    "points": int(pts.shape[0]),
                    "points_requested": int(pts.shape[0]),
                    "method": method,
                    "status": "error",
                    "message": str(exc),
                    "home_substituted": bool(cell.home_substituted),
                    "ik_sampling": sampling,
                }
            )
            continue
        wall_plan = res.planning_time_s + t_ik
        cpu_total = cpu_plan + cpu_ik
        planning = cpu_total if clock == "cpu" else wall_plan
        recovery = res.extra.get("posture_recovery") or {}
        breakdown = dict(res.breakdown_s)
        breakdown["ik"] = t_ik
        row = {
            "cell": label,
            "robot": cell.arm.name,
            "points": int(pts.shape[0]),
            "method": method,
            "status": res.status,
            "execution_time_s": None if math.isnan(res.execution_time_s) else res.execution_time_s,
            "planning_time_s": planning,
            "planning_time_excl_ik_s": cpu_plan if clock == "cpu" else res.planning_time_s,
            "planning_clock": clock,
            "budget_clock": motion.clock,
            "planning_wall_s": wall_plan,
            "planning_cpu_s": cpu_total,
            "ik_time_s": t_ik,
            "ik_cpu_s": cpu_ik,
            "points_requested": res.points_requested,
            "points_reached": res.points_reached,
            "clusters": res.clusters,
            "k": res.clusters,
            "home_substituted": bool(cell.home_substituted),  # True only with --home-fallback
            "ik_sampling": sampling,
            "tsp_solver": opts.solver,  # the method's TSP/CTSP solver (VARIANTS may fix it)
            "tsp_metric": opts.metric,
            "estimated_time_s": res.estimated_cost,
            "breakdown_s": breakdown,
            "segments": res.extra.get("segments", {}),
            "unverified": sum(1 for s in res.segments if s.status != "failed" and not s.verified),
            "lower_bound_s": bound,
            # points with IK solutions that no move reached (tasks.rtsp.recovery), and the recoveries
            "motion_unreached": list(recovery.get("unreached", [])),
            "posture_recovery": {k: v for k, v in recovery.items() if k != "records"},
        }
        rows.append(row)
        exe = "-" if row["execution_time_s"] is None else f"{row['execution_time_s']:.2f}"
        print(
            f"  {label:>16} {cell.arm.name:>6} n={pts.shape[0]:<5} {method:>12}: exec {exe:>8} s  "
            f"(est {res.estimated_cost:6.2f})  plan {planning:7.2f} s {clock}  reached {res.points_reached:5d}  "
            f"k {res.clusters:2d}  {res.status} {row['segments']}"
            + (
                f"  recovered {recovery.get('recovered', 0)}/{recovery.get('failed_moves', 0)} moves, "
                f"unreached {row['motion_unreached']}"
                if recovery.get("failed_moves")
                else ""
            ),
            flush=True,
        )
    return rows


COMPARABLE_STATUSES = ("success", "sequenced")
"""Plans compared as complete: every segment planned and verified (``success``), or sequencing
only (``sequenced``, --no-motion).  A ``partial`` plan (a failed or unverified segment), a
``failed`` one and an ``error`` are left out of every ratio (never charged as if complete) and
listed under ``left_out``."""


def comparable(row: dict[str, Any] | None) -> bool:
    """Whether a run may be compared as a complete plan (see ``COMPARABLE_STATUSES``)."""
    return row is not None and row.get("status") in COMPARABLE_STATUSES


def same_points(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether two runs of a case visited the same points: a point no move reached (posture
    recovery left it unreached) is left out of that plan, so two plans are compared only when
    they left out the same points."""
    return sorted(a.get("motion_unreached") or []) == sorted(b.get("motion_unreached") or [])


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Ratios of both Cluster-RTSP variants to RoboTSP and TSP per case, and their medians per cell.

    Only complete plans are compared (:func:`comparable`); the others are listed in ``left_out``.
    """
    key = "execution_time_s"
    cases: dict[tuple[str, str, int], dict[str, dict[str, Any]]] = {}
    for r in rows:
        cases.setdefault((r["cell"], r["robot"], r["points"]), {})[r["method"]] = r
    ratios = []
    for (cell, robot, n), by in cases.items():
        entry: dict[str, Any] = {"cell": cell, "robot": robot, "points": n}
        for mine, tag in (
            ("cluster-rtsp", ""),
            ("cluster-rtsp-t", "t_"),
            ("cluster-rtsp+", "plus_"),
            ("alternating", "alternating_"),
        ):
            c = by.get(mine)
            if c is None or not comparable(c):
                continue
            for other in ("robotsp", "tsp"):
                o = by.get(other)
                if o is None or not comparable(o) or not same_points(c, o):
                    continue
                for metric in (key, "estimated_time_s", "planning_time_s", "planning_time_excl_ik_s"):
                    if c.get(metric) is not None and o.get(metric):
                        entry[f"{tag}{metric}_vs_{other}"] = c[metric] / o[metric]
        robo = by.get("robotsp")
        bound = next((r.get("lower_bound_s") for r in by.values() if r.get("lower_bound_s")), None)
        if comparable(robo) and robo is not None and robo.get("execution_time_s") and bound:
            # no method can be better than RoboTSP by more than 1 - this
            entry["lower_bound_vs_robotsp"] = bound / robo["execution_time_s"]
        ratios.append(entry)
    medians: dict[str, dict[str, float]] = {}
    for cell in sorted({e["cell"] for e in ratios}):
        sel = [e for e in ratios if e["cell"] == cell]
        med: dict[str, float] = {}
        for metric in sorted({k for e in sel for k in e if k.endswith(("_vs_robotsp", "_vs_tsp"))}):
            vals = [e[metric] for e in sel if metric in e]
            if vals:
                med[metric] = statistics.median(vals)
        medians[cell] = med
    left_out = [
        {
            "cell": r["cell"],
            "robot": r["robot"],
            "points": r["points"],
            "method": r["method"],
            "status": r.get("status"),
        }
        for r in rows
        if not comparable(r)
    ]
    return {"ratios": ratios, "medians": medians, "left_out": left_out, "compared_statuses": list(COMPARABLE_STATUSES)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", nargs="*", default=["A", "B", "C", "D"], help="generated cells")
    ap.add_argument("--robots", nargs="+", default=["ur5", "kr6"])
    ap.add_argument("--points", nargs="+", type=int, default=[224, 561, 919])
    ap.add_argument("--erica", type=Path, default=None, help="ERICA pipe cell folder (read in place)")
    ap.add_argument("--erica-points", nargs="+", type=int, default=[425, 645, 948, 0], help="0: all points")
    ap.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    ap.add_argument("--solver", choices=SOLVERS, default="2opt")
    ap.add_argument(
        "--metric",
        choices=("euclidean", "weighted", "max_time", "trapezoid"),
        default="euclidean",
        help="non-+ methods",
    )
    ap.add_argument("--population", choices=("xmeans", "exact"), default="xmeans")
    ap.add_argument("--planner", choices=PLANNERS, default="RRTConnect")
    ap.add_argument("--time-limit", type=float, default=5.0, help="planning time per segment attempt (s)")
    ap.add_argument(
        "--first-time-limit",
        type=float,
        default=MotionOptions().first_time_limit,
        help="planning time of the first query from the task configurations (s)",
    )
    ap.add_argument("--simplify-time", type=float, default=0.2, help="path shortening per segment (s)")
    ap.add_argument(
        "--shortcut-iterations",
        type=int,
        default=MotionOptions().shortcut_iterations,
        help="Ruckig shortcuts tried per planned segment (0: off, TOPP-RA along the planner's path)",
    )
    ap.add_argument(
        "--clock",
        choices=CLOCKS,
        default="wall",
        help="planning time, and the motion planners' time budgets, by the wall clock or by the process CPU time "
        "(threads and child processes included)",
    )
    ap.add_argument("--no-motion", action="store_true", help="sequencing only (estimated times)")
    ap.add_argument(
        "--ik-sampling",
        choices=("thesis", "extended"),
        default="thesis",
        help="IK solutions per pose: the thesis's 8 branches (reproduction, default) or ours with extra joint turns",
    )
    ap.add_argument(
        "--home-fallback",
        action="store_true",
        help="a home in collision is replaced by the nearest free configuration (recorded: home_substituted)",
    )
    ap.add_argument("--quick", action="store_true", help="cells A and C, kr6, 150 points; pipe 425")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    add_engine_arguments(ap)
    args = ap.parse_args(argv)
    check_output_path(args.json)
    if args.workers is None and args.scheduler is None:
        args.workers = 1  # planning times are compared: one case at a time unless asked otherwise
    # a crash inside a compiled library (OMPL, pinocchio, Ruckig, OpenMP) prints the Python stack
    faulthandler.enable()
    from ompl_ext.logs import set_ompl_log_level

    set_ompl_log_level("warn")  # OMPL's per-query INFO lines would drown the table
    if args.quick:
        args.cells = [c for c in args.cells if c in ("A", "C")] or ["A", "C"]
        args.robots = args.robots[-1:]
        args.points = [150]
        args.erica_points = [425]
    cases = _cases(args)
    items = [{"cell": cell, "robot": robot, "points": n, "args": vars(args)} for cell, robot, n in cases]
    done: dict[int, list[dict[str, Any]]] = {}
    for index, case_rows in iter_items(run_item, items, engine_options_from_args(args, "bench_rtsp cases")):
        done[index] = case_rows
        cell, robot, n = cases[index]
        print(f"[{len(done)}/{len(cases)}] {cell} {robot or ''} {n or 'all'} points done", flush=True)
        if args.json is not None:  # after every case: a crash of the interpreter loses one case at most
            rows = [r for k in sorted(done) for r in done[k]]
            write_json_atomic(args.json, {"runs": rows, "summary": summarise(rows), "complete": False})
    rows = [r for k in sorted(done) for r in done[k]]
    summary = summarise(rows)
    for cell, med in summary["medians"].items():
        text = "  ".join(f"{k} {v:.3f}" for k, v in med.items())
        print(f"median ratios {cell}: {text}", flush=True)
    if summary["left_out"]:
        print(f"left out of the ratios (not complete plans): {len(summary['left_out'])} runs", flush=True)
    if args.json is not None:
        write_json_atomic(args.json, {"runs": rows, "summary": summary, "complete": True})
    return 0


if __name__ == "__main__":
    sys.exit(main())
