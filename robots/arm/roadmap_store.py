"""A dynamic roadmap on disk and in memory: graph, voxel index, metadata, refusal on mismatch.

A :class:`Roadmap` holds the joint-space graph (nodes, undirected edges with their lengths) and
the voxel -> nodes and voxel -> edges indices in compressed sparse (CSR) form (thesis 3.4.1.3:
"the database would contain a list of all the cells in the workspace along with the edges and
nodes that would become invalidated by a cell should it be occupied").  It is the *workspace
mapper* handed to the DRM planner (:mod:`planners.drm`): :meth:`Roadmap.blocked` turns obstacles
(boxes, spheres, point clouds) into the nodes and edges they invalidate.

Files are ``.npz`` (uncompressed: loading stays fast) with a JSON ``metadata`` entry: robot
name and geometry hash, cell name and obstacle hash, build options, grid, build statistics.
:func:`load_roadmap` refuses a file built for another robot or cell with
:class:`~robots.errors.RoadmapError`, as it does a truncated or foreign file.
"""

from __future__ import annotations

import hashlib
import json
import logging
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.model import ArmModel
from robots.arm.voxels import VoxelGrid, lookup_csr, occupied_voxels
from robots.errors import RoadmapError
from robots.world import Obstacle

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["FORMAT_VERSION", "Roadmap", "cell_hash", "load_roadmap", "robot_hash", "save_roadmap"]

_log = logging.getLogger(__name__)

FORMAT_VERSION = 1
_ARRAYS = ("nodes", "edges", "edge_lengths", "node_indptr", "node_indices", "edge_indptr", "edge_indices")


def robot_hash(arm: ArmModel) -> str:
    """SHA-256 (16 hex digits) of what the voxel mapping depends on: kinematics, base, tool,
    joint limits and collision geometry."""
    h = hashlib.sha256()
    h.update(arm.name.encode())
    for arr in (arm.joint_placements, arm.joint_axes, arm.tcp_in_last_joint, arm.lower, arm.upper):
        h.update(np.ascontiguousarray(np.round(arr, 9)).tobytes())
    for obj in arm.collision_model.geometryObjects:
        h.update(f"{obj.name}:{obj.parentJoint}:{type(obj.geometry).__name__}".encode())
        h.update(np.round(np.asarray(obj.placement.homogeneous), 9).tobytes())
        n = getattr(obj.geometry, "num_vertices", None)
        if n is not None:
            h.update(str(n).encode())
    return h.hexdigest()[:16]


def cell_hash(obstacles: Iterable[Obstacle]) -> str:
    """SHA-256 (16 hex digits) of the static obstacles (names, shapes, poses)."""
    h = hashlib.sha256()
    for ob in sorted(obstacles, key=lambda o: o.name):
        h.update(f"{ob.name}:{ob.shape!r}".encode())
        h.update(np.round(np.asarray(ob.pose, dtype=np.float64), 9).tobytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True, eq=False)
