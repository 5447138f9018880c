"""Collision checking of an arm against a world, with the batch API of ``BatchCollisionChecker``.

The robot's pinocchio ``GeometryModel`` (links and tool) is joined by the world obstacles
(:mod:`robots.world` shapes, placed on the universe joint) and checked with coal through
pinocchio: robot-vs-obstacle pairs for every moving link, and the model's filtered
self-collision pairs (SRDF or adjacency, see :mod:`robots.arm.model`).  Geometry fixed to the
world (the root link) is not checked against obstacles: such pairs never change.

Batches run through pinocchio's broadphase manager pool and ``computeCollisionsInParallel``
(one C++ call for ``N`` configurations, AABB-tree culling of far pairs); the
single-configuration path uses the same pool.  Moving an obstacle updates its placement in
place in the checker's geometry model and in every geometry model of the pool (no rebuild:
dynamic planning moves obstacles every cycle; 0.2 ms per update on cell D against 60 ms for a
rebuilt pool, answers identical to a freshly built checker, tested).
Configurations outside the joint limits are invalid.  Moving obstacles are updated with
:meth:`ArmCollisionChecker.set_obstacle_pose` or :meth:`ArmCollisionChecker.set_time`.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.model import ArmModel
from robots.errors import InvalidInputError, UnknownNameError
from robots.world import Obstacle, obstacle_to_coal

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["ArmCollisionChecker", "CollisionOptions"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CollisionOptions:
    """Options of :class:`ArmCollisionChecker`."""

    self_collision: bool = True
    """Check the model's self-collision pairs."""
    include_hidden: bool = False
    """Also check obstacles marked ``hidden`` (unknown to the planner)."""
    security_margin: float = 0.0
    """Distance (m) below which two bodies count as colliding (inflates every pair)."""
    threads: int | None = None
    """Threads of large batch queries (None: every core this process may run on).  Batches of
    fewer than ``parallel_min_batch`` configurations, and the stop-at-first-collision edge checks,
    run on one thread: splitting them costs more than it saves."""
    parallel_min_batch: int = 256
    """Smallest batch split across threads (on the ERICA cell 2 threads check 20 000 KR6
    configurations 1.9x faster than one)."""
    tool_contact_tolerance: float = 1e-3
    """Length (m) by which the tool's tip is shortened for collision checks: the tool touches
    the task surface by design (ERICA's stand-off is 1e-6 m against faceted pipe meshes), so
    contact within this depth is not a collision.  Applies to self-collision too."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.security_margin) and self.security_margin >= 0):
            raise InvalidInputError(f"security_margin must be >= 0 m, got {self.security_margin}")
        if not (math.isfinite(self.tool_contact_tolerance) and self.tool_contact_tolerance >= 0):
            raise InvalidInputError(f"tool_contact_tolerance must be >= 0 m, got {self.tool_contact_tolerance}")
        if self.threads is not None and self.threads < 1:
            raise InvalidInputError(f"threads must be >= 1 or None, got {self.threads}")
        if self.parallel_min_batch < 1:
            raise InvalidInputError(f"parallel_min_batch must be >= 1, got {self.parallel_min_batch}")

    @property
    def thread_count(self) -> int:
        """The threads of a large batch query: ``threads``, or the cores available to this process."""
        if self.threads is not None:
            return self.threads
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:  # not on Linux
            return max(1, os.cpu_count() or 1)


class ArmCollisionChecker:
    """Collision and clearance queries of one arm in one world (implements ``BatchCollisionChecker``)."""

    def __init__(
        self, model: ArmModel, world_obstacles: Iterable[Obstacle] = (), options: CollisionOptions | None = None
    ) -> None:
        import pinocchio as pin

        self.model = model
        self.options = options or CollisionOptions()
        self.obstacles: tuple[Obstacle, ...] = tuple(
            o for o in world_obstacles if self.options.include_hidden or not o.hidden
        )
        gm = model.collision_model.copy()
        robot_count = gm.ngeoms
        self._obstacle_ids: dict[str, int] = {}
        for ob in self.obstacles:
            if ob.name in self._obstacle_ids:
                raise InvalidInputError(f"duplicate obstacle name '{ob.name}'")
            geometry, placement = obstacle_to_coal(ob)
            obj = pin.GeometryObject(
                f"obstacle:{ob.name}", 0, 0, pin.SE3(placement.getRotation(), placement.getTranslation()), geometry
            )
            self._obstacle_ids[ob.name] = gm.addGeometryObject(obj)
        pairs: list[tuple[int, int]] = []
        if self.options.self_collision:
            pairs.extend(model.self_collision_pairs)
        moving = [i for i in range(robot_count) if gm.geometryObjects[i].parentJoint != 0]
        for k in self._obstacle_ids.values():
            pairs.extend((i, k) for i in moving)
        for a, b in pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        self._pairs = tuple(pairs)
        self._gm = gm
        self._margins = [self.options.security_margin] * len(pairs)
        if self.options.tool_contact_tolerance > 0 and self._obstacle_ids:
            self._shorten_tool(gm, self.options.tool_contact_tolerance)
        self._gd = gm.createData()
        self._apply_margins(self._gd)
        self._data = model.pin_model.createData()
        self._pool: Any = None
        _log.debug("%s: collision checker with %d obstacles, %d pairs", model.name, len(self.obstacles), len(pairs))

    def _shorten_tool(self, gm: Any, tolerance: float) -> None:
        """Pull the tool's far end back by ``tolerance`` along the flange z axis (coal has no
        negative security margin for meshes, so the tolerance is built into the geometry)."""
        import coal
        import pinocchio as pin
        import trimesh

        tool = self.model.tool
        if not gm.existGeometryName("tool"):
            return
        obj = gm.geometryObjects[gm.getGeometryId("tool")]
        if tool.mesh is not None:
            mesh: Any = trimesh.load(tool.mesh, force="mesh")
            vertices = np.asarray(mesh.vertices, dtype=np.float64) * tool.mesh_scale
            top = float(vertices[:, 2].max())
            if top <= tolerance:
                return
            vertices[:, 2] *= (top - tolerance) / top
            bvh = coal.BVHModelOBBRSS()
            bvh.beginModel(len(mesh.faces), len(vertices))
            bvh.addVertices(vertices)
            bvh.addTriangles(np.asarray(mesh.faces, dtype=np.int64))
            bvh.endModel()
            obj.geometry = bvh
        elif tool.length > tolerance:
            obj.geometry = coal.Cylinder(tool.radius, tool.length - tolerance)
            shift = pin.SE3(np.eye(3), np.array([0.0, 0.0, -tolerance / 2]))
            obj.placement = obj.placement * shift

    def _apply_margins(self, gd: Any) -> None:
        for req, margin in zip(gd.collisionRequests, self._margins, strict=True):
            req.security_margin = margin

    @classmethod
    def from_world(cls, model: ArmModel, world: Any, options: CollisionOptions | None = None) -> ArmCollisionChecker:
        """A checker for the obstacles of a 3-D :class:`robots.world.World` or world file path."""
        from pathlib import Path

        from robots.world import World
        from robots.world_file import load_world

        loaded = load_world(world) if isinstance(world, str | Path) else world
        if not isinstance(loaded, World) or loaded.dimension != 3:
            raise InvalidInputError("an arm needs a 3-D world (dimension 3)")
        return cls(model, loaded.obstacles, options)

    # ------------------------------------------------------------------ protocol
    @property
    def dimension(self) -> int:
        """Number of joints."""
        return self.model.dof

    @property
    def pair_count(self) -> int:
        """Number of checked geometry pairs."""
        return len(self._pairs)

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        """Names of the obstacles in the checker."""
        return tuple(self._obstacle_ids)

    def is_valid(self, q: FloatArray) -> bool:
        """True when ``q`` (dof,) is inside the joint limits and collision-free."""
        import pinocchio as pin

        qq = self.model.check_q(q)
        if not bool(self.model.within_limits(qq)[0]):
            return False
        if not self._pairs:
            return True
        # The broadphase pool, as in the batch: with many primitive shapes (the built-in KR6 has
        # 63, 790 self pairs) the pairwise loop took 470-730 us per configuration, the dynamic
        # AABB tree 90-100 us; on mesh robots 120-135 us against 140-230 us.
        hits = pin.computeCollisionsInParallel(
            1, self._pool_or_new(), self._broadphase_pool_inputs(qq[None]), True, True
        )
        return not bool(hits[0])

    def is_valid_batch(self, qs: FloatArray) -> BoolArray:
        """Validity (N,) of configurations ``qs`` (N, dof) in one pinocchio call."""
        import pinocchio as pin

        Q = self.model.check_batch(qs)
        inside = self.model.within_limits(Q)
        out = np.zeros(Q.shape[0], dtype=bool)
        if not self._pairs:
            return inside
        todo = np.flatnonzero(inside)
        if todo.size == 0:
            return out
        # Broadphase (dynamic AABB tree) pool: same answers as the pairwise loop, about 3x
        # faster on the ERICA cell (36 vs 100 us per KR6 configuration).
        threads = self.options.thread_count if todo.size >= self.options.parallel_min_batch else 1
        hits = pin.computeCollisionsInParallel(
            threads, self._pool_or_new(), self._broadphase_pool_inputs(Q[todo]), True, False
        )
        out[todo] = ~np.asarray(hits, dtype=bool)
        return out

    def all_valid(self, qs: FloatArray) -> bool:
        """True when every row of ``qs`` (N, dof) is valid; stops at the first collision.

        Same answer as ``is_valid_batch(qs).all()``; an edge check that orders its samples
        coarse-to-fine finds a blocked edge after a few states instead of all of them.
        """
        import pinocchio as pin

        Q = self.model.check_batch(qs)
        if not bool(np.all(self.model.within_limits(Q))):
            return False
        if not self._pairs or Q.shape[0] == 0:
            return True
        hits = pin.computeCollisionsInParallel(1, self._pool_or_new(), self._broadphase_pool_inputs(Q), True, True)
        return not bool(np.any(hits))

    def _pool_or_new(self) -> Any:
        import pinocchio as pin

        if self._pool is None:
            self._pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(
                self.model.pin_model, self._gm, self.options.thread_count
            )
            for gd in self._pool.getGeometryDatas():
                self._apply_margins(gd)
        return self._pool

    @staticmethod
    def _broadphase_pool_inputs(Q: FloatArray) -> FloatArray:
        return np.asfortranarray(Q.T)

    def clearance(self, q: FloatArray) -> float:
        """Smallest distance (m) between checked pairs at ``q``; <= 0 in collision or outside limits."""
        import pinocchio as pin

        qq = self.model.check_q(q)
        if not self._pairs:
            return math.inf
        if not bool(self.model.within_limits(qq)[0]):
            return 0.0
        pin.computeDistances(self.model.pin_model, self._data, self._gm, self._gd, qq)
        dist = min(float(r.min_distance) for r in self._gd.distanceResults)
        if dist > 0 and pin.computeCollisions(self.model.pin_model, self._data, self._gm, self._gd, qq, True):
            return 0.0  # mesh pairs report a positive distance between touching BVH leaves
        return dist

    def clearance_batch(self, qs: FloatArray) -> FloatArray:
        """Clearance (N,) of each row of ``qs`` (N, dof)."""
        Q = self.model.check_batch(qs)
        return np.array([self.clearance(q) for q in Q], dtype=np.float64)

    # ------------------------------------------------------------------ dynamic world
    def set_obstacle_pose(self, name: str, pose: FloatArray) -> None:
        """Move obstacle ``name`` to ``pose`` (4, 4) in the world."""
        import pinocchio as pin

        if name not in self._obstacle_ids:
            raise UnknownNameError("obstacle", name, list(self._obstacle_ids))
        T = np.asarray(pose, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError(f"obstacle pose must be a finite (4, 4) matrix, got shape {T.shape}")
        index = self._obstacle_ids[name]
        placement = pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())
        self._gm.geometryObjects[index].placement = placement
        if self._pool is not None:
            # The pool holds one copy of the geometry model per thread: set the placement in each,
            # in place.  ``pool.sync`` would copy whole geometry objects, replacing the geometry
            # pointer that the pool's collision functors keep (wrong answers, measured); a rebuilt
            # pool costs ~300x more than this loop.
            for model in self._pool.getGeometryModels():
                model.geometryObjects[index].placement = placement

    def resize_box(self, name: str, half_extents: FloatArray) -> None:
        """Give the box obstacle ``name`` new half extents (3,) (m), in place: its coal shape in
        the geometry model and in the broadphase pool's copies (measured on the KR6 cell: ~0.1 ms,
        against ~40 ms for a new checker with its pool; the answers match a new checker's)."""
        import coal

        if name not in self._obstacle_ids:
            raise UnknownNameError("obstacle", name, list(self._obstacle_ids))
        half = np.asarray(half_extents, dtype=np.float64)
        if half.shape != (3,) or not np.all(np.isfinite(half)) or np.any(half <= 0):
            raise InvalidInputError(f"box half extents must be 3 finite values > 0 m, got {half.tolist()}")
        index = self._obstacle_ids[name]
        models = [self._gm, *(self._pool.getGeometryModels() if self._pool is not None else ())]
        for model in models:
            shape = model.geometryObjects[index].geometry
            if not isinstance(shape, coal.Box):
                raise InvalidInputError(f"obstacle '{name}' is a {type(shape).__name__}, not a box")
            shape.halfSide = half
            shape.computeLocalAABB()

    def set_time(self, t: float) -> None:
        """Place every obstacle with a trajectory at its pose at time ``t`` (s)."""
        for ob in self.obstacles:
            if ob.trajectory is not None:
                self.set_obstacle_pose(ob.name, ob.pose_at(t))

    def colliding_pairs(self, q: FloatArray) -> list[tuple[str, str]]:
        """Names of the colliding geometry pairs at ``q`` (for diagnostics)."""
        import pinocchio as pin

        qq = self.model.check_q(q)
        pin.computeCollisions(self.model.pin_model, self._data, self._gm, self._gd, qq, False)
        names = [g.name for g in self._gm.geometryObjects]
        return [
            (names[p.first], names[p.second])
            for p, r in zip(self._gm.collisionPairs, self._gd.collisionResults, strict=True)
            if r.isCollision()
        ]
