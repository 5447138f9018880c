"""A collision checker whose world can be swapped while OMPL holds it (dynamic scenes).

OMPL keeps the validity checker installed on a ``SpaceInformation``; a planner that answers
queries as obstacles come and go (DRM, a PRM grown once) needs that checker to see the current
world.  :class:`SwitchableChecker` delegates every call to its ``inner`` checker, which the
caller replaces with :meth:`SwitchableChecker.switch` (e.g. a new
:class:`robots.arm.collision.ArmCollisionChecker` for each obstacle set).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from robots.protocols import BatchCollisionChecker

FloatArray = NDArray[np.float64]

__all__ = ["SwitchableChecker"]


class SwitchableChecker:
    """A ``BatchCollisionChecker`` that forwards to a replaceable inner checker."""

    def __init__(self, inner: BatchCollisionChecker) -> None:
        self.inner: Any = inner

    def switch(self, inner: BatchCollisionChecker) -> None:
        """Forward to ``inner`` from now on (same dimension)."""
        if inner.dimension != self.inner.dimension:
            raise InvalidInputError(
                f"checker for {inner.dimension} joints cannot replace one for {self.inner.dimension}"
            )
        self.inner = inner

    @property
    def dimension(self) -> int:
        return int(self.inner.dimension)

    def is_valid(self, q: FloatArray) -> bool:
        return bool(self.inner.is_valid(q))

    def is_valid_batch(self, qs: FloatArray) -> NDArray[np.bool_]:
        return np.asarray(self.inner.is_valid_batch(qs), dtype=bool)

    def all_valid(self, qs: FloatArray) -> bool:
        fn = getattr(self.inner, "all_valid", None)
        return bool(fn(qs)) if fn is not None else bool(np.all(self.inner.is_valid_batch(qs)))

    def clearance(self, q: FloatArray) -> float:
        return float(self.inner.clearance(q))

    def clearance_batch(self, qs: FloatArray) -> FloatArray:
        return np.asarray(self.inner.clearance_batch(qs), dtype=np.float64)
