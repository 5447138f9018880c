"""The clustered TSP of Cluster-RTSP (thesis 6.2.2.3, Algorithm 4 lines 7-14).

A free CTSP: every cluster is visited contiguously, in any order.

1. Global TSP over the clusters plus two dummy clusters holding the home node, fixed as the start
   and the end; the distance between two clusters is the distance of their closest pair of nodes.
2. Entry and exit nodes from those closest pairs along the global order (home -> first cluster,
   cluster -> next, last cluster -> home).  When the closest pair would make a cluster's exit equal
   to its entry (and the cluster has more nodes), the exit is the closest node other than the entry.
3. An open TSP inside each cluster from its entry to its exit.

The cluster order of step 1 is the thesis's (``cluster_order="closest-pair"``, the default): a TSP over
the closest-pair distances.  Those distances see neither how far a cluster's entry lies from its
exit nor what the open tour between them costs, so the order they give is not the one whose whole
tour is shortest (cell C, session 9: 0.3-1.6 % longer tours).  ``cluster_order="tour"`` (ours, session 9)
keeps steps 2-3 as they are and chooses the order by the length of the whole tour it yields:
every order when k <= :data:`EXHAUSTIVE_CLUSTERS`, else 2-opt moves on the cluster order from the
thesis's order until none shortens the tour.

With one cluster this is the plain TSP: one closed tour through home (thesis 6.3.2, k = 1).
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError, UnknownNameError
from tasks.rtsp.tsp import check_distance_matrix, path_length, solve_path

__all__ = [
    "CLUSTER_ORDERS",
    "EXHAUSTIVE_CLUSTERS",
    "ClusteredTour",
    "GlobalClusterTour",
    "cluster_path",
    "clustered_tour",
    "global_cluster_tour",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

CLUSTER_ORDERS: tuple[str, ...] = ("closest-pair", "tour")
"""How step 1 orders the clusters: the thesis's TSP over closest-pair distances, or by whole-tour length."""

EXHAUSTIVE_CLUSTERS = 4
"""``cluster_order="tour"`` tries every cluster order up to this many clusters (4! = 24 orders)."""


@dataclass(frozen=True)
class ClusteredTour:
    """``order``: node indices from home back to home; ``cluster_order``: cluster labels in visiting
    order; ``entries``/``exits``: entry and exit node of each visited cluster; ``length``: sum of the
    distances along ``order``."""

    order: IntArray
    cluster_order: IntArray
    entries: IntArray
    exits: IntArray
    length: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "order": self.order.tolist(),
            "cluster_order": self.cluster_order.tolist(),
            "entries": self.entries.tolist(),
            "exits": self.exits.tolist(),
            "length": self.length,
        }


def _closest_pair(dist: FloatArray, a: IntArray, b: IntArray) -> tuple[float, int, int]:
    sub = dist[np.ix_(a, b)]
    flat = int(np.argmin(sub))
    i, j = divmod(flat, b.size)
    return float(sub[i, j]), int(a[i]), int(b[j])


@dataclass(frozen=True)
class GlobalClusterTour:
    """Steps 1-2 of the CTSP: ``visit`` the cluster labels in visiting order, ``members`` the nodes
    of each (same order), ``entries``/``exits`` the entry and exit node of each visited cluster;
    with one cluster the entry and exit are -1 (the closed tour through home decides them)."""

    visit: IntArray
    members: tuple[IntArray, ...]
    entries: IntArray
    exits: IntArray


def _entries_exits(d: FloatArray, groups: list[IntArray], visit: list[int], home: int) -> tuple[list[int], list[int]]:
    """Step 2 along ``visit`` (indices into ``groups``): the closest pairs cluster to cluster."""
    home_arr = np.array([home], dtype=np.intp)
    entries: list[int] = []
    exits: list[int] = []
    _, _, entry = _closest_pair(d, home_arr, groups[visit[0]])
    for t, c in enumerate(visit):
        nxt = groups[visit[t + 1]] if t + 1 < len(visit) else home_arr
        cand = groups[c]
        if cand.size > 1:
            cand = cand[cand != entry]
        _, ex, next_entry = _closest_pair(d, cand, nxt)
        entries.append(entry)
        exits.append(ex)
        entry = next_entry
    return entries, exits


def _order_by_tour(
    d: FloatArray, groups: list[IntArray], first: list[int], home: int, solver: str, seed: int
) -> list[int]:
    """``cluster_order="tour"``: the cluster order (indices into ``groups``) whose whole tour - steps 2-3
    along it - is shortest; every order up to :data:`EXHAUSTIVE_CLUSTERS` clusters, else 2-opt
    moves from ``first``."""
    paths: dict[tuple[int, int, int], float] = {}

    def length(visit: list[int]) -> float:
        entries, exits = _entries_exits(d, groups, visit, home)
        total = float(d[home, entries[0]])
        for t, (c, en, ex) in enumerate(zip(visit, entries, exits, strict=True)):
            key = (c, en, ex)
            if key not in paths:
                paths[key] = path_length(d, cluster_path(d, groups[c], en, ex, solver=solver, seed=seed))
            nxt = entries[t + 1] if t + 1 < len(visit) else home
            total += paths[key] + float(d[ex, nxt])
        return total

    if len(first) <= EXHAUSTIVE_CLUSTERS:
        return list(min(itertools.permutations(first), key=lambda v: length(list(v))))
    best, best_len = list(first), length(list(first))
    improved = True
    while improved:
        improved = False
        for i in range(len(best) - 1):
            for j in range(i + 1, len(best)):
                cand = best[:i] + best[i : j + 1][::-1] + best[j + 1 :]
                cand_len = length(cand)
                if cand_len < best_len - 1e-12:
                    best, best_len, improved = cand, cand_len, True
    return best


