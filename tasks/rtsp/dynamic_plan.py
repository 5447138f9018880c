"""The plan d-Cluster-RTSP executes: Cluster-RTSP up to the global cluster tour, IK sets kept.

:func:`initial_plan` runs :func:`tasks.rtsp.pipeline.plan_task` without motion planning (IK,
assignment, clustering, the clustered tour) and keeps what re-planning needs: every task point's
stored IK solutions (Algorithm 6 reads them instead of solving IK again), its assigned
configuration and cluster, the cluster tour and each cluster's visiting order.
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
    ``result``: the sequencing :class:`~tasks.rtsp.result.RTSPResult`."""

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
        return np.arange(first, first + p.shape[0], dtype=np.intp)


def initial_plan(cell: Any, options: Any = None, *, seed: int = 0) -> TaskPlan:
    """Cluster-RTSP on ``cell`` (a :class:`robots.arm.cells.Cell`) up to the cluster tour.

    ``options``: a :class:`tasks.rtsp.pipeline.ClusterRTSP` (None: the thesis defaults with
    ``seed``); its ``plan_motion`` is set to False (motions are planned per sub-task)."""
    from robots.arm.ik import solve_task_points
    from tasks.rtsp.pipeline import ClusterRTSP, plan_task

    opts = options if options is not None else ClusterRTSP(seed=seed)
    opts = replace(opts, plan_motion=False)
    captured: list[FloatArray] = []

    def ik(*args: Any, **kwargs: Any) -> list[FloatArray]:
        sets = solve_task_points(*args, **kwargs)
        captured.extend(sets)
        return sets

    t0 = time.perf_counter()
    yaw = float(cell.yaw_step) if opts.yaw_step is None else float(opts.yaw_step)
    off = float(cell.standoff) if opts.standoff is None else float(opts.standoff)
    result = plan_task(
        cell.arm,
        cell.checker,
        cell.points,
        cell.normals,
        opts,
        home=np.asarray(cell.home, dtype=np.float64),
        yaw_step=yaw,
        standoff=off,
        ik=ik,
    )
    wall = time.perf_counter() - t0
    n = np.asarray(cell.points).shape[0]
    d = int(cell.arm.dof)
    if len(captured) != n:
        raise InvalidInputError(f"IK returned {len(captured)} sets for {n} points")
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
        ik_sets=[np.asarray(s, dtype=np.float64).reshape(-1, d) for s in captured],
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
    )
