"""The transition test of T-RRT (thesis Eq. 4.2-4.3), one adaptive temperature per tree.

Given a tree node ``q_i`` and a candidate ``q_j`` with state costs ``c_i``, ``c_j``:

1. reject when ``c_j > max_cost`` (the maximum threshold ``c_max`` of the text);
2. accept when ``c_j <= c_i`` (downhill);
3. otherwise accept with probability ``p_ij = exp(-Δc_ij / (K H))`` (Eq. 4.2), where
   ``Δc_ij = (c_j - c_i) / |q_j - q_i|`` is the cost slope, ``K`` the mean state cost of the
   tree's nodes (the normalising constant) and ``H`` the tree's temperature.

The temperature adapts (Eq. 4.3): after an accepted uphill move ``H <- H / alpha`` with
``alpha = 2 ** ((c_j - c_i) / (c_hi - c_lo))`` (``c_hi``, ``c_lo`` the highest and lowest state
cost among the tree's nodes), after a rejection ``H <- H * 2 ** rate``.  So ``rate`` (h_rate)
controls how fast a tree learns to climb into high-cost regions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

__all__ = ["TransitionOptions", "TransitionTest"]


@dataclass(frozen=True)
class TransitionOptions:
    """Parameters of the transition test (thesis 4.4 defaults)."""

    initial_temperature: float = 1e-9
    """Initial temperature H of every tree (dimensionless; thesis 4.4: 1e-9)."""
    rate: float = 0.01
    """Temperature rate h_rate: a rejection multiplies H by 2**rate (thesis 4.4: 0.01)."""
    max_cost: float = math.inf
    """State cost (units of the cost map) above which a state is always rejected (c_max)."""

    def __post_init__(self) -> None:
        if not (self.initial_temperature > 0 and math.isfinite(self.initial_temperature)):
            raise InvalidInputError(
                f"initial_temperature: expected a finite number > 0, got {self.initial_temperature}"
            )
        if not (self.rate >= 0 and math.isfinite(self.rate)):
            raise InvalidInputError(f"rate: expected a finite number >= 0, got {self.rate}")
        if not self.max_cost > 0:
            raise InvalidInputError(f"max_cost: expected a number > 0 (inf for no threshold), got {self.max_cost}")


class TransitionTest:
    """Per-tree transition test state: temperature and node-cost statistics."""

    def __init__(self, trees: int, options: TransitionOptions | None = None) -> None:
        self.options = options if options is not None else TransitionOptions()
        self.temperature = np.full(trees, self.options.initial_temperature)
        self._cost_sum = np.zeros(trees)
        self._count = np.zeros(trees, dtype=np.int64)
        self.cost_low = np.full(trees, math.inf)
        self.cost_high = np.full(trees, -math.inf)
        self.accepted = 0
        self.rejected = 0

    def add_tree(self) -> int:
        """State for one more tree; returns its index."""
        self.temperature = np.append(self.temperature, self.options.initial_temperature)
        self._cost_sum = np.append(self._cost_sum, 0.0)
        self._count = np.append(self._count, 0)
        self.cost_low = np.append(self.cost_low, math.inf)
        self.cost_high = np.append(self.cost_high, -math.inf)
        return len(self.temperature) - 1

    def record_node(self, tree: int, state_cost: float) -> None:
        """Account a node added to ``tree`` (updates K, c_lo and c_hi)."""
        self._cost_sum[tree] += state_cost
        self._count[tree] += 1
        self.cost_low[tree] = min(self.cost_low[tree], state_cost)
        self.cost_high[tree] = max(self.cost_high[tree], state_cost)

    def forget_node(self, tree: int, state_cost: float, remaining_costs: FloatArray | None = None) -> None:
        """Undo :meth:`record_node` for a node removed from ``tree`` (pruned or invalidated).

        K loses the node exactly.  c_lo / c_hi change only when the node held one of them: then
        they are recomputed from ``remaining_costs`` (the state costs of the tree's remaining
        nodes) when given, else kept (a range that is too wide only softens Eq. 4.3's step).
        """
        if self._count[tree] <= 0:
            return
        self._cost_sum[tree] -= state_cost
        self._count[tree] -= 1
        if self._count[tree] == 0:
            self._cost_sum[tree] = 0.0
            self.cost_low[tree], self.cost_high[tree] = math.inf, -math.inf
            return
        held_bound = state_cost <= self.cost_low[tree] or state_cost >= self.cost_high[tree]
        if held_bound and remaining_costs is not None and len(remaining_costs):
            self.cost_low[tree] = float(np.min(remaining_costs))
            self.cost_high[tree] = float(np.max(remaining_costs))

    def set_statistics(self, tree: int, state_costs: FloatArray) -> None:
        """Replace ``tree``'s K, c_lo and c_hi by those of ``state_costs`` (after the cost field changed)."""
        costs = np.asarray(state_costs, dtype=np.float64)
        self._cost_sum[tree] = float(np.sum(costs))
        self._count[tree] = len(costs)
        self.cost_low[tree] = float(np.min(costs)) if len(costs) else math.inf
        self.cost_high[tree] = float(np.max(costs)) if len(costs) else -math.inf

    def remove_tree(self, tree: int) -> None:
        """Drop the state of one tree (later trees shift down by one)."""
        keep = np.arange(len(self.temperature)) != tree
        self.temperature = self.temperature[keep]
        self._cost_sum = self._cost_sum[keep]
        self._count = self._count[keep]
        self.cost_low = self.cost_low[keep]
        self.cost_high = self.cost_high[keep]

    def node_count(self, tree: int) -> int:
        """Nodes accounted for ``tree``."""
        return int(self._count[tree])

    def normaliser(self, tree: int) -> float:
        """K: the mean state cost of the tree's nodes (1 before any node)."""
        count = int(self._count[tree])
        mean = self._cost_sum[tree] / count if count else 1.0
        return float(mean) if mean > 0 else 1.0

    def __call__(self, tree: int, cost_from: float, cost_to: float, distance: float, uniform: float) -> bool:
        """Accept the move from a node of cost ``cost_from`` to a state of cost ``cost_to``.

        ``distance`` is |q_j - q_i| (state units), ``uniform`` a U(0, 1) draw.
        """
        if cost_to > self.options.max_cost:
            self.rejected += 1
            return False
        if cost_to <= cost_from:
            self.accepted += 1
            return True
        slope = (cost_to - cost_from) / max(distance, 1e-12)
        temperature = float(self.temperature[tree])
        probability = math.exp(-slope / (self.normaliser(tree) * temperature))
        if uniform < probability:
            spread = float(self.cost_high[tree] - self.cost_low[tree])
            exponent = (cost_to - cost_from) / spread if spread > 0 and math.isfinite(spread) else 1.0
            # floor: a zero temperature would make the next probability a division by zero
            self.temperature[tree] = max(temperature / 2.0 ** min(exponent, 64.0), 1e-300)
            self.accepted += 1
            return True
        self.temperature[tree] = temperature * 2.0**self.options.rate
        self.rejected += 1
        return False
