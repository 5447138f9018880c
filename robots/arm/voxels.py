"""Workspace voxels and the configuration -> voxel mapping of dynamic roadmaps (thesis 3.4.1.2-3.4.1.3).

- :class:`VoxelGrid`: a uniform grid of cubic voxels over the arm's reach; voxel ids are flat
  (C-order) indices; boxes, spheres, oriented obstacles and point clouds give the voxels they
  occupy (:func:`occupied_voxels`).
- :class:`LinkPointCloud`: every moving collision geometry of the arm (meshes and primitives)
  as surface points in its joint's frame, subdivided until neighbouring points are at most
  ``spacing`` apart (the thesis models each link as a point cloud, figure 3.5).  Points are
  placed for ``N`` configurations at once with the vectorised forward kinematics.
- :func:`configuration_voxels`: the voxels each configuration touches (point mapping), and
  :func:`configuration_voxels_coal`: the same by coal collision of each link shape against
  every voxel box inside the link's bounding box (the thesis' bounding-box restriction), exact
  but a Python loop.  :func:`compare_mappings` measures both on sample configurations and
  :func:`choose_mapping` keeps the better one (the point mapping when it agrees with coal
  within a tolerance, being about two orders of magnitude faster).
- :func:`edge_voxels_midpoint`: the thesis' recursive midpoint procedure for edges (figure
  3.6): check an edge's midpoint; recurse into both halves while it touches voxels not seen
  before on that edge; vectorised over all edges level by level.

Tolerance of the point mapping: a voxel is mapped only when a surface point falls inside it, so
a voxel the surface clips by less than the point spacing near a corner can be missed; it is
never mapped wrongly (each point lies on the real geometry).  A voxel fully inside a closed
link (no surface through it) is not mapped, as coal (which tests surfaces) agrees.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.model import ArmModel
from robots.errors import InvalidInputError
from robots.world import Box, Cylinder, Obstacle, Sphere

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "LinkPointCloud",
    "VoxelGrid",
    "choose_mapping",
    "compare_mappings",
    "configuration_voxels",
    "configuration_voxels_coal",
    "edge_voxels_dense",
    "edge_voxels_midpoint",
    "occupied_voxels",
]

_log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class VoxelGrid:
    """Cubic voxels of side ``size`` (m) from ``low`` (3,) with ``shape`` (3,) voxels per axis."""

    low: FloatArray
    size: float
    shape: tuple[int, int, int]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.size) and self.size > 0):
            raise InvalidInputError(f"voxel size must be > 0 m, got {self.size}")
        if any(n < 1 for n in self.shape):
            raise InvalidInputError(f"voxel grid shape must be positive, got {self.shape}")

    @classmethod
    def around_arm(cls, arm: ArmModel, size: float, margin: float = 0.1) -> VoxelGrid:
        """A grid over the arm's reach: the base origin +- (sum of link offsets + tool + ``margin``)."""
        if not (math.isfinite(size) and size > 0):
            raise InvalidInputError(f"voxel size must be > 0 m, got {size}")
        reach = float(np.sum(np.linalg.norm(arm.joint_placements[1:, :3, 3], axis=1)))
        reach += float(np.linalg.norm(arm.tcp_in_last_joint[:3, 3])) + margin
        centre = arm.joint_placements[0, :3, 3]
        low = centre - reach
        count = math.ceil(2 * reach / size)
        if count**3 > 50_000_000:
            raise InvalidInputError(
                f"voxel size {size} m gives {count}^3 voxels over a reach of {reach:.2f} m; use a larger size"
            )
        return cls(np.asarray(low, dtype=np.float64), float(size), (count, count, count))

    @property
    def count(self) -> int:
        """Number of voxels."""
        return int(np.prod(self.shape))

    @property
    def high(self) -> FloatArray:
        """Upper corner of the grid (m)."""
        return np.asarray(self.low + self.size * np.asarray(self.shape), dtype=np.float64)

    def cell_of(self, points: FloatArray) -> tuple[IntArray, NDArray[np.bool_]]:
        """Integer cell coordinates (M, 3) of ``points`` (M, 3) and whether each is inside the grid."""
        ijk = np.floor((np.asarray(points, dtype=np.float64) - self.low) / self.size).astype(np.int64)
        inside = np.all((ijk >= 0) & (ijk < np.asarray(self.shape)), axis=-1)
        return ijk, inside

    def flat(self, ijk: IntArray) -> IntArray:
        """Flat ids of cell coordinates (..., 3)."""
        _nx, ny, nz = self.shape
        return np.asarray((ijk[..., 0] * ny + ijk[..., 1]) * nz + ijk[..., 2], dtype=np.int64)

    def ids_of_points(self, points: FloatArray) -> IntArray:
        """Sorted unique ids of the voxels containing ``points`` (M, 3) (points outside are dropped)."""
        ijk, inside = self.cell_of(points)
        return np.unique(self.flat(ijk[inside]))

    def centres(self, ids: IntArray) -> FloatArray:
        """Centres (M, 3) of voxels ``ids``."""
        ijk = np.stack(np.unravel_index(np.asarray(ids, dtype=np.int64), self.shape), axis=-1)
        return np.asarray(self.low + (ijk + 0.5) * self.size, dtype=np.float64)

    def box_ids(self, lo: FloatArray, hi: FloatArray) -> IntArray:
        """Ids of the voxels overlapping the axis-aligned box [lo, hi] (m)."""
        a = np.floor((np.asarray(lo) - self.low) / self.size).astype(np.int64)
        b = np.floor((np.asarray(hi) - self.low) / self.size).astype(np.int64)
        a = np.maximum(a, 0)
        b = np.minimum(b, np.asarray(self.shape) - 1)
        if np.any(b < a):
            return np.zeros(0, dtype=np.int64)
        axes = [np.arange(a[k], b[k] + 1) for k in range(3)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        return self.flat(grid)

    def sphere_ids(self, centre: FloatArray, radius: float) -> IntArray:
        """Ids of the voxels whose box intersects the sphere."""
        c = np.asarray(centre, dtype=np.float64)
        ids = self.box_ids(c - radius, c + radius)
        ijk = np.stack(np.unravel_index(ids, self.shape), axis=-1)
        lo = self.low + ijk * self.size
        nearest = np.clip(c, lo, lo + self.size)
        return ids[np.linalg.norm(nearest - c, axis=1) <= radius]

    def metadata(self) -> dict[str, Any]:
        return {"low": [float(v) for v in self.low], "size": self.size, "shape": list(self.shape)}


def _obstacle_aabb(obstacle: Obstacle, t: float = 0.0) -> tuple[FloatArray, FloatArray]:
    pose = obstacle.pose_at(t)
    shape = obstacle.shape
    if isinstance(shape, Box):
        half = np.asarray(shape.half_extents, dtype=np.float64)
    elif isinstance(shape, Sphere):
        half = np.full(3, float(shape.radius))
    elif isinstance(shape, Cylinder):
        half = np.array([shape.radius, shape.radius, shape.half_length], dtype=np.float64)
    else:
        raise InvalidInputError(
            f"obstacle '{obstacle.name}': DRM maps boxes, spheres and cylinders, got {type(shape).__name__}"
        )
    extent = np.abs(pose[:3, :3]) @ half  # the AABB of the rotated shape (conservative, thesis 3.4.2.1)
    return pose[:3, 3] - extent, pose[:3, 3] + extent


def occupied_voxels(
    grid: VoxelGrid,
    obstacles: Iterable[Obstacle] = (),
    points: FloatArray | None = None,
    t: float = 0.0,
    inflate: float = 0.0,
) -> IntArray:
    """Sorted ids of the voxels occupied by ``obstacles`` at time ``t`` and by a point cloud.

    Boxes and cylinders count by their axis-aligned bounding box (the thesis' unoriented
    bounding box from the camera), spheres exactly; every shape grows by ``inflate`` (m).
    """
    if not (math.isfinite(inflate) and inflate >= 0):
        raise InvalidInputError(f"inflate must be >= 0 m, got {inflate}")
    parts: list[IntArray] = [np.zeros(0, dtype=np.int64)]
    for ob in obstacles:
        if isinstance(ob.shape, Sphere):
            parts.append(grid.sphere_ids(ob.pose_at(t)[:3, 3], float(ob.shape.radius) + inflate))
        else:
            lo, hi = _obstacle_aabb(ob, t)
            parts.append(grid.box_ids(lo - inflate, hi + inflate))
    if points is not None:
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(P)):
            raise InvalidInputError("point cloud has non-finite values")
        if inflate > 0:
            parts.extend(grid.box_ids(p - inflate, p + inflate) for p in P)
        else:
            parts.append(grid.ids_of_points(P))
    return np.unique(np.concatenate(parts))


