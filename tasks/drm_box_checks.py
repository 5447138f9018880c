"""Collision checks of the pick-and-place loop against a moving box of varying size.

:class:`BoxCheckers` caches one coal checker per box size (rounded up to 5 mm: building one
costs ~1.2 ms, moving its box ~50 us); :func:`polyline_blocked` checks a remaining path with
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
    """Collision checkers against one box of varying size, cached by size rounded up to 5 mm
    (a checker and its broadphase pool cost ~1.2 ms to build; moving one costs ~50 us)."""

    def __init__(self, arm: Any, static: tuple[Obstacle, ...], name: str, limit: int = 512) -> None:
        self.arm, self.static, self.name, self.limit = arm, static, name, limit
        self._cache: dict[tuple[bool, tuple[int, int, int]], ArmCollisionChecker] = {}

    def get(self, half: FloatArray, pose: FloatArray, full: bool) -> tuple[ArmCollisionChecker, FloatArray]:
        """A checker (``full``: with the static cell and self-collision) holding the box of at
        least ``half`` extents at ``pose``, and the half extents (m) of the box it holds."""
        key_half = tuple(math.ceil(h / 0.005 - 1e-9) for h in half)
        key = (full, (key_half[0], key_half[1], key_half[2]))
        shape = Box(tuple(0.005 * k for k in key[1]))  # type: ignore[arg-type]
        checker = self._cache.get(key)
        if checker is None:
            if len(self._cache) >= self.limit:
                self._cache.clear()
            box = Obstacle(self.name, shape, pose)
            checker = (
                ArmCollisionChecker(self.arm, (*self.static, box))
                if full
                else ArmCollisionChecker(self.arm, (box,), CollisionOptions(self_collision=False))
            )
            self._cache[key] = checker
        checker.set_obstacle_pose(self.name, pose)
        return checker, 0.005 * np.asarray(key[1], dtype=np.float64)
