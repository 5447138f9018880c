"""The stages of an RTSP plan (Algorithm 4), each callable on its own, the per-cluster ones for one cluster.

In pipeline order, each filling its part of an :class:`~tasks.rtsp.plan.RTSPPlan`::

    plan = new_plan(arm, points, normals, ClusterRTSP(), home=q0)
    solve_ik(plan, arm, checker, yaw_step=math.pi / 6, standoff=0.0)   # IK sets
    assign(plan)                   # Algorithm 5
    cluster(plan)                  # X-means in joint space: labels, centroids
    plan_global_tour(plan)         # cluster order, entry and exit points
    for c in plan.visit_order():
        plan_cluster_tour(plan, c)     # open tour inside the cluster, entry -> exit
    planner = SegmentPlanner(arm, checker, plan.options.motion)
    for c in plan.visit_order():
        plan_cluster_motions(plan, c, planner)   # entry move + inner moves
    plan_return_motion(plan, planner)

:func:`sequence` runs the sequencing stages of the plan's method (and the whole-sequence options
``edge_rounds`` and ``refine`` after them); :func:`plan_motions` every motion.  Re-running one
cluster: :func:`plan_cluster_tour` with ``start_configuration`` (and ``points``, the ones left)
solves its tour from a given state, :func:`plan_cluster_motions` with ``start_configuration``
plans its moves from there (partial and dynamic planning, thesis ch. 7).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.assignment import arm_joint_weights, assign_configurations
from tasks.rtsp.cluster_rtsp import _collision_aware_tour, cluster_configurations, metric_scale, refine_choice
from tasks.rtsp.clustered_tsp import ClusteredTour, cluster_path, global_cluster_tour
from tasks.rtsp.metrics import configuration_distances
from tasks.rtsp.motion import SegmentPlanner
from tasks.rtsp.motion_options import MotionOptions
from tasks.rtsp.motion_stages import (
    ProgressCallback,
    _position,
    entry_configuration,
    plan_cluster_motions,
    plan_motions,
    plan_return_motion,
    seed_ompl_once,
    tour_context,
)
from tasks.rtsp.options import ClusterRTSP
from tasks.rtsp.plan import Assignment, Clusters, ClusterTour, GlobalTour, RTSPPlan
from tasks.rtsp.points import check_task_points
from tasks.rtsp.sequencing import sequence_configurations
from tasks.rtsp.tsp import path_length, solve_path

__all__ = [
    "CLUSTER_METHODS",
    "IK_CHUNK",
    "ProgressCallback",
    "assign",
    "cluster",
    "entry_configuration",
    "new_plan",
    "plan_cluster_motions",
    "plan_cluster_tour",
    "plan_global_tour",
    "plan_motions",
    "plan_return_motion",
    "seed_ompl_once",
    "sequence",
    "solve_ik",
    "tour_context",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

IK_CHUNK = 25
"""Task points per IK call when a progress callback is given (IK is per point: same results)."""

CLUSTER_METHODS: tuple[str, ...] = ("cluster-rtsp", "fixed-k", "tsp")
"""Methods sequenced stage by stage (assignment, clustering, global tour, cluster tours); the
others (``robotsp``, ``alternating``) sequence all points at once and make one cluster of them."""


def new_plan(
    model: Any, points: FloatArray, normals: FloatArray, options: ClusterRTSP | None = None, *, home: Any = None
) -> RTSPPlan:
    """An empty plan for arm ``model`` (its home unless ``home``): points, limits and weights checked.

    Raises :class:`InvalidInputError` for malformed points or a home out of limits (the collision
    check of the home is :func:`solve_ik`'s, which has the checker)."""
    opts = options if options is not None else ClusterRTSP()
    p, n = check_task_points(points, normals)
    q0 = np.asarray(model.home if home is None else home, dtype=np.float64)
    if q0.shape != (model.dof,) or not np.all(np.isfinite(q0)):
        raise InvalidInputError(f"home must be {model.dof} finite joint values, got {q0}")
    if np.any(q0 < model.lower - 1e-9) or np.any(q0 > model.upper + 1e-9):
        raise InvalidInputError(f"home configuration {np.round(q0, 4).tolist()} is outside the joint limits")
    weights = (
        np.asarray(opts.joint_weights, dtype=np.float64) if opts.joint_weights is not None else arm_joint_weights(model)
    )
    # the limits the trajectories will use (TOPP-RA at velocity/acceleration_scale of the rated ones)
    vel = np.asarray(model.velocity_limits, dtype=np.float64) * opts.motion.velocity_scale
    acc = np.asarray(model.acceleration_limits, dtype=np.float64) * opts.motion.acceleration_scale
    return RTSPPlan(opts, p, n, q0, vel, acc, weights, np.asarray(model.fk(q0), dtype=np.float64)[:3, 3])


def solve_ik(
    plan: RTSPPlan,
    model: Any,
    checker: Any,
    *,
    yaw_step: float = math.pi / 6,
    standoff: float = 1e-6,
    ik: Callable[..., list[FloatArray]] | None = None,
    progress: ProgressCallback | None = None,
) -> list[FloatArray]:
    """Stage 1: every collision-free IK solution of every point (the options' ``yaw_step`` /
    ``standoff`` / ``ik_sampling`` win over the arguments).  ``ik`` replaces
    ``robots.arm.ik.solve_task_points`` (same signature).  Raises :class:`InvalidInputError`
    when the home is in collision or no point is reachable."""
    if not checker.is_valid(plan.home):
        raise InvalidInputError(f"home configuration {np.round(plan.home, 4).tolist()} is in collision")
    if ik is None:
        from robots.arm.ik import solve_task_points

        ik = solve_task_points
    opts = plan.options
    step = opts.yaw_step if opts.yaw_step is not None else yaw_step
    off = opts.standoff if opts.standoff is not None else standoff
    kwargs: dict[str, Any] = {"yaw_step": step, "standoff": off}
    if opts.ik_options() is not None:
        kwargs["options"] = opts.ik_options()
    p, n = plan.points, plan.normals
    t0 = time.perf_counter()
    if progress is None:
        sets = ik(model, checker, p, n, **kwargs)
    else:
        sets = []
        progress("ik", 0, p.shape[0])
        for first in range(0, p.shape[0], IK_CHUNK):
            chunk = slice(first, first + IK_CHUNK)
            sets.extend(ik(model, checker, p[chunk], n[chunk], **kwargs))
            progress("ik", min(first + IK_CHUNK, p.shape[0]), p.shape[0])
    plan.breakdown_s["ik"] = time.perf_counter() - t0
    plan.ik_sets = [np.asarray(s, dtype=np.float64).reshape(-1, plan.dof) for s in sets]
    if plan.reached.size == 0:
        raise InvalidInputError(f"none of the {p.shape[0]} task points is reachable without collision")
    if plan.unreachable.size:
        log.info("%d of %d task points unreachable", plan.unreachable.size, p.shape[0])
    return plan.ik_sets


def _reached_sets(plan: RTSPPlan) -> list[FloatArray]:
    if plan.ik_sets is None:
        raise InvalidInputError("the plan has no IK stage yet (run solve_ik first)")
    return [plan.ik_sets[i] for i in plan.reached]


def assign(plan: RTSPPlan) -> Assignment:
    """Stage 2 (Algorithm 5): one configuration per reached point."""
    seq = plan.options.sequencing_options()
    t0 = time.perf_counter()
    a_opts = seq.assignment if seq.assignment.seed == seq.seed else replace(seq.assignment, seed=seq.seed)
    result = assign_configurations(_reached_sets(plan), plan.home, plan.joint_weights, a_opts)
    plan.breakdown_s["assignment"] = plan.breakdown_s.get("assignment", 0.0) + time.perf_counter() - t0
    plan.assignment = Assignment(np.asarray(result.choice, dtype=np.intp), result.configurations)
    plan.distances = None
    return plan.assignment


def cluster(plan: RTSPPlan) -> Clusters:
    """Stage 3: the assigned configurations clustered in joint space (X-means, k-means or one)."""
    if plan.assignment is None:
        raise InvalidInputError("the plan has no assignment yet (run assign first)")
    seq = plan.options.sequencing_options()
    t0 = time.perf_counter()
    q = plan.assignment.configurations
    labels, centroids = cluster_configurations(
        q, seq, metric_scale(seq, plan.dof, plan.joint_weights, plan.velocity_limits)
    )
    plan.breakdown_s["clustering"] = plan.breakdown_s.get("clustering", 0.0) + time.perf_counter() - t0
    plan.clusters = Clusters(labels, centroids)
    return plan.clusters


def _node_distances(plan: RTSPPlan) -> FloatArray:
    """The node matrix ``[home, reached...]`` in the tour metric (cached on the plan)."""
    if plan.distances is None:
        if plan.assignment is None:
            raise InvalidInputError("the plan has no assignment yet (run assign first)")
        nodes = np.vstack([plan.home[None, :], plan.assignment.configurations])
        plan.distances = _distances(plan, nodes)
    return plan.distances


def _distances(plan: RTSPPlan, nodes: FloatArray) -> FloatArray:
    return configuration_distances(
        nodes,
        metric=plan.options.metric,
        weights=plan.joint_weights,
        velocity_limits=plan.velocity_limits,
        acceleration_limits=plan.acceleration_limits,
    )


def plan_global_tour(plan: RTSPPlan) -> GlobalTour:
    """Stage 4 (thesis 6.2.2.3 step 1-2): the cluster order and each cluster's entry and exit
    point.  With one cluster the entry and exit are -1 until :func:`plan_cluster_tour` solves the
    closed tour through home (the plain TSP, k = 1)."""
    if plan.clusters is None:
        raise InvalidInputError("the plan has no clusters yet (run cluster first)")
    t0 = time.perf_counter()
    dist = _node_distances(plan)
    labels = np.concatenate(([-1], plan.clusters.labels))
    glob = global_cluster_tour(
        dist, labels, 0, solver=plan.options.solver, seed=plan.options.seed, cluster_order=plan.options.cluster_order
    )
    reached = plan.reached

    def to_points(nodes: IntArray) -> IntArray:
        return np.where(nodes >= 1, reached[np.maximum(nodes - 1, 0)], -1).astype(np.intp)

    plan.global_tour = GlobalTour(glob.visit, to_points(glob.entries), to_points(glob.exits))
    plan.cluster_tours.clear()
    plan.motions.clear()
    plan.return_segment = None
    plan.return_recovery = None
    plan.breakdown_s["tsp"] = plan.breakdown_s.get("tsp", 0.0) + time.perf_counter() - t0
    return plan.global_tour


def _reached_index(plan: RTSPPlan) -> dict[int, int]:
    return {int(p): k for k, p in enumerate(plan.reached)}


def _set_tour(
    plan: RTSPPlan, cluster_id: int, positions: IntArray, choice: IntArray, start: FloatArray | None
) -> ClusterTour:
    """Store a cluster tour given as positions into ``plan.reached`` and IK rows."""
    sets = _reached_sets(plan)
    configs = (
        np.vstack([sets[k][c] for k, c in zip(positions, choice, strict=True)])
        if positions.size
        else np.zeros((0, plan.dof))
    )
    tour = ClusterTour(cluster_id, plan.reached[positions].astype(np.intp), choice.astype(np.intp), configs, start)
    plan.cluster_tours[cluster_id] = tour
    plan.motions.pop(cluster_id, None)
    return tour


def plan_cluster_tour(
    plan: RTSPPlan,
    cluster_id: int,
    *,
    start_configuration: FloatArray | None = None,
    points: Sequence[int] | None = None,
) -> ClusterTour:
    """Stage 5 for one cluster: the open tour through its points.

    Default: from the cluster's entry point to its exit point on the plan's node matrix (the
    thesis's 6.2.2.3 step 3; with one cluster the closed tour through home).  With
    ``start_configuration`` (d,) and/or ``points`` (requested-point indices, a subset of the
    cluster: the ones left): from that configuration (default: the one before the cluster,
    :func:`entry_configuration`) through those points, ending at the exit point when it is among
    them (else anywhere), each point at its current configuration (its tour's, else its
    assignment's).  The per-cluster result has no ``refine`` (a whole-sequence option)."""
    if plan.global_tour is None or plan.assignment is None or plan.clusters is None:
        raise InvalidInputError("the plan has no global tour yet (run plan_global_tour first)")
    t_pos = _position(plan, cluster_id)
    opts = plan.options
    t0 = time.perf_counter()
    index = _reached_index(plan)
    members = np.flatnonzero(plan.clusters.labels == cluster_id).astype(np.intp)  # positions in reached
    if start_configuration is None and points is None:
        dist = _node_distances(plan)
        nodes = members + 1
        if plan.global_tour.cluster_order.size == 1:  # plain TSP: a closed tour through home
            order = solve_path(
                dist, np.append(nodes, 0), start=0, end=0, solver=opts.solver, seed=opts.seed, check=False
            )
            path = np.asarray(order[1:-1], dtype=np.intp)
            plan.global_tour = GlobalTour(
                plan.global_tour.cluster_order,
                np.array([plan.reached[path[0] - 1]], dtype=np.intp),
                np.array([plan.reached[path[-1] - 1]], dtype=np.intp),
            )
        else:
            entry = index[int(plan.global_tour.entry_points[t_pos])] + 1
            exit_ = index[int(plan.global_tour.exit_points[t_pos])] + 1
            path = cluster_path(dist, nodes, entry, exit_, solver=opts.solver, seed=opts.seed)
        positions = path - 1
        tour = _set_tour(plan, cluster_id, positions, plan.assignment.choice[positions], None)
        plan.breakdown_s["tsp"] = plan.breakdown_s.get("tsp", 0.0) + time.perf_counter() - t0
        return tour
    wanted = members if points is None else np.array([_member(plan, index, cluster_id, p) for p in points], np.intp)
    start = (
        entry_configuration(plan, cluster_id)
        if start_configuration is None
        else np.asarray(start_configuration, np.float64)
    )
    if start.shape != (plan.dof,):
        raise InvalidInputError(f"start_configuration must have {plan.dof} joint values, got shape {start.shape}")
    # each point at its current configuration: its row in the cluster's tour, else its assignment's
    previous = plan.cluster_tours.get(cluster_id)
    rows = {} if previous is None else {int(p): int(r) for p, r in zip(previous.points, previous.choice, strict=True)}
    choice = np.array([rows.get(int(plan.reached[k]), int(plan.assignment.choice[k])) for k in wanted], dtype=np.intp)
    if wanted.size == 0:
        tour = _set_tour(plan, cluster_id, wanted, choice, start)
        return tour
    sets = _reached_sets(plan)
    configs = np.vstack([sets[k][c] for k, c in zip(wanted, choice, strict=True)])
    dist = _distances(plan, np.vstack([start[None, :], configs]))
    exit_point = int(plan.global_tour.exit_points[t_pos])
    ends = [j + 1 for j, k in enumerate(wanted) if int(plan.reached[k]) == exit_point]
    end = ends[0] if ends and wanted.size > 1 else None
    order = solve_path(dist, None, start=0, end=end, solver=opts.solver, seed=opts.seed, check=False)
    sel = np.asarray(order[1:], dtype=np.intp) - 1
    tour = _set_tour(plan, cluster_id, wanted[sel], choice[sel], start)
    plan.breakdown_s["tsp"] = plan.breakdown_s.get("tsp", 0.0) + time.perf_counter() - t0
    return tour


def _member(plan: RTSPPlan, index: dict[int, int], cluster_id: int, point: int) -> int:
    k = index.get(int(point))
    if k is None or plan.clusters is None or int(plan.clusters.labels[k]) != cluster_id:
        raise InvalidInputError(f"point {point} is not a reached point of cluster {cluster_id}")
    return k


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


def sequence(plan: RTSPPlan, *, model: Any = None, checker: Any = None) -> None:
    """Every sequencing stage of the plan's method (Algorithm 4 lines 5-15).

    ``cluster-rtsp`` / ``fixed-k`` / ``tsp``: :func:`assign`, :func:`cluster`,
    :func:`plan_global_tour`, :func:`plan_cluster_tour` for each cluster, then the whole-sequence
    options (``edge_rounds``: collision-aware re-solves, needs ``checker``; ``refine``).
    ``robotsp`` / ``alternating`` sequence every point at once (one cluster holds them; the
    ``alternating`` method needs ``model`` and ``checker``)."""
    opts = plan.options
    if opts.method not in CLUSTER_METHODS:
        _sequence_whole(plan, model, checker)
        return
    assign(plan)
    cluster(plan)
    plan_global_tour(plan)
    for c in plan.visit_order():
        plan_cluster_tour(plan, c)
    dist = _node_distances(plan)
    nodes_order = _node_order(plan)
    plan.sequencing_cost = path_length(dist, nodes_order)
    if opts.edge_rounds > 0 and checker is not None:
        t0 = time.perf_counter()
        assert plan.assignment is not None and plan.clusters is not None and plan.global_tour is not None
        current = ClusteredTour(
            nodes_order,
            plan.global_tour.cluster_order,
            np.zeros(0, np.intp),
            np.zeros(0, np.intp),
            plan.sequencing_cost,
        )
        nodes = np.vstack([plan.home[None, :], plan.assignment.configurations])
        best = _collision_aware_tour(
            current,
            dist,
            nodes,
            np.concatenate(([-1], plan.clusters.labels)),
            _edge_checker(checker, opts.edge_check_resolution),
            opts.sequencing_options(),
        )
        _store_node_order(plan, best.order, best.cluster_order)
        plan.sequencing_cost = best.length
        plan.breakdown_s["tsp"] += time.perf_counter() - t0
    if opts.refine:
        t0 = time.perf_counter()
        order = _node_order(plan)[1:-1] - 1
        choice = refine_choice(_reached_sets(plan), order, plan.home, plan.velocity_limits, plan.acceleration_limits)
        _store_node_order(plan, _node_order(plan), plan.global_tour.cluster_order if plan.global_tour else None, choice)
        plan.breakdown_s["assignment"] += time.perf_counter() - t0


def _node_order(plan: RTSPPlan) -> IntArray:
    """Nodes (0 home, k + 1 reached point k) home -> every cluster tour -> home."""
    index = _reached_index(plan)
    inner = [index[int(p)] + 1 for p in plan.sequence()]
    return np.asarray([0, *inner, 0], dtype=np.intp)


def _store_node_order(
    plan: RTSPPlan, order: IntArray, cluster_order: IntArray | None, choice: IntArray | None = None
) -> None:
    """Cluster tours, entries and exits from a whole node order (clusters visited contiguously)."""
    assert plan.clusters is not None and plan.assignment is not None
    positions = np.asarray(order[1:-1], dtype=np.intp) - 1
    rows = plan.assignment.choice[positions] if choice is None else np.asarray(choice, dtype=np.intp)
    labels = plan.clusters.labels[positions]
    visit = [int(c) for c in (cluster_order if cluster_order is not None else [])] or [int(labels[0])]
    entries, exits = [], []
    for c in visit:
        sel = np.flatnonzero(labels == c)
        _set_tour(plan, c, positions[sel], rows[sel], None)
        entries.append(int(plan.reached[positions[sel[0]]]))
        exits.append(int(plan.reached[positions[sel[-1]]]))
    plan.global_tour = GlobalTour(np.asarray(visit, np.intp), np.asarray(entries, np.intp), np.asarray(exits, np.intp))


def _sequence_whole(plan: RTSPPlan, model: Any, checker: Any) -> None:
    """``robotsp`` / ``alternating``: one sequence of every point, stored as one cluster."""
    opts = plan.options
    sets = _reached_sets(plan)
    if opts.method == "alternating" and (checker is None or (opts.plan_motion and model is None)):
        raise InvalidInputError("method 'alternating' needs the arm model and the collision checker")
    seq = sequence_configurations(
        sets,
        plan.home,
        options=opts.sequencing_options(),
        points=plan.points[plan.reached],
        home_point=plan.home_point,
        velocity_limits=plan.velocity_limits,
        acceleration_limits=plan.acceleration_limits,
        joint_weights=plan.joint_weights,
        edge_valid=(
            _edge_checker(checker, opts.edge_check_resolution)
            if checker is not None and (opts.edge_rounds > 0 or opts.method == "alternating")
            else None
        ),
        detour_time=(
            _detour_timer(model, checker, opts.motion) if opts.method == "alternating" and opts.plan_motion else None
        ),
    )
    for key, value in seq.breakdown_s.items():
        plan.breakdown_s[key] = plan.breakdown_s.get(key, 0.0) + value
    n = len(sets)
    choice_in_order = np.array(
        [int(np.argmin(np.abs(sets[i] - q).max(axis=1))) for i, q in zip(seq.order, seq.configurations, strict=True)],
        dtype=np.intp,
    )
    choice = np.zeros(n, dtype=np.intp)
    choice[seq.order] = choice_in_order
    configs = np.vstack([sets[i][c] for i, c in enumerate(choice)])
    plan.assignment = Assignment(choice, configs)
    plan.clusters = Clusters(np.zeros(n, dtype=np.intp), configs.mean(axis=0, keepdims=True))
    plan.distances = None
    plan.cluster_tours.clear()
    plan.motions.clear()
    plan.return_segment = None
    plan.return_recovery = None
    reached = plan.reached
    plan.global_tour = GlobalTour(
        np.zeros(1, np.intp), np.array([reached[seq.order[0]]], np.intp), np.array([reached[seq.order[-1]]], np.intp)
    )
    plan.cluster_tours[0] = ClusterTour(0, reached[seq.order].astype(np.intp), choice_in_order, seq.configurations)
    plan.sequencing_cost = seq.cost
