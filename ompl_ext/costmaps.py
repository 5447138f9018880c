"""Continuous state-cost maps: the cost spaces of thesis chapter 4.

A cost map assigns every state a scalar cost ``c(q) >= 0`` and answers for whole arrays of
states at once.  ``lower_bound`` is a number no state's cost is below; objectives use it for
admissible heuristics (BITstar's ``motionCostHeuristic``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robots.errors import InvalidInputError
from robots.world import HeightMap

FloatArray = NDArray[np.float64]

__all__ = ["ClearanceCostMap", "ClearanceSource", "ElevationCostMap", "StateCostMap", "UniformCostMap"]


@runtime_checkable
class StateCostMap(Protocol):
    """A continuous cost over states."""

    @property
    def lower_bound(self) -> float:
        """A lower bound of ``cost_batch`` over the whole space."""
        ...

    def cost_batch(self, states: FloatArray) -> FloatArray:
        """Cost of each row of ``states`` (N, d), shape (N,)."""
        ...


class ClearanceSource(Protocol):
    """Anything that gives a smooth clearance field (e.g. ``robots.disc_robot.DiscRobotChecker``)."""

    def interpolated_clearance(self, qs: FloatArray) -> FloatArray: ...


def _states(states: ArrayLike) -> FloatArray:
    arr = np.asarray(states, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2:
        raise InvalidInputError(f"states: expected shape (N, d), got {np.shape(states)}")
    return arr


@dataclass(frozen=True)
class ClearanceCostMap:
    """Inverse clearance, thesis 4.4 simulation 1: ``c(q) = 1 / max(clearance(q), min_clearance)``.

    Minimising it keeps paths away from obstacles.  The clearance is the bilinear interpolation
    of the checker's signed-distance grid (continuous; within half a grid cell of the exact
    distance).  ``max_clearance`` caps the field where a map is wide open, which bounds the
    cost from below (``lower_bound = 1 / max_clearance``).
    """

    source: ClearanceSource
    min_clearance: float = 1e-2
    """Clearance (world units) below which the cost saturates at ``1 / min_clearance``."""
    max_clearance: float = float("inf")
    """Clearance (world units) above which the cost no longer decreases."""

    def __post_init__(self) -> None:
        if not self.min_clearance > 0:
            raise InvalidInputError(f"min_clearance: expected a number > 0, got {self.min_clearance}")
        if not self.max_clearance > self.min_clearance:
            raise InvalidInputError(
                f"max_clearance: expected a number > min_clearance ({self.min_clearance}), got {self.max_clearance}"
            )

    @property
    def lower_bound(self) -> float:
        return 0.0 if not np.isfinite(self.max_clearance) else 1.0 / self.max_clearance

    def cost_batch(self, states: FloatArray) -> FloatArray:
        clearance = self.source.interpolated_clearance(_states(states))
        # np.minimum(np.maximum(...)): np.clip's values, without its Python wrapper (a hot path)
        return 1.0 / np.minimum(np.maximum(clearance, self.min_clearance), self.max_clearance)


@dataclass(frozen=True)
class ElevationCostMap:
    """Elevation cost (thesis 4.4 simulation 2, the "mountain" world): bilinear interpolation
    of a height map, shifted so that its minimum is ``offset`` (costs stay >= 0)."""

    height_map: HeightMap
    offset: float = 0.0

    def __post_init__(self) -> None:
        values = np.asarray(self.height_map.values)
        if values.ndim != 2 or min(values.shape) < 2:
            raise InvalidInputError(f"height map: expected a 2-D grid of at least 2 x 2, got shape {values.shape}")

    @property
    def lower_bound(self) -> float:
        return float(self.offset)

    def cost_batch(self, states: FloatArray) -> FloatArray:
        pts = _states(states)[:, :2]
        values = np.asarray(self.height_map.values, dtype=np.float64)
        ny, nx = values.shape
        low = np.asarray(self.height_map.low)
        high = np.asarray(self.height_map.high)
        rel = (pts - low) / (high - low) * np.array([nx - 1, ny - 1])
        rel = np.clip(rel, 0.0, np.array([nx - 1, ny - 1], dtype=np.float64))
        i0 = np.minimum(np.floor(rel), np.array([nx - 2, ny - 2])).astype(np.intp)
        fx, fy = (rel - i0).T
        x0, y0 = i0.T
        top = values[y0, x0] * (1 - fx) + values[y0, x0 + 1] * fx
        bottom = values[y0 + 1, x0] * (1 - fx) + values[y0 + 1, x0 + 1] * fx
        base = float(values.min())
        return np.asarray(top * (1 - fy) + bottom * fy - base + self.offset, dtype=np.float64)


@dataclass(frozen=True)
class UniformCostMap:
    """The same cost everywhere: Eq. 4.1 then reduces to a multiple of path length."""

    value: float = 1.0

    def __post_init__(self) -> None:
        if not self.value >= 0:
            raise InvalidInputError(f"value: expected a number >= 0, got {self.value}")

    @property
    def lower_bound(self) -> float:
        return float(self.value)

    def cost_batch(self, states: FloatArray) -> FloatArray:
        return np.full(len(_states(states)), float(self.value))