def global_cluster_tour(
    dist: FloatArray,
    labels: NDArray[Any],
    home: int,
    *,
    solver: str = "2opt",
    seed: int = 0,
    cluster_order: str = "closest-pair",
) -> GlobalClusterTour:
    """Steps 1-2 of :func:`clustered_tour` on a checked matrix (the cluster order, entries, exits);
    ``cluster_order``: one of :data:`CLUSTER_ORDERS` (the module says how each orders the clusters)."""
    if cluster_order not in CLUSTER_ORDERS:
        raise UnknownNameError("cluster order", cluster_order, CLUSTER_ORDERS)
    d = np.asarray(dist, dtype=np.float64)
    n = d.shape[0]
    lab = np.asarray(labels).reshape(-1)
    if lab.size != n:
        raise InvalidInputError(f"labels must have one entry per node ({n}), got {lab.size}")
    if not 0 <= home < n:
        raise InvalidInputError(f"home node {home} out of range [0, {n})")
    others = np.flatnonzero(np.arange(n) != home)
    if others.size == 0:
        empty = np.zeros(0, np.intp)
        return GlobalClusterTour(empty, (), empty, empty)
    names, inverse = np.unique(lab[others], return_inverse=True)
    members = [others[inverse == c] for c in range(names.size)]
    k = len(members)
    if k == 1:
        minus = np.array([-1], dtype=np.intp)
        return GlobalClusterTour(names.astype(np.intp), (members[0],), minus, minus.copy())
    # 1. global TSP over [home-start, clusters..., home-end] with closest-pair distances
    home_arr = np.array([home], dtype=np.intp)
    groups = [home_arr, *members, home_arr]
    g = k + 2
    dc = np.zeros((g, g))
    for a in range(g):
        for b in range(a + 1, g):
            if a == 0 and b == g - 1:
                continue  # the two home dummies are never adjacent in a path through k >= 1 clusters
            dc[a, b] = dc[b, a] = _closest_pair(d, groups[a], groups[b])[0]
    gorder = solve_path(dc, None, start=0, end=g - 1, solver=solver, seed=seed, check=False)
    visit = [int(c) for c in gorder[1:-1]]  # indices into groups (1..k)
    if cluster_order == "tour":
        visit = _order_by_tour(d, groups, visit, home, solver, seed)
    # 2. entry/exit nodes from the closest pairs along the global order
    entries, exits = _entries_exits(d, groups, visit, home)
    return GlobalClusterTour(
        names[np.asarray(visit) - 1].astype(np.intp),
        tuple(groups[c] for c in visit),
        np.asarray(entries, dtype=np.intp),
        np.asarray(exits, dtype=np.intp),
    )


def cluster_path(
    dist: FloatArray, nodes: IntArray, entry: int, exit: int, *, solver: str = "2opt", seed: int = 0
) -> IntArray:
    """Step 3 of :func:`clustered_tour`: the open tour through ``nodes`` from ``entry`` to ``exit``."""
    if nodes.size == 1:
        return np.array([entry], dtype=np.intp)
    return np.asarray(solve_path(dist, nodes, start=entry, end=exit, solver=solver, seed=seed, check=False), np.intp)


def clustered_tour(
    dist: FloatArray,
    labels: NDArray[Any],
    home: int,
    *,
    solver: str = "2opt",
    seed: int = 0,
    check: bool = True,
    cluster_order: str = "closest-pair",
) -> ClusteredTour:
    """Solve the free CTSP on the symmetric matrix ``dist`` (N,N).

    ``labels`` (N,) gives each node's cluster (any integers; the entry of ``home`` is ignored);
    ``home`` is the node where the tour starts and ends.  ``solver`` is a :func:`solve_path`
    solver name used for both levels; ``seed`` seeds LKH; ``cluster_order`` how step 1 orders
    the clusters (:data:`CLUSTER_ORDERS`).  The steps one by one:
    :func:`global_cluster_tour`, then :func:`cluster_path` per cluster.
    """
    d = check_distance_matrix(dist) if check else np.asarray(dist, dtype=np.float64)
    glob = global_cluster_tour(d, labels, home, solver=solver, seed=seed, cluster_order=cluster_order)
    if glob.visit.size == 0:
        return ClusteredTour(
            np.array([home, home]), np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0, np.intp), 0.0
        )
    if glob.visit.size == 1:  # plain TSP: a closed tour through home
        others = glob.members[0]
        order = solve_path(d, np.append(others, home), start=home, end=home, solver=solver, seed=seed, check=False)
        return ClusteredTour(order, glob.visit, np.array([order[1]]), np.array([order[-2]]), path_length(d, order))
    # 3. open TSP inside each cluster between its entry and exit
    seq: list[int] = [home]
    for nodes, en, ex in zip(glob.members, glob.entries, glob.exits, strict=True):
        seq.extend(cluster_path(d, nodes, int(en), int(ex), solver=solver, seed=seed).tolist())
    seq.append(home)
    order = np.asarray(seq, dtype=np.intp)
    return ClusteredTour(order, glob.visit, glob.entries, glob.exits, path_length(d, order))
