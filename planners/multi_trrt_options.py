"""Parameters of Multi-T-RRT* and the formulas its iterations share (thesis 4.3, 5.4.3)."""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ompl_ext.objectives import segment_costs
from planners.transition_test import TransitionOptions
from robots.clocks import CLOCKS, clock_function
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = [
    "PLANNER_PARAMETERS",
    "REPAIR_CLOCKS",
    "CostFunctions",
    "MultiTrrtOptions",
    "best_parent_exhaustive",
    "shrinking_ball_radius",
]


REPAIR_CLOCKS = CLOCKS
"""The clocks a repair budget can be counted in (``MultiTrrtOptions.repair_clock``; :mod:`robots.clocks`)."""

PLANNER_PARAMETERS: list[tuple[str, type, str]] = [
    ("range", float, "0.:1.:10000."),
    ("goal_bias", float, "0.:.05:1."),
    ("rewire", bool, "0,1"),
    ("rewire_factor", float, "1.0:0.01:2.0"),
    ("max_radius", float, "0.:1.:10000."),
    ("initial_temperature", float, "1e-12:1e-9:1."),
    ("temperature_rate", float, "0.:0.005:1."),
    ("max_cost", float, "0.:1.:inf"),
    ("cost_weight", float, "-1.:0.01:1."),
    ("length_weight", float, "-1.:0.01:1."),
    ("edge_resolution", float, "0.:0.1:100."),
    ("shortcut", bool, "0,1"),
    ("shortcut_random_rounds", int, "0:10:1000"),
    ("refine_rounds", int, "0:10:1000"),
    ("stop_when_connected", bool, "0,1"),
    ("max_iterations", int, "0:1000:10000000"),
    ("max_nodes", int, "0:1000:10000000"),
    ("stop_at_nodes", int, "0:1000:10000000"),
    ("prune_refresh", int, "1:256:100000"),
    ("prune_connection_leaves", bool, "0,1"),
    ("graph_paths", bool, "0,1"),
    ("single_tree", bool, "0,1"),
    ("orphan_radius_factor", float, "1.:0.5:10."),
    ("repair_rewire_rooted", bool, "0,1"),
    ("orphan_bridge_steps", float, "0.:1.:100."),
    ("regrow_time_s", float, "0.:0.1:60."),
    ("regrow_iterations", int, "0:1000:10000000"),
    ("regrow_bias", float, "0.:0.1:1."),
    ("correction_grow_time_s", float, "0.:0.05:10."),
    ("correction_grow_iterations", int, "0:100:1000000"),
    ("correction_merge_all_trees", bool, "0,1"),
    ("repair_clock", str, "wall,cpu"),
    ("gap_bias", float, "0.:0.05:1."),
    ("gap_candidates", int, "1:4:256"),
]
"""The planner's named parameters (OMPL ``declareParam`` style): name, type, range suggestion.
Each is the :class:`MultiTrrtOptions` field of the same name."""


