"""The plan d-Cluster-RTSP executes: Cluster-RTSP up to the global cluster tour, IK sets kept.

:func:`initial_plan` runs Cluster-RTSP's stages without motion planning
(:func:`tasks.rtsp.pipeline.plan_stages`: IK, assignment, clustering, the global tour and the
cluster tours) and keeps the staged :class:`~tasks.rtsp.plan.RTSPPlan` (``TaskPlan.staged``)
with what re-planning needs: every task point's stored IK solutions (Algorithm 6 reads them
instead of solving IK again), its assigned configuration and cluster, the cluster tour and each
cluster's visiting order.  The executor plans every sub-task's motions into that RTSPPlan with
Cluster-RTSP's own stage (:meth:`TaskPlan.plan_subtask`, i.e.
:func:`tasks.rtsp.stages.plan_cluster_motions`), so what it executes went through the same
motion planning and post-processing as the Cluster-RTSP plan it is compared with.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

__all__ = ["TaskPlan", "initial_plan"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(eq=False)
class TaskPlan:
    """``points`` / ``normals`` (N, 3); ``ik_sets``: (S_i, d) per point; ``configurations`` (N, d)
    assigned (NaN rows: unreachable); ``labels`` (N,) cluster (-1: none); ``tour``: cluster
    labels in visiting order; ``sequence``: point indices in Cluster-RTSP's visiting order;
    ``home`` (d,); ``weights``: Eq. 6.1 w_j; ``planning_time_s``: wall time of the plan;
    ``result``: the sequencing :class:`~tasks.rtsp.result.RTSPResult`; ``staged``: the
    :class:`~tasks.rtsp.plan.RTSPPlan` of the stages, which the executor plans every sub-task
    into (:meth:`plan_subtask`; :func:`initial_plan` makes it)."""

    points: FloatArray
    normals: FloatArray
    ik_sets: list[FloatArray]
    configurations: FloatArray
    labels: IntArray
    tour: list[int]
    sequence: IntArray
    home: FloatArray
    weights: FloatArray
    planning_time_s: float
    yaw_step: float
    standoff: float
    result: Any = field(default=None, repr=False)
    staged: Any = field(default=None, repr=False)

    @property
    def has_ik(self) -> NDArray[np.bool_]:
        """(N,) True where the point has a stored IK solution."""
        return np.array([s.shape[0] > 0 for s in self.ik_sets], dtype=bool)

    def order_of(self, cluster: int) -> IntArray:
        """Points of ``cluster`` in Cluster-RTSP's visiting order."""
        seq = self.sequence
        out: IntArray = seq[self.labels[seq] == cluster].astype(np.intp)
        return out

    def add_points(self, cell: Any, points: FloatArray, normals: FloatArray) -> IntArray:
        """Append task points (their IK solved now, filtered against the static world); their
        configuration and cluster are left for the caller (NaN, -1).  Returns their indices."""
        from robots.arm.ik import solve_task_points
        from tasks.rtsp.points import check_task_points

        p, n = check_task_points(points, normals)
        sets = solve_task_points(cell.arm, cell.checker, p, n, yaw_step=self.yaw_step, standoff=self.standoff)
        first = self.points.shape[0]
        self.points = np.vstack([self.points, p])
        self.normals = np.vstack([self.normals, n])
        d = self.home.size
        self.ik_sets.extend(np.asarray(s, dtype=np.float64).reshape(-1, d) for s in sets)
        self.configurations = np.vstack([self.configurations, np.full((p.shape[0], d), np.nan)])
        self.labels = np.concatenate([self.labels, np.full(p.shape[0], -1, dtype=np.intp)])
        if self.staged is not None:  # the stages read the IK sets of the requested points
            self.staged.points = self.points.copy()
            self.staged.normals = self.normals.copy()
            self.staged.ik_sets = list(self.ik_sets)
        return np.arange(first, first + p.shape[0], dtype=np.intp)

    def row_of(self, point: int, configuration: FloatArray) -> int:
        """The row of ``configuration`` in ``point``'s stored IK set (reassignment picks stored
        solutions only); raises :class:`InvalidInputError` when it is not one of them."""
        sols = self.ik_sets[point]
        if sols.shape[0] == 0:
            raise InvalidInputError(f"task point {point} has no stored IK solution")
        gap = np.max(np.abs(sols - np.asarray(configuration, dtype=np.float64)), axis=1)
        row = int(np.argmin(gap))
        if gap[row] > 1e-9:
            raise InvalidInputError(
                f"configuration of task point {point} is not one of its stored IK solutions "
                f"(nearest off by {gap[row]:.3g} rad)"
            )
        return row

    def plan_subtask(
        self,
        cluster: int,
        order: list[int],
        configurations: FloatArray,
        start: FloatArray,
        planner: Any,
        tour: list[int],
    ) -> Any:
        """Plan the motions of sub-task ``cluster`` (its points ``order`` at ``configurations``,
        from ``start``) with Cluster-RTSP's stage :func:`tasks.rtsp.stages.plan_cluster_motions`
        on :attr:`staged`, the sub-task written as the cluster's tour first; ``tour``: the
        executor's cluster order (the staged global tour follows it after a re-clustering).
        Returns the :class:`~tasks.rtsp.plan.ClusterMotion` (``segments[i]`` the move to
        ``order[i]`` from the previous target; a failed one stays in the list)."""
        from tasks.rtsp.plan import ClusterTour, GlobalTour
        from tasks.rtsp.stages import plan_cluster_motions

        staged = self.staged
        if staged is None:
            raise InvalidInputError("the plan has no staged RTSPPlan (build it with initial_plan)")
        old = staged.visit_order()
        if old != [int(c) for c in tour]:
            # re-clustered (beyond the thesis): the new clusters have no entry / exit point (-1);
            # the moves start from the given configuration, so none is needed
            gt = staged.global_tour
            entry = {c: int(gt.entry_points[i]) for i, c in enumerate(old)}
            exit_ = {c: int(gt.exit_points[i]) for i, c in enumerate(old)}
            staged.global_tour = GlobalTour(
                np.asarray(tour, dtype=np.intp),
                np.array([entry.get(int(c), -1) for c in tour], dtype=np.intp),
                np.array([exit_.get(int(c), -1) for c in tour], dtype=np.intp),
            )
        rows = np.array([self.row_of(p, q) for p, q in zip(order, configurations, strict=True)], dtype=np.intp)
        staged.cluster_tours[cluster] = ClusterTour(
            cluster,
            np.asarray(order, dtype=np.intp),
            rows,
            np.asarray(configurations, dtype=np.float64).reshape(len(order), -1).copy(),
            np.asarray(start, dtype=np.float64).copy(),
        )
        return plan_cluster_motions(staged, cluster, planner, start_configuration=start)


