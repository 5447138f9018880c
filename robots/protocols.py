"""Structural interfaces shared by the robot models and the OMPL glue.

``robots`` knows nothing of OMPL.  A robot model (2-D disc, arm) gives the upper layers a
:class:`BatchCollisionChecker`; ``ompl_ext.validity`` wraps any such object into an OMPL
``StateValidityChecker`` and ``MotionValidator`` and adds batch edge checking.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@runtime_checkable
class BatchCollisionChecker(Protocol):
    """Collision and clearance queries for configurations of one robot in one world.

    Configurations are float64 arrays: one of shape ``(d,)`` or a batch of shape ``(N, d)``.
    Implementations must give the same answer for a state whether it is asked alone or in a
    batch (the batch path may be accelerated, never approximate).
    """

    @property
    def dimension(self) -> int:
        """Number of configuration coordinates ``d``."""
        ...

    def is_valid(self, q: FloatArray) -> bool:
        """True when configuration ``q`` (shape ``(d,)``) is collision-free."""
        ...

    def is_valid_batch(self, qs: FloatArray) -> BoolArray:
        """Validity of each row of ``qs`` (shape ``(N, d)``), as a bool array of shape ``(N,)``."""
        ...

    def clearance(self, q: FloatArray) -> float:
        """Distance (m or world units) from the robot at ``q`` to the nearest obstacle; <= 0 in collision."""
        ...

    def clearance_batch(self, qs: FloatArray) -> FloatArray:
        """Clearance of each row of ``qs``, shape ``(N,)``."""
        ...