@dataclass(frozen=True)
class MultiTrrtOptions:
    """Parameters of Multi-T-RRT* (defaults: thesis 4.4 where it gives one)."""

    range: float = 0.0
    """Maximum steering step r_step (state units); 0: 1 % of the largest bound extent (the
    thesis uses 1 in its 100 x 100 worlds)."""
    goal_bias: float = 0.05
    """Probability of sampling one of the other trees' roots instead of a uniform state."""
    rewire: bool = True
    """RRT* rewiring (False: Multi-T-RRT, thesis 4.5.4)."""
    rewire_factor: float = 1.1
    """Multiplier of gamma_RRT* in the shrinking-ball radius (Eq. 4.4), as OMPL's RRTstar."""
    max_radius: float = 0.0
    """Upper bound eta of the radius (Eq. 4.4, state units); 0: 2 x range."""
    initial_temperature: float = 1e-9
    """Initial transition-test temperature H (thesis 4.4: 1e-9)."""
    temperature_rate: float = 0.01
    """Temperature rate h_rate (thesis 4.4: 0.01)."""
    max_cost: float = math.inf
    """State cost above which the transition test always rejects (c_max)."""
    cost_weight: float = -1.0
    """w_c of Eq. 4.1; < 0: the problem objective's own (thesis: 0.99)."""
    length_weight: float = -1.0
    """w_l of Eq. 4.1; < 0: the problem objective's own (thesis: 0.01)."""
    edge_resolution: float = 0.0
    """Edge checking spacing (state units); 0: the spacing installed on the space information."""
    shortcut: bool = True
    """Cost-aware shortcutting of the final paths (Alg. 1 line 28)."""
    shortcut_random_rounds: int = 0
    """Extra random shortcut rounds per path (not in the thesis; 0: thesis procedure only)."""
    refine_rounds: int = 0
    """Cost-aware perturbation rounds per final path after shortcutting (not in the thesis,
    :func:`planners.shortcut.refine_path`; 0: off)."""
    stop_when_connected: bool = False
    """End solve() as soon as every landmark pair has a path (a termination criterion of 4.3.1)."""
    max_iterations: int = 0
    """End solve() after this many iterations of the loop of Alg. 1 (0: no limit)."""
    max_nodes: int = 0
    """N_max of tree pruning (thesis 5.4.3): once the trees hold this many nodes in total, a new
    node is added to a tree only in place of a less useful node of that tree (conditions 1-3,
    :mod:`planners.pruning`), so the count never exceeds it while planning still improves the
    paths.  0: unbounded (no pruning)."""
    stop_at_nodes: int = 0
    """End solve() once the trees hold this many nodes in total (0: no limit; thesis 4.4 counts
    its 5000 "successful iterations" this way)."""
    prune_refresh: int = 256
    """Iterations between refreshes of the per-pair best costs used by the usefulness of
    Eq. 5.3 (pruning condition 3; a Dijkstra over the forest per refresh)."""
    prune_connection_leaves: bool = False
    """Pruning may also delete a childless connection node that lies on no pair's current best
    path (refreshed with the best costs every ``prune_refresh`` iterations; nodes added since are
    kept).  Not the thesis's rule (5.4.3 keeps every connection node), but at the cap nearly all
    childless nodes are connection nodes (connectTrees adds every state that reaches another
    tree as a leaf there), so with the thesis's rule most new nodes find nothing to replace.
    No best pair cost rises either way (every pair keeps its path).  False: the thesis's rule."""
    graph_paths: bool = True
    """Paths may chain several trees through their connection nodes: the best path of a pair
    is the shortest one over the union of all trees (Dijkstra; the "joining together multiple
    trees" of thesis 4.4).  False: only direct connections of the pair's two trees (Alg. 1
    lines 22-23)."""
    single_tree: bool = False
    """Expand only the first tree (T-RRT*): the others stay roots and are reached by connectTrees."""
    orphan_radius_factor: float = 2.0
    """Multiplier of the neighbour radius (Eq. 4.4) within which the repair's rewire queue
    looks for a rooted node of the orphan's own tree to re-parent it to (>= 1; the edge is
    collision-checked, so a wider ball only finds more candidates)."""
    repair_rewire_rooted: bool = False
    """The repair's rewire queue also re-parents rooted neighbours whose cost-to-root drops
    through a popped node (RRTX's rewireNeighbors).  Off by default: on trees of 7600 nodes with
    3000-4000 orphans the cascade took up to 20 s (at load 18 on 2 cores) for a cost gain within
    the benchmark's noise (docs/repair.md); False: the queue only reconnects orphans."""
    orphan_bridge_steps: float = 12.0
    """After the rewire queue, the orphans nearest to their tree's rooted part may be re-parented
    through one collision-free edge up to this many steering steps (``range``) long (0: off)."""
    regrow_time_s: float = 1.5
    """Wall-clock budget (seconds) of the re-growth after a repair: while a pair that the
    repair left without a path has both trees unblocked, their trees keep expanding, sampling
    biased to their orphans and the changed regions, until every such pair reconnects or the
    budget is spent (0: no re-growth)."""
    regrow_iterations: int = 20_000
    """Iteration cap of the re-growth after a repair (0: no cap besides ``regrow_time_s``)."""
    regrow_bias: float = 0.6
    """Probability that a re-growth sample is near an orphan of the expanding tree or inside a
    changed region grown by a few steps (half each); else the usual sample (Alg. 1 line 7)."""
    correction_grow_time_s: float = 0.1
    """Wall-clock budget (seconds) of the local correction's short growth of the merged tree
    when the merge does not reach the robot's configuration (0: none, the correction then
    returns ``TIMEOUT`` at once)."""
    correction_grow_iterations: int = 600
    """Iteration cap of that short growth."""
    gap_bias: float = 0.0
    """Probability that an iteration samples the largest coverage gap of the forest instead of
    Alg. 1 line 7's sample (:mod:`planners.gap_exploration`; not in the thesis).  It finds
    homotopy classes through pockets no tree has entered.  0: off, the thesis's sampling."""
    gap_candidates: int = 8
    """Valid uniform states drawn per gap iteration; the one farthest from every tree's nearest
    node is the sample (more: nearer the centre of the largest empty ball, and ``gap_candidates``
    x trees nearest-neighbour queries per gap iteration)."""
    correction_merge_all_trees: bool = True
    """With ``graph_paths``, the local correction merges every tree that can carry a path (a
    pair's best path may chain several trees); False: only the pair's two trees (Algorithm 2
    as written, for trees that connect pairs directly)."""
    repair_clock: str = "wall"
    """Clock of the repair's budgets and durations (``regrow_time_s``, ``correction_grow_time_s``,
    ``RepairReport.time_s``, ``PathCorrection.time_s``): ``"wall"`` (``time.perf_counter``) or
    ``"cpu"`` (``time.process_time``, this process's CPU time: on a shared machine a wall-clock
    budget buys whatever share of the cores the other jobs leave, so what fails depends on the load)."""

    def __post_init__(self) -> None:
        checks = [
            ("range", self.range >= 0 and math.isfinite(self.range), "a finite number >= 0"),
            ("goal_bias", 0.0 <= self.goal_bias <= 1.0, "a probability in [0, 1]"),
            ("rewire_factor", self.rewire_factor > 0 and math.isfinite(self.rewire_factor), "a number > 0"),
            ("max_radius", self.max_radius >= 0 and math.isfinite(self.max_radius), "a finite number >= 0"),
            ("edge_resolution", self.edge_resolution >= 0 and math.isfinite(self.edge_resolution), "a number >= 0"),
            ("shortcut_random_rounds", self.shortcut_random_rounds >= 0, "an integer >= 0"),
            ("refine_rounds", self.refine_rounds >= 0, "an integer >= 0"),
            ("max_iterations", self.max_iterations >= 0, "an integer >= 0"),
            ("max_nodes", self.max_nodes >= 0, "an integer >= 0 (0: no pruning)"),
            ("stop_at_nodes", self.stop_at_nodes >= 0, "an integer >= 0"),
            ("prune_refresh", self.prune_refresh >= 1, "an integer >= 1"),
            ("cost_weight", self.cost_weight <= 1.0, "a weight <= 1 (< 0: the objective's)"),
            ("length_weight", self.length_weight <= 1.0, "a weight <= 1 (< 0: the objective's)"),
            (
                "orphan_radius_factor",
                self.orphan_radius_factor >= 1.0 and math.isfinite(self.orphan_radius_factor),
                "a finite number >= 1",
            ),
            (
                "orphan_bridge_steps",
                self.orphan_bridge_steps >= 0 and math.isfinite(self.orphan_bridge_steps),
                "a finite number >= 0",
            ),
            ("regrow_time_s", self.regrow_time_s >= 0 and math.isfinite(self.regrow_time_s), "seconds >= 0"),
            ("regrow_iterations", self.regrow_iterations >= 0, "an integer >= 0"),
            ("regrow_bias", 0.0 <= self.regrow_bias <= 1.0, "a probability in [0, 1]"),
            (
                "correction_grow_time_s",
                self.correction_grow_time_s >= 0 and math.isfinite(self.correction_grow_time_s),
                "seconds >= 0",
            ),
            ("correction_grow_iterations", self.correction_grow_iterations >= 0, "an integer >= 0"),
            ("gap_bias", 0.0 <= self.gap_bias <= 1.0, "a probability in [0, 1]"),
            ("gap_candidates", self.gap_candidates >= 1, "an integer >= 1"),
            ("repair_clock", self.repair_clock in REPAIR_CLOCKS, f"one of {', '.join(REPAIR_CLOCKS)}"),
        ]
        for name, ok, expected in checks:
            if not ok:
                raise InvalidInputError(f"{name}: expected {expected}, got {getattr(self, name)}")
        # the transition-test fields are checked by TransitionOptions
        self.transition_options()

    def repair_clock_fn(self) -> Callable[[], float]:
        """The clock of ``repair_clock`` (seconds)."""
        return clock_function(self.repair_clock)

    def transition_options(self) -> TransitionOptions:
        return TransitionOptions(self.initial_temperature, self.temperature_rate, self.max_cost)