def initial_plan(cell: Any, options: Any = None, *, seed: int = 0) -> TaskPlan:
    """Cluster-RTSP on ``cell`` (a :class:`robots.arm.cells.Cell`) up to the cluster tour.

    ``options``: a :class:`tasks.rtsp.pipeline.ClusterRTSP` (None: the thesis defaults with
    ``seed``); its ``plan_motion`` is set to False (motions are planned per sub-task)."""
    from tasks.rtsp.pipeline import ClusterRTSP, plan_stages

    opts = options if options is not None else ClusterRTSP(seed=seed)
    opts = replace(opts, plan_motion=False)
    t0 = time.perf_counter()
    yaw = float(cell.yaw_step) if opts.yaw_step is None else float(opts.yaw_step)
    off = float(cell.standoff) if opts.standoff is None else float(opts.standoff)
    staged = plan_stages(
        cell.arm,
        cell.checker,
        cell.points,
        cell.normals,
        opts,
        home=np.asarray(cell.home, dtype=np.float64),
        yaw_step=yaw,
        standoff=off,
    )
    wall = time.perf_counter() - t0
    result = staged.to_result(wall)
    # the executor recovers a failed move itself (Algorithms 6 / 7, the unreachable list and its
    # retries, the obstacle having moved on): no posture recovery inside its sub-task plans
    staged.options = replace(staged.options, recovery_postures=0)
    n = np.asarray(cell.points).shape[0]
    d = int(cell.arm.dof)
    sets = staged.ik_sets
    if sets is None or len(sets) != n:
        raise InvalidInputError(f"IK returned {0 if sets is None else len(sets)} sets for {n} points")
    configurations = np.full((n, d), np.nan)
    labels = np.full(n, -1, dtype=np.intp)
    configurations[result.sequence] = result.configurations
    labels[result.sequence] = result.labels
    tour: list[int] = []
    for lab in result.labels.tolist():
        if lab not in tour:
            tour.append(int(lab))
    return TaskPlan(
        points=np.asarray(cell.points, dtype=np.float64).copy(),
        normals=np.asarray(cell.normals, dtype=np.float64).copy(),
        ik_sets=[np.asarray(s, dtype=np.float64).reshape(-1, d) for s in sets],
        configurations=configurations,
        labels=labels,
        tour=tour,
        sequence=np.asarray(result.sequence, dtype=np.intp),
        home=np.asarray(result.home, dtype=np.float64).copy(),
        weights=np.asarray(result.extra["joint_weights"], dtype=np.float64),
        planning_time_s=wall,
        yaw_step=yaw,
        standoff=off,
        result=result,
        staged=staged,
    )
