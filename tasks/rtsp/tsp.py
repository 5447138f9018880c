"""Travelling-salesman solvers on a distance matrix: nearest neighbour, plain 2-opt, LKH-3.

Every solver works on *paths with fixed endpoints* (thesis 6.2.2.3: the clusters' entry and exit
points, and the two home dummy clusters, are fixed): a path visits each node of ``nodes`` once,
starts at ``start`` and ends at ``end``.  A closed tour through ``start`` is the path with
``end == start``; an open path with a free end is ``end=None``.

* ``"2opt"``: the thesis's solver (6.2.2.3, Croes' 2-opt [133]) - nearest-neighbour start, then
  plain 2-opt (segment reversal only, no or-opt) to a local minimum.  The move evaluation of one
  sweep position is vectorised over all partners with numpy.
* ``"lkh"``: LKH-3 (Helsgaun) through ``elkai``.  It escapes 2-opt's local minima (Table 6.1:
  2-opt ends 4-15% above the best known tours).  Fixed endpoints use the dummy-node transformation:
  a node joined to ``start`` and ``end`` at cost 0 and to every other node at a prohibitive cost,
  so the optimal tour crosses the dummy between the two endpoints.  (elkai's text interface with
  a FIXED_EDGES_SECTION segfaults, so that route is not used.)

Distances must be symmetric, finite and non-negative.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError, UnknownNameError

__all__ = [
    "SOLVERS",
    "TspSolverName",
    "check_distance_matrix",
    "euclidean_matrix",
    "lkh_path",
    "nearest_neighbour_path",
    "path_length",
    "solve_path",
    "two_opt",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
TspSolverName = Literal["2opt", "lkh", "nn"]
SOLVERS: tuple[str, ...] = ("2opt", "lkh", "nn")

_LKH_MAX_WEIGHT = 100_000  # scaled integer distances; LKH multiplies by PRECISION (100) in int32
_LKH_FORBIDDEN = 10_000_000  # dummy-node edges that must not be used (100x the largest distance)


def euclidean_matrix(a: FloatArray, b: FloatArray | None = None) -> FloatArray:
    """Pairwise Euclidean distances between the rows of ``a`` (n,d) and ``b`` (m,d), shape (n,m)."""
    a = np.asarray(a, dtype=np.float64)
    b = a if b is None else np.asarray(b, dtype=np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise InvalidInputError(f"expected two (n,d) arrays with equal d, got {a.shape} and {b.shape}")
    sq = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * (a @ b.T)
    np.maximum(sq, 0.0, out=sq)
    out: FloatArray = np.sqrt(sq)
    if b is a:
        np.fill_diagonal(out, 0.0)
    return out


def check_distance_matrix(dist: FloatArray) -> FloatArray:
    """Return ``dist`` as a float64 (n,n) array after checking it is square, finite, >= 0, symmetric."""
    d = np.asarray(dist, dtype=np.float64)
    if d.ndim != 2 or d.shape[0] != d.shape[1]:
        raise InvalidInputError(f"distance matrix must be square (n,n), got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise InvalidInputError("distance matrix has NaN or infinite entries")
    if np.any(d < 0.0):
        raise InvalidInputError("distance matrix has negative entries")
    scale = max(1.0, float(d.max(initial=0.0)))
    if not np.allclose(d, d.T, rtol=0.0, atol=1e-9 * scale):
        raise InvalidInputError("distance matrix must be symmetric")
    return d


def path_length(dist: FloatArray, path: Sequence[int] | IntArray) -> float:
    """Sum of ``dist`` along consecutive entries of ``path`` (a closed tour repeats its first node)."""
    p = np.asarray(path, dtype=np.intp)
    if p.size < 2:
        return 0.0
    return float(np.asarray(dist)[p[:-1], p[1:]].sum())


def _nodes_and_ends(
    n: int, nodes: Sequence[int] | IntArray | None, start: int, end: int | None
) -> tuple[IntArray, int, int | None]:
    """Validate the node set; return the inner nodes (all but the endpoints), start and end."""
    all_nodes = np.arange(n, dtype=np.intp) if nodes is None else np.asarray(nodes, dtype=np.intp)
    if all_nodes.ndim != 1 or all_nodes.size == 0:
        raise InvalidInputError("nodes must be a non-empty 1-D sequence of indices")
    if all_nodes.min() < 0 or all_nodes.max() >= n:
        raise InvalidInputError(f"node indices must lie in [0, {n}), got [{all_nodes.min()}, {all_nodes.max()}]")
    if np.unique(all_nodes).size != all_nodes.size:
        raise InvalidInputError("nodes contain duplicates")
    members = set(all_nodes.tolist())
    if start not in members:
        raise InvalidInputError(f"start node {start} is not one of the nodes")
    if end is not None and end not in members:
        raise InvalidInputError(f"end node {end} is not one of the nodes")
    inner = all_nodes[(all_nodes != start) & (all_nodes != (start if end is None else end))]
    return inner, start, end


def nearest_neighbour_path(
    dist: FloatArray, nodes: Sequence[int] | IntArray | None = None, start: int = 0, end: int | None = None
) -> IntArray:
    """Greedy nearest-neighbour path from ``start`` through every node, then to ``end``.

    Returns the node sequence: ``[start, ..., end]`` (``end == start`` gives a closed tour whose last
    entry repeats ``start``; ``end=None`` an open path ending wherever the greedy walk ends).
    """
    d = np.asarray(dist, dtype=np.float64)
    inner, start, end = _nodes_and_ends(d.shape[0], nodes, start, end)
    order = np.empty(inner.size, dtype=np.intp)
    remaining = np.ones(inner.size, dtype=bool)
    sub = d[np.ix_(inner, inner)] if inner.size else np.zeros((0, 0))
    from_start = d[start, inner]
    cur = -1
    for k in range(inner.size):
        row = from_start if cur < 0 else sub[cur]
        cand = np.where(remaining, row, np.inf)
        cur = int(np.argmin(cand))
        remaining[cur] = False
        order[k] = cur
    seq = [start, *inner[order].tolist()]
    if end is not None:
        seq.append(end)
    return np.asarray(seq, dtype=np.intp)


def two_opt(
    dist: FloatArray,
    path: Sequence[int] | IntArray,
    *,
    fixed_end: bool = True,
    max_sweeps: int = 1000,
) -> IntArray:
    """Plain 2-opt (segment reversal) on ``path`` keeping ``path[0]`` (and ``path[-1]`` if fixed_end).

    A move reverses ``path[i..j]`` when ``d(p[i-1],p[j]) + d(p[i],p[j+1]) < d(p[i-1],p[i]) +
    d(p[j],p[j+1])``.  For each ``i`` of a sweep the gain of every ``j`` is computed at once and the
    best improving move is applied; sweeps repeat until none improves (a 2-opt local minimum) or
    ``max_sweeps`` is reached.  The result is never longer than the input.  With ``fixed_end=False``
    the last node may move too (a free open end).
    """
    d = np.asarray(dist, dtype=np.float64)
    p = np.array(path, dtype=np.intp)
    if p.ndim != 1:
        raise InvalidInputError("path must be 1-D")
    if not fixed_end:
        # A zero-cost virtual end node makes the free end an ordinary movable position.
        n = d.shape[0]
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = d
        res = two_opt(aug, np.append(p, n), fixed_end=True, max_sweeps=max_sweeps)
        return res[:-1]
    length = p.size
    if length < 4:
        return p
    edges = d[p[:-1], p[1:]]  # edges[k] = d(p[k], p[k+1])
    tol = 1e-12 * max(1.0, float(edges.max(initial=0.0)))
    for _sweep in range(max_sweeps):
        improved = False
        for i in range(1, length - 2):
            a, b = p[i - 1], p[i]
            js = np.arange(i + 1, length - 1)
            gain = d[a, p[js]] + d[b, p[js + 1]] - edges[i - 1] - edges[js]
            k = int(np.argmin(gain))
            if gain[k] < -tol:
                j = int(js[k])
                p[i : j + 1] = p[i : j + 1][::-1].copy()
                edges[i - 1 : j + 1] = d[p[i - 1 : j + 1], p[i : j + 2]]
                improved = True
        if not improved:
            break
    return p


def _lkh_tour(
    weights: NDArray[np.int64], runs: int, seed: int, max_trials: int | None, initial_period: int | None = None
) -> list[int]:
    """Solve the symmetric TSP of the integer matrix ``weights`` with LKH-3 (0-based tour, no repeat)."""
    from elkai import _elkai  # deferred: the extension is only needed for this solver

    n = weights.shape[0]
    header = (
        f"TYPE : TSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EXPLICIT\n"
        "EDGE_WEIGHT_FORMAT : FULL_MATRIX\nEDGE_WEIGHT_SECTION\n"
    )
    body = "\n".join(" ".join(map(str, row)) for row in weights.tolist())
    params = f"RUNS = {runs}\nSEED = {seed}\nPROBLEM_FILE = :stdin:\n"
    if max_trials is not None:
        params += f"MAX_TRIALS = {max_trials}\n"
    if initial_period is not None:
        params += f"INITIAL_PERIOD = {initial_period}\n"
    tour = _elkai.solve_problem(params, header + body + "\nEOF\n")
    return [int(v) - 1 for v in tour]


def lkh_path(
    dist: FloatArray,
    nodes: Sequence[int] | IntArray | None = None,
    start: int = 0,
    end: int | None = None,
    *,
    runs: int = 1,
    seed: int = 0,
    max_trials: int | None = None,
    initial_period: int | None = None,
) -> IntArray:
    """LKH-3 path from ``start`` through ``nodes`` to ``end`` (same conventions as :func:`solve_path`).

    ``max_trials`` and ``initial_period`` cap LKH's trials per run and the length of its
    subgradient ascent (defaults: the number of nodes and half of it); small values trade a
    little tour quality for a lot of time on repeated solves.

    Distances are scaled to integers up to 1e5 (LKH works on integers).  Fixed endpoints: a dummy
    node at cost 0 from ``start`` and ``end`` (from every node when ``end`` is None) and a prohibitive
    cost from the others.  The result is checked; should LKH ever cross the dummy elsewhere the 2-opt
    path is returned instead (logged as a warning).
    """
    d = np.asarray(dist, dtype=np.float64)
    inner, start, end = _nodes_and_ends(d.shape[0], nodes, start, end)
    closed = end == start
    ids = np.concatenate(([start], inner, [] if (end is None or closed) else [end])).astype(np.intp)
    m = ids.size
    if m <= 3:
        return _small_path(d, ids, start, end)
    sub = d[np.ix_(ids, ids)]
    top = float(sub.max())
    scale = _LKH_MAX_WEIGHT / top if top > 0 else 1.0
    w = np.rint(sub * scale).astype(np.int64)
    if not closed:
        full = np.full((m + 1, m + 1), _LKH_FORBIDDEN, dtype=np.int64)
        full[:m, :m] = w
        full[m, m] = 0
        if end is None:
            full[m, :m] = 0
            full[:m, m] = 0
        else:
            full[m, [0, m - 1]] = 0
            full[[0, m - 1], m] = 0
        w = full
    tour = _lkh_tour(w, runs, seed, max_trials, initial_period)
    if closed:
        k = tour.index(0)
        seq = [*tour[k:], *tour[:k], 0]
    else:
        k = tour.index(m)
        rot = tour[k + 1 :] + tour[:k]  # the path between two crossings of the dummy
        if rot[0] != 0:
            rot = rot[::-1]
        if rot[0] != 0 or (end is not None and rot[-1] != m - 1):
            log.warning("LKH did not keep the fixed endpoints; falling back to 2-opt")
            return solve_path(d, ids, start, end, solver="2opt", check=False)
        seq = rot
    return ids[np.asarray(seq, dtype=np.intp)]


def _small_path(d: FloatArray, ids: IntArray, start: int, end: int | None) -> IntArray:
    """Exact answer for at most three nodes (nothing to optimise but the order of two inner ones)."""
    nn = nearest_neighbour_path(d, ids, start, end)
    return two_opt(d, nn, fixed_end=end is not None)


def solve_path(
    dist: FloatArray,
    nodes: Sequence[int] | IntArray | None = None,
    start: int = 0,
    end: int | None = None,
    *,
    solver: str = "2opt",
    seed: int = 0,
    lkh_runs: int = 1,
    lkh_max_trials: int | None = None,
    lkh_initial_period: int | None = None,
    check: bool = True,
) -> IntArray:
    """Shortest path found by ``solver`` from ``start`` through every node of ``nodes`` to ``end``.

    ``dist`` is the full symmetric (N,N) matrix; ``nodes`` the indices to visit (all when None),
    which must contain ``start`` and ``end``.  ``end == start`` asks for a closed tour (the returned
    sequence repeats ``start`` last), ``end=None`` for an open path with a free end.  Returns the
    node sequence as an int array.  ``seed`` feeds LKH's random restarts (2-opt is deterministic).
    ``check=False`` skips the O(N^2) validation of ``dist`` (for callers that validated it once).
    """
    if solver not in SOLVERS:
        raise UnknownNameError("TSP solver", solver, SOLVERS)
    d = check_distance_matrix(dist) if check else np.asarray(dist, dtype=np.float64)
    if solver == "lkh":
        return lkh_path(
            d,
            nodes,
            start,
            end,
            runs=lkh_runs,
            seed=seed,
            max_trials=lkh_max_trials,
            initial_period=lkh_initial_period,
        )
    nn = nearest_neighbour_path(d, nodes, start, end)
    if solver == "nn":
        return nn
    return two_opt(d, nn, fixed_end=end is not None)
