"""Graph search over the DRM's valid roadmap: A* (thesis 3.4.2.2), Dijkstra's reference cost and
the connected components that tell A* beforehand when start and goal are apart."""

from __future__ import annotations

import heapq
import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Adjacency = list[list[tuple[int, int, float]]]
"""``adjacency[u]`` = [(v, edge id, cost)]: the roadmap's edges, then the query's own."""

__all__ = ["Adjacency", "astar", "dijkstra_cost", "query_components", "roadmap_labels", "sides_meet"]


def astar(
    adjacency: list[list[tuple[int, int, float]]],
    edge_ok: list[bool],
    heuristic: list[float],
    source: int,
    target: int,
) -> tuple[list[int], float] | None:
    """A* from ``source`` to ``target``; ``adjacency[u]`` = [(v, edge id, cost)], edges usable when
    ``edge_ok[id]``.  Returns (node sequence, cost) or None."""
    # flat lists instead of dicts and sets: profiled, the search on a 3000-node roadmap was the
    # largest Python cost of a query (~25 ms per search with dicts on a loaded machine)
    size = len(adjacency)
    inf = math.inf
    best = [inf] * size
    best[source] = 0.0
    parent = [-1] * size
    closed = bytearray(size)
    heap = [(heuristic[source], 0.0, source)]
    pop, push = heapq.heappop, heapq.heappush
    while heap:
        _, g, u = pop(heap)
        if closed[u]:
            continue
        if u == target:
            seq = [u]
            while parent[seq[-1]] != -1:
                seq.append(parent[seq[-1]])
            return seq[::-1], g
        closed[u] = 1
        for v, e, c in adjacency[u]:
            if closed[v] or not edge_ok[e]:
                continue
            ng = g + c
            if ng < best[v]:
                best[v] = ng
                parent[v] = u
                push(heap, (ng + heuristic[v], ng, v))
    return None


def dijkstra_cost(count: int, edges: NDArray[np.int32], costs: FloatArray, source: int, target: int) -> float:
    """Shortest path cost by scipy's Dijkstra (the reference A* is tested against)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    m = coo_matrix((costs, (edges[:, 0], edges[:, 1])), shape=(count, count)).tocsr()
    dist = dijkstra(m, directed=False, indices=source)
    return float(dist[target])


def roadmap_labels(count: int, edges: NDArray[np.int64], edge_ok: NDArray[np.bool_]) -> NDArray[np.int32]:
    """Connected-component labels of ``count`` roadmap nodes over the valid roadmap edges
    (``edge_ok`` over at least the (E,) roadmap edges)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    valid = edges[edge_ok[: len(edges)]]
    m = coo_matrix((np.ones(len(valid)), (valid[:, 0], valid[:, 1])), shape=(count, count))
    return np.asarray(connected_components(m, directed=False)[1], dtype=np.int32)


def sides_meet(
    labels: NDArray[np.int32], adjacency: Adjacency, edge_ok: list[bool], bridged: list[tuple[int, int]]
) -> bool:
    """Whether the usable connections of start (vertex n = ``len(labels)``) and goal (n + 1), and
    the bridges, reach a common component of the valid roadmap (``labels``): then A* can find a
    path, else it cannot."""
    n = len(labels)
    start_links = [(v, eid) for v, eid, _c in adjacency[n] if edge_ok[eid]]
    if any(v == n + 1 for v, _eid in start_links):
        return True  # the direct move, unchecked yet

    # components as vertices (start -1, goal -2), the query's edges between them
    def tag(w: int) -> int:
        return -1 if w == n else -2 if w == n + 1 else int(labels[w])

    links: dict[int, set[int]] = {}
    pairs = [(n, v) for v, _eid in start_links]
    pairs += [(n + 1, v) for v, eid, _c in adjacency[n + 1] if edge_ok[eid]]
    pairs += bridged
    for a, b in pairs:
        ta, tb = tag(a), tag(b)
        links.setdefault(ta, set()).add(tb)
        links.setdefault(tb, set()).add(ta)
    seen, frontier = {-1}, [-1]
    while frontier:
        nxt = [w for u in frontier for w in links.get(u, ()) if w not in seen]
        seen.update(nxt)
        frontier = nxt
    return -2 in seen


def query_components(
    count: int,
    edges: NDArray[np.int64],
    roadmap_edge_ok: NDArray[np.bool_],
    adjacency: Adjacency,
    edge_ok: list[bool],
    touched: list[int],
    base_degree: list[int],
) -> NDArray[np.int32]:
    """Connected-component labels of the ``count`` roadmap nodes, start (``count``) and goal
    (``count + 1``) over the usable edges: the valid roadmap edges and the query's own
    (connections, bridges: past ``base_degree[u]`` in ``adjacency[u]`` of the ``touched`` nodes)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = count
    valid = edges[roadmap_edge_ok[: len(edges)]]
    extra = (
        [
            (u, v)
            for u in (n, n + 1)  # every query edge has the start, the goal or a touched node at one end
            for v, eid, _c in adjacency[u]
            if edge_ok[eid]
        ]
        + [(u, v) for u in set(touched) for v, eid, _c in adjacency[u][base_degree[u] :] if edge_ok[eid]]
    )
    pairs = np.vstack([valid, np.asarray(extra, dtype=np.int64).reshape(-1, 2)])
    m = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n + 2, n + 2))
    return np.asarray(connected_components(m, directed=False)[1], dtype=np.int32)
