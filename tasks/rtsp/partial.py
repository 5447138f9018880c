"""p-Cluster-RTSP (thesis 7.3.1): start executing before planning ends.

Everything up to the global cluster tour runs as in Cluster-RTSP (IK, assignment, clustering,
global tour with entry and exit points: :mod:`tasks.rtsp.stages`).  Then every cluster is a
sub-task - its tour (entry -> exit, the thesis's step 3) and its motions (the entry move from the
previous cluster's exit point, then one move per point; the last sub-task also the move home) -
planned in worker processes (OMPL's ``solve`` holds the GIL) and handed to an
:class:`ExecutionQueue` that releases a sub-task only once every one of its segments passed the
independent check.  Since the global tour fixes each cluster's exit point, every sub-task's start
configuration is known before any tour is solved: all sub-tasks are submitted at once in tour
order, so the next sub-task (its entry move included) is planned while the current one executes
- the idle time between sub-tasks the thesis names as a limitation (8.3).

Execution runs in simulated time through :class:`robots.arm.executor.ExecutionSimulator` (every
executed state re-checked for collision), anchored to the wall clock: the first motion command is
given when the first sub-task is released (``pre_execution_time_s`` after planning started), a
sub-task starts when the previous one ended or when it is released, whichever is later (the
difference is ``idle_time_s``), and ``completion_time_s`` = pre-execution + execution + idle.

The executed plan is Cluster-RTSP's for the same seed: the same stages up to the global tour, the
same tour solver on the same distances inside each cluster (the sub-task gets its block of the
node matrix), the same segment planner.  A segment's trajectory is exactly the one the serial
pipeline plans when it is a straight move; an OMPL-planned segment is a random draw of OMPL's
process-wide generator (seeded once per process), so it is the same draw only when the same
process plans the same queries in the same order - with workers it is an equally valid other draw.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.options import ClusterRTSP
from tasks.rtsp.plan import ClusterMotion, ClusterTour, RTSPPlan
from tasks.rtsp.result import RTSPResult
from tasks.rtsp.stages import (
    ProgressCallback,
    _node_distances,
    _reached_index,
    assign,
    cluster,
    new_plan,
    plan_cluster_tour,
    plan_global_tour,
    solve_ik,
    tour_context,
)
from tasks.rtsp.subtasks import ExecutionQueue, SubTask, SubTaskPool, SubTaskResult

__all__ = [
    "ExecutionQueue",
    "PartialOptions",
    "PartialResult",
    "SubTask",
    "SubTaskPool",
    "SubTaskRecord",
    "SubTaskResult",
    "cell_world",
    "plan_partial",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class PartialOptions:
    """Options of :func:`plan_partial`.

    ``workers``: planning processes; ``control_period_s``: execution simulator period (s; the
    thesis's RSI runs at 12 ms, 4 ms is the simulator's default); ``retries``: new plans of a
    sub-task whose motions failed the check before the task stops there; ``check_execution``:
    collision-check every executed state (an independent check of what the arm did);
    ``segments_per_subtask``: None - one sub-task per cluster, its tour solved in the worker (the
    thesis); a number - every cluster's tour solved first (milliseconds, the same stage as
    Cluster-RTSP's) and its moves planned in sub-tasks of at most that many segments, so the first
    motion command waits for a few segments instead of a whole cluster (beyond the thesis).
    """

    workers: int = 2
    control_period_s: float = 0.004
    retries: int = 1
    check_execution: bool = True
    segments_per_subtask: int | None = None

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise InvalidInputError(f"workers must be >= 1, got {self.workers}")
        if not (math.isfinite(self.control_period_s) and self.control_period_s > 0):
            raise InvalidInputError(f"control_period_s must be > 0 s, got {self.control_period_s}")
        if self.retries < 0:
            raise InvalidInputError(f"retries must be >= 0, got {self.retries}")
        if self.segments_per_subtask is not None and self.segments_per_subtask < 1:
            raise InvalidInputError(f"segments_per_subtask must be >= 1 or None, got {self.segments_per_subtask}")


@dataclass(frozen=True)
class SubTaskRecord:
    """The timeline of one sub-task (s from the start of planning): ``released_s`` when the queue
    handed it out, ``start_s`` / ``end_s`` its execution, ``idle_before_s`` the wait for it."""

    position: int
    cluster: int
    released_s: float
    start_s: float
    end_s: float
    idle_before_s: float
    planning_time_s: float
    attempts: int
    verified: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return dict(self.__dict__)


@dataclass(frozen=True)
class PartialResult:
    """A p-Cluster-RTSP run: ``result`` the usual contract (its ``planning_time_s`` is the wall
    time until the last sub-task was verified); ``plan`` every stage; the times (s, from the start
    of planning); ``subtasks`` their timeline; ``executed_t`` / ``executed_q`` the executed states
    (simulated time, every control period); ``collisions``: executed states in collision."""

    result: RTSPResult
    plan: RTSPPlan
    pre_execution_time_s: float
    idle_time_s: float
    execution_time_s: float
    completion_time_s: float
    subtasks: tuple[SubTaskRecord, ...]
    executed_t: FloatArray = field(repr=False)
    executed_q: FloatArray = field(repr=False)
    collisions: int
    warm_up_s: float

    def to_dict(self) -> dict[str, Any]:
        """The contract JSON of ``result`` plus the partial-planning keys."""
        out = self.result.to_dict()
        out.update(
            pre_execution_time_s=self.pre_execution_time_s,
            idle_time_s=self.idle_time_s,
            completion_time_s=self.completion_time_s,
            subtasks=[s.to_dict() for s in self.subtasks],
            collisions=self.collisions,
            worker_warm_up_s=self.warm_up_s,
        )
        return out


def _subtasks(plan: RTSPPlan) -> list[SubTask]:
    """One sub-task per cluster along the global tour (their start configurations from the exit
    points the global tour fixed)."""
    assert plan.assignment is not None and plan.clusters is not None and plan.global_tour is not None
    dist = _node_distances(plan)
    index = _reached_index(plan)
    order = plan.visit_order()
    single = len(order) == 1
    tasks: list[SubTask] = []
    start = plan.home.copy()
    for t, c in enumerate(order):
        members = np.flatnonzero(plan.clusters.labels == c).astype(np.intp)  # positions in reached
        configs = plan.assignment.configurations[members]
        if single:
            nodes = np.append(members + 1, 0)
            entry = exit_ = -1
        else:
            nodes = members + 1
            local = {int(k): j for j, k in enumerate(members)}
            entry = local[index[int(plan.global_tour.entry_points[t])]]
            exit_ = local[index[int(plan.global_tour.exit_points[t])]]
        block = np.ascontiguousarray(dist[np.ix_(nodes, nodes)])
        tasks.append(
            SubTask(
                t,
                c,
                configs,
                block,
                entry,
                exit_,
                start,
                plan.home,
                t == len(order) - 1,
                plan.options,
                context=tour_context(plan, c, plan.reached[members]),
                rows=plan.assignment.choice[members],
            )
        )
        if not single:
            start = configs[exit_].copy()
    return tasks


def _chunked_subtasks(plan: RTSPPlan, size: int) -> list[SubTask]:
    """Every cluster's tour solved here (:func:`~tasks.rtsp.stages.plan_cluster_tour`), then its
    moves in sub-tasks of at most ``size`` segments, in execution order."""
    assert plan.assignment is not None and plan.clusters is not None
    index = _reached_index(plan)
    order = plan.visit_order()
    tasks: list[SubTask] = []
    start = plan.home.copy()
    for t, c in enumerate(order):
        tour = plan_cluster_tour(plan, c)
        members = np.flatnonzero(plan.clusters.labels == c).astype(np.intp)
        configs = plan.assignment.configurations[members]
        local_of = {int(k): j for j, k in enumerate(members)}
        local = np.array([local_of[index[int(p)]] for p in tour.points], dtype=np.intp)
        pieces = [local[i : i + size] for i in range(0, local.size, size)]
        context = tour_context(plan, c, plan.reached[members])
        for k, piece in enumerate(pieces):
            last = t == len(order) - 1 and k == len(pieces) - 1
            tasks.append(
                SubTask(
                    len(tasks),
                    c,
                    configs,
                    None,
                    -1,
                    -1,
                    start,
                    plan.home,
                    last,
                    plan.options,
                    order=piece,
                    context=context,
                    rows=plan.assignment.choice[members],
                )
            )
            start = configs[piece[-1]].copy()
    return tasks


def plan_partial(
    model: Any,
    checker: Any,
    points: FloatArray,
    normals: FloatArray,
    options: ClusterRTSP | None = None,
    *,
    pool: SubTaskPool,
    partial: PartialOptions | None = None,
    home: FloatArray | None = None,
    yaw_step: float = math.pi / 6,
    standoff: float = 1e-6,
    ik: Callable[..., list[FloatArray]] | None = None,
    progress: ProgressCallback | None = None,
) -> PartialResult:
    """p-Cluster-RTSP on the parts of a cell (as :func:`tasks.rtsp.pipeline.plan_task`), the
    sub-tasks planned by ``pool`` (built for the same world and options) and executed in
    simulated time as they are released.  Methods with clusters only (``cluster-rtsp``,
    ``fixed-k``, ``tsp``); the whole-sequence options ``refine`` and ``edge_rounds`` are refused
    (they re-plan across sub-tasks)."""
    from robots.arm.executor import ExecutionSimulator

    opts = options if options is not None else ClusterRTSP()
    part = partial if partial is not None else PartialOptions()
    if opts.method not in ("cluster-rtsp", "fixed-k", "tsp"):
        raise InvalidInputError(f"partial planning needs a method with clusters, got '{opts.method}'")
    if opts.refine or opts.edge_rounds > 0:
        raise InvalidInputError("partial planning plans each cluster on its own: drop refine and edge_rounds")
    if not opts.plan_motion:
        raise InvalidInputError("partial planning executes motions: plan_motion must be True")
    verified_period = opts.motion.control_period
    if verified_period is not None and verified_period != part.control_period_s:
        # trajectories verified at one period and executed at another could touch between checks
        raise InvalidInputError(
            f"partial planning executes at control_period_s = {part.control_period_s} s: expected the "
            f"motion options to verify at the same period, got control_period = {verified_period} s"
        )
    if pool.options.seed != opts.seed or pool.options.motion != opts.motion:
        raise InvalidInputError("the sub-task pool was built for other options (seed, motion)")
    t_start = time.perf_counter()
    staged = new_plan(model, points, normals, opts, home=home)
    solve_ik(staged, model, checker, yaw_step=yaw_step, standoff=standoff, ik=ik, progress=progress)
    assign(staged)
    cluster(staged)
    plan_global_tour(staged)
    size = part.segments_per_subtask
    tasks = _subtasks(staged) if size is None else _chunked_subtasks(staged, size)
    chunks = {c: sum(task.cluster == c for task in tasks) for c in staged.visit_order()}
    parts: dict[int, list[SubTaskResult]] = {}

    def resubmit(position: int, attempt: int) -> cf.Future[SubTaskResult]:
        task = tasks[position]
        return pool.submit(SubTask(**{**task.__dict__, "attempt": attempt}))

    queue = ExecutionQueue(len(tasks), resubmit, part.retries)
    for task in tasks:
        queue.add(task.position, pool.submit(task))
    simulator = ExecutionSimulator(model, part.control_period_s, checker if part.check_execution else None)
    records: list[SubTaskRecord] = []
    executed_t: list[FloatArray] = []
    executed_q: list[FloatArray] = []
    collisions = 0
    commands: list[tuple[float, Any]] = []  # (simulated start time, segment) in execution order
    clock = math.nan  # simulated time (s from t_start) at which the arm finishes what it was given
    idle = 0.0
    reached_positions = {c: np.flatnonzero(staged.clusters.labels == c) for c in staged.visit_order()}  # type: ignore[union-attr]
    done = 0
    restarts = 0
    try:
        while (item := queue.next()) is not None:
            sub, arrival = item
            released = arrival - t_start
            wait = 0.0 if math.isnan(clock) else max(0.0, released - clock)
            begin = released if math.isnan(clock) else max(clock, released)
            idle += wait
            t = begin
            for seg in sub.segments:
                if seg.duration_s > 0 and seg.trajectory is not None:
                    commands.append((t, seg))
                t += seg.duration_s
            clock = t
            following = sub.position + 1
            if following < len(tasks):
                # a posture recovery moved this sub-task's last configuration (or left its last
                # point unreached): the next one is planned again from where the arm really is
                end = sub.end_configuration(tasks[sub.position])
                if not np.array_equal(end, tasks[following].start):
                    tasks[following] = replace(tasks[following], start=end.copy())
                    queue.restart(following, pool.submit(tasks[following]))
                    restarts += 1
            parts.setdefault(sub.cluster, []).append(sub)
            if len(parts[sub.cluster]) == chunks[sub.cluster]:
                _store(
                    staged,
                    _joined(parts[sub.cluster]),
                    reached_positions[sub.cluster],
                    _first_start(tasks, sub.cluster),
                )
            records.append(
                SubTaskRecord(
                    sub.position,
                    sub.cluster,
                    released,
                    begin,
                    clock,
                    wait,
                    sub.planning_time_s,
                    queue.attempts[sub.position],
                    True,
                )
            )
            done += 1
            if progress is not None:
                progress("subtasks", done, len(tasks))
    finally:
        queue.cancel()  # after a failure or an error nothing is left queued for the next task
    # planning ends when the last sub-task is verified (the executor's own work is not planning)
    planning_wall = max((r.released_s for r in records), default=time.perf_counter() - t_start)
    # the arm's controller runs beside the planner, not on its cores: its simulation (every
    # control period, each state re-checked) is replayed once the queue is drained - it gives
    # the same states at the same simulated times and changes no release (measured: run inside
    # the loop it slowed the workers' planning 2-10x on this 2-core machine)
    for t_cmd, seg in commands:
        run = simulator.run_trajectory(_executable(seg.trajectory), t_start=t_cmd)
        executed_t.append(run.times)
        executed_q.append(run.positions)
        collisions += int(run.collision_time is not None)
    if queue.failed is not None:
        c = queue.failed.cluster
        _store(staged, _joined([*parts.get(c, []), queue.failed]), reached_positions[c], _first_start(tasks, c))
    segments = staged.segments()
    staged.breakdown_s["motion_planning"] = sum(s.planning_time_s for s in segments) + sum(
        r.planning_time_s for r in staged.recoveries()
    )
    staged.breakdown_s["parameterisation"] = sum(s.parameterisation_time_s for s in segments)
    result = staged.to_result(planning_wall, {"partial": True, "restarted_subtasks": restarts})
    if queue.failed is not None:
        result = _with_status(
            result,
            "partial",
            f"sub-task {queue.failed.position} (cluster {queue.failed.cluster}) "
            "failed the independent check; execution stopped before it",
        )
    pre = records[0].released_s if records else math.nan
    execution = float(sum(r.end_s - r.start_s for r in records))
    return PartialResult(
        result=result,
        plan=staged,
        pre_execution_time_s=pre,
        idle_time_s=idle,
        execution_time_s=execution,
        completion_time_s=(pre + execution + idle) if records else math.nan,
        subtasks=tuple(records),
        executed_t=np.concatenate(executed_t) if executed_t else np.zeros(0),
        executed_q=np.vstack(executed_q) if executed_q else np.zeros((0, staged.dof)),
        collisions=collisions,
        warm_up_s=pool.warm_up_s,
    )


def _joined(results: list[SubTaskResult]) -> SubTaskResult:
    """The chunks of one cluster as one result (in execution order)."""
    if len(results) == 1:
        return results[0]
    order = np.concatenate([r.order for r in results]).astype(np.intp)
    segments = tuple(seg for r in results for seg in r.segments)
    first = results[0]
    with_rows = all(r.rows is not None and r.configurations is not None for r in results)
    return SubTaskResult(
        first.position,
        first.cluster,
        order,
        segments,
        sum(r.planning_time_s for r in results),
        first.attempt,
        np.concatenate([r.rows for r in results]).astype(np.intp) if with_rows else None,  # type: ignore[misc]
        np.vstack([r.configurations for r in results]) if with_rows else None,  # type: ignore[misc]
        tuple(rec for r in results for rec in r.recoveries),
    )


def _first_start(tasks: list[SubTask], cluster_id: int) -> FloatArray:
    return next(t.start for t in tasks if t.cluster == cluster_id)


def _executable(trajectory: Any) -> Any:
    """The executor's interface (``ok``, ``status``, ``duration``, ``sample``) for any segment
    trajectory (TOPP-RA ``Trajectory``, spliced Ruckig shortcuts, a stationary one)."""
    if hasattr(trajectory, "ok"):
        return trajectory

    class _Wrapped:
        ok = True
        status = "ok"
        duration = float(trajectory.duration)

        def sample(self, t: Any) -> Any:
            out = trajectory.sample(t)
            return out if isinstance(out, tuple) else (out, np.zeros_like(out), np.zeros_like(out))

    return _Wrapped()


def _store(plan: RTSPPlan, sub: SubTaskResult, members: IntArray, start: FloatArray) -> None:
    """The sub-task's tour and motions into the plan (as the serial stages would have)."""
    assert plan.assignment is not None
    positions = members[sub.order]
    plan.cluster_tours[sub.cluster] = ClusterTour(
        sub.cluster,
        plan.reached[positions].astype(np.intp),
        plan.assignment.choice[positions] if sub.rows is None else sub.rows,
        plan.assignment.configurations[positions] if sub.configurations is None else sub.configurations,
    )
    inner = sub.segments[: positions.size]
    plan.motions[sub.cluster] = ClusterMotion(sub.cluster, start, tuple(inner), sub.planning_time_s, sub.recoveries)
    if len(sub.segments) > positions.size:
        plan.return_segment = sub.segments[-1]
    if plan.global_tour is not None and plan.global_tour.cluster_order.size == 1 and positions.size:
        from tasks.rtsp.plan import GlobalTour

        plan.global_tour = GlobalTour(
            plan.global_tour.cluster_order,
            np.array([plan.reached[positions[0]]], np.intp),
            np.array([plan.reached[positions[-1]]], np.intp),
        )


def _with_status(result: RTSPResult, status: str, message: str) -> RTSPResult:
    from dataclasses import replace

    return replace(result, status=status, message=message)


def cell_world(
    cell: str, robot: str | None = None, points: int | None = None, seed: int = 0, home_fallback: bool = False
) -> tuple[Any, Any]:
    """The arm and collision checker of a cell by name or folder (a :data:`WorldFactory` for
    :class:`SubTaskPool` with ``functools.partial``)."""
    from tasks.rtsp.pipeline import load_task_cell

    c, _pts, _nrm = load_task_cell(cell, robot=robot, n_points=points, seed=seed, home_fallback=home_fallback)
    return c.arm, c.checker
