"""The clustered TSP of Cluster-RTSP (thesis 6.2.2.3, Algorithm 4 lines 7-14).

A free CTSP: every cluster is visited contiguously, in any order.

1. Global TSP over the clusters plus two dummy clusters holding the home node, fixed as the start
   and the end; the distance between two clusters is the distance of their closest pair of nodes.
2. Entry and exit nodes from those closest pairs along the global order (home -> first cluster,
   cluster -> next, last cluster -> home).  When the closest pair would make a cluster's exit equal
   to its entry (and the cluster has more nodes), the exit is the closest node other than the entry.
3. An open TSP inside each cluster from its entry to its exit.

With one cluster this is the plain TSP: one closed tour through home (thesis 6.3.2, k = 1).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.tsp import check_distance_matrix, path_length, solve_path

__all__ = ["ClusteredTour", "GlobalClusterTour", "cluster_path", "clustered_tour", "global_cluster_tour"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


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


def global_cluster_tour(
    dist: FloatArray, labels: NDArray[Any], home: int, *, solver: str = "2opt", seed: int = 0
) -> GlobalClusterTour:
    """Steps 1-2 of :func:`clustered_tour` on a checked matrix (the cluster order, entries, exits)."""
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
    # 2. entry/exit nodes from the closest pairs along the global order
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
) -> ClusteredTour:
    """Solve the free CTSP on the symmetric matrix ``dist`` (N,N).

    ``labels`` (N,) gives each node's cluster (any integers; the entry of ``home`` is ignored);
    ``home`` is the node where the tour starts and ends.  ``solver`` is a :func:`solve_path`
    solver name used for both levels; ``seed`` seeds LKH.  The steps one by one:
    :func:`global_cluster_tour`, then :func:`cluster_path` per cluster.
    """
    d = check_distance_matrix(dist) if check else np.asarray(dist, dtype=np.float64)
    glob = global_cluster_tour(d, labels, home, solver=solver, seed=seed)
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
