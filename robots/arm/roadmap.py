"""Offline build of a dynamic roadmap for one arm in one cell (thesis 3.4.1).

1. Nodes (3.4.1.1): uniform joint samples accepted only where the tool (TCP) lies inside the
   Cartesian task workspace; optionally over the first three joints only with the wrist held
   (the thesis' spherical-wrist reduction); self-collision and the static cell filtered.
2. Edges: the ``neighbours`` nearest nodes (or all within ``radius``) by scipy's kd-tree,
   checked against the static cell at ``edge_resolution``.
3. Voxels (3.4.1.2) over the arm's reach, and the mapping (3.4.1.3) of every node (forward
   kinematics of the link point clouds) and every edge (recursive midpoint procedure) to the
   voxels it touches, in independent chunks run through :mod:`robots.parallel` (one process per
   core by default); the point mapping is measured against coal's exact one on sample
   configurations first and the better one is kept (:func:`robots.arm.voxels.choose_mapping`).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.cells import Cell
from robots.arm.loading import load_arm
from robots.arm.model import ArmModel
from robots.arm.roadmap_store import Roadmap, cell_hash, robot_hash
from robots.arm.voxels import (
    LinkPointCloud,
    VoxelGrid,
    choose_mapping,
    compare_mappings,
    configuration_voxels,
    configuration_voxels_coal,
    csr_from_pairs,
    edge_voxels_midpoint,
)
from robots.errors import InvalidInputError
from robots.parallel import EngineOptions, map_items

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["RoadmapOptions", "build_roadmap", "sample_task_configurations"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RoadmapOptions:
    """Parameters of :func:`build_roadmap`."""

    nodes: int = 2000
    """Roadmap nodes N (the thesis: thousands to tens of thousands)."""
    voxel_size: float = 0.05
    """Side of a workspace voxel (m)."""
    neighbours: int = 10
    """Edges to the k nearest nodes (joint-space Euclidean), when ``radius`` is None."""
    radius: float | None = None
    """Edges to every node within this joint-space distance (rad) instead of k nearest."""
    workspace_low: tuple[float, float, float] | None = None
    """Lower corner of the Cartesian task workspace of the TCP (m, cell frame); None: the cell's
    task points' bounding box grown by ``workspace_margin``, or no restriction without points."""
    workspace_high: tuple[float, float, float] | None = None
    """Upper corner of the task workspace (m)."""
    workspace_margin: float = 0.15
    """Growth of the task points' bounding box when no workspace is given (m)."""
    reduce_wrist: bool = False
    """Sample the first three joints only, the others held at ``wrist`` (spherical-wrist reduction)."""
    wrist: tuple[float, ...] | None = None
    """Held values of joints 4.. (rad); None: the arm's home."""
    point_spacing: float | None = None
    """Spacing of the link surface points (m); None: half the voxel size (on a UR5 it misses 5-8 %
    of coal's voxels, those the surface only touches or clips at a corner; a quarter of the size
    misses 2-4 % at 4x the mapping time).  The query's dense check catches what slips through."""
    mapping: str = "auto"
    """``points``, ``coal`` or ``auto`` (measure both on ``compare_samples`` configurations, keep the better)."""
    compare_samples: int = 4
    """Configurations on which ``auto`` compares the point and coal mappings."""
    edge_resolution: float = 0.02
    """Joint-space spacing (rad) of the static edge checks."""
    max_depth: int = 10
    """Most halvings of the recursive midpoint edge mapping."""
    max_attempts_per_node: int = 200
    """Samples drawn per requested node before the task workspace counts as empty."""
    chunk: int = 400
    """Nodes or edges per parallel work item."""
    connect_components: bool = True
    """Join the roadmap's static components to the largest one by RRT-Connect motions that may
    leave the task workspace (:mod:`robots.arm.roadmap_connect`; measured on a UR5: 8 % of
    3000 nodes hold the shoulder over the top, apart from the rest)."""
    connect_iterations: int = 1500
    """RRT-Connect iterations per join before a component is left apart."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.nodes < 2:
            raise InvalidInputError(f"nodes must be >= 2, got {self.nodes}")
        if not (math.isfinite(self.voxel_size) and self.voxel_size > 0):
            raise InvalidInputError(f"voxel size must be > 0 m, got {self.voxel_size}")
        if self.neighbours < 1:
            raise InvalidInputError(f"neighbours must be >= 1, got {self.neighbours}")
        if self.radius is not None and not (math.isfinite(self.radius) and self.radius > 0):
            raise InvalidInputError(f"radius must be > 0 rad, got {self.radius}")
        if (self.workspace_low is None) != (self.workspace_high is None):
            raise InvalidInputError("give both workspace_low and workspace_high, or neither")
        if self.workspace_low is not None and self.workspace_high is not None:
            lo, hi = np.asarray(self.workspace_low), np.asarray(self.workspace_high)
            if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi > lo):
                raise InvalidInputError(
                    f"task workspace is empty: expected low < high on every axis, got low={list(lo)} high={list(hi)}"
                )
        if self.point_spacing is not None and not self.point_spacing > 0:
            raise InvalidInputError(f"point_spacing must be > 0 m, got {self.point_spacing}")
        if self.mapping not in ("auto", "points", "coal"):
            raise InvalidInputError(f"mapping must be auto, points or coal, got '{self.mapping}'")
        if not self.edge_resolution > 0:
            raise InvalidInputError(f"edge_resolution must be > 0 rad, got {self.edge_resolution}")
        if self.max_depth < 1 or self.chunk < 1 or self.max_attempts_per_node < 1 or self.connect_iterations < 1:
            raise InvalidInputError("max_depth, chunk and max_attempts_per_node must be >= 1")


def _workspace(cell: Cell, options: RoadmapOptions) -> tuple[FloatArray, FloatArray] | None:
    if options.workspace_low is not None and options.workspace_high is not None:
        return np.asarray(options.workspace_low, dtype=np.float64), np.asarray(options.workspace_high, dtype=np.float64)
    if cell.points.shape[0] == 0:
        return None
    m = options.workspace_margin
    return cell.points.min(axis=0) - m, cell.points.max(axis=0) + m


def sample_task_configurations(
    cell: Cell, count: int, options: RoadmapOptions, rng: np.random.Generator
) -> tuple[FloatArray, dict[str, int]]:
    """``count`` collision-free configurations with the TCP in the task workspace (thesis 3.4.1.1)."""
    arm = cell.arm
    box = _workspace(cell, options)
    wrist = np.asarray(options.wrist if options.wrist is not None else arm.home[3:], dtype=np.float64)
    if options.reduce_wrist and wrist.shape != (arm.dof - 3,):
        raise InvalidInputError(f"wrist must hold {arm.dof - 3} joints, got {wrist.shape[0]}")
    accepted: list[FloatArray] = []
    drawn = in_box = 0
    budget = count * options.max_attempts_per_node
    batch = max(256, 4 * count)
    have = 0
    while have < count and drawn < budget:
        Q = rng.uniform(arm.lower, arm.upper, (batch, arm.dof))
        if options.reduce_wrist:
            Q[:, 3:] = wrist
        drawn += batch
        if box is not None:
            tcp = arm.fk_batch(Q)[:, :3, 3]
            Q = Q[np.all((tcp >= box[0]) & (tcp <= box[1]), axis=1)]
        in_box += len(Q)
        if len(Q):
            Q = Q[cell.checker.is_valid_batch(Q)]
            accepted.append(Q)
            have += len(Q)
    if have < count:
        where = f"[{list(np.round(box[0], 3))}, {list(np.round(box[1], 3))}]" if box is not None else "the joint space"
        raise InvalidInputError(
            f"task workspace {where} gives only {have} of {count} collision-free configurations of "
            f"{arm.name} in {drawn} samples ({in_box} with the tool inside): the workspace is empty or "
            "out of reach; enlarge it or lower the node count"
        )
    return np.concatenate(accepted)[:count], {"drawn": drawn, "tool_inside": in_box}


def _edges(nodes: FloatArray, options: RoadmapOptions) -> NDArray[np.int32]:
    from scipy.spatial import cKDTree

    tree = cKDTree(nodes)
    if options.radius is not None:
        pairs = tree.query_pairs(options.radius, output_type="ndarray")
    else:
        k = min(options.neighbours + 1, len(nodes))
        _, idx = tree.query(nodes, k=k)
        src = np.repeat(np.arange(len(nodes)), k - 1)
        dst = idx[:, 1:].ravel()
        pairs = np.stack([np.minimum(src, dst), np.maximum(src, dst)], axis=1)
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=np.int32)
    return np.unique(np.asarray(pairs, dtype=np.int32), axis=0)


def _check_static_edges(
    checker: Any, a: FloatArray, b: FloatArray, resolution: float, batch: int = 20000
) -> NDArray[np.bool_]:
    """Validity of the straight edges ``a[k] -> b[k]`` sampled every ``resolution`` rad (ends assumed valid)."""
    lengths = np.linalg.norm(b - a, axis=1)
    counts = np.maximum(1, np.ceil(lengths / resolution)).astype(np.int64) - 1  # interior samples
    ok = np.ones(len(a), dtype=bool)
    edge_of = np.repeat(np.arange(len(a)), counts)
    step = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts) + 1
    frac = step / np.repeat(counts + 1, counts)
    for lo in range(0, len(edge_of), batch):
        e = edge_of[lo : lo + batch]
        pts = a[e] + frac[lo : lo + batch, None] * (b[e] - a[e])
        bad = ~checker.is_valid_batch(pts)
        ok[e[bad]] = False
    return ok


# ---------------------------------------------------------------------- parallel mapping

_ARM_CACHE: dict[str, tuple[ArmModel, LinkPointCloud]] = {}


def _worker_cloud(item: dict[str, Any]) -> tuple[LinkPointCloud, VoxelGrid]:
    key = f"{item['robot']}|{item['base']}|{item['spacing']}"
    if key not in _ARM_CACHE:
        arm = load_arm(item["robot"], base_pose=np.asarray(item["base"], dtype=np.float64))
        _ARM_CACHE[key] = (arm, LinkPointCloud.of(arm, item["spacing"]))
    grid = VoxelGrid(np.asarray(item["grid_low"]), item["grid_size"], tuple(item["grid_shape"]))
    return _ARM_CACHE[key][1], grid


def _map_chunk(item: dict[str, Any]) -> tuple[IntArray, IntArray, int]:
    """One work item: (owner, voxel) pairs of a chunk of nodes or edges, owner ids global."""
    cloud, grid = _worker_cloud(item)
    offset = int(item["offset"])
    if item["kind"] == "nodes":
        Q = np.asarray(item["a"], dtype=np.float64)
        if item["mapping"] == "coal":
            pairs = [(k, v) for k, q in enumerate(Q) for v in configuration_voxels_coal(cloud, grid, q)]
            rows = np.array([p[0] for p in pairs], dtype=np.int64)
            vox = np.array([p[1] for p in pairs], dtype=np.int64)
        else:
            rows, vox = configuration_voxels(cloud, grid, Q)
        return rows + offset, vox, len(Q)
    if item["mapping"] == "coal":
        raise InvalidInputError("the coal mapping is for nodes; edges use the point mapping's midpoint procedure")
    edge, vox, stats = edge_voxels_midpoint(cloud, grid, item["a"], item["b"], item["max_depth"])
    return edge + offset, vox, int(stats["configurations"])


def build_roadmap(
    cell: Cell, options: RoadmapOptions | None = None, engine: EngineOptions | None = None, robot: str | None = None
) -> Roadmap:
    """Build the roadmap of ``cell.arm`` in ``cell`` (see the module docstring).

    ``robot`` is the name or URDF the cell's arm was loaded from (workers reload it by name;
    default: the arm's name).  ``engine`` defaults to one process per core; ``EngineOptions(serial=True)``
    gives the same result in this process.
    """
    opts = options or RoadmapOptions()
    arm = cell.arm
    rng = np.random.default_rng(opts.seed)
    started = time.perf_counter()
    timings: dict[str, float] = {}

    t0 = time.perf_counter()
    nodes, sampling = sample_task_configurations(cell, opts.nodes, opts, rng)
    timings["sample_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    candidate = _edges(nodes, opts)
    ok = _check_static_edges(cell.checker, nodes[candidate[:, 0]], nodes[candidate[:, 1]], opts.edge_resolution)
    edges = candidate[ok]
    timings["edges_s"] = time.perf_counter() - t0
    connect_stats: dict[str, Any] = {}
    if opts.connect_components and len(edges):
        from robots.arm.roadmap_connect import ConnectOptions, connect_graph

        connect = ConnectOptions(
            max_iterations=opts.connect_iterations, resolution=opts.edge_resolution, seed=opts.seed
        )
        nodes, edges, connect_stats = connect_graph(nodes, edges, cell.checker, arm.lower, arm.upper, connect)
    lengths = np.linalg.norm(nodes[edges[:, 1]] - nodes[edges[:, 0]], axis=1)

    grid = VoxelGrid.around_arm(arm, opts.voxel_size)
    spacing = opts.point_spacing or opts.voxel_size / 2
    cloud = LinkPointCloud.of(arm, spacing)
    mapping = opts.mapping
    measured: dict[str, float] = {}
    if mapping == "auto":
        measured = compare_mappings(cloud, grid, nodes[: opts.compare_samples])
        mapping = choose_mapping(measured)
        _log.info("voxel mapping: %s (%s)", mapping, measured)

    base = {
        "robot": robot or arm.name,
        "base": arm.base_pose.tolist(),
        "spacing": spacing,
        "grid_low": grid.low.tolist(),
        "grid_size": grid.size,
        "grid_shape": list(grid.shape),
        "max_depth": opts.max_depth,
    }
    items: list[dict[str, Any]] = []
    for lo in range(0, len(nodes), opts.chunk):
        items.append({**base, "kind": "nodes", "mapping": mapping, "offset": lo, "a": nodes[lo : lo + opts.chunk]})
    for lo in range(0, len(edges), opts.chunk):
        sel = edges[lo : lo + opts.chunk]
        items.append(
            {**base, "kind": "edges", "mapping": "points", "offset": lo, "a": nodes[sel[:, 0]], "b": nodes[sel[:, 1]]}
        )
    t0 = time.perf_counter()
    eng = engine or EngineOptions(description="DRM voxel mapping")
    if not eng.serial and len(items) > 1:
        _ARM_CACHE.clear()
    if not eng.serial:
        # workers rebuild the arm by name: make sure that gives this arm
        probe = load_arm(base["robot"], base_pose=arm.base_pose)
        if robot_hash(probe.with_limits(lower=arm.lower, upper=arm.upper)) != robot_hash(arm):
            raise InvalidInputError(
                f"load_arm('{base['robot']}') does not give the cell's arm; pass robot= the name it was loaded from"
            )
    else:
        _ARM_CACHE[f"{base['robot']}|{base['base']}|{spacing}"] = (arm, cloud)
    results = map_items(_map_chunk, items, eng)
    timings["mapping_s"] = time.perf_counter() - t0
    node_parts = [r for it, r in zip(items, results, strict=True) if it["kind"] == "nodes"]
    edge_parts = [r for it, r in zip(items, results, strict=True) if it["kind"] == "edges"]
    empty = np.zeros(0, dtype=np.int64)
    n_owner = np.concatenate([empty, *(p[0] for p in node_parts)])
    n_vox = np.concatenate([empty, *(p[1] for p in node_parts)])
    e_owner = np.concatenate([empty, *(p[0] for p in edge_parts)])
    e_vox = np.concatenate([empty, *(p[1] for p in edge_parts)])
    node_indptr, node_indices = csr_from_pairs(n_owner, n_vox, grid.count)
    edge_indptr, edge_indices = csr_from_pairs(e_owner, e_vox, grid.count)
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    stats = {
        **timings,
        **sampling,
        "build_time_s": time.perf_counter() - started,
        "peak_rss_bytes": int(peak),
        "candidate_edges": len(candidate),
        "edges": len(edges),
        "edge_configurations": int(sum(p[2] for p in edge_parts)),
        "voxels": grid.count,
        "node_voxel_pairs": len(n_vox),
        "edge_voxel_pairs": len(e_vox),
        "points_per_robot": int(cloud.points.shape[0]),
        "mapping": mapping,
        "mapping_measured": measured,
        "workers": 1 if eng.serial else eng.worker_count(),
        "connect": connect_stats,
    }
    workspace = _workspace(cell, opts)
    options_meta = asdict(opts)
    options_meta["workspace"] = None if workspace is None else [workspace[0].tolist(), workspace[1].tolist()]
    metadata = {
        "robot": arm.name,
        "robot_source": base["robot"],
        "robot_hash": robot_hash(arm),
        "cell": cell.name,
        "cell_hash": cell_hash(cell.obstacles),
        "options": options_meta,
        "stats": stats,
        "velocity_limits": arm.velocity_limits.tolist(),
        "acceleration_limits": arm.acceleration_limits.tolist(),
    }
    roadmap = Roadmap(
        nodes, edges.astype(np.int32), lengths, grid, node_indptr, node_indices, edge_indptr, edge_indices, metadata
    )
    metadata["stats"]["roadmap_bytes"] = roadmap.nbytes
    _log.info(
        "DRM %s in %s: %d nodes, %d edges, %d voxels, %.1f s",
        arm.name,
        cell.name,
        len(nodes),
        len(edges),
        grid.count,
        stats["build_time_s"],
    )
    return roadmap
