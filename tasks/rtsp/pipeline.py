"""The whole RTSP pipeline (Algorithm 4): IK, sequencing, motion planning, time-parameterisation.

Python API::

    from tasks.rtsp import ClusterRTSP, plan
    result = plan("C", ClusterRTSP(method="cluster-rtsp", solver="2opt"), robot="kr6", n_points=300)
    print(result.execution_time_s, result.breakdown_s)
    result.save_json("plan.json")

:func:`plan` takes a cell (a generated cell name ``A``..``D``, ``pipe``, or a scenario folder, or
a loaded ``Cell``); :func:`plan_task` the parts (arm model, collision checker, points, normals).
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError, UnknownNameError
from tasks.rtsp.assignment import AssignmentOptions
from tasks.rtsp.motion import MotionOptions, SegmentPlanner
from tasks.rtsp.points import check_task_points
from tasks.rtsp.result import STAGES, RTSPResult, SegmentResult
from tasks.rtsp.sequencing import (
    MethodName,
    SequencingOptions,
    sequence_configurations,
    time_metric_cost,
)
from tasks.rtsp.xmeans import XMeansOptions

__all__ = ["IK_CHUNK", "ClusterRTSP", "ProgressCallback", "joint_weights", "plan", "plan_task"]

ProgressCallback = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: called by :func:`plan_task` after each chunk of IK
(``"ik"``, points) and each motion-planning segment (``"motion_planning"``, segments), so that a
caller can show progress (the library itself prints nothing)."""

IK_CHUNK = 25
"""Task points per IK call when a progress callback is given (IK is per point: same results)."""

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ClusterRTSP:
    """Options of an RTSP plan.

    ``method``: ``"cluster-rtsp"`` | ``"robotsp"`` | ``"tsp"`` (k = 1) | ``"fixed-k"``; ``k``: clusters
    of fixed-k; ``solver``: ``"2opt"`` (thesis) | ``"lkh"`` | ``"nn"``; ``metric``: joint distance of
    the clustered TSP (``"euclidean"`` rad, thesis; ``"weighted"``; ``"max_time"`` s;
    ``"trapezoid"`` s, the exact duration of a straight move under the scaled limits); ``b_s``/``b_0``:
    Eq. 6.2 biases; ``k_min``/``k_max``: X-means bounds (Table 6.3: 3, 40); ``bic_penalty``:
    ``"per_cluster"`` (pyclustering's; default, with XMeansOptions' author-code reading it gives the
    thesis's k = 3-8) or ``"total"`` (Eq. 6.6 as written: k reaches k_max); ``population``: Eq. 6.5
    over X-means centroids (``"xmeans"``) or Eq. 6.3 in closed form (``"exact"``); ``refine``:
    re-choose the configurations for the final order by the layered-graph shortest path;
    ``edge_rounds``: collision-aware re-solves of the tour (blocked straight edges made dearer);
    ``edge_check_resolution``: sample spacing (rad) of the straight-move checks that sequencing
    uses for its estimates (``edge_rounds``, ``"alternating"``; motion planning checks at
    ``motion.resolution``) - coarser than the planner's, since a missed thin obstacle only makes an
    estimate optimistic;
    ``joint_weights``: Eq. 6.1 w_j (None: from the arm geometry); ``plan_motion``: run motion
    planning and TOPP-RA; ``motion``: their options; ``yaw_step`` (rad) / ``standoff`` (m): IK
    discretisation of the free tool rotation and stand-off (None: the cell's); ``seed``.
    """

    method: MethodName = "cluster-rtsp"
    k: int = 3
    solver: str = "2opt"
    metric: str = "euclidean"
    b_s: float = 0.9
    b_0: float = 0.1
    k_min: int = 3
    k_max: int = 40
    bic_penalty: str = "per_cluster"
    population: str = "xmeans"
    refine: bool = False
    edge_rounds: int = 0
    edge_check_resolution: float = 0.05
    joint_weights: tuple[float, ...] | None = None
    plan_motion: bool = True
    motion: MotionOptions = field(default_factory=MotionOptions)
    yaw_step: float | None = None
    standoff: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        # method, solver and metric are checked by SequencingOptions (sequencing_options() below)
        if self.population not in ("xmeans", "exact"):
            raise UnknownNameError("assignment population", self.population, ("xmeans", "exact"))
        if not (math.isfinite(self.edge_check_resolution) and self.edge_check_resolution > 0):
            raise InvalidInputError(f"edge_check_resolution must be > 0 rad, got {self.edge_check_resolution}")
        if self.yaw_step is not None and not 0 < self.yaw_step <= 2 * math.pi:
            raise InvalidInputError(f"yaw_step must lie in (0, 2 pi], got {self.yaw_step}")
        if self.standoff is not None and not (math.isfinite(self.standoff) and self.standoff >= 0):
            raise InvalidInputError(f"standoff must be >= 0, got {self.standoff}")
        # the nested option classes validate method, solver, metric, b_s/b_0, k bounds, k
        self.sequencing_options()

    def sequencing_options(self) -> SequencingOptions:
        """The :class:`SequencingOptions` these options stand for."""
        return SequencingOptions(
            method=self.method,
            k=self.k,
            solver=self.solver,
            metric=self.metric,
            assignment=AssignmentOptions(b_s=self.b_s, b_0=self.b_0, population=self.population, seed=self.seed),
            clustering=XMeansOptions(k_min=self.k_min, k_max=self.k_max, seed=self.seed, penalty=self.bic_penalty),
            refine=self.refine,
            edge_rounds=self.edge_rounds,
            seed=self.seed,
        )