def shrinking_ball_radius(n: int, dimension: int, free_volume: float, rewire_factor: float, max_radius: float) -> float:
    """Eq. 4.4: ``min((gamma / zeta_d * log n / n) ** (1/d), eta)`` with OMPL's gamma_RRT*.

    ``gamma = rewire_factor * 2 * (1 + 1/d) ** (1/d) * (free_volume / zeta_d) ** (1/d)``, where
    zeta_d is the volume of the unit d-ball.
    """
    d = float(dimension)
    zeta = math.pi ** (d / 2.0) / math.gamma(d / 2.0 + 1.0)
    gamma = rewire_factor * 2.0 * (1.0 + 1.0 / d) ** (1.0 / d) * (free_volume / zeta) ** (1.0 / d)
    n = max(n, 2)
    return float(min(gamma * (math.log(n) / n) ** (1.0 / d), max_radius))


def best_parent_exhaustive(candidates: IntArray, costs_through: FloatArray, edge_valid: NDArray[np.bool_]) -> int:
    """Reference for tests: the cheapest candidate whose edge is valid, checking all (-1: none)."""
    ok = np.flatnonzero(edge_valid)
    if ok.size == 0:
        return -1
    return int(candidates[ok[np.argmin(costs_through[ok])]])


@dataclass
class CostFunctions:
    """The Eq. 4.1 evaluators in use during one solve."""

    cost_map: Any
    cost_weight: float
    length_weight: float
    resolution: float

    def segments(self, a: FloatArray, b: FloatArray) -> FloatArray:
        return segment_costs(self.cost_map, a, b, self.cost_weight, self.length_weight, self.resolution)

    def cost_to_go(self, a: FloatArray, b: FloatArray) -> FloatArray:
        """Admissible straight-line lower bound of Eq. 4.1 between the rows of ``a`` and ``b``:
        ``|b - a| * (w_c * c_min + w_l)`` with c_min the cost map's lower bound (pruning, Eq. 5.3)."""
        low = float(getattr(self.cost_map, "lower_bound", 0.0))
        return np.asarray(
            np.linalg.norm(b - a, axis=-1) * (self.cost_weight * max(low, 0.0) + self.length_weight), dtype=np.float64
        )

    def states(self, q: FloatArray) -> FloatArray:
        return np.asarray(self.cost_map.cost_batch(q), dtype=np.float64)


def cost_functions_of(objective: Any, options: MultiTrrtOptions, resolution: float, planner_name: str) -> CostFunctions:
    """The Eq. 4.1 evaluators of a problem's objective, the options' weights overriding its own
    when >= 0 (a non-``PathCostObjective``: path length, with a warning)."""
    from ompl_ext.costmaps import UniformCostMap
    from ompl_ext.objectives import PathCostObjective

    if isinstance(objective, PathCostObjective):
        w_c = objective.cost_weight if options.cost_weight < 0 else options.cost_weight
        w_l = objective.length_weight if options.length_weight < 0 else options.length_weight
        if not math.isclose(w_c + w_l, 1.0, abs_tol=1e-9):
            raise InvalidInputError(f"cost weights: expected w_c + w_l = 1 (Eq. 4.1), got {w_c} + {w_l}")
        return CostFunctions(objective.cost_map, w_c, w_l, objective.resolution)
    if objective is not None:
        logging.getLogger("planners.multi_trrt_star").warning(
            "%s: objective %s is not a PathCostObjective; optimising path length instead",
            planner_name,
            type(objective).__name__,
        )
    return CostFunctions(UniformCostMap(1.0), 0.0, 1.0, resolution)
