"""Sub-tasks of partial planning (p-Cluster-RTSP, :mod:`tasks.rtsp.partial`): what a worker plans,
the worker pool, and the execution queue that releases verified sub-tasks only.

A sub-task is a cluster's tour and moves (or a chunk of its moves); workers are separate
processes (OMPL's ``solve`` holds the GIL), ``spawn``ed, each with its own arm, checker and
segment planner built by a picklable world factory.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import math
import multiprocessing
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.clustered_tsp import cluster_path
from tasks.rtsp.options import ClusterRTSP
from tasks.rtsp.recovery import PostureRecovery, TourContext
from tasks.rtsp.result import SegmentResult

__all__ = [
    "ExecutionQueue",
    "SubTask",
    "SubTaskPool",
    "SubTaskResult",
    "WorldFactory",
    "plan_subtask",
    "warm_up_planner",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
WorldFactory = Callable[[], tuple[Any, Any]]
"""A picklable callable returning ``(arm model, collision checker)``: each worker builds its own
(pinocchio's geometry data do not pickle)."""


@dataclass(frozen=True)
class SubTask:
    """Moves to plan in a worker: ``configurations`` (m, d) of a cluster's points (assigned, in
    the cluster's member order); ``order`` the local indices to visit, in order, when the tour is
    known (a chunk of it), else None and the worker solves the tour on ``distances`` (their block
    of the node matrix) from ``entry`` to ``exit`` (local indices; -1 / -1 with a single cluster:
    a closed tour through home, whose node is then row m of ``distances``); ``start`` the
    configuration before it, ``home`` (d,) and ``return_home`` (the last sub-task also plans the
    move home); ``context`` / ``rows`` the IK sets and the rows of ``configurations`` (aligned
    with them) for the posture recovery of a failed move (None: no recovery, a failed move is
    kept)."""

    position: int
    cluster: int
    configurations: FloatArray
    distances: FloatArray | None
    entry: int
    exit: int
    start: FloatArray
    home: FloatArray
    return_home: bool
    options: ClusterRTSP
    order: IntArray | None = None
    attempt: int = 0
    context: TourContext | None = None
    rows: IntArray | None = None


@dataclass(frozen=True)
class SubTaskResult:
    """A planned sub-task: ``order`` local indices in visiting order (a point left unreached by
    the posture recovery is not in it), ``segments`` (entry move first, the move home last when
    asked), ``planning_time_s`` the worker's wall time; ``rows`` / ``configurations`` the IK row
    and configuration of each visited point (None: the sub-task's own) and ``recoveries``."""

    position: int
    cluster: int
    order: IntArray
    segments: tuple[SegmentResult, ...]
    planning_time_s: float
    attempt: int
    rows: IntArray | None = None
    configurations: FloatArray | None = None
    recoveries: tuple[PostureRecovery, ...] = ()

    def end_configuration(self, task: SubTask) -> FloatArray:
        """Where the arm is after this sub-task's last point (its start when it visited none)."""
        if self.configurations is not None:
            return self.configurations[-1] if self.configurations.shape[0] else task.start
        return task.configurations[self.order[-1]] if self.order.size else task.start

    @property
    def verified(self) -> bool:
        """Every segment planned and passed the independent check."""
        return all(s.status != "failed" and s.verified for s in self.segments)


_WORKER: dict[str, Any] = {}


def _init_worker(world: WorldFactory, seed: int, motion: Any) -> None:
    """Worker start: its own arm, checker, segment planner and OMPL seed."""
    import faulthandler

    faulthandler.enable()
    from ompl_ext.logs import set_ompl_log_level
    from tasks.rtsp.motion import SegmentPlanner
    from tasks.rtsp.stages import seed_ompl_once

    set_ompl_log_level("warn")
    model, checker = world()
    seed_ompl_once(seed)
    planner = SegmentPlanner(model, checker, motion)
    warm_up_planner(planner, model, checker)
    _WORKER.update(model=model, checker=checker, planner=planner, motion=motion)


def warm_up_planner(planner: Any, model: Any, checker: Any) -> None:
    """One small straight move near home through ``planner``: the first time parameterisation and
    independent check of a process pay their set-up (25 ms on the KR6 cell C), charged to neither
    side of a comparison; no OMPL query, so OMPL's random stream is untouched."""
    home = np.asarray(model.home, dtype=np.float64)
    step = np.clip(home + 0.01, np.asarray(model.lower), np.asarray(model.upper))
    if checker.is_valid(home) and checker.is_valid(step):
        planner.plan(home, step)


def _ping() -> bool:
    return bool(_WORKER)


def plan_subtask(task: SubTask, planner: Any = None) -> SubTaskResult:
    """The tour and motions of one sub-task (in a worker, or here with a ``planner``)."""
    import itertools

    from tasks.rtsp.motion import SegmentPlanner

    t0 = time.perf_counter()
    if planner is None:
        planner = _WORKER["planner"]
        if task.options.motion != _WORKER["motion"]:
            planner = SegmentPlanner(_WORKER["model"], _WORKER["checker"], task.options.motion)
    opts = task.options
    m = task.configurations.shape[0]
    if task.order is not None:
        local = np.asarray(task.order, dtype=np.intp)
    elif task.entry < 0:  # one cluster: the closed tour through home (node m)
        from tasks.rtsp.tsp import solve_path

        nodes = np.arange(m + 1)
        assert task.distances is not None
        order = solve_path(task.distances, nodes, start=m, end=m, solver=opts.solver, seed=opts.seed, check=False)
        local = np.asarray(order[1:-1], dtype=np.intp)
    else:
        assert task.distances is not None
        local = cluster_path(task.distances, np.arange(m), task.entry, task.exit, solver=opts.solver, seed=opts.seed)
    if task.context is not None and task.rows is not None and opts.recovery_postures > 0:
        from tasks.rtsp.recovery import plan_tour_motions

        moves = plan_tour_motions(
            planner,
            task.start,
            task.context,
            local,
            np.asarray(task.rows, dtype=np.intp)[local],
            postures=opts.recovery_postures,
            recovery=_recovery_planner(planner, opts),
            home=task.home if task.return_home else None,
        )
        return SubTaskResult(
            task.position,
            task.cluster,
            moves.order,
            moves.segments,
            time.perf_counter() - t0,
            task.attempt,
            moves.rows,
            moves.configurations,
            moves.recoveries,
        )
    chain = np.vstack([task.start[None, :], task.configurations[local]])
    if task.return_home:
        chain = np.vstack([chain, task.home[None, :]])
    segments = tuple(planner.plan(a, b) for a, b in itertools.pairwise(chain))
    return SubTaskResult(task.position, task.cluster, local, segments, time.perf_counter() - t0, task.attempt)


def _recovery_planner(planner: Any, options: ClusterRTSP) -> Any:
    """The recovery's segment planner for ``planner`` (one per planner and time limit, kept)."""
    from tasks.rtsp.recovery import recovery_planner

    key = (id(planner), options.recovery_time_limit)
    cache = _WORKER.setdefault("recovery", {})
    if key not in cache:
        cache[key] = (planner, recovery_planner(planner, options))  # the planner kept: its id stays its own
    return cache[key][1]


class SubTaskPool:
    """Worker processes that plan sub-tasks (``spawn``ed: OMPL and pinocchio keep threads that a
    fork would copy half-way).  Starting them (imports, the arm and checker of ``world``) is not
    planning: :meth:`warm` waits for it, and a pool serves many plans (one per task, as a
    planning service would)."""

    def __init__(self, world: WorldFactory, options: ClusterRTSP, workers: int = 2) -> None:
        self.workers = workers
        self.options = options
        self._pool = cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(world, options.seed, options.motion),
        )
        self.warm_up_s = math.nan

    def warm(self) -> float:
        """Start every worker and wait until each is ready; returns the seconds it took."""
        t0 = time.perf_counter()
        # more pings than workers: each worker runs its initializer before its first item
        for f in [self._pool.submit(_ping) for _ in range(2 * self.workers)]:
            if not f.result():
                raise InvalidInputError("a sub-task worker failed to start")
        self.warm_up_s = time.perf_counter() - t0
        return self.warm_up_s

    def submit(self, task: SubTask) -> cf.Future[SubTaskResult]:
        """Plan ``task`` in a worker."""
        return self._pool.submit(plan_subtask, task)

    def close(self) -> None:
        """Stop the workers."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> SubTaskPool:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


class ExecutionQueue:
    """Planned sub-tasks waiting for execution, handed out in tour order, each only once every
    segment passed the independent check; a sub-task that failed it is planned again (``retries``
    times) and, failing still, ends the queue (the arm cannot go on past it)."""

    def __init__(self, count: int, resubmit: Callable[[int, int], cf.Future[SubTaskResult]], retries: int) -> None:
        self._count = count
        self._futures: dict[int, cf.Future[SubTaskResult]] = {}
        self._arrival: dict[int, float] = {}
        self._attempts: dict[int, int] = {}
        self._resubmit = resubmit
        self._retries = retries
        self._next = 0
        self.failed: SubTaskResult | None = None

    def add(self, position: int, future: cf.Future[SubTaskResult]) -> None:
        """Track the future of the sub-task at ``position``; its arrival time is recorded."""
        self._futures[position] = future
        self._attempts[position] = self._attempts.get(position, 0) + 1

        def arrived(_f: cf.Future[SubTaskResult], pos: int = position) -> None:
            self._arrival[pos] = time.perf_counter()

        future.add_done_callback(arrived)

    def next(self) -> tuple[SubTaskResult, float] | None:
        """The next sub-task in tour order and the time (``perf_counter``) it was verified;
        waits for it.  None when every sub-task was handed out or one failed for good."""
        if self._next >= self._count or self.failed is not None:
            return None
        position = self._next
        while True:
            result = self._futures[position].result()
            if result.verified:
                self._next += 1
                # the done-callback may run just after result() returned: then it arrived now
                return result, self._arrival.get(position, time.perf_counter())
            if self._attempts[position] > self._retries:
                log.warning(
                    "sub-task %d (cluster %d) failed the check %d times",
                    position,
                    result.cluster,
                    self._attempts[position],
                )
                self.failed = result
                return None
            self.add(position, self._resubmit(position, self._attempts[position]))

    def restart(self, position: int, future: cf.Future[SubTaskResult]) -> None:
        """Replace the sub-task at ``position`` (not handed out yet) by a new plan of it, e.g. from
        another start configuration: its earlier plan is cancelled or ignored, its retries reset."""
        if position < self._next:
            raise InvalidInputError(f"sub-task {position} was already handed out")
        old = self._futures.get(position)
        if old is not None:
            old.cancel()
        self._attempts[position] = 0
        self.add(position, future)

    def cancel(self) -> None:
        """Cancel every sub-task not started yet (after a failure, or when the caller stops)."""
        for future in self._futures.values():
            future.cancel()

    @property
    def attempts(self) -> dict[int, int]:
        """Plans made per sub-task position."""
        return dict(self._attempts)