def joint_weights(model: Any, *, samples: int = 200, seed: int = 0, floor_ratio: float = 0.05) -> FloatArray:
    """Eq. 6.1 weights: for each joint, the largest distance of any downstream joint origin or the
    TCP from its axis (the largest displacement per radian of a robot point, [135]), maximised over
    random configurations; raised to at least ``floor_ratio`` times the largest weight."""
    from tasks.rtsp.assignment import joint_weights_from_model

    if not hasattr(model, "joint_frames_batch"):
        return joint_weights_from_model(model.fk_batch, model.lower, model.upper, samples=samples, seed=seed)
    rng = np.random.default_rng(seed)
    lo = np.maximum(model.lower, -math.pi)
    hi = np.minimum(model.upper, math.pi)
    q = rng.uniform(lo, hi, size=(samples, model.dof))
    frames = np.asarray(model.joint_frames_batch(q))  # (N, dof+1, 4, 4), last = TCP
    axes = np.einsum("nkij,kj->nki", frames[:, : model.dof, :3, :3], np.asarray(model.joint_axes))
    origins = frames[:, :, :3, 3]
    w = np.zeros(model.dof)
    for j in range(model.dof):
        lever = origins[:, j + 1 :] - origins[:, j : j + 1]
        along = np.einsum("nki,ni->nk", lever, axes[:, j])
        radial = np.linalg.norm(lever - along[..., None] * axes[:, j, None, :], axis=-1)
        w[j] = float(radial.max())
    top = float(w.max())
    out: FloatArray = np.maximum(w, floor_ratio * top) if top > 0 else np.ones(model.dof)
    return out