# ---------------------------------------------------------------------- link geometry


def _shape_mesh(geometry: Any) -> tuple[FloatArray, NDArray[np.int64]]:
    """Vertices and faces of a coal geometry (BVH mesh, convex, box, cylinder, sphere, capsule)."""
    import coal
    import trimesh

    if isinstance(geometry, coal.Box):
        mesh = trimesh.creation.box(extents=2.0 * np.asarray(geometry.halfSide))
    elif isinstance(geometry, coal.Cylinder):
        mesh = trimesh.creation.cylinder(radius=geometry.radius, height=2.0 * geometry.halfLength, sections=24)
    elif isinstance(geometry, coal.Sphere):
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=geometry.radius)
    elif isinstance(geometry, coal.Capsule):
        mesh = trimesh.creation.capsule(height=2.0 * geometry.halfLength, radius=geometry.radius)
    elif hasattr(geometry, "num_tris") and hasattr(geometry, "vertices"):
        vertices = np.asarray(geometry.vertices(), dtype=np.float64)
        faces = np.array(
            [[geometry.tri_indices(i)[k] for k in range(3)] for i in range(geometry.num_tris)], dtype=np.int64
        )
        return vertices, faces.reshape(-1, 3)
    else:
        raise InvalidInputError(f"cannot sample collision geometry of type {type(geometry).__name__}")
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


