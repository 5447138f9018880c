"""The motion stages of an RTSP plan (Algorithm 4 lines 16-18), per cluster: see :mod:`tasks.rtsp.stages`.

:func:`plan_cluster_motions` plans one cluster's entry move and inner moves (from any start
configuration: re-planning one cluster), :func:`plan_return_motion` the move home,
:func:`plan_motions` all of them along the global tour.  Re-exported by :mod:`tasks.rtsp.stages`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.motion import SegmentPlanner
from tasks.rtsp.plan import ClusterMotion, ClusterTour, RTSPPlan
from tasks.rtsp.recovery import TourContext, plan_tour_motions, recovery_planner
from tasks.rtsp.result import SegmentResult

__all__ = [
    "ProgressCallback",
    "entry_configuration",
    "plan_cluster_motions",
    "plan_motions",
    "plan_return_motion",
    "seed_ompl_once",
    "tour_context",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]

ProgressCallback = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: told after each chunk of IK (``"ik"``, points) and each
motion-planning segment (``"motion_planning"``, segments); the library itself prints nothing."""


def _position(plan: RTSPPlan, cluster_id: int) -> int:
    order = plan.visit_order()
    if cluster_id not in order:
        raise InvalidInputError(f"cluster {cluster_id} is not in the global tour {order}")
    return order.index(cluster_id)


_OMPL_SEEDED: list[int] = []


def seed_ompl_once(seed: int) -> None:
    """Seed OMPL's global RNG before its first use in this process (later seeds are refused by
    OMPL with an error line, so a second plan in one process keeps drawing from the first seed)."""
    if _OMPL_SEEDED:
        if _OMPL_SEEDED[0] != seed:
            log.info("OMPL already seeded with %d in this process; seed %d not applied", _OMPL_SEEDED[0], seed)
        return
    from ompl_ext.logs import seed_ompl

    seed_ompl(seed)
    _OMPL_SEEDED.append(seed)


def entry_configuration(plan: RTSPPlan, cluster_id: int) -> FloatArray:
    """The configuration the arm is at before ``cluster_id``: home for the first cluster, else the
    last configuration of the previous cluster's tour."""
    t = _position(plan, cluster_id)
    if t == 0:
        return plan.home.copy()
    prev = plan.visit_order()[t - 1]
    tour = plan.cluster_tours.get(prev)
    if tour is None:
        raise InvalidInputError(f"cluster {prev} (before {cluster_id}) has no tour yet")
    if tour.points.size == 0:
        return entry_configuration(plan, prev)
    return np.asarray(tour.configurations[-1], dtype=np.float64).copy()


def tour_context(plan: RTSPPlan, cluster_id: int, points: Any) -> TourContext:
    """The :class:`~tasks.rtsp.recovery.TourContext` of ``points`` (requested-point indices of
    ``cluster_id``, local index = position in ``points``): what a posture recovery needs to
    re-plan the rest of the cluster's tour."""
    if plan.ik_sets is None or plan.global_tour is None:
        raise InvalidInputError("the plan has no IK stage or global tour yet")
    pts = np.asarray(points, dtype=np.intp)
    exit_point = int(plan.global_tour.exit_points[_position(plan, cluster_id)])
    single = plan.global_tour.cluster_order.size == 1  # one cluster: the tour ends at home
    exits = [] if single else np.flatnonzero(pts == exit_point).tolist()
    return TourContext(
        pts,
        tuple(np.asarray(plan.ik_sets[int(p)], dtype=np.float64) for p in pts),
        plan.options.method,
        int(exits[0]) if exits else -1,
        plan.joint_weights,
        plan.velocity_limits,
        plan.acceleration_limits,
        plan.home,
        plan.options,
    )


