"""Cluster-RTSP's sequencing as the thesis states it (Algorithm 4, lines 5-15), stage by stage.

1. configuration assignment (Algorithm 5, :mod:`~tasks.rtsp.assignment`);
2. clustering of the assigned configurations in joint space: X-means (Eq. 6.6-6.9), k-means at a
   given k (``"fixed-k"``, thesis 6.3.2) or one cluster (``"tsp"``);
3. the clustered TSP (6.2.2.3, :mod:`~tasks.rtsp.clustered_tsp`): the global cluster tour with
   entry and exit points, then an open tour inside each cluster.

Options of ours on top (off by default, the thesis's setting): ``edge_rounds`` (collision-aware
re-solves of the tour) and ``refine`` (the layered-graph choice of configurations for the final
order).  :func:`cluster_sequence` keeps every stage (:class:`ClusterSequence`): the staged plan
(:mod:`~tasks.rtsp.stages`) stores them and re-runs single clusters.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from tasks.rtsp.assignment import AssignmentResult, assign_configurations
from tasks.rtsp.clustered_tsp import ClusteredTour, clustered_tour
from tasks.rtsp.metrics import configuration_distances
from tasks.rtsp.robotsp import layered_graph_assignment
from tasks.rtsp.tsp import path_length
from tasks.rtsp.xmeans import kmeans, xmeans

if TYPE_CHECKING:
    from tasks.rtsp.sequencing import SequencingOptions

__all__ = ["ClusterSequence", "cluster_configurations", "cluster_sequence", "metric_scale", "refine_choice"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
EdgeValid = Callable[[FloatArray, FloatArray], NDArray[np.bool_]]


@dataclass(frozen=True)
class ClusterSequence:
    """Every stage of Cluster-RTSP's sequencing.

    Point indices are into the ``ik_sets`` given (the reached points).  ``assignment``: Algorithm
    5's result (one configuration and its IK row per point); ``labels`` (n,): cluster of each
    point; ``centroids`` (k, d): the cluster means in joint space (rad), row ``c`` for label ``c``;
    ``tour``: the clustered tour over the nodes ``[home, point 0, point 1, ...]`` (``cluster_order``,
    ``entries`` and ``exits`` as node indices); ``order`` (n,): the points in visiting order;
    ``choice`` (n,): the IK row used at each visited point (after ``refine``, its choice);
    ``configurations`` (n, d) in visiting order; ``distances``: the node matrix the tours were
    solved on (the metric of the options); ``cost``: the tour length; ``breakdown_s``.
    """

    assignment: AssignmentResult
    labels: IntArray
    centroids: FloatArray
    tour: ClusteredTour
    order: IntArray
    choice: IntArray
    configurations: FloatArray
    distances: FloatArray = field(repr=False)
    cost: float
    breakdown_s: dict[str, float] = field(default_factory=dict)

    @property
    def clusters(self) -> int:
        """Number of clusters."""
        return int(np.unique(self.labels).size)


def metric_scale(
    opts: SequencingOptions, dof: int, joint_weights: FloatArray | None, velocity_limits: FloatArray | None
) -> FloatArray:
    """Per-joint scale of the clustering space, matching the tour metric (ones for ``"euclidean"``)."""
    if opts.metric == "weighted" and joint_weights is not None:
        return np.asarray(np.sqrt(np.asarray(joint_weights, dtype=np.float64)), dtype=np.float64)
    if opts.metric in ("max_time", "trapezoid") and velocity_limits is not None:
        return np.asarray(1.0 / np.asarray(velocity_limits, dtype=np.float64), dtype=np.float64)
    return np.ones(dof)


def cluster_configurations(q: FloatArray, opts: SequencingOptions, scale: FloatArray) -> tuple[IntArray, FloatArray]:
    """Step 2: labels (n,) and centroids (k, d) in joint space of the assigned configurations."""
    if opts.method == "tsp" or q.shape[0] < 2:
        labels = np.zeros(q.shape[0], dtype=np.intp)
    elif opts.method == "fixed-k":
        labels = np.asarray(kmeans(q * scale, opts.k, seed=opts.seed).labels, dtype=np.intp)
    else:
        labels = np.asarray(xmeans(q * scale, replace(opts.clustering, seed=opts.seed)).labels, dtype=np.intp)
    k = int(labels.max()) + 1 if labels.size else 0
    centroids = np.zeros((k, q.shape[1]))
    for c in range(k):
        if np.any(labels == c):
            centroids[c] = q[labels == c].mean(axis=0)
    return labels, centroids


def _collision_aware_tour(
    tour: ClusteredTour,
    dist: FloatArray,
    nodes: FloatArray,
    labels: IntArray,
    edge_valid: EdgeValid,
    opts: SequencingOptions,
) -> ClusteredTour:
    """Re-solve the tour with its blocked straight edges made dearer (``edge_rounds`` times)."""
    pen = dist.copy()
    off = dist + np.diag(np.full(dist.shape[0], np.inf))
    scale = float(np.median(off.min(axis=1)))
    tried = [tour]
    known: set[tuple[int, int]] = set()
    for _round in range(opts.edge_rounds):
        seq = tried[-1].order
        ok = np.asarray(edge_valid(nodes[seq[:-1]], nodes[seq[1:]]), dtype=bool)
        new = [(int(a), int(b)) for a, b, v in zip(seq[:-1], seq[1:], ok, strict=True) if not v]
        new = [e for e in new if e not in known and e[::-1] not in known]
        if not new:
            break
        for a, b in new:
            known.add((a, b))
            pen[a, b] = pen[b, a] = (1.0 + opts.edge_penalty) * dist[a, b] + opts.edge_penalty * scale
        tried.append(
            clustered_tour(
                pen, labels, home=0, solver=opts.solver, seed=opts.seed, check=False, cluster_order=opts.cluster_order
            )
        )
    best = min(tried, key=lambda t: path_length(pen, t.order))
    log.debug("collision-aware tour: %d blocked edges found in %d tours", len(known), len(tried))
    return best


def refine_choice(
    ik_sets: Sequence[FloatArray],
    order: IntArray,
    home: FloatArray,
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray | None,
) -> IntArray:
    """``refine``: the IK row of every point of ``order`` by the exact layered-graph shortest path
    home -> order -> home (RoboTSP's step 2; ``"trapezoid"`` weights with acceleration limits)."""
    metric = "trapezoid" if acceleration_limits is not None else "max_time"
    choice, _cost = layered_graph_assignment(
        [np.asarray(ik_sets[i], dtype=np.float64) for i in order],
        home,
        velocity_limits,
        metric=metric,
        acceleration_limits=acceleration_limits,
    )
    return np.asarray(choice, dtype=np.intp)


def cluster_sequence(
    ik_sets: Sequence[FloatArray],
    home: FloatArray,
    opts: SequencingOptions,
    *,
    velocity_limits: FloatArray | None = None,
    acceleration_limits: FloatArray | None = None,
    joint_weights: FloatArray | None = None,
    edge_valid: EdgeValid | None = None,
) -> ClusterSequence:
    """Cluster-RTSP's sequencing (methods ``"cluster-rtsp"``, ``"fixed-k"``, ``"tsp"``), every stage kept."""
    q0 = np.asarray(home, dtype=np.float64)
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    assign_opts = opts.assignment if opts.assignment.seed == opts.seed else replace(opts.assignment, seed=opts.seed)
    assigned = assign_configurations(ik_sets, q0, joint_weights, assign_opts)
    times["assignment"] = time.perf_counter() - t0
    q = assigned.configurations
    t1 = time.perf_counter()
    labels, centroids = cluster_configurations(q, opts, metric_scale(opts, q0.size, joint_weights, velocity_limits))
    times["clustering"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    nodes = np.vstack([q0[None, :], q])
    dist = configuration_distances(
        nodes,
        metric=opts.metric,
        weights=joint_weights,
        velocity_limits=velocity_limits,
        acceleration_limits=acceleration_limits,
    )
    node_labels = np.concatenate(([-1], labels))
    tour = clustered_tour(
        dist, node_labels, home=0, solver=opts.solver, seed=opts.seed, check=False, cluster_order=opts.cluster_order
    )
    if opts.edge_rounds > 0 and edge_valid is not None:
        tour = _collision_aware_tour(tour, dist, nodes, node_labels, edge_valid, opts)
    times["tsp"] = time.perf_counter() - t2
    order = np.asarray(tour.order[1:-1] - 1, dtype=np.intp)
    choice = np.asarray(assigned.choice, dtype=np.intp)[order]
    if opts.refine and velocity_limits is not None:
        t3 = time.perf_counter()
        choice = refine_choice(ik_sets, order, q0, velocity_limits, acceleration_limits)
        times["assignment"] += time.perf_counter() - t3
        configs = np.vstack([np.asarray(ik_sets[i], dtype=np.float64)[c] for i, c in zip(order, choice, strict=True)])
    else:
        configs = q[order]
    log.info("%s: %d points, %d clusters, tour cost %.3f", opts.method, order.size, centroids.shape[0], tour.length)
    return ClusterSequence(assigned, labels, centroids, tour, order, choice, configs, dist, tour.length, times)
