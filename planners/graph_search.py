"""Best landmark-to-landmark paths over a forest and its connections (thesis 4.3-4.4).

Two ways to read a pair's best path from the trees:

* **direct** (Algorithm 1 lines 22-23): the cheapest connection between the pair's own two
  trees, ``root_i -> a == b -> root_j`` (:func:`direct_paths`);
* **graph** ("joining together multiple trees", thesis 4.4): the shortest path over the union
  of every tree's edges plus the connection links (a connection is one state held by two
  trees: a link of cost ~0), one Dijkstra from each root (:func:`graph_paths`).

Virtual landmarks (the robot's configuration, thesis 5.4.2) end paths but never carry another
pair's path: links into a virtual tree are one-way in the Dijkstra graph.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial

import numpy as np
from numpy.typing import NDArray

from planners.connections import ConnectionSet
from planners.tree_store import Forest

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

PathMaker = Callable[[], FloatArray]

__all__ = ["direct_paths", "forest_graph_distances", "graph_path", "graph_paths", "tree_pair_path"]

_LINK = 1e-300
"""Weight of a connection link (an explicit 0 would be "no edge" in a scipy sparse graph)."""


def forest_graph_distances(
    forest: Forest, connections: ConnectionSet, sources: list[int], virtual: set[int] | None = None
) -> tuple[FloatArray, NDArray[np.int32]]:
    """Dijkstra from the roots of the trees ``sources`` over tree edges and connection links.

    Returns ``(dist, pred)`` of shape (len(sources), forest.used).  Dead slots are not part of
    the graph; orphaned subtrees are (their edges are valid; repair cut only their link to
    their own root, and a connection may still join them to another tree).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    n = forest.used
    skip = np.zeros(max(forest.tree_count, 1), dtype=bool)
    for v in virtual or set():
        if v < forest.tree_count:
            skip[v] = True
    # every valid edge, an orphaned subtree's too (only its own root is cut off from it)
    child = np.flatnonzero(forest.alive & (forest.parents >= 0))
    weight = np.maximum(forest.edge_costs[child], _LINK)
    rows = [forest.parents[child], child]
    cols = [child, forest.parents[child]]
    weights = [weight, weight]
    a, b, ta, tb = connections.arrays()
    if a.size:
        both = ~skip[ta] & ~skip[tb]
        rows += [a[both], b[both]]
        cols += [b[both], a[both]]
        weights += [np.full(int(both.sum()), _LINK)] * 2
        into_b = ~skip[ta] & skip[tb]  # a real tree -> a virtual one, never back
        into_a = skip[ta] & ~skip[tb]
        rows += [a[into_b], b[into_a]]
        cols += [b[into_b], a[into_a]]
        weights += [np.full(int(into_b.sum()), _LINK), np.full(int(into_a.sum()), _LINK)]
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    roots = np.asarray([forest.roots[t] for t in sources], dtype=np.intp)
    dist, pred = dijkstra(graph.tocsr(), directed=True, indices=roots, return_predecessors=True)
    return np.atleast_2d(np.asarray(dist, dtype=np.float64)), np.atleast_2d(np.asarray(pred))


def graph_path(forest: Forest, pred_row: NDArray[np.int32], source_root: int, target: int) -> FloatArray:
    """States from ``source_root`` to slot ``target`` along a Dijkstra predecessor row."""
    chain = [int(target)]
    while chain[-1] != source_root:
        chain.append(int(pred_row[chain[-1]]))
    states = forest.positions[np.array(chain[::-1], dtype=np.intp)]
    return _drop_repeats(states)


def _drop_repeats(states: FloatArray) -> FloatArray:
    """Drop the zero-length steps of connection links (one state in two trees)."""
    keep = np.concatenate([[True], np.linalg.norm(np.diff(states, axis=0), axis=1) > 1e-12])
    return np.asarray(states[keep], dtype=np.float64)


def graph_paths(
    forest: Forest, connections: ConnectionSet, virtual: set[int] | None = None
) -> dict[tuple[int, int], tuple[float, PathMaker]]:
    """(i < j) -> (tree cost, a function giving the states i -> j) for every reachable pair."""
    virtual = virtual or set()
    m = forest.tree_count
    sources = [t for t in range(m) if t not in virtual]
    out: dict[tuple[int, int], tuple[float, PathMaker]] = {}
    if not sources:
        return out
    dist, pred = forest_graph_distances(forest, connections, sources, virtual)
    row_of = {t: k for k, t in enumerate(sources)}
    for i in range(m):
        for j in range(i + 1, m):
            if i in row_of:
                cost = float(dist[row_of[i], forest.roots[j]])
                if math.isfinite(cost):
                    out[(i, j)] = (cost, partial(graph_path, forest, pred[row_of[i]], forest.roots[i], forest.roots[j]))
            elif j in row_of:  # i virtual: the path j -> i, reversed (costs are symmetric)
                cost = float(dist[row_of[j], forest.roots[i]])
                if math.isfinite(cost):
                    make = partial(graph_path, forest, pred[row_of[j]], forest.roots[j], forest.roots[i])
                    out[(i, j)] = (cost, partial(_reversed, make))
    return out


def _reversed(make: PathMaker) -> FloatArray:
    return np.ascontiguousarray(make()[::-1])


def tree_pair_path(forest: Forest, slot_a: int, slot_b: int) -> FloatArray:
    """States root(a) -> a == b -> root(b) of one direct connection."""
    pos = forest.positions
    first = pos[forest.path_to_root(slot_a)[::-1]]
    second = pos[forest.path_to_root(slot_b)[1:]]
    return np.asarray(np.vstack([first, second]), dtype=np.float64)


def direct_paths(
    forest: Forest, connections: ConnectionSet, virtual: set[int] | None = None
) -> tuple[FloatArray, dict[tuple[int, int], tuple[float, PathMaker]]]:
    """The cheapest direct connection of every pair (Algorithm 1 lines 22-23).

    Returns the (m, m) tree-cost matrix and (i < j) -> (cost, states maker).  ``virtual`` is
    accepted for symmetry with :func:`graph_paths` (a direct connection never passes a third tree).
    """
    matrix, best = connections.best_direct(forest.costs, forest.tree_count)
    out: dict[tuple[int, int], tuple[float, PathMaker]] = {}
    for (i, j), (a, b) in sorted(best.items()):
        out[(i, j)] = (float(matrix[i, j]), partial(tree_pair_path, forest, a, b))
    return matrix, out