def plan_cluster_motions(
    plan: RTSPPlan,
    cluster_id: int,
    planner: SegmentPlanner,
    *,
    start_configuration: FloatArray | None = None,
    on_segment: Callable[[SegmentResult], None] | None = None,
    recovery: SegmentPlanner | None = None,
) -> ClusterMotion:
    """Stage 6 for one cluster: its entry move (from ``start_configuration``, default
    :func:`entry_configuration`) and one move per next point of its tour; ``on_segment`` is
    called after each.  A move that fails is recovered (:mod:`tasks.rtsp.recovery`, at most the
    options' ``recovery_postures`` other postures, planned by ``recovery``, default
    :func:`~tasks.rtsp.recovery.recovery_planner`): the cluster's tour is then stored with the
    re-chosen rows and order, without the points left unreached, and the records kept in the
    motion."""
    tour = plan.cluster_tours.get(cluster_id)
    if tour is None:
        raise InvalidInputError(f"cluster {cluster_id} has no tour yet (run plan_cluster_tour first)")
    start = (
        entry_configuration(plan, cluster_id)
        if start_configuration is None
        else np.asarray(start_configuration, np.float64)
    )
    t0 = time.perf_counter()
    opts = plan.options
    if recovery is None and opts.recovery_postures > 0:
        recovery = recovery_planner(planner, opts)
    context = tour_context(plan, cluster_id, tour.points)
    moves = plan_tour_motions(
        planner,
        start,
        context,
        np.arange(tour.points.size, dtype=np.intp),
        tour.choice,
        postures=opts.recovery_postures,
        recovery=recovery,
        on_segment=on_segment,
    )
    if moves.recoveries:
        plan.cluster_tours[cluster_id] = ClusterTour(
            cluster_id, tour.points[moves.order], moves.rows, moves.configurations, tour.start_configuration
        )
    motion = ClusterMotion(cluster_id, start, moves.segments, time.perf_counter() - t0, moves.recoveries)
    plan.motions[cluster_id] = motion
    return motion


def plan_return_motion(
    plan: RTSPPlan,
    planner: SegmentPlanner,
    *,
    start_configuration: FloatArray | None = None,
    recovery: SegmentPlanner | None = None,
) -> SegmentResult:
    """The move from the last point (or ``start_configuration``) back home.  When it fails from
    the last point it is recovered (:mod:`tasks.rtsp.home_recovery`: tried again from the arm's
    earlier configurations, reached back along its own moves; at most the options'
    ``recovery_postures`` + 1 of them, planned by ``recovery``, default
    :func:`~tasks.rtsp.recovery.recovery_planner`) and the record kept in ``plan.return_recovery``."""
    plan.return_recovery = None
    if start_configuration is not None:
        start = np.asarray(start_configuration, dtype=np.float64)
    else:
        configs = plan.configurations()
        start = configs[-1] if configs.shape[0] else plan.home
    segment = planner.plan(start, plan.home)
    postures = plan.options.recovery_postures
    if start_configuration is None and postures > 0 and (segment.status == "failed" or not segment.verified):
        from tasks.rtsp.home_recovery import recover_return

        moves = tuple(s for c in plan.visit_order() if c in plan.motions for s in plan.motions[c].segments)
        if recovery is None:
            recovery = recovery_planner(planner, plan.options)
        segment, plan.return_recovery = recover_return(
            planner, recovery, moves, plan.sequence(), plan.home, segment, postures
        )
    plan.return_segment = segment
    return segment


def plan_motions(plan: RTSPPlan, model: Any, checker: Any, progress: ProgressCallback | None = None) -> None:
    """Stage 6 for the whole plan: every cluster's motions along the global tour, then home; the
    ``motion_planning`` and ``parameterisation`` seconds of the breakdown are their sums."""
    seed_ompl_once(plan.options.seed)
    planner = SegmentPlanner(model, checker, plan.options.motion)
    recovery = recovery_planner(planner, plan.options) if plan.options.recovery_postures > 0 else None
    total = plan.sequence().size + 1
    done = [0]

    def tick(_segment: SegmentResult) -> None:
        done[0] += 1
        if progress is not None:
            progress("motion_planning", done[0], total)

    if progress is not None:
        progress("motion_planning", 0, total)
    for c in plan.visit_order():
        plan_cluster_motions(plan, c, planner, on_segment=tick, recovery=recovery)
    tick(plan_return_motion(plan, planner, recovery=recovery))
    segments = plan.segments()
    # the failed moves and the recoveries' candidate moves are motion planning too
    plan.breakdown_s["motion_planning"] = (
        sum(s.planning_time_s for s in segments)
        + sum(r.planning_time_s for r in plan.recoveries())
        + (0.0 if plan.return_recovery is None else plan.return_recovery.planning_time_s)
    )
    plan.breakdown_s["parameterisation"] = sum(s.parameterisation_time_s for s in segments)