def _edge_checker(checker: Any, resolution: float) -> Callable[[FloatArray, FloatArray], NDArray[np.bool_]]:
    """Batch straight-edge validity through the collision checker (``ompl_ext.validity``)."""
    from ompl_ext.validity import check_edges

    def valid(a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        return np.asarray(check_edges(checker, a, b, resolution), dtype=bool)

    return valid


def _detour_timer(model: Any, checker: Any, motion: MotionOptions) -> Callable[[FloatArray, FloatArray], FloatArray]:
    """Durations (s; NaN when unplannable) of planned motions for blocked moves, one query each."""

    def timer(a: FloatArray, b: FloatArray) -> FloatArray:
        planner = SegmentPlanner(model, checker, replace(motion, improve_queries=0, verify=False))
        out = []
        for qa, qb in zip(a, b, strict=True):
            seg = planner.plan(qa, qb)
            out.append(seg.duration_s if seg.status != "failed" else math.nan)
        return np.asarray(out, dtype=np.float64)

    return timer


_OMPL_SEEDED: list[int] = []


def _seed_ompl_once(seed: int) -> None:
    """Seed OMPL's global RNG before its first use in this process (later seeds are refused by
    OMPL with an error line, so a second plan in one process keeps drawing from the first seed)."""
    if _OMPL_SEEDED:
        if _OMPL_SEEDED[0] != seed:
            log.info("OMPL already seeded with %d in this process; seed %d not applied", _OMPL_SEEDED[0], seed)
        return
    from ompl_ext.logs import seed_ompl

    seed_ompl(seed)
    _OMPL_SEEDED.append(seed)


def plan_task(
    model: Any,
    checker: Any,
    points: FloatArray,
    normals: FloatArray,
    options: ClusterRTSP | None = None,
    *,
    home: FloatArray | None = None,
    yaw_step: float = math.pi / 6,
    standoff: float = 1e-6,
    ik: Callable[..., list[FloatArray]] | None = None,
    progress: ProgressCallback | None = None,
) -> RTSPResult:
    """Plan the RTSP of ``points``/``normals`` (N,3) for arm ``model`` in the world of ``checker``.

    Raises :class:`InvalidInputError` for malformed points, a home configuration in collision or
    out of limits, or when no task point is reachable.  Unreachable points are reported in the
    result and left out; failed segments make the status ``"partial"``.  ``ik`` replaces
    ``robots.arm.ik.solve_task_points`` (same signature), e.g. with a cached or synthetic solver.
    ``progress`` (see :data:`ProgressCallback`) is told how far IK and motion planning are.
    """
    if ik is None:
        from robots.arm.ik import solve_task_points

        ik = solve_task_points

    opts = options if options is not None else ClusterRTSP()
    t_start = time.perf_counter()
    p, n = check_task_points(points, normals)
    q0 = np.asarray(model.home if home is None else home, dtype=np.float64)
    if q0.shape != (model.dof,) or not np.all(np.isfinite(q0)):
        raise InvalidInputError(f"home must be {model.dof} finite joint values, got {q0}")
    if np.any(q0 < model.lower - 1e-9) or np.any(q0 > model.upper + 1e-9):
        raise InvalidInputError(f"home configuration {np.round(q0, 4).tolist()} is outside the joint limits")
    if not checker.is_valid(q0):
        raise InvalidInputError(f"home configuration {np.round(q0, 4).tolist()} is in collision")
    step = opts.yaw_step if opts.yaw_step is not None else yaw_step
    off = opts.standoff if opts.standoff is not None else standoff
    breakdown = dict.fromkeys(STAGES, 0.0)
    t0 = time.perf_counter()
    if progress is None:
        ik_sets = ik(model, checker, p, n, yaw_step=step, standoff=off)
    else:
        ik_sets = []
        progress("ik", 0, p.shape[0])
        for first in range(0, p.shape[0], IK_CHUNK):
            chunk = slice(first, first + IK_CHUNK)
            ik_sets.extend(ik(model, checker, p[chunk], n[chunk], yaw_step=step, standoff=off))
            progress("ik", min(first + IK_CHUNK, p.shape[0]), p.shape[0])
    breakdown["ik"] = time.perf_counter() - t0
    sizes = np.array([np.shape(s)[0] for s in ik_sets], dtype=np.intp)
    reached = np.flatnonzero(sizes > 0)
    unreachable = np.flatnonzero(sizes == 0)
    if reached.size == 0:
        raise InvalidInputError(f"none of the {p.shape[0]} task points is reachable without collision")
    if unreachable.size:
        log.info("%d of %d task points unreachable", unreachable.size, p.shape[0])
    weights = (
        np.asarray(opts.joint_weights, dtype=np.float64) if opts.joint_weights is not None else joint_weights(model)
    )
    home_point = np.asarray(model.fk(q0))[:3, 3]
    # the limits the trajectories will use (TOPP-RA at velocity/acceleration_scale of the rated ones)
    vel = np.asarray(model.velocity_limits, dtype=np.float64) * opts.motion.velocity_scale
    acc = np.asarray(model.acceleration_limits, dtype=np.float64) * opts.motion.acceleration_scale
    if opts.plan_motion:
        _seed_ompl_once(opts.seed)  # before sequencing: "alternating" plans calibration moves
    seq = sequence_configurations(
        [np.asarray(ik_sets[i], dtype=np.float64) for i in reached],
        q0,
        options=opts.sequencing_options(),
        points=p[reached],
        home_point=home_point,
        velocity_limits=vel,
        acceleration_limits=acc,
        joint_weights=weights,
        edge_valid=(
            _edge_checker(checker, opts.edge_check_resolution)
            if opts.edge_rounds > 0 or opts.method == "alternating"
            else None
        ),
        detour_time=(
            _detour_timer(model, checker, opts.motion) if opts.method == "alternating" and opts.plan_motion else None
        ),
    )
    for key, value in seq.breakdown_s.items():
        breakdown[key] = breakdown.get(key, 0.0) + value
    sequence = reached[seq.order]
    estimate = time_metric_cost(seq.configurations, q0, vel, acc)
    segments: list[SegmentResult] = []
    status = "sequenced"
    execution = math.nan
    message = ""
    if opts.plan_motion:
        _seed_ompl_once(opts.seed)
        planner = SegmentPlanner(model, checker, opts.motion)
        chain = np.vstack([q0[None, :], seq.configurations, q0[None, :]])
        total = chain.shape[0] - 1
        if progress is not None:
            progress("motion_planning", 0, total)
        for a, b in itertools.pairwise(chain):
            segments.append(planner.plan(a, b))
            if progress is not None:
                progress("motion_planning", len(segments), total)
        breakdown["motion_planning"] = sum(s.planning_time_s for s in segments)
        breakdown["parameterisation"] = sum(s.parameterisation_time_s for s in segments)
        failed = [i for i, s in enumerate(segments) if s.status == "failed"]
        unverified = [i for i, s in enumerate(segments) if s.status != "failed" and not s.verified]
        execution = float(sum(s.duration_s for s in segments if s.status != "failed"))
        status = "success" if not failed and not unverified else "partial"
        if failed or unverified:
            message = f"{len(failed)} segments failed, {len(unverified)} failed the independent check"
    planning_time = time.perf_counter() - t_start
    counts = {
        "direct": sum(s.status == "direct" for s in segments),
        "planned": sum(s.status == "planned" for s in segments),
        "failed": sum(s.status == "failed" for s in segments),
    }
    return RTSPResult(
        status=status,
        method=opts.method,
        points_requested=int(p.shape[0]),
        unreachable=unreachable.astype(np.intp),
        sequence=sequence.astype(np.intp),
        configurations=seq.configurations,
        labels=seq.labels,
        clusters=seq.clusters,
        home=q0,
        execution_time_s=execution,
        planning_time_s=planning_time,
        breakdown_s=breakdown,
        segments=tuple(segments),
        estimated_cost=estimate,
        message=message,
        extra={
            "ik_solutions": int(sizes.sum()),
            "sequencing_cost": seq.cost,
            "segments": counts,
            "solver": opts.solver,
            "metric": opts.metric,
            "planner": opts.motion.planner,
            "joint_weights": weights.tolist(),
            "home_point": home_point.tolist(),
        },
        points=p,
    )


def plan(
    cell: Any,
    options: ClusterRTSP | None = None,
    *,
    robot: str | None = None,
    n_points: int | None = None,
    points: FloatArray | None = None,
    normals: FloatArray | None = None,
    progress: ProgressCallback | None = None,
) -> RTSPResult:
    """Plan an RTSP on ``cell``: a generated cell name (``A``..``D``, ``pipe``), a scenario folder,
    or a loaded ``Cell``.  ``robot`` picks the arm of a generated cell; ``n_points`` asks a
    generated cell for that many points (a scenario's points are subsampled evenly to it);
    ``points``/``normals`` replace the cell's task points; ``progress`` as in :func:`plan_task`."""
    from robots.arm.cells import load_cell

    opts = options if options is not None else ClusterRTSP()
    if n_points is not None and n_points < 1:
        raise InvalidInputError(f"n_points must be >= 1, got {n_points}")
    c = load_cell(cell, robot=robot, points=n_points, seed=opts.seed) if isinstance(cell, str) else cell
    pts = np.asarray(c.points if points is None else points, dtype=np.float64)
    nrm = np.asarray(c.normals if normals is None else normals, dtype=np.float64)
    if points is None and n_points is not None and pts.shape[0] > n_points:
        keep = np.linspace(0, pts.shape[0] - 1, n_points).round().astype(np.intp)
        pts, nrm = pts[keep], nrm[keep]
    return plan_task(
        c.arm,
        c.checker,
        pts,
        nrm,
        opts,
        home=np.asarray(c.home, dtype=np.float64),
        yaw_step=float(c.yaw_step),
        standoff=float(c.standoff),
        progress=progress,
    )
