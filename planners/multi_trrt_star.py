"""Multi-T-RRT* (thesis Algorithm 1, 4.3): all-pairs multi-goal planning in a continuous cost space.

One tree per landmark (Alg. 1 lines 1-3), expanded round-robin (line 6).  An iteration samples
a state with a bias toward the other trees' roots (line 7), steers the nearest node of the
expanding tree toward it by at most ``range`` (lines 8-9), applies the T-RRT transition test
(line 10, Eq. 4.2-4.3), collects the neighbours within the shrinking-ball radius (line 11,
Eq. 4.4), sorts them by the path cost through them (line 12) so that the first collision-free
one is the best parent (line 13), adds the node (line 14), rewires the neighbours (lines
15-19, RRT*) and connects the node to every other tree whose nearest node is within
``range`` (lines 20-25, connectTrees: the same insertion applied to that tree).  Each such
connection is a path between two roots; the best per landmark pair is kept.  The final paths
are shortcut with the cost-aware procedure (line 28, :mod:`planners.shortcut`).

The costs are the OMPL problem's objective (:class:`ompl_ext.objectives.PathCostObjective`,
Eq. 4.1), evaluated in batches; edges are checked in batches through
:func:`ompl_ext.validity.check_edges`.  The insertion of one new state into several trees
(its own and every tree it connects to) is vectorised over those trees: one neighbour cost
call, one batch of first-choice parent checks, one batch of rewire checks.

Variants selected by name (:mod:`planners.registry`): ``multi-trrt-star``; ``multi-trrt``
(no rewiring, thesis 4.5.4); ``trrt-star`` (one pair, a single tree grown from the start and
connected to the goal, the per-pair baseline of 4.5.1).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob

from ompl_ext.costmaps import UniformCostMap
from ompl_ext.multigoal import MultiGoalResult, declared_landmarks
from ompl_ext.objectives import PathCostObjective
from ompl_ext.planner_base import TampPlanner, TreeArrays
from ompl_ext.spaces import array_to_path, goal_state_array, space_bounds
from ompl_ext.validity import check_edges, checker_of, resolution_of
from planners.shortcut import RefineOptions, ShortcutOptions, refine_path, shortcut_path
from planners.transition_test import TransitionOptions, TransitionTest
from planners.tree_store import Forest
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

logger = logging.getLogger(__name__)

__all__ = ["MultiTrrtOptions", "MultiTrrtStar", "best_parent_exhaustive", "shrinking_ball_radius"]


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
    """End solve() once the trees hold this many nodes in total (0: no limit; thesis 4.4 counts
    its 5000 "successful iterations" this way)."""
    graph_paths: bool = True
    """Paths may chain several trees through their connection nodes: the best path of a pair
    is the shortest one over the union of all trees (Dijkstra; the "joining together multiple
    trees" of thesis 4.4).  False: only direct connections of the pair's two trees (Alg. 1
    lines 22-23)."""
    single_tree: bool = False
    """Expand only the first tree (T-RRT*): the others stay roots and are reached by connectTrees."""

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
            ("max_nodes", self.max_nodes >= 0, "an integer >= 0"),
            ("cost_weight", self.cost_weight <= 1.0, "a weight <= 1 (< 0: the objective's)"),
            ("length_weight", self.length_weight <= 1.0, "a weight <= 1 (< 0: the objective's)"),
        ]
        for name, ok, expected in checks:
            if not ok:
                raise InvalidInputError(f"{name}: expected {expected}, got {getattr(self, name)}")
        # the transition-test fields are checked by TransitionOptions
        self.transition_options()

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
class _Cost:
    """The Eq. 4.1 evaluators in use during one solve."""

    cost_map: Any
    cost_weight: float
    length_weight: float
    resolution: float

    def segments(self, a: FloatArray, b: FloatArray) -> FloatArray:
        from ompl_ext.objectives import segment_costs

        return segment_costs(self.cost_map, a, b, self.cost_weight, self.length_weight, self.resolution)

    def states(self, q: FloatArray) -> FloatArray:
        return np.asarray(self.cost_map.cost_batch(q), dtype=np.float64)


@dataclass(frozen=True)
class _Candidates:
    """Sorted parent candidates of one new state in several trees (see ``parent_candidates``)."""

    cand: IntArray
    """Candidate slots, grouped by target tree, ascending path cost within a group."""
    edge: FloatArray
    """Edge cost candidate -> new state."""
    through: FloatArray
    """Cost-to-root through the candidate."""
    pos: FloatArray
    starts_at: IntArray
    ends_at: IntArray
    parent_at: IntArray
    """Index into ``cand`` of each target's parent (-1: none found or not searched)."""
    checked: int
    """Edges collision-checked by the parent search."""


