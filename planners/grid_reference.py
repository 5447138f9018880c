"""Reference optimum per landmark pair: Dijkstra on a fine 16-connected grid over Eq. 4.1.

A benchmark that only compares planners with each other cannot say how far both are from the
limit.  This module gives a reference cost per landmark pair for a 2-D world:

* the nodes are the valid points of a regular grid of spacing ``h`` over the world's bounds,
  plus the landmarks themselves;
* grid edges join each node to its 16-connected neighbours (offsets (1,0), (1,1), (2,1) and
  their symmetric images); each landmark is joined to every grid node within
  ``attach_radius`` (default ``2.5 h``);
* an edge is kept only when its sampled interior is valid (the project's batch edge check,
  :func:`ompl_ext.validity.check_edges`, at the problem's edge-checking spacing), and it
  costs its Eq. 4.1 segment cost (the project's vectorised
  :meth:`ompl_ext.objectives.PathCostObjective.segment_costs`, the very function the planners
  optimise);
* scipy's sparse-graph Dijkstra gives the cheapest grid path of every pair.

Every grid path is a feasible path, so its cost is an upper bound of the continuous optimum
(under the same midpoint-rule cost evaluation).  Its discretisation error: restricted to the
16 lattice directions, a straight free-space segment costs up to ``sqrt(1 + (sqrt(5) - 2)**2)
= 1.0275`` times its length (the direction halfway between (1, 0) and (2, 1)); passages
narrower than about ``h`` may be missed.  The grid paths are then shortcut with the same
cost-aware triplet shortcutting the planners use (:func:`planners.shortcut.shortcut_path`,
thesis 4.3.2), which removes most of the lattice zig-zag and never raises the cost; the
reference is the shortcut cost, and the raw grid cost is kept next to it.  A ratio
"planner / reference" may therefore fall slightly below 1 (at most by the remaining
discretisation error), never far below.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planners.shortcut import ShortcutOptions, shortcut_path
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
SegmentCosts = Callable[[FloatArray, FloatArray], FloatArray]
EdgesValid = Callable[[FloatArray, FloatArray], BoolArray]
StatesValid = Callable[[FloatArray], BoolArray]

logger = logging.getLogger(__name__)

__all__ = [
    "GRID16_LENGTH_ERROR",
    "GridConnectivity",
    "GridReference",
    "GridReferenceOptions",
    "grid_connectivity",
    "grid_offsets",
    "grid_reference",
]

GRID16_LENGTH_ERROR = math.sqrt(1.0 + (math.sqrt(5.0) - 2.0) ** 2)
"""Worst ratio of the 16-connected lattice length of a free straight segment to its length."""


@dataclass(frozen=True)
class GridReferenceOptions:
    """Parameters of :func:`grid_reference`."""

    spacing: float = 0.0
    """Grid spacing h (state units); 0: the largest extent / ``cells``."""
    cells: int = 600
    """Grid cells along the largest extent when ``spacing`` is 0."""
    connectivity: int = 16
    """8 or 16 (neighbour offsets (1,0), (1,1) [, (2,1)] and their symmetric images)."""
    attach_radius: float = 0.0
    """Landmark-to-grid edges up to this length (state units); 0: 2.5 h."""
    shortcut: bool = True
    """Shortcut the grid paths (thesis 4.3.2 triplet shortcutting; never raises the cost)."""
    chunk_edges: int = 400_000
    """Edges checked and costed per batch (bounds the memory of one batch)."""

    def __post_init__(self) -> None:
        if not (self.spacing >= 0 and math.isfinite(self.spacing)):
            raise InvalidInputError(f"spacing: expected a finite number >= 0, got {self.spacing}")
        if self.cells < 2:
            raise InvalidInputError(f"cells: expected an integer >= 2, got {self.cells}")
        if self.connectivity not in (8, 16):
            raise InvalidInputError(f"connectivity: expected 8 or 16, got {self.connectivity}")
        if not (self.attach_radius >= 0 and math.isfinite(self.attach_radius)):
            raise InvalidInputError(f"attach_radius: expected a finite number >= 0, got {self.attach_radius}")
        if self.chunk_edges < 1:
            raise InvalidInputError(f"chunk_edges: expected an integer >= 1, got {self.chunk_edges}")


@dataclass(frozen=True)
class GridReference:
    """Reference costs of every landmark pair (symmetric (m, m) matrices, inf: not connected)."""

    costs: FloatArray
    """The reference: shortcut grid path cost (the raw grid cost when shortcutting is off)."""
    grid_costs: FloatArray
    """Dijkstra's cost of the cheapest grid path."""
    paths: dict[tuple[int, int], FloatArray]
    """(i, j), i < j -> the reference path's states, from landmark i to landmark j."""
    spacing: float
    connectivity: int
    nodes: int
    """Valid grid nodes."""
    edges: int
    """Valid edges (grid and landmark attachments)."""
    build_time_s: float

    def pair_costs(self) -> FloatArray:
        """The reference cost of each pair i < j, in ``np.triu_indices`` order."""
        return np.asarray(self.costs[np.triu_indices(len(self.costs), 1)], dtype=np.float64)


