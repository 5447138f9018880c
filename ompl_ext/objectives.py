"""The thesis path cost (Eq. 4.1) as an OMPL optimization objective and as array functions.

Eq. 4.1: ``c_p(sigma) = length(sigma) * (w_c * (1/w) * sum_k c(sigma(s_k)) + w_l)`` with
``w_c + w_l = 1``: the discrete integral of the state cost along the path with a bias toward
short paths.  We evaluate it per straight segment with the midpoint rule at a fixed
arc-length spacing (``resolution``), i.e. segment cost ``L * (w_c * mean_j c(q_j) + w_l)`` at
``n = ceil(L / resolution)`` midpoints ``q_j``.  That makes the cost additive over segments
(required by RRT* rewiring and by OMPL's objective API) and symmetric in the direction of
travel, and it tends to the integral form as the spacing shrinks.

``PathCostObjective`` subclasses ``ob.OptimizationObjective`` (a Python override of
``StateCostIntegralObjective.stateCost`` is never called from C++ in OMPL 2.0.1), so OMPL's own
optimizing planners (RRTstar, BITstar, ...) optimise exactly the cost our planners optimise.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ompl import base as ob

from ompl_ext.costmaps import StateCostMap
from ompl_ext.sample_kernels import COMPILED_MAX_DIM as _COMPILED_MAX_DIM
from ompl_ext.sample_kernels import segment_samples
from ompl_ext.spaces import state_to_array
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

__all__ = ["PathCostObjective", "path_cost", "segment_costs"]


def _check_weights(cost_weight: float, length_weight: float) -> None:
    if not (0.0 <= cost_weight <= 1.0 and 0.0 <= length_weight <= 1.0):
        raise InvalidInputError(f"weights: expected values in [0, 1], got w_c={cost_weight}, w_l={length_weight}")
    if not math.isclose(cost_weight + length_weight, 1.0, abs_tol=1e-9):
        raise InvalidInputError(f"weights: expected w_c + w_l = 1 (Eq. 4.1), got {cost_weight} + {length_weight}")


def segment_costs(
    cost_map: StateCostMap,
    starts: ArrayLike,
    ends: ArrayLike,
    cost_weight: float = 0.99,
    length_weight: float = 0.01,
    resolution: float = 1.0,
) -> FloatArray:
    """Eq. 4.1 cost of each straight segment ``starts[k] -> ends[k]``, vectorised, shape (E,)."""
    a = np.asarray(starts, dtype=np.float64)
    b = np.asarray(ends, dtype=np.float64)
    if a.ndim == 1:
        a, b = a[None], b[None]
    if a.shape != b.shape:
        raise InvalidInputError(f"segments: expected starts and ends of one shape, got {a.shape} and {b.shape}")
    if not resolution > 0:
        raise InvalidInputError(f"resolution: expected a number > 0, got {resolution}")
    if len(a) == 0:
        return np.zeros(0)
    if a.shape[1] < _COMPILED_MAX_DIM:
        # compiled: the same points as below, without a dozen numpy calls per (small) batch
        points, counts, lengths = segment_samples(
            np.ascontiguousarray(a), np.ascontiguousarray(b), float(resolution), 0.5
        )
        offsets = np.cumsum(counts) - counts
    else:
        lengths = np.linalg.norm(b - a, axis=1)
        counts = np.maximum(1, np.ceil(lengths / resolution)).astype(np.intp)
        offsets = np.cumsum(counts) - counts
        edge_of = np.repeat(np.arange(len(a)), counts)
        frac = (np.arange(int(counts.sum())) - np.repeat(offsets, counts) + 0.5) / np.repeat(counts, counts)
        points = a[edge_of] + frac[:, None] * (b[edge_of] - a[edge_of])
    costs = cost_map.cost_batch(points)
    mean_cost = np.add.reduceat(costs, offsets) / counts
    return np.asarray(lengths * (cost_weight * mean_cost + length_weight), dtype=np.float64)


def path_cost(
    cost_map: StateCostMap,
    states: ArrayLike,
    cost_weight: float = 0.99,
    length_weight: float = 0.01,
    resolution: float = 1.0,
) -> float:
    """Eq. 4.1 cost of a piecewise-linear path through the rows of ``states`` (N, d)."""
    arr = np.asarray(states, dtype=np.float64)
    if arr.ndim != 2:
        raise InvalidInputError(f"path: expected an array of shape (N, d), got {arr.shape}")
    if len(arr) < 2:
        return 0.0
    return float(np.sum(segment_costs(cost_map, arr[:-1], arr[1:], cost_weight, length_weight, resolution)))


class PathCostObjective(ob.OptimizationObjective):
    """Eq. 4.1 as an OMPL objective over a real-vector space.

    ``cost_weight`` (w_c) and ``length_weight`` (w_l) must sum to 1; the thesis uses
    w_c = 0.99, w_l = 0.01 for the clearance cost.  ``resolution`` is the arc-length spacing
    of the cost samples in state units.
    """

    def __init__(
        self,
        si: ob.SpaceInformation,
        cost_map: StateCostMap,
        cost_weight: float = 0.99,
        length_weight: float = 0.01,
        resolution: float = 1.0,
    ) -> None:
        super().__init__(si)
        _check_weights(cost_weight, length_weight)
        if not resolution > 0:
            raise InvalidInputError(f"resolution: expected a number > 0, got {resolution}")
        self.cost_map = cost_map
        self.cost_weight = float(cost_weight)
        self.length_weight = float(length_weight)
        self.resolution = float(resolution)
        self._dim = int(si.getStateDimension())
        self.motion_cost_calls = 0
        # the cheapest any unit of length can be: an admissible heuristic factor
        self._heuristic_factor = self.cost_weight * float(cost_map.lower_bound) + self.length_weight

    # ------------------------------------------------------------------ numpy API

    def segment_costs(self, starts: ArrayLike, ends: ArrayLike) -> FloatArray:
        """Cost of each segment (vectorised), shape (E,)."""
        return segment_costs(self.cost_map, starts, ends, self.cost_weight, self.length_weight, self.resolution)

    def path_cost(self, states: ArrayLike) -> float:
        """Cost of the path through the rows of ``states``."""
        return path_cost(self.cost_map, states, self.cost_weight, self.length_weight, self.resolution)

    def heuristic(self, starts: ArrayLike, ends: ArrayLike) -> FloatArray:
        """Admissible lower bound of the segment costs: ``L * (w_c * c_min + w_l)``."""
        a = np.asarray(starts, dtype=np.float64)
        b = np.asarray(ends, dtype=np.float64)
        return np.asarray(np.linalg.norm(b - a, axis=-1) * self._heuristic_factor, dtype=np.float64)

    # ------------------------------------------------------------------ OMPL API

    def stateCost(self, state: object) -> ob.Cost:
        q = state_to_array(state, self._dim)
        return ob.Cost(float(self.cost_map.cost_batch(q[None])[0]))

    def motionCost(self, s1: object, s2: object) -> ob.Cost:
        self.motion_cost_calls += 1
        a = state_to_array(s1, self._dim)
        b = state_to_array(s2, self._dim)
        return ob.Cost(float(self.segment_costs(a[None], b[None])[0]))

    def motionCostHeuristic(self, s1: object, s2: object) -> ob.Cost:
        a = state_to_array(s1, self._dim)
        b = state_to_array(s2, self._dim)
        return ob.Cost(float(np.linalg.norm(b - a) * self._heuristic_factor))

    def isSymmetric(self) -> bool:
        return True

    def costToGo(self, state: object, goal: object) -> ob.Cost:
        """Admissible cost-to-go: the heuristic factor times the distance to a goal state.

        Used by informed samplers (BITstar); zero when the goal is not a single state.
        """
        target = getattr(goal, "getState", None)
        if target is None:
            return ob.Cost(0.0)
        a = state_to_array(state, self._dim)
        b = state_to_array(target(), self._dim)
        return ob.Cost(float(np.linalg.norm(b - a) * self._heuristic_factor))