class MultiTrrtStar(TampPlanner):
    """Multi-T-RRT* as an OMPL planner (see the module docstring and ``ompl_ext.multigoal``)."""

    def __init__(
        self,
        si: ob.SpaceInformation,
        name: str = "multi-trrt-star",
        seed: int = 0,
        options: MultiTrrtOptions | None = None,
    ) -> None:
        super().__init__(si, name, seed)
        self.options = options if options is not None else MultiTrrtOptions()
        self._declare_params()
        self.add_progress_property("iterations INTEGER", lambda: self.iterations)
        self.add_progress_property("nodes INTEGER", lambda: self.forest.node_count if self.forest else 0)
        self.add_progress_property("pairs connected INTEGER", lambda: self._connected_pairs())
        self.add_progress_property("mean pair cost REAL", lambda: self._mean_tree_pair_cost())
        self.forest: Forest | None = None
        self._kept_paths: list[Any] = []
        self.landmarks = np.zeros((0, int(si.getStateDimension())))
        self.iterations = 0
        self.edge_checks = 0
        self.solve_time_s = 0.0
        self._reset_search()

    # ------------------------------------------------------------------ parameters

    def _declare_params(self) -> None:
        fields: list[tuple[str, type, str]] = [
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
            ("graph_paths", bool, "0,1"),
            ("single_tree", bool, "0,1"),
        ]
        for name, kind, suggestion in fields:
            self.declare_typed_param(name, kind, self._option_setter(name), self._option_getter(name), suggestion)

    def _option_setter(self, name: str) -> Callable[[Any], None]:
        def set_option(value: Any) -> None:
            self.options = replace(self.options, **{name: value})

        return set_option

    def _option_getter(self, name: str) -> Callable[[], Any]:
        return lambda: getattr(self.options, name)

    # ------------------------------------------------------------------ state

    def _reset_search(self) -> None:
        self.forest = None
        self.landmarks = np.zeros((0, int(self.getSpaceInformation().getStateDimension())))
        self.iterations = 0
        self.edge_checks = 0
        self.solve_time_s = 0.0
        self._transition: TransitionTest | None = None
        self._connections: dict[tuple[int, int], list[tuple[int, int]]] = {}
        self._best_tree_cost = np.zeros((0, 0))
        self._best_conn: dict[tuple[int, int], tuple[int, int]] = {}
        self._final: dict[tuple[int, int], tuple[float, FloatArray]] = {}
        self._final_key: dict[tuple[int, int], tuple[int, int, float]] = {}
        self._goal_index = -1
        self._result_cache: MultiGoalResult | None = None
        self._component: list[int] = []
        self._graph_pairs = 0
        self._step = 1.0

    def clear_planner(self) -> None:
        self._reset_search()

    def tree_arrays(self) -> list[TreeArrays]:
        if self.forest is None:
            return []
        return [self.forest.tree_arrays(t, label=f"T{t}") for t in range(self.forest.tree_count)]

    def _connected_pairs(self) -> int:
        if not self.options.graph_paths:
            return len(self._best_conn)
        return self._graph_pairs

    def _find(self, tree: int) -> int:
        while self._component[tree] != tree:
            self._component[tree] = self._component[self._component[tree]]
            tree = self._component[tree]
        return tree

    def _union(self, a: int, b: int) -> None:
        ra, rb = self._find(a), self._find(b)
        if ra == rb:
            return
        self._component[rb] = ra
        sizes: dict[int, int] = {}
        for t in range(len(self._component)):
            r = self._find(t)
            sizes[r] = sizes.get(r, 0) + 1
        self._graph_pairs = sum(n * (n - 1) // 2 for n in sizes.values())

    def _mean_tree_pair_cost(self) -> float:
        if not self._best_tree_cost.size:
            return math.inf
        upper = self._best_tree_cost[np.triu_indices(len(self._best_tree_cost), 1)]
        finite = upper[np.isfinite(upper)]
        return float(np.mean(finite)) if finite.size else math.inf

    # ------------------------------------------------------------------ input

    def _landmarks_from(self, starts: FloatArray) -> FloatArray:
        pdef = self.getProblemDefinition()
        dim = starts.shape[1]
        goal = goal_state_array(pdef, dim)
        marks = starts
        if goal is not None and not np.any(np.all(np.isclose(starts, goal, rtol=0, atol=1e-12), axis=1)):
            marks = np.vstack([starts, goal[None]])
        return marks

    def validate_starts(self, starts: FloatArray) -> tuple[str, str] | None:
        pdef = self.getProblemDefinition()
        declared = declared_landmarks(pdef)
        given = int(pdef.getStartStateCount())
        if len(starts) < given:
            # OMPL dropped some start states: name the first one (bounds or collision)
            si = self.getSpaceInformation()
            low, high = space_bounds(si)
            if declared is not None and len(declared) == given:
                kept = {tuple(np.round(s, 12)) for s in starts}
                for k, q in enumerate(declared):
                    if tuple(np.round(q, 12)) not in kept:
                        outside = bool(np.any((q < low) | (q > high)))
                        where = f"outside the bounds {low.tolist()}..{high.tolist()}" if outside else "in collision"
                        return "INVALID_START", f"landmark {k} {q.tolist()} is {where}"
            return "INVALID_START", (
                f"{given - len(starts)} of {given} landmarks (start states) are outside the bounds or in collision"
            )
        problem = super().validate_starts(starts)
        if problem is not None:
            return problem
        marks = self._landmarks_from(starts)
        if len(marks) < 2:
            return "INVALID_START", f"multi-goal planning needs at least two landmarks, got {len(marks)}"
        if self.options.single_tree and len(marks) != 2:
            return "INVALID_START", (
                f"{self.getName()} plans one pair: expected one start and one goal, got {len(marks)} landmarks"
            )
        diff = np.linalg.norm(marks[:, None, :] - marks[None, :, :], axis=2)
        i, j = np.triu_indices(len(marks), 1)
        dup = np.flatnonzero(diff[i, j] <= 1e-9)
        if dup.size:
            k = int(dup[0])
            a, b = int(i[k]), int(j[k])
            return "INVALID_START", f"landmarks {a} and {b} are duplicates ({marks[a].tolist()})"
        if len(marks) > len(starts):
            goal = marks[-1]
            low, high = space_bounds(self.getSpaceInformation())
            checker = checker_of(self.getSpaceInformation())
            inside = bool(np.all((goal >= low) & (goal <= high)))
            valid = inside and (bool(checker.is_valid(goal)) if checker is not None else True)
            if not valid:
                return "INVALID_GOAL", f"goal state {goal.tolist()} is outside the bounds or in collision"
        return None

    # ------------------------------------------------------------------ setup of one solve

    def _cost_functions(self) -> _Cost:
        objective = self.getProblemDefinition().getOptimizationObjective()
        res = self._edge_resolution()
        if isinstance(objective, PathCostObjective):
            w_c = objective.cost_weight if self.options.cost_weight < 0 else self.options.cost_weight
            w_l = objective.length_weight if self.options.length_weight < 0 else self.options.length_weight
            if not math.isclose(w_c + w_l, 1.0, abs_tol=1e-9):
                raise InvalidInputError(f"cost weights: expected w_c + w_l = 1 (Eq. 4.1), got {w_c} + {w_l}")
            return _Cost(objective.cost_map, w_c, w_l, objective.resolution)
        if objective is not None:
            logger.warning(
                "%s: objective %s is not a PathCostObjective; optimising path length instead",
                self.getName(),
                type(objective).__name__,
            )
        return _Cost(UniformCostMap(1.0), 0.0, 1.0, res)

    def _edge_resolution(self) -> float:
        if self.options.edge_resolution > 0:
            return self.options.edge_resolution
        res = resolution_of(self.getSpaceInformation())
        if res is not None:
            return res
        si = self.getSpaceInformation()
        return float(si.getStateValidityCheckingResolution() * si.getStateSpace().getMaximumExtent())

    def _edges_valid(self, a: FloatArray, b: FloatArray) -> NDArray[np.bool_]:
        self.edge_checks += len(a)
        if self._checker is not None:
            return check_edges(self._checker, a, b, self._resolution)
        from ompl_ext.spaces import array_to_state

        si = self.getSpaceInformation()
        return np.array(
            [bool(si.checkMotion(array_to_state(si, p), array_to_state(si, q))) for p, q in zip(a, b, strict=True)],
            dtype=bool,
        )

    def _init_trees(self, marks: FloatArray) -> None:
        self._reset_search()
        self.landmarks = marks.copy()
        m, d = marks.shape
        self.forest = Forest(d)
        self._transition = TransitionTest(0, self.options.transition_options())
        root_costs = self._cost.states(marks)
        for k in range(m):
            self.forest.add_tree(marks[k], float(root_costs[k]))
            self._transition.add_tree()
            self._transition.record_node(k, float(root_costs[k]))
        self._best_tree_cost = np.full((m, m), math.inf)
        np.fill_diagonal(self._best_tree_cost, 0.0)
        self._component = list(range(m))
        self._graph_pairs = 0
        goal = goal_state_array(self.getProblemDefinition(), d)
        self._goal_index = m - 1
        if goal is not None:
            hits = np.flatnonzero(np.all(np.isclose(marks, goal, rtol=0, atol=1e-12), axis=1))
            self._goal_index = int(hits[0]) if hits.size else m - 1

    # ------------------------------------------------------------------ solve

    def solve_starts(self, starts: FloatArray, ptc: ob.PlannerTerminationCondition) -> str:
        marks = self._landmarks_from(starts)
        si = self.getSpaceInformation()
        self._checker = checker_of(si)
        self._resolution = self._edge_resolution()
        self._cost = self._cost_functions()
        if self.forest is None or self.landmarks.shape != marks.shape or not np.allclose(self.landmarks, marks):
            self._init_trees(marks)
        else:
            logger.debug("%s: continuing the search on %d nodes", self.getName(), self.forest.node_count)
        assert self.forest is not None
        opts = self.options
        low, high = space_bounds(si)
        extent = float(np.max(high - low))
        step = opts.range if opts.range > 0 else extent / 100.0
        self._step = step
        eta = opts.max_radius if opts.max_radius > 0 else 2.0 * step
        volume = float(np.prod(high - low))
        m = len(self.landmarks)
        expanding = [0] if opts.single_tree else list(range(m))
        started = time.perf_counter()
        iterations_here = 0
        rng = self.rng
        while True:
            if opts.max_iterations and iterations_here >= opts.max_iterations:
                break
            if opts.max_nodes and self.forest.node_count >= opts.max_nodes:
                break
            if opts.stop_when_connected and self._connected_pairs() == m * (m - 1) // 2:
                break
            if iterations_here % 16 == 0 and ptc.eval():
                break
            tree = expanding[self.iterations % len(expanding)]  # Alg. 1 line 6, round robin
            self.iterations += 1
            iterations_here += 1
            self._iterate(tree, rng, low, high, step, eta, volume)
        self.solve_time_s += time.perf_counter() - started
        self.record_progress()
        self._result_cache = None
        connected = self._connected_pairs()
        total = m * (m - 1) // 2
        result = self.result()
        self._add_solution(result)
        if connected == total:
            self.last_message = f"all {total} landmark pairs connected"
            return "EXACT_SOLUTION"
        if connected:
            self.last_message = f"{connected} of {total} landmark pairs connected"
            return "APPROXIMATE_SOLUTION"
        self.last_message = f"no landmark pair connected after {self.iterations} iterations"
        return "TIMEOUT"

    def _sample(self, tree: int, rng: np.random.Generator, low: FloatArray, high: FloatArray) -> FloatArray:
        """Alg. 1 line 7: uniform, or (goal bias) one of the other roots with equal probability."""
        assert self.forest is not None
        m = self.forest.tree_count
        if m > 1 and rng.random() < self.options.goal_bias:
            other = int(rng.integers(m - 1))
            other += other >= tree
            return np.array(self.forest.positions[self.forest.roots[other]])
        return low + rng.random(len(low)) * (high - low)

    def _iterate(
        self,
        tree: int,
        rng: np.random.Generator,
        low: FloatArray,
        high: FloatArray,
        step: float,
        eta: float,
        volume: float,
    ) -> None:
        forest = self.forest
        assert forest is not None and self._transition is not None
        q_rand = self._sample(tree, rng, low, high)
        near_slot, dist = forest.nearest(tree, q_rand)  # line 8
        if near_slot < 0 or dist <= 1e-12:
            return
        q_near = forest.positions[near_slot]
        q_new = q_near + (q_rand - q_near) * (step / dist) if dist > step else q_rand.copy()  # line 9
        c_new = float(self._cost.states(q_new[None])[0])
        moved = min(dist, step)
        if not self._transition(tree, float(forest.state_costs[near_slot]), c_new, moved, float(rng.random())):
            return  # line 10
        # connectTrees (lines 20-25): every other tree whose nearest node is within range
        targets = [tree]
        forced = [near_slot]
        for other in range(forest.tree_count):
            if other == tree:
                continue
            slot, d_other = forest.nearest(other, q_new)
            if slot >= 0 and d_other <= step:
                targets.append(other)
                forced.append(slot)
        added = self._insert(q_new, c_new, targets, forced, eta, volume)
        if added.get(tree) is None:
            return
        mine = added[tree]
        for other, slot in added.items():
            if other != tree:
                self._record_connection(tree, mine, other, slot)

    def parent_candidates(
        self, q_new: FloatArray, targets: list[int], forced: list[int], eta: float, volume: float
    ) -> _Candidates:
        """Lines 11-13 for ``q_new`` in each tree of ``targets``: neighbours, sorted, best parents.

        ``forced[k]`` (the nearest node) is always a candidate of ``targets[k]``.  The parent
        search stops early (``parent_at[0] == -1``) when the first target has no valid parent.
        """
        forest = self.forest
        assert forest is not None
        d = forest.dimension
        groups: list[IntArray] = []
        labels: list[IntArray] = []
        for k, (t, must) in enumerate(zip(targets, forced, strict=True)):
            radius = shrinking_ball_radius(forest.tree_size(t), d, volume, self.options.rewire_factor, eta)
            nbrs = forest.near(t, q_new, radius)  # line 11
            if not np.any(nbrs == must):
                nbrs = np.append(nbrs, must)
            groups.append(nbrs)
            labels.append(np.full(len(nbrs), k, dtype=np.intp))
        cand = np.concatenate(groups)
        group = np.concatenate(labels)
        pos = forest.positions[cand]
        edge = self._cost.segments(pos, np.repeat(q_new[None], len(pos), axis=0))
        through = forest.costs[cand] + edge
        order = np.lexsort((through, group))  # line 12: per tree, ascending path cost
        cand, group, edge, through, pos = cand[order], group[order], edge[order], through[order], pos[order]
        starts_at = np.searchsorted(group, np.arange(len(targets)))
        ends_at = np.searchsorted(group, np.arange(len(targets)), side="right")
        # line 13, getParent: check candidate r of every unresolved tree in one batch; the
        # first valid one in sorted order is the best parent, worse ones are never checked
        parent_at = np.full(len(targets), -1, dtype=np.intp)
        cursor = starts_at.copy()
        pending = np.arange(len(targets))
        checked = 0
        while pending.size:
            probe = cursor[pending]
            ok = self._edges_valid(pos[probe], np.repeat(q_new[None], len(probe), axis=0))
            checked += len(probe)
            parent_at[pending[ok]] = probe[ok]
            cursor[pending[~ok]] += 1
            pending = pending[~ok]
            pending = pending[cursor[pending] < ends_at[pending]]
            if parent_at[0] < 0 and (pending.size == 0 or pending[0] != 0):
                break  # the expanding tree has no collision-free parent: nothing will be added
        return _Candidates(cand, edge, through, pos, starts_at, ends_at, parent_at, checked)

    def _insert(
        self,
        q_new: FloatArray,
        c_new: float,
        targets: list[int],
        forced: list[int],
        eta: float,
        volume: float,
    ) -> dict[int, int]:
        """Lines 11-19 for ``q_new`` in each of ``targets`` at once; returns tree -> new slot.

        Nothing is added when the first target (the expanding tree) finds no parent.
        """
        forest = self.forest
        assert forest is not None and self._transition is not None
        found = self.parent_candidates(q_new, targets, forced, eta, volume)
        if found.parent_at[0] < 0:
            return {}
        cand, edge, pos = found.cand, found.edge, found.pos
        starts_at, ends_at, parent_at = found.starts_at, found.ends_at, found.parent_at
        added: dict[int, int] = {}
        rewire_new: list[int] = []
        rewire_idx: list[IntArray] = []
        for k, t in enumerate(targets):
            at = int(parent_at[k])
            if at < 0:
                continue
            slot = forest.add_node(t, q_new, int(cand[at]), float(edge[at]), c_new)  # line 14
            self._transition.record_node(t, c_new)
            added[t] = slot
            if self.options.rewire:
                # lines 15-16: neighbours whose cost improves through q_new (edge costs are symmetric)
                span = np.arange(starts_at[k], ends_at[k])
                span = span[span != at]
                if span.size:
                    new_cost = forest.costs[slot]
                    better = new_cost + edge[span] < forest.costs[cand[span]] - 1e-12 * (1.0 + new_cost)
                    span = span[better]
                    if span.size:
                        rewire_new.append(slot)
                        rewire_idx.append(span)
        if rewire_idx:
            idx = np.concatenate(rewire_idx)
            owner = np.concatenate(
                [np.full(len(s), n, dtype=np.intp) for n, s in zip(rewire_new, rewire_idx, strict=True)]
            )
            ok = self._edges_valid(pos[idx], np.repeat(q_new[None], len(idx), axis=0))
            for k_idx, new_slot in zip(idx[ok].tolist(), owner[ok].tolist(), strict=True):
                node = int(cand[k_idx])
                # line 17; re-test: an earlier rewire in this batch may have lowered this cost already
                if forest.costs[new_slot] + edge[k_idx] < forest.costs[node] - 1e-12 * (1.0 + forest.costs[node]):
                    forest.set_parent(node, new_slot, float(edge[k_idx]))
        return added

    def _record_connection(self, tree_a: int, slot_a: int, tree_b: int, slot_b: int) -> None:
        """Lines 22-23: a path root_a -> q_new -> root_b; keep every connection, best per pair."""
        assert self.forest is not None
        key = (tree_a, slot_a, tree_b, slot_b) if tree_a < tree_b else (tree_b, slot_b, tree_a, slot_a)
        i, a, j, b = key
        self._connections.setdefault((i, j), []).append((a, b))
        self._union(i, j)
        cost = float(self.forest.costs[a] + self.forest.costs[b])
        if cost < self._best_tree_cost[i, j]:
            self._best_tree_cost[i, j] = self._best_tree_cost[j, i] = cost
            self._best_conn[(i, j)] = (a, b)

    # ------------------------------------------------------------------ results

    def _refresh_best(self) -> None:
        """Re-evaluate every kept connection with the current costs-to-root (rewiring lowers them)."""
        assert self.forest is not None
        costs = self.forest.costs
        for (i, j), conns in self._connections.items():
            arr = np.asarray(conns, dtype=np.intp)
            total = costs[arr[:, 0]] + costs[arr[:, 1]]
            k = int(np.argmin(total))
            self._best_tree_cost[i, j] = self._best_tree_cost[j, i] = float(total[k])
            self._best_conn[(i, j)] = (int(arr[k, 0]), int(arr[k, 1]))

    def _pair_tree_paths(self) -> dict[tuple[int, int], tuple[float, Callable[[], FloatArray]]]:
        """(i < j) -> (tree cost, a function giving the states) of each connected pair's best path."""
        out: dict[tuple[int, int], tuple[float, Callable[[], FloatArray]]] = {}
        if self.options.graph_paths:
            dist, pred = self._forest_graph_distances()
            assert self.forest is not None
            roots = self.forest.roots
            for i in range(len(roots)):
                for j in range(i + 1, len(roots)):
                    cost = float(dist[i, roots[j]])
                    if math.isfinite(cost):
                        out[(i, j)] = (cost, partial(self._graph_path, pred, i, j))
            return out
        self._refresh_best()
        for i, j in sorted(self._best_conn):
            cost = float(self._best_tree_cost[i, j])
            out[(i, j)] = (cost, partial(self._direct_path, i, j))
        return out

    def _forest_graph_distances(self) -> tuple[FloatArray, NDArray[np.int32]]:
        """Dijkstra from every root over the tree edges plus the connection links (cost ~0)."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        forest = self.forest
        assert forest is not None
        n = forest.used
        child = np.flatnonzero(forest.alive & (forest.parents >= 0))
        rows = [forest.parents[child]]
        cols = [child]
        weights = [np.maximum(forest.edge_costs[child], 1e-300)]  # an explicit 0 would be "no edge"
        links = [c for conns in self._connections.values() for c in conns]
        if links:
            arr = np.asarray(links, dtype=np.intp)
            rows.append(arr[:, 0])
            cols.append(arr[:, 1])
            weights.append(np.full(len(arr), 1e-300))
        graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        dist, pred = dijkstra(graph.tocsr(), directed=False, indices=np.asarray(forest.roots), return_predecessors=True)
        return np.asarray(dist, dtype=np.float64), np.asarray(pred)

    def _graph_path(self, pred: NDArray[np.int32], i: int, j: int) -> FloatArray:
        assert self.forest is not None
        roots = self.forest.roots
        chain = [roots[j]]
        while chain[-1] != roots[i]:
            chain.append(int(pred[i, chain[-1]]))
        states = self.forest.positions[np.array(chain[::-1], dtype=np.intp)]
        # drop the zero-length steps of connection links (one state in two trees)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(states, axis=0), axis=1) > 1e-12])
        return np.asarray(states[keep], dtype=np.float64)

    def _direct_path(self, i: int, j: int) -> FloatArray:
        path = self.pair_tree_path(i, j)
        assert path is not None
        return path

    def pair_tree_path(self, i: int, j: int) -> FloatArray | None:
        """The tree path (before shortcutting) of the best connection between landmarks i and j."""
        assert self.forest is not None
        key = (min(i, j), max(i, j))
        conn = self._best_conn.get(key)
        if conn is None:
            return None
        a, b = conn
        pos = self.forest.positions
        first = pos[self.forest.path_to_root(a)[::-1]]
        second = pos[self.forest.path_to_root(b)[1:]]
        path = np.vstack([first, second])
        return path if i < j else path[::-1].copy()

    def result(self) -> MultiGoalResult:
        """The current best paths and costs (shortcut, Alg. 1 line 28); anytime-monotone."""
        if self._result_cache is not None:
            return self._result_cache
        m = len(self.landmarks)
        matrix = np.full((m, m), math.inf)
        np.fill_diagonal(matrix, 0.0)
        tree_costs = matrix.copy()
        paths: dict[tuple[int, int], FloatArray] = {}
        if self.forest is not None:
            for (i, j), (tree_cost, make_states) in sorted(self._pair_tree_paths().items()):
                tree_costs[i, j] = tree_costs[j, i] = tree_cost
                key = (i, j, tree_cost)
                if self._final_key.get((i, j)) != key:
                    self._final_key[(i, j)] = key
                    states = make_states()
                    cost = float(np.sum(self._cost.segments(states[:-1], states[1:])))
                    if self.options.shortcut:
                        short = shortcut_path(
                            states,
                            self._cost.segments,
                            self._edges_valid,
                            ShortcutOptions(
                                random_rounds=self.options.shortcut_random_rounds, seed=self.seed + 31 * i + j
                            ),
                        )
                        states, cost = short.states, short.cost
                    if self.options.refine_rounds:
                        refined = refine_path(
                            states,
                            self._cost.segments,
                            self._edges_valid,
                            RefineOptions(self.options.refine_rounds, self._step, seed=self.seed + 17 * i + j),
                        )
                        states, cost = refined.states, refined.cost
                    previous = self._final.get((i, j))
                    if previous is None or cost < previous[0]:
                        self._final[(i, j)] = (cost, states)
                cost, states = self._final[(i, j)]
                matrix[i, j] = matrix[j, i] = cost
                paths[(i, j)] = states
                paths[(j, i)] = states[::-1].copy()
        total = m * (m - 1) // 2
        connected = sum(1 for i in range(m) for j in range(i + 1, m) if math.isfinite(matrix[i, j]))
        status = "APPROXIMATE_SOLUTION" if connected else "TIMEOUT"
        if m > 1 and connected == total:
            status = "EXACT_SOLUTION"
        self._result_cache = MultiGoalResult(
            landmarks=self.landmarks.copy(),
            cost_matrix=matrix,
            paths=paths,
            status=status,
            nodes=self.forest.node_count if self.forest is not None else 0,
            iterations=self.iterations,
            time_s=self.solve_time_s,
            tree_costs=tree_costs,
        )
        return self._result_cache

    def _add_solution(self, result: MultiGoalResult) -> None:
        """Give OMPL the path from landmark 0 to the goal landmark (see ``ompl_ext.multigoal``)."""
        states = result.path(0, self._goal_index)
        if states is None:
            return
        pdef = self.getProblemDefinition()
        path = array_to_path(self.getSpaceInformation(), states)
        self._kept_paths.append(path)  # OMPL keeps a pointer to each; keep every Python owner too
        pdef.addSolutionPath(path, False, 0.0, self.getName())