def grid_offsets(connectivity: int) -> NDArray[np.intp]:
    """One offset per undirected neighbour direction: 4 for 8-connectivity, 8 for 16."""
    base = [(1, 0), (0, 1), (1, 1), (1, -1)]
    if connectivity == 16:
        base += [(2, 1), (1, 2), (2, -1), (1, -2)]
    elif connectivity != 8:
        raise InvalidInputError(f"connectivity: expected 8 or 16, got {connectivity}")
    return np.asarray(base, dtype=np.intp)


def _valid_edges_costed(
    a: FloatArray, b: FloatArray, segment_costs: SegmentCosts, edges_valid: EdgesValid, chunk: int
) -> tuple[BoolArray, FloatArray]:
    ok = np.zeros(len(a), dtype=bool)
    cost = np.full(len(a), math.inf)
    for lo in range(0, len(a), chunk):
        hi = min(len(a), lo + chunk)
        valid = np.asarray(edges_valid(a[lo:hi], b[lo:hi]), dtype=bool)
        ok[lo:hi] = valid
        if np.any(valid):
            idx = np.flatnonzero(valid) + lo
            cost[idx] = segment_costs(a[idx], b[idx])
    return ok, cost


def grid_reference(
    landmarks: FloatArray,
    low: FloatArray,
    high: FloatArray,
    segment_costs: SegmentCosts,
    edges_valid: EdgesValid,
    states_valid: StatesValid,
    options: GridReferenceOptions | None = None,
) -> GridReference:
    """Reference cost of every pair of ``landmarks`` (m, 2) in the box ``low``..``high``.

    ``segment_costs(a, b)`` is the Eq. 4.1 cost of each segment a[k] -> b[k] (vectorised),
    ``edges_valid(a, b)`` whether each segment is collision-free (start excluded) and
    ``states_valid(q)`` whether each state is valid.
    """
    opts = options or GridReferenceOptions()
    marks = np.asarray(landmarks, dtype=np.float64)
    lo = np.asarray(low, dtype=np.float64)
    hi = np.asarray(high, dtype=np.float64)
    if marks.ndim != 2 or marks.shape[1] != 2 or lo.shape != (2,) or hi.shape != (2,):
        raise InvalidInputError(
            f"grid_reference: expected 2-D landmarks (m, 2) and bounds (2,), got {marks.shape}, {lo.shape}, {hi.shape}"
        )
    if not np.all(hi > lo):
        raise InvalidInputError(f"grid_reference: expected high > low, got {lo.tolist()}..{hi.tolist()}")
    started = time.perf_counter()
    extent = hi - lo
    h = opts.spacing if opts.spacing > 0 else float(np.max(extent)) / opts.cells
    shape = (math.floor(extent[0] / h + 1e-9) + 1, math.floor(extent[1] / h + 1e-9) + 1)
    ix, iy = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    points = np.column_stack([lo[0] + ix.ravel() * h, lo[1] + iy.ravel() * h])
    valid_node = np.asarray(states_valid(points), dtype=bool).reshape(shape)
    m = len(marks)
    n_grid = points.shape[0]
    rows: list[NDArray[np.intp]] = []
    cols: list[NDArray[np.intp]] = []
    weights: list[FloatArray] = []
    flat = np.arange(n_grid, dtype=np.intp).reshape(shape)
    for dx, dy in grid_offsets(opts.connectivity):
        x0, x1 = max(0, -dx), shape[0] - max(0, dx)
        y0, y1 = max(0, -dy), shape[1] - max(0, dy)
        if x1 <= x0 or y1 <= y0:
            continue
        src = flat[x0:x1, y0:y1]
        dst = flat[x0 + dx : x1 + dx, y0 + dy : y1 + dy]
        both = valid_node[x0:x1, y0:y1] & valid_node[x0 + dx : x1 + dx, y0 + dy : y1 + dy]
        s, d = src[both], dst[both]
        ok, cost = _valid_edges_costed(points[s], points[d], segment_costs, edges_valid, opts.chunk_edges)
        rows.append(s[ok])
        cols.append(d[ok])
        weights.append(cost[ok])
    # landmarks: extra nodes n_grid .. n_grid + m - 1, joined to the grid nodes near them
    radius = opts.attach_radius if opts.attach_radius > 0 else 2.5 * h
    reach = math.ceil(radius / h)
    for k, q in enumerate(marks):
        cx, cy = np.floor((q - lo) / h).astype(int)
        xs = np.arange(max(0, cx - reach), min(shape[0], cx + reach + 2))
        ys = np.arange(max(0, cy - reach), min(shape[1], cy + reach + 2))
        if xs.size == 0 or ys.size == 0:
            continue
        near = flat[np.ix_(xs, ys)].ravel()
        near = near[valid_node.ravel()[near]]
        near = near[np.linalg.norm(points[near] - q, axis=1) <= radius + 1e-12]
        if near.size == 0:
            continue
        a = np.repeat(q[None], len(near), axis=0)
        # the edge is checked from the grid node to the landmark (landmarks are valid states)
        ok, cost = _valid_edges_costed(points[near], a, segment_costs, edges_valid, opts.chunk_edges)
        rows.append(near[ok])
        cols.append(np.full(int(ok.sum()), n_grid + k, dtype=np.intp))
        weights.append(cost[ok])
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    n = n_grid + m
    row = np.concatenate(rows) if rows else np.zeros(0, dtype=np.intp)
    col = np.concatenate(cols) if cols else np.zeros(0, dtype=np.intp)
    weight = np.concatenate(weights) if weights else np.zeros(0)
    # an explicit 0 would read as "no edge" in a sparse matrix (two coincident landmarks' nodes)
    graph = coo_matrix((np.maximum(weight, 1e-300), (row, col)), shape=(n, n)).tocsr()
    sources = np.arange(n_grid, n, dtype=np.intp)
    dist, pred = dijkstra(graph, directed=False, indices=sources, return_predecessors=True)
    all_points = np.vstack([points, marks])
    grid_costs = np.full((m, m), math.inf)
    np.fill_diagonal(grid_costs, 0.0)
    costs = grid_costs.copy()
    paths: dict[tuple[int, int], FloatArray] = {}
    for i in range(m):
        for j in range(i + 1, m):
            grid_cost = float(dist[i, n_grid + j])
            if not math.isfinite(grid_cost):
                continue
            chain = [n_grid + j]
            while chain[-1] != n_grid + i:
                chain.append(int(pred[i, chain[-1]]))
            states = all_points[np.asarray(chain[::-1], dtype=np.intp)]
            path_cost = float(np.sum(segment_costs(states[:-1], states[1:])))
            if opts.shortcut and len(states) > 2:
                short = shortcut_path(states, segment_costs, edges_valid, ShortcutOptions())
                states, path_cost = short.states, min(path_cost, float(short.cost))
            grid_costs[i, j] = grid_costs[j, i] = grid_cost
            costs[i, j] = costs[j, i] = path_cost
            paths[(i, j)] = states
    took = time.perf_counter() - started
    logger.info(
        "grid reference: %d x %d grid (h = %.4g), %d valid nodes, %d edges, %.1f s",
        shape[0],
        shape[1],
        h,
        int(valid_node.sum()),
        len(row),
        took,
    )
    return GridReference(
        costs=costs,
        grid_costs=grid_costs,
        paths=paths,
        spacing=h,
        connectivity=opts.connectivity,
        nodes=int(valid_node.sum()),
        edges=len(row),
        build_time_s=took,
    )


