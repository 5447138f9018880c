"""Joining the static components of a dynamic roadmap (PRM's "expansion" step, Kavraki et al. 1996).

A roadmap whose nodes all put the tool inside the task workspace (thesis 3.4.1.1) can fall apart
even without obstacles: on a UR5 with joints in [-pi, pi], 8-9 % of 3000 nodes hold the shoulder
over the top (joint 2 near +2.7 rad) and no straight edge joins them to the rest, because every
connecting motion swings the tool out of the workspace.  A query with its start in one part and
its goal in the other then always fell back to RRT-Connect (8 of 30 UR5 queries, session 7).

:func:`connect_graph` joins every component of at least ``min_component`` nodes to the largest
one with a bidirectional RRT-Connect between the two node sets (forests rooted at all their
nodes; samples anywhere in the joint limits, so the tool may leave the workspace), checked
against the static cell; the path is shortcut and its waypoints become new nodes, its segments
new edges.  :func:`connect_roadmap` does it for a built roadmap: only the new nodes and edges are
mapped to voxels (the build's own mapping) and merged into the index.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.voxels import LinkPointCloud, configuration_voxels, csr_from_pairs, edge_voxels_midpoint
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["ConnectOptions", "connect_graph", "connect_roadmap", "forest_rrt_connect", "shortcut_path"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ConnectOptions:
    """Parameters of :func:`connect_graph`."""

    min_component: int = 3
    """Smallest component (nodes) that is joined to the largest one."""
    step: float = 0.3
    """RRT-Connect extension step (rad, joint-space Euclidean)."""
    resolution: float = 0.02
    """Joint-space spacing (rad) of the static checks of the connecting motions."""
    max_iterations: int = 1500
    """RRT-Connect iterations per component before it is left apart."""
    joins: int = 3
    """Connections made per component (independent RRT-Connect runs): one thin connection is
    cut by the first obstacle near it."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.min_component < 1 or self.max_iterations < 1 or self.joins < 1:
            raise InvalidInputError("min_component, max_iterations and joins must be >= 1")
        for name in ("step", "resolution"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidInputError(f"{name} must be > 0 rad, got {value}")


def _segment_free(checker: Any, a: FloatArray, b: FloatArray, resolution: float) -> bool:
    count = max(1, math.ceil(float(np.linalg.norm(b - a)) / resolution))
    points = a + np.linspace(0.0, 1.0, count + 1)[1:, None] * (b - a)
    return bool(np.all(checker.is_valid_batch(points)))


def forest_rrt_connect(
    checker: Any,
    lower: FloatArray,
    upper: FloatArray,
    roots_a: FloatArray,
    roots_b: FloatArray,
    rng: np.random.Generator,
    options: ConnectOptions,
) -> tuple[FloatArray, int, int] | None:
    """A collision-free path (K, dof) from one of ``roots_a`` to one of ``roots_b`` and the
    indices of its end roots, by RRT-Connect over two forests; None within ``max_iterations``."""
    parents: list[list[int]] = [[-1] * len(roots_a), [-1] * len(roots_b)]
    # node buffers grown by doubling (a copy of the whole forest per added node was quadratic in
    # the bridge's size, and the online bridge runs inside a query); rows [:size[k]] are the nodes
    roots = [np.asarray(roots_a, dtype=np.float64), np.asarray(roots_b, dtype=np.float64)]
    buffers = [np.empty((max(16, 2 * len(r)), r.shape[1])) for r in roots]
    for buffer, r in zip(buffers, roots, strict=True):
        buffer[: len(r)] = r
    size = [len(roots_a), len(roots_b)]

    def nodes(k: int) -> FloatArray:
        return buffers[k][: size[k]]

    def add(k: int, q: FloatArray, parent: int) -> int:
        if size[k] == buffers[k].shape[0]:
            grown = np.empty((2 * size[k], buffers[k].shape[1]))
            grown[: size[k]] = buffers[k]
            buffers[k] = grown
        buffers[k][size[k]] = q
        parents[k].append(parent)
        size[k] += 1
        return size[k] - 1

    def nearest(k: int, q: FloatArray) -> int:
        return int(np.argmin(np.sum((nodes(k) - q) ** 2, axis=1)))

    def steer(k: int, target: FloatArray) -> tuple[int, bool, bool]:
        """One step of tree ``k`` towards ``target``: (node index, a node was added, target reached)."""
        i = nearest(k, target)
        q = buffers[k][i].copy()
        d = float(np.linalg.norm(target - q))
        if d < 1e-12:
            return i, False, True
        new = target if d <= options.step else q + (target - q) * (options.step / d)
        if not _segment_free(checker, q, new, options.resolution):
            return i, False, False
        return add(k, np.asarray(new, dtype=np.float64), i), True, d <= options.step

    def branch(k: int, i: int) -> list[int]:
        out = [i]
        while parents[k][out[-1]] != -1:
            out.append(int(parents[k][out[-1]]))
        return out  # from i to its root

    a, b = 0, 1
    for _ in range(options.max_iterations):
        i, added, _reached = steer(a, rng.uniform(lower, upper))
        if added:
            target = buffers[a][i].copy()
            while True:  # connect: tree b steps towards the new node until blocked or there
                j, grew, reached = steer(b, target)
                if reached:
                    ends = {a: branch(a, i), b: branch(b, j)}
                    first = [buffers[0][m] for m in ends[0]][::-1]  # root of tree 0 ... meeting point
                    second = [buffers[1][m] for m in ends[1]]  # meeting point ... root of tree 1
                    return np.asarray(first + second[1:], dtype=np.float64), ends[0][-1], ends[1][-1]
                if not grew:
                    break
        a, b = b, a
    return None


def shortcut_path(checker: Any, path: FloatArray, resolution: float) -> FloatArray:
    """Greedy shortcuts of ``path``: from each kept waypoint the farthest later one reachable straight."""
    out = [path[0]]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not _segment_free(checker, path[i], path[j], resolution):
            j -= 1
        out.append(path[j])
        i = j
    return np.asarray(out, dtype=np.float64)


def connect_graph(
    nodes: FloatArray,
    edges: NDArray[np.int32],
    checker: Any,
    lower: FloatArray,
    upper: FloatArray,
    options: ConnectOptions | None = None,
) -> tuple[FloatArray, NDArray[np.int32], dict[str, Any]]:
    """``nodes`` and ``edges`` with every component of at least ``min_component`` nodes joined
    to the largest (new nodes appended; see the module docstring) and counters."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    opts = options or ConnectOptions()
    rng = np.random.default_rng(opts.seed)
    t0 = time.perf_counter()
    n = len(nodes)
    m = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    count, labels = connected_components(m, directed=False)
    sizes = np.bincount(labels, minlength=count)
    main = int(np.argmax(sizes))
    new_nodes: list[FloatArray] = []
    new_edges: list[tuple[int, int]] = []
    joined = failed = 0
    for comp in np.argsort(-sizes):
        if comp == main or sizes[comp] < opts.min_component:
            continue
        ids_a, ids_b = np.flatnonzero(labels == comp), np.flatnonzero(labels == main)
        made = 0
        for _join in range(opts.joins):
            found = forest_rrt_connect(checker, lower, upper, nodes[ids_a], nodes[ids_b], rng, opts)
            if found is None:
                break
            path, root_a, root_b = found
            path = shortcut_path(checker, path, opts.resolution)
            chain = [int(ids_a[root_a])]
            for q in path[1:-1]:
                chain.append(n + len(new_nodes))
                new_nodes.append(q)
            chain.append(int(ids_b[root_b]))
            new_edges.extend(itertools.pairwise(chain))
            made += 1
        if made == 0:
            failed += 1
            _log.info("component of %d nodes left apart after %d iterations", sizes[comp], opts.max_iterations)
        joined += int(made > 0)
    out_nodes = np.vstack([nodes, *(q[None] for q in new_nodes)]) if new_nodes else nodes
    extra = np.asarray([(min(a, b), max(a, b)) for a, b in new_edges], dtype=np.int32).reshape(-1, 2)
    out_edges = np.unique(np.vstack([edges, extra]).astype(np.int32), axis=0) if len(extra) else edges
    stats = {
        "components_before": int(count),
        "joined": joined,
        "left_apart": failed,
        "added_nodes": len(new_nodes),
        "added_edges": len(extra),
        "connect_s": time.perf_counter() - t0,
    }
    _log.info("roadmap components: %s", stats)
    return out_nodes, out_edges, stats


def _pairs(indptr: IntArray, indices: NDArray[np.int32]) -> tuple[IntArray, IntArray]:
    """(owner, voxel) pairs of a voxel -> owners index."""
    voxels = np.repeat(np.arange(len(indptr) - 1, dtype=np.int64), np.diff(indptr))
    return np.asarray(indices, dtype=np.int64), voxels


def connect_roadmap(roadmap: Any, cell: Any, options: ConnectOptions | None = None) -> Any:
    """A copy of ``roadmap`` (built for ``cell``) with its components joined; the new nodes and
    edges are mapped to voxels with the roadmap's own point spacing and merged into the index."""
    from robots.arm.roadmap_store import Roadmap

    arm = cell.arm
    roadmap.check_compatible(arm, cell.obstacles, cell.name)
    t0 = time.perf_counter()
    nodes, edges, stats = connect_graph(roadmap.nodes, roadmap.edges, cell.checker, arm.lower, arm.upper, options)
    n0 = len(roadmap.nodes)
    # edges are re-sorted by np.unique: map old edge ids to new ones, new edges mapped afresh
    old_key = roadmap.edges[:, 0].astype(np.int64) * len(nodes) + roadmap.edges[:, 1]
    new_key = edges[:, 0].astype(np.int64) * len(nodes) + edges[:, 1]
    position = np.searchsorted(new_key, old_key)
    fresh = np.ones(len(edges), dtype=bool)
    fresh[position] = False
    meta_opts = roadmap.metadata.get("options", {})
    spacing = meta_opts.get("point_spacing") or roadmap.grid.size / 2
    cloud = LinkPointCloud.of(arm, float(spacing))
    n_owner, n_vox = _pairs(roadmap.node_indptr, roadmap.node_indices)
    e_owner, e_vox = _pairs(roadmap.edge_indptr, roadmap.edge_indices)
    e_owner = position[e_owner]
    if len(nodes) > n0:
        rows, vox = configuration_voxels(cloud, roadmap.grid, nodes[n0:])
        n_owner, n_vox = np.concatenate([n_owner, rows + n0]), np.concatenate([n_vox, vox])
    added = np.flatnonzero(fresh)
    if added.size:
        max_depth = int(meta_opts.get("max_depth", 10))
        rows, vox, _ = edge_voxels_midpoint(
            cloud, roadmap.grid, nodes[edges[added, 0]], nodes[edges[added, 1]], max_depth
        )
        e_owner, e_vox = np.concatenate([e_owner, added[rows]]), np.concatenate([e_vox, vox])
    node_indptr, node_indices = csr_from_pairs(n_owner, n_vox, roadmap.grid.count)
    edge_indptr, edge_indices = csr_from_pairs(e_owner, e_vox, roadmap.grid.count)
    lengths = np.linalg.norm(nodes[edges[:, 1]] - nodes[edges[:, 0]], axis=1)
    meta = dict(roadmap.metadata)
    meta["stats"] = dict(meta.get("stats", {}))
    meta["stats"]["connect"] = {**stats, "total_s": time.perf_counter() - t0}
    meta["stats"]["build_time_s"] = float(meta["stats"].get("build_time_s", 0.0)) + stats["connect_s"]
    meta["options"] = dict(meta_opts, connect=True)
    out = Roadmap(
        nodes, edges.astype(np.int32), lengths, roadmap.grid, node_indptr, node_indices, edge_indptr, edge_indices, meta
    )
    meta["stats"]["roadmap_bytes"] = out.nbytes
    return out