def _surface_points(vertices: FloatArray, faces: NDArray[np.int64], spacing: float) -> FloatArray:
    """Points on the triangles, no two neighbours farther apart than ``spacing``."""
    if faces.shape[0] == 0:
        return vertices
    tri = vertices[faces]  # (F, 3, 3)
    longest = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    out = [vertices]
    # barycentric grid per triangle, resolution chosen by its longest edge
    for n in np.unique(np.maximum(1, np.ceil(longest / spacing)).astype(int)):
        sel = tri[np.maximum(1, np.ceil(longest / spacing)).astype(int) == n]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = (i + j) <= n
        u, v = i[keep] / n, j[keep] / n
        w = 1.0 - u - v
        pts = (
            u[None, :, None] * sel[:, None, 0] + v[None, :, None] * sel[:, None, 1] + w[None, :, None] * sel[:, None, 2]
        )
        out.append(pts.reshape(-1, 3))
    allp = np.concatenate(out)
    # thin duplicates at a fraction of the spacing
    key = np.round(allp / (spacing * 0.25)).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    return np.ascontiguousarray(allp[np.sort(first)])


@dataclass(frozen=True, eq=False)
class LinkPointCloud:
    """Surface points of the arm's moving collision geometries, each in its joint's frame."""

    arm: ArmModel
    spacing: float
    """Largest distance (m) between neighbouring points on a surface."""
    joint_of_point: NDArray[np.int64]
    """(P,) index (0-based arm joint) whose frame each point is given in."""
    points: FloatArray
    """(P, 3) points in their joint's frame."""
    geometry_of_point: NDArray[np.int64]
    """(P,) index of the collision geometry each point belongs to."""

    @classmethod
    def of(cls, arm: ArmModel, spacing: float) -> LinkPointCloud:
        if not (math.isfinite(spacing) and spacing > 0):
            raise InvalidInputError(f"point spacing must be > 0 m, got {spacing}")
        joints, pts, geoms = [], [], []
        for g_index, obj in enumerate(arm.collision_model.geometryObjects):
            if obj.parentJoint == 0:
                continue  # fixed to the world: never moves, never invalidated by an obstacle
            vertices, faces = _shape_mesh(obj.geometry)
            local = _surface_points(vertices, faces, spacing)
            M = np.asarray(obj.placement.homogeneous, dtype=np.float64)
            placed = local @ M[:3, :3].T + M[:3, 3]
            pts.append(placed)
            joints.append(np.full(len(placed), obj.parentJoint - 1, dtype=np.int64))
            geoms.append(np.full(len(placed), g_index, dtype=np.int64))
        if not pts:
            raise InvalidInputError(f"{arm.name}: no moving collision geometry to map to voxels")
        joint_of_point = np.concatenate(joints)
        order = np.argsort(joint_of_point, kind="stable")  # contiguous per joint (see world_points)
        return cls(arm, float(spacing), joint_of_point[order], np.concatenate(pts)[order], np.concatenate(geoms)[order])

    def world_points(self, qs: FloatArray) -> FloatArray:
        """(N, P, 3) world positions of every point for configurations ``qs`` (N, dof)."""
        frames = self.arm.joint_frames_batch(qs)
        out = np.empty((frames.shape[0], self.points.shape[0], 3))
        # one (N, 3, 3) @ (3, P_j) product per joint: gathering a frame per point costs 10x more
        for joint, (lo, hi) in self._groups().items():
            F = frames[:, joint]
            P = self.points[lo:hi]
            for i in range(3):  # explicit 3x3 products: numpy's batched matmul is slow for 3x3
                out[:, lo:hi, i] = (
                    F[:, i, 0, None] * P[:, 0]
                    + F[:, i, 1, None] * P[:, 1]
                    + F[:, i, 2, None] * P[:, 2]
                    + F[:, i, 3, None]
                )
        return out

    def _groups(self) -> dict[int, tuple[int, int]]:
        cached = getattr(self, "_group_cache", None)
        if cached is None:
            cached = {}
            for joint in np.unique(self.joint_of_point):
                idx = np.flatnonzero(self.joint_of_point == joint)
                cached[int(joint)] = (int(idx[0]), int(idx[-1]) + 1)
            object.__setattr__(self, "_group_cache", cached)
        return dict(cached)


