"""Collision checks of the pick-and-place loop against a moving box of varying size.

:class:`BoxCheckers` keeps one coal checker per kind and resizes its box in place (sizes rounded
up to 5 mm; moving the box costs ~50 us); :func:`polyline_blocked` checks a remaining path with
single-configuration checks (the box moves every camera cycle, which would rebuild a batch
checker's broadphase pool).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.collision import ArmCollisionChecker, CollisionOptions
from robots.world import Box, Obstacle

FloatArray = NDArray[np.float64]

__all__ = ["BoxCheckers", "polyline_blocked"]


def polyline_blocked(checker: ArmCollisionChecker, q: FloatArray, waypoints: FloatArray, step: float) -> bool:
    """True when the polyline q -> waypoints collides (single-configuration checks: the box moves
    every cycle, which would rebuild a batch checker's broadphase pool)."""
    points = np.vstack([q, waypoints])
    for a, b in itertools.pairwise(points):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            if not checker.is_valid(a + s * (b - a)):
                return True
    return False


class BoxCheckers:
    """Collision checkers against one box of varying size: one checker with the static cell and
    self-collision, one with the box alone, each resized in place
    (:meth:`ArmCollisionChecker.resize_box`) to the size asked for, rounded up to 5 mm.

    Session 8 cached one checker per rounded size; building one with its broadphase pool costs
    ~40 ms on the KR6 cell (~1.2 ms on the UR5), and the box's growth changes with every
    sensing: profiled on the KR6, 42 checker builds took 0.7 s of 1 s of simulated time.  A
    resize costs ~0.1 ms and gives the same answers (the same rounded sizes)."""

    def __init__(self, arm: Any, static: tuple[Obstacle, ...], name: str) -> None:
        self.arm, self.static, self.name = arm, static, name
        self._checkers: dict[bool, tuple[ArmCollisionChecker, tuple[int, int, int]]] = {}

    def get(self, half: FloatArray, pose: FloatArray, full: bool) -> tuple[ArmCollisionChecker, FloatArray]:
        """A checker (``full``: with the static cell and self-collision) holding the box of at
        least ``half`` extents at ``pose``, and the half extents (m) of the box it holds.  The
        checker is shared: the next call resizes and moves its box."""
        rounded = tuple(math.ceil(h / 0.005 - 1e-9) for h in half)
        key = (rounded[0], rounded[1], rounded[2])
        held = 0.005 * np.asarray(key, dtype=np.float64)
        entry = self._checkers.get(full)
        if entry is None:
            box = Obstacle(self.name, Box((float(held[0]), float(held[1]), float(held[2]))), pose)
            checker = (
                ArmCollisionChecker(self.arm, (*self.static, box))
                if full
                else ArmCollisionChecker(self.arm, (box,), CollisionOptions(self_collision=False))
            )
            self._checkers[full] = (checker, key)
        else:
            checker, current = entry
            if current != key:
                checker.resize_box(self.name, held)
                self._checkers[full] = (checker, key)
        checker.set_obstacle_pose(self.name, pose)
        return checker, held
