"""The motion stages of an RTSP plan (Algorithm 4 lines 16-18), per cluster: see :mod:`tasks.rtsp.stages`.

:func:`plan_cluster_motions` plans one cluster's entry move and inner moves (from any start
configuration: re-planning one cluster), :func:`plan_return_motion` the move home,
:func:`plan_motions` all of them along the global tour.  Re-exported by :mod:`tasks.rtsp.stages`.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.motion import SegmentPlanner
from tasks.rtsp.plan import ClusterMotion, RTSPPlan
from tasks.rtsp.result import SegmentResult

__all__ = [
    "ProgressCallback",
    "entry_configuration",
    "plan_cluster_motions",
    "plan_motions",
    "plan_return_motion",
    "seed_ompl_once",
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


def plan_cluster_motions(
    plan: RTSPPlan,
    cluster_id: int,
    planner: SegmentPlanner,
    *,
    start_configuration: FloatArray | None = None,
    on_segment: Callable[[SegmentResult], None] | None = None,
) -> ClusterMotion:
    """Stage 6 for one cluster: its entry move (from ``start_configuration``, default
    :func:`entry_configuration`) and one move per next point of its tour; ``on_segment`` is
    called after each."""
    tour = plan.cluster_tours.get(cluster_id)
    if tour is None:
        raise InvalidInputError(f"cluster {cluster_id} has no tour yet (run plan_cluster_tour first)")
    start = (
        entry_configuration(plan, cluster_id)
        if start_configuration is None
        else np.asarray(start_configuration, np.float64)
    )
    t0 = time.perf_counter()
    segments: list[SegmentResult] = []
    for a, b in itertools.pairwise(np.vstack([start[None, :], tour.configurations])):
        segments.append(planner.plan(a, b))
        if on_segment is not None:
            on_segment(segments[-1])
    motion = ClusterMotion(cluster_id, start, tuple(segments), time.perf_counter() - t0)
    plan.motions[cluster_id] = motion
    return motion


def plan_return_motion(
    plan: RTSPPlan, planner: SegmentPlanner, *, start_configuration: FloatArray | None = None
) -> SegmentResult:
    """The move from the last point (or ``start_configuration``) back home."""
    if start_configuration is not None:
        start = np.asarray(start_configuration, dtype=np.float64)
    else:
        configs = plan.configurations()
        start = configs[-1] if configs.shape[0] else plan.home
    plan.return_segment = planner.plan(start, plan.home)
    return plan.return_segment


def plan_motions(plan: RTSPPlan, model: Any, checker: Any, progress: ProgressCallback | None = None) -> None:
    """Stage 6 for the whole plan: every cluster's motions along the global tour, then home; the
    ``motion_planning`` and ``parameterisation`` seconds of the breakdown are their sums."""
    seed_ompl_once(plan.options.seed)
    planner = SegmentPlanner(model, checker, plan.options.motion)
    total = plan.sequence().size + 1
    done = [0]

    def tick(_segment: SegmentResult) -> None:
        done[0] += 1
        if progress is not None:
            progress("motion_planning", done[0], total)

    if progress is not None:
        progress("motion_planning", 0, total)
    for c in plan.visit_order():
        plan_cluster_motions(plan, c, planner, on_segment=tick)
    tick(plan_return_motion(plan, planner))
    segments = plan.segments()
    plan.breakdown_s["motion_planning"] = sum(s.planning_time_s for s in segments)
    plan.breakdown_s["parameterisation"] = sum(s.parameterisation_time_s for s in segments)