def _block_keys(cloud: LinkPointCloud, grid: VoxelGrid, block: FloatArray) -> IntArray:
    """Flat voxel ids (N, P) of every point for the rows of ``block``, -1 outside the grid.

    Fused per axis in float32 grid units: this loop is the offline build's hot path and is
    memory-bound (on 2 shared cores: 6 ms per 256 UR5 configurations x 7000 points vs 500 ms
    for the float64 (N, P, 3) arrays of :meth:`LinkPointCloud.world_points`)."""
    frames = cloud.arm.joint_frames_batch(block)
    n = frames.shape[0]
    shape = np.asarray(grid.shape)
    keys = np.zeros((n, cloud.points.shape[0]), dtype=np.int64)
    inside = np.ones((n, cloud.points.shape[0]), dtype=bool)
    strides = (shape[1] * shape[2], shape[2], 1)
    inv = 1.0 / grid.size
    for joint, (lo, hi) in cloud._groups().items():
        F = frames[:, joint].astype(np.float32)
        P = cloud.points[lo:hi].astype(np.float32)
        for i in range(3):
            g = F[:, i, 0, None] * P[:, 0] + F[:, i, 1, None] * P[:, 1] + F[:, i, 2, None] * P[:, 2]
            g += F[:, i, 3, None] - np.float32(grid.low[i])
            g *= np.float32(inv)
            cell = np.floor(g).astype(np.int64)
            inside[:, lo:hi] &= (cell >= 0) & (cell < shape[i])
            keys[:, lo:hi] += cell * strides[i]
    keys[~inside] = -1
    return keys


