"""Distance between an arm and ONE obstacle, for the safety margins of dynamic re-planning.

A boolean collision check answers "does the arm touch the obstacle now"; a monitor that senses a
moving obstacle every few tens of milliseconds needs "how far could the obstacle come before the
arm touches it": the smallest distance (m) between the arm's moving links and the obstacle's
shape at a given pose.  Against an obstacle whose speed is bounded by ``v`` (m/s), a
configuration with distance ``d`` is safe for ``d / v`` seconds whatever the obstacle does (its
reachable set is the shape grown by ``v t``).

Built on pinocchio's ``computeDistances`` over the robot's collision geometry (links and tool)
and the obstacle's coal shape (one pair per moving link); the obstacle is moved in place.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from robots.arm.model import ArmModel
from robots.errors import InvalidInputError
from robots.world import Obstacle, obstacle_to_coal

FloatArray = NDArray[np.float64]

__all__ = ["ObstacleDistance"]


class ObstacleDistance:
    """Smallest distance (m) between the moving links of ``model`` and ``obstacle`` at a pose."""

    def __init__(self, model: ArmModel, obstacle: Obstacle) -> None:
        import pinocchio as pin

        self.model = model
        self.obstacle = obstacle
        gm = model.collision_model.copy()
        moving = [i for i in range(gm.ngeoms) if gm.geometryObjects[i].parentJoint != 0]
        geometry, placement = obstacle_to_coal(obstacle)
        obj = pin.GeometryObject(
            f"obstacle:{obstacle.name}", 0, 0, pin.SE3(placement.getRotation(), placement.getTranslation()), geometry
        )
        self._index = gm.addGeometryObject(obj)
        for i in moving:
            gm.addCollisionPair(pin.CollisionPair(i, self._index))
        if not moving:
            raise InvalidInputError(f"{model.name}: no moving link to measure a distance from")
        self._gm = gm
        self._gd = gm.createData()
        self._data = model.pin_model.createData()
        self._pose = np.array(obstacle.pose, dtype=np.float64)

    def set_pose(self, pose: FloatArray) -> None:
        """Place the obstacle at ``pose`` (4, 4) in the world."""
        import pinocchio as pin

        T = np.asarray(pose, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInputError(f"obstacle pose must be a finite (4, 4) matrix, got shape {T.shape}")
        self._pose = T.copy()
        self._gm.geometryObjects[self._index].placement = pin.SE3(T[:3, :3].copy(), T[:3, 3].copy())

    @property
    def pose(self) -> FloatArray:
        """The obstacle's current pose (4, 4)."""
        return self._pose.copy()

    def distance(self, q: FloatArray) -> float:
        """Smallest distance (m) between the arm at ``q`` and the obstacle; <= 0 in contact."""
        import pinocchio as pin

        qq = self.model.check_q(q)
        pin.computeDistances(self.model.pin_model, self._data, self._gm, self._gd, qq)
        dist = min(float(r.min_distance) for r in self._gd.distanceResults)
        return dist if math.isfinite(dist) else 0.0

    def distances(self, qs: FloatArray) -> FloatArray:
        """:meth:`distance` of each row of ``qs`` (N, dof)."""
        Q = self.model.check_batch(qs)
        return np.array([self.distance(q) for q in Q], dtype=np.float64)