@dataclass(frozen=True)
class GridConnectivity:
    """Which landmark pairs a dense grid joins through free space (an independent check)."""

    joined: BoolArray
    """(m, m) symmetric: True when a 4-connected chain of valid grid points joins i and j."""
    spacing: float
    """Grid spacing h (state units)."""
    build_time_s: float


def grid_connectivity(
    landmarks: FloatArray,
    low: FloatArray,
    high: FloatArray,
    states_valid: StatesValid,
    edges_valid: EdgesValid,
    cells: int = 800,
) -> GridConnectivity:
    """Dense-grid breadth-first connectivity of the landmarks of a 2-D world (``cells`` along the
    largest extent): the valid grid points, 4-connected (scipy's ``ndimage.label``), and each
    landmark joined to the valid points within 1.5 h whose segment to it is collision-free.

    Two valid grid neighbours h apart are taken as joined by a free segment: choose h well
    below the robot's radius (the clearance shapes are then smooth at that scale).  A pair
    joined here has a way through free space; a pair not joined has none at this resolution
    (a passage narrower than about h may be missed).
    """
    from scipy import ndimage

    if cells < 2:
        raise InvalidInputError(f"grid_connectivity: expected cells >= 2, got {cells}")
    marks = np.asarray(landmarks, dtype=np.float64)
    lo = np.asarray(low, dtype=np.float64)
    hi = np.asarray(high, dtype=np.float64)
    if marks.ndim != 2 or marks.shape[1] != 2 or lo.shape != (2,) or hi.shape != (2,):
        raise InvalidInputError(f"grid_connectivity: expected 2-D landmarks (m, 2), got {marks.shape}")
    started = time.perf_counter()
    h = float(np.max(hi - lo)) / cells
    shape = (math.floor((hi[0] - lo[0]) / h + 1e-9) + 1, math.floor((hi[1] - lo[1]) / h + 1e-9) + 1)
    ix, iy = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    points = np.column_stack([lo[0] + ix.ravel() * h, lo[1] + iy.ravel() * h])
    valid = np.asarray(states_valid(points), dtype=bool).reshape(shape)
    labels, _ = ndimage.label(valid)  # 4-connectivity (the default structure)
    flat_labels = labels.ravel()
    m = len(marks)
    sets: list[set[int]] = []
    for q in marks:
        cx, cy = np.round((q - lo) / h).astype(int)
        xs = np.arange(max(0, cx - 2), min(shape[0], cx + 3))
        ys = np.arange(max(0, cy - 2), min(shape[1], cy + 3))
        near = (xs[:, None] * shape[1] + ys[None, :]).ravel()
        near = near[flat_labels[near] > 0]
        near = near[np.linalg.norm(points[near] - q, axis=1) <= 1.5 * h + 1e-12]
        if near.size:
            ok = np.asarray(edges_valid(points[near], np.repeat(q[None], len(near), axis=0)), dtype=bool)
            near = near[ok]
        sets.append({int(v) for v in flat_labels[near].tolist()})
    joined = np.eye(m, dtype=bool)
    for i in range(m):
        for j in range(i + 1, m):
            joined[i, j] = joined[j, i] = bool(sets[i] & sets[j])
    return GridConnectivity(joined, h, time.perf_counter() - started)