def configuration_voxels(
    cloud: LinkPointCloud, grid: VoxelGrid, qs: FloatArray, chunk: int = 64
) -> tuple[IntArray, IntArray]:
    """Pairs (configuration row, voxel id), sorted and unique, of the voxels each row of ``qs`` touches.

    Duplicates are removed by marking a (rows x voxels) bitmap and reading it back, 5-10x
    faster than sorting the points' keys (the build's hot path)."""
    Q = cloud.arm.check_batch(qs)
    rows_out, ids_out = [], []
    count = grid.count
    rows_per_chunk = max(1, min(chunk, 16_000_000 // max(count, 1)))
    mark = np.zeros(rows_per_chunk * count, dtype=bool)
    for start in range(0, Q.shape[0], rows_per_chunk):
        keys = _block_keys(cloud, grid, Q[start : start + rows_per_chunk])
        r = keys.shape[0]
        local = (np.arange(r, dtype=np.int64)[:, None] * count + keys)[keys >= 0]
        mark[local] = True
        hit = np.flatnonzero(mark[: r * count])
        mark[local] = False
        rows_out.append(hit // count + start)
        ids_out.append(hit % count)
    if not rows_out:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    return np.concatenate(rows_out), np.concatenate(ids_out)


def configuration_voxels_coal(cloud: LinkPointCloud, grid: VoxelGrid, q: FloatArray) -> IntArray:
    """Voxel ids whose box collides (coal) with a moving link at ``q``: each link against every
    voxel inside its bounding box (the thesis' restriction)."""
    import coal
    import pinocchio as pin

    arm = cloud.arm
    qq = arm.check_q(q)
    data = arm.pin_model.createData()
    gdata = arm.collision_model.createData()
    pin.updateGeometryPlacements(arm.pin_model, data, arm.collision_model, gdata, qq)
    W = cloud.world_points(qq[None])[0]
    voxel = coal.Box(grid.size, grid.size, grid.size)
    request = coal.CollisionRequest()
    found: list[int] = []
    for g_index in np.unique(cloud.geometry_of_point):
        obj = arm.collision_model.geometryObjects[int(g_index)]
        pose = gdata.oMg[int(g_index)]
        tf = coal.Transform3s(pose.rotation, pose.translation)
        pts = W[cloud.geometry_of_point == g_index]
        for vid in grid.box_ids(pts.min(axis=0), pts.max(axis=0)):
            centre = grid.centres(np.array([vid]))[0]
            result = coal.CollisionResult()
            if coal.collide(obj.geometry, tf, voxel, coal.Transform3s(np.eye(3), centre), request, result):
                found.append(int(vid))
    return np.unique(np.asarray(found, dtype=np.int64))


def compare_mappings(cloud: LinkPointCloud, grid: VoxelGrid, qs: FloatArray) -> dict[str, float]:
    """Time per configuration and agreement of the point mapping with coal's on ``qs`` (N, dof).

    ``missed`` is the fraction of coal's voxels the points miss, ``extra`` the fraction of the
    points' voxels coal does not confirm (0 up to contact at a voxel face).
    """
    Q = cloud.arm.check_batch(qs)
    t0 = time.perf_counter()
    rows, ids = configuration_voxels(cloud, grid, Q)
    t_points = (time.perf_counter() - t0) / len(Q)
    t0 = time.perf_counter()
    exact = [configuration_voxels_coal(cloud, grid, q) for q in Q]
    t_coal = (time.perf_counter() - t0) / len(Q)
    missed = extra = total_exact = total_points = 0
    for k, ref in enumerate(exact):
        mine = ids[rows == k]
        missed += int(np.setdiff1d(ref, mine).size)
        extra += int(np.setdiff1d(mine, ref).size)
        total_exact += int(ref.size)
        total_points += int(mine.size)
    return {
        "points_s_per_config": t_points,
        "coal_s_per_config": t_coal,
        "missed": missed / max(total_exact, 1),
        "extra": extra / max(total_points, 1),
    }


def choose_mapping(measured: dict[str, float], tolerance: float = 0.1) -> str:
    """``"points"`` when the point mapping misses at most ``tolerance`` of coal's voxels and is
    faster, else ``"coal"``."""
    if measured["missed"] <= tolerance and measured["points_s_per_config"] < measured["coal_s_per_config"]:
        return "points"
    return "coal"


# ---------------------------------------------------------------------- edges


def edge_voxels_midpoint(
    cloud: LinkPointCloud,
    grid: VoxelGrid,
    a: FloatArray,
    b: FloatArray,
    max_depth: int = 10,
) -> tuple[IntArray, IntArray, dict[str, int]]:
    """Voxels of the edges ``a[k] -> b[k]`` by the thesis' recursive midpoint procedure (figure 3.6).

    Start with the voxels of both end nodes; check each segment's midpoint; a segment whose
    midpoint touches voxels new to its edge is split into its two halves and those are checked
    at the next level, until no new voxel appears (or ``max_depth`` halvings).  Returns sorted
    unique pairs (edge index, voxel id) and counters (configurations mapped, depth reached).
    """
    A = np.asarray(a, dtype=np.float64)
    B = np.asarray(b, dtype=np.float64)
    E = A.shape[0]
    count = grid.count
    if E == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), {"configurations": 0, "depth": 0}
    r0, v0 = configuration_voxels(cloud, grid, np.vstack([A, B]))
    edge = np.where(r0 < E, r0, r0 - E)
    known = np.unique(edge * count + v0)
    seg_edge = np.arange(E)
    seg_lo = np.zeros(E)
    seg_hi = np.ones(E)
    configs = 2 * E
    depth = 0
    while seg_edge.size and depth < max_depth:
        depth += 1
        mid_t = 0.5 * (seg_lo + seg_hi)
        mids = A[seg_edge] + mid_t[:, None] * (B[seg_edge] - A[seg_edge])
        configs += len(mids)
        rows, vox = configuration_voxels(cloud, grid, mids)
        keys = seg_edge[rows] * count + vox
        new = ~np.isin(keys, known, assume_unique=False)
        grew = np.unique(rows[new])
        known = np.union1d(known, keys)
        # recurse into both halves of the segments whose midpoint found new voxels
        seg_edge, seg_lo, seg_hi = (
            np.concatenate([seg_edge[grew], seg_edge[grew]]),
            np.concatenate([seg_lo[grew], mid_t[grew]]),
            np.concatenate([mid_t[grew], seg_hi[grew]]),
        )
    return known // count, known % count, {"configurations": int(configs), "depth": depth}


def edge_voxels_dense(
    cloud: LinkPointCloud, grid: VoxelGrid, a: FloatArray, b: FloatArray, step: float
) -> list[IntArray]:
    """Reference: voxels of each edge by dense interpolation every ``step`` rad (for tests)."""
    out: list[IntArray] = []
    for qa, qb in zip(np.atleast_2d(a), np.atleast_2d(b), strict=True):
        n = max(2, math.ceil(float(np.linalg.norm(qb - qa)) / step) + 1)
        qs = qa + np.linspace(0.0, 1.0, n)[:, None] * (qb - qa)
        out.append(np.unique(configuration_voxels(cloud, grid, qs)[1]))
    return out


def csr_from_pairs(owner: IntArray, voxel: IntArray, voxel_count: int) -> tuple[IntArray, NDArray[np.int32]]:
    """The voxel -> owners index (indptr (V+1,), indices) of pairs (owner, voxel)."""
    order = np.lexsort((owner, voxel))
    counts = np.bincount(voxel, minlength=voxel_count)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return indptr, np.asarray(owner[order], dtype=np.int32)


def lookup_csr(indptr: IntArray, indices: NDArray[np.int32], voxels: Sequence[int] | IntArray) -> NDArray[np.int32]:
    """Unique owners of ``voxels`` in a voxel -> owners index."""
    v = np.asarray(voxels, dtype=np.int64)
    if v.size == 0:
        return np.zeros(0, dtype=np.int32)
    starts, ends = indptr[v], indptr[v + 1]
    lengths = ends - starts
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int32)
    offsets = np.repeat(starts - np.cumsum(lengths) + lengths, lengths) + np.arange(total)
    owners = indices[offsets]
    # a bitmap instead of np.unique's sort: profiled, the sort was most of a roadmap update
    marks = np.zeros(int(owners.max()) + 1, dtype=bool)
    marks[owners] = True
    return np.flatnonzero(marks).astype(np.int32)


__all__ += ["csr_from_pairs", "lookup_csr"]