class Roadmap:
    """The offline product of a DRM build (see the module docstring)."""

    nodes: FloatArray
    """(N, dof) joint configurations (rad)."""
    edges: NDArray[np.int32]
    """(E, 2) node indices, first < second."""
    edge_lengths: FloatArray
    """(E,) joint-space Euclidean length of each edge (rad): the A* cost."""
    grid: VoxelGrid
    node_indptr: IntArray
    node_indices: NDArray[np.int32]
    edge_indptr: IntArray
    edge_indices: NDArray[np.int32]
    metadata: dict[str, Any] = field(default_factory=dict)
    """robot, robot_hash, cell, cell_hash, options, stats."""

    @property
    def dof(self) -> int:
        return int(self.nodes.shape[1])

    @property
    def nbytes(self) -> int:
        """Bytes of the arrays (graph and voxel index)."""
        return int(sum(getattr(self, name).nbytes for name in _ARRAYS))

    def occupied(
        self, obstacles: Iterable[Obstacle] = (), points: FloatArray | None = None, inflate: float = 0.0, t: float = 0.0
    ) -> IntArray:
        """Voxel ids occupied by ``obstacles`` (at time ``t``) and a point cloud (m, cell frame)."""
        return occupied_voxels(self.grid, obstacles, points, t=t, inflate=inflate)

    def blocked_by_voxels(self, voxels: IntArray) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
        """Node ids and edge ids mapped to any of ``voxels``."""
        return lookup_csr(self.node_indptr, self.node_indices, voxels), lookup_csr(
            self.edge_indptr, self.edge_indices, voxels
        )

    def blocked(
        self, obstacles: Iterable[Obstacle] = (), points: FloatArray | None = None, inflate: float = 0.0, t: float = 0.0
    ) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
        """Node ids and edge ids that ``obstacles`` and ``points`` invalidate (thesis 3.4.2.1)."""
        return self.blocked_by_voxels(self.occupied(obstacles, points, inflate, t))

    def check_compatible(
        self, arm: ArmModel, obstacles: Iterable[Obstacle] | None = None, cell: str | None = None
    ) -> None:
        """Raise :class:`RoadmapError` unless this roadmap was built for ``arm`` (and the cell)."""
        meta = self.metadata
        mine = robot_hash(arm)
        if meta.get("robot_hash") != mine:
            raise RoadmapError(
                f"roadmap was built for robot '{meta.get('robot')}' (geometry hash {meta.get('robot_hash')}), "
                f"not for '{arm.name}' (hash {mine}); rebuild it with `ompl-tamp drm build`"
            )
        if obstacles is not None:
            ch = cell_hash(obstacles)
            if meta.get("cell_hash") != ch:
                raise RoadmapError(
                    f"roadmap was built for cell '{meta.get('cell')}' (obstacle hash {meta.get('cell_hash')}), "
                    f"not for {'cell ' + repr(cell) if cell else 'this cell'} (hash {ch}); rebuild it"
                )


def save_roadmap(roadmap: Roadmap, path: str | Path) -> int:
    """Write ``roadmap`` to ``path`` (.npz); returns the file size in bytes."""
    target = Path(path)
    meta = dict(roadmap.metadata, format_version=FORMAT_VERSION, grid=roadmap.grid.metadata())
    arrays = {name: getattr(roadmap, name) for name in _ARRAYS}
    with target.open("wb") as fh:
        np.savez(fh, metadata=np.array(json.dumps(meta)), **arrays)
    return target.stat().st_size


def load_roadmap(
    path: str | Path, arm: ArmModel | None = None, obstacles: Iterable[Obstacle] | None = None, cell: str | None = None
) -> Roadmap:
    """Read a roadmap; with ``arm`` (and ``obstacles``) refuse one built for another robot or cell."""
    source = Path(path)
    if not source.is_file():
        raise RoadmapError(f"roadmap file '{source}' does not exist")
    try:
        with np.load(source, allow_pickle=False) as data:
            missing = [name for name in ("metadata", *_ARRAYS) if name not in data.files]
            if missing:
                raise RoadmapError(f"'{source}' is not a DRM roadmap: missing {', '.join(missing)}")
            meta = json.loads(str(data["metadata"]))
            arrays = {name: np.array(data[name]) for name in _ARRAYS}
    except RoadmapError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
        raise RoadmapError(f"cannot read roadmap '{source}' (truncated or not a roadmap file): {exc}") from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise RoadmapError(f"roadmap '{source}' has format {meta.get('format_version')}, expected {FORMAT_VERSION}")
    g = meta["grid"]
    grid = VoxelGrid(np.asarray(g["low"], dtype=np.float64), float(g["size"]), tuple(int(v) for v in g["shape"]))  # type: ignore[arg-type]
    roadmap = Roadmap(
        nodes=np.asarray(arrays["nodes"], dtype=np.float64),
        edges=np.asarray(arrays["edges"], dtype=np.int32),
        edge_lengths=np.asarray(arrays["edge_lengths"], dtype=np.float64),
        grid=grid,
        node_indptr=np.asarray(arrays["node_indptr"], dtype=np.int64),
        node_indices=np.asarray(arrays["node_indices"], dtype=np.int32),
        edge_indptr=np.asarray(arrays["edge_indptr"], dtype=np.int64),
        edge_indices=np.asarray(arrays["edge_indices"], dtype=np.int32),
        metadata=meta,
    )
    if roadmap.node_indptr.shape != (grid.count + 1,) or roadmap.edge_indptr.shape != (grid.count + 1,):
        raise RoadmapError(f"roadmap '{source}': voxel index does not match its grid of {grid.count} voxels")
    if arm is not None:
        roadmap.check_compatible(arm, obstacles, cell)
    _log.info("loaded roadmap %s: %d nodes, %d edges", source, len(roadmap.nodes), len(roadmap.edges))
    return roadmap
