"""Multi-T-RRT* (thesis Algorithm 1, 4.3): all-pairs multi-goal planning in a continuous cost space.

One tree per landmark (Alg. 1 lines 1-3), expanded round-robin (line 6).  An iteration samples
a state with a bias toward the other trees' roots (line 7), steers the nearest node of the
expanding tree toward it by at most ``range`` (lines 8-9), applies the T-RRT transition test
(line 10, Eq. 4.2-4.3), then inserts the state into its tree and into every other tree whose
nearest node is within ``range`` (lines 11-25, :mod:`planners.insertion`: sorted neighbours,
best parent, RRT* rewiring, connectTrees).  Each connection is a path between two roots
(:mod:`planners.connections`); the best path per pair is read from the trees
(:mod:`planners.graph_search`) and shortcut (line 28, :mod:`planners.result_assembly`).

In a changing world (thesis 5.4) the planner is also dynamic:

* ``max_nodes`` caps the nodes over all trees (tree pruning, 5.4.3, :mod:`planners.pruning`);
* :meth:`MultiTrrtStar.repair` repairs every tree after the validity checker changed
  (Algorithm 3 lines 1-5, :mod:`planners.repair`);
* :meth:`MultiTrrtStar.local_path_correction` merges one pair's trees and re-attaches the
  robot (Algorithm 2, :mod:`planners.local_correction`);
* :meth:`MultiTrrtStar.add_virtual_landmark` inserts the robot's configuration as a landmark,
  incrementally (Algorithm 3 line 7).

Variants selected by name (:mod:`planners.registry`): ``multi-trrt-star``; ``multi-trrt``
(no rewiring, thesis 4.5.4); ``trrt-star`` (one pair, a single tree grown from the start and
connected to the goal, the per-pair baseline of 4.5.1).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob

from ompl_ext.costmaps import UniformCostMap
from ompl_ext.multigoal import MultiGoalResult
from ompl_ext.objectives import PathCostObjective
from ompl_ext.planner_base import TampPlanner, TreeArrays
from ompl_ext.spaces import array_to_path, goal_state_array, space_bounds
from ompl_ext.validity import check_edges, checker_of, resolution_of
from planners import dynamic_ops, landmark_input
from planners.connections import ConnectionSet
from planners.graph_search import direct_paths, graph_paths, tree_pair_path
from planners.insertion import Candidates, SearchContext, insert_state, parent_candidates
from planners.local_correction import PathCorrection
from planners.multi_trrt_options import CostFunctions, MultiTrrtOptions, best_parent_exhaustive, shrinking_ball_radius
from planners.repair import RepairReport
from planners.result_assembly import AssemblyOptions, ResultAssembler
from planners.transition_test import TransitionTest
from planners.tree_store import Forest
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

logger = logging.getLogger(__name__)

__all__ = [
    "MultiTrrtOptions",
    "MultiTrrtStar",
    "PathCorrection",
    "RepairReport",
    "best_parent_exhaustive",
    "shrinking_ball_radius",
]

_PARAMS: list[tuple[str, type, str]] = [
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
]


class MultiTrrtStar(TampPlanner):
    """Multi-T-RRT* as an OMPL planner (see the module docstring and ``ompl_ext.multigoal``)."""

    # the dynamic operations of thesis 5.4 (planners.dynamic_ops)
    repair = dynamic_ops.repair
    local_path_correction = dynamic_ops.local_path_correction
    add_virtual_landmark = dynamic_ops.add_virtual_landmark
    remove_virtual_landmark = dynamic_ops.remove_virtual_landmark
    global_replanning = dynamic_ops.global_replanning
    planner_statistics = dynamic_ops.planner_statistics
    _require_context = dynamic_ops._require_context
    _check_state = dynamic_ops._check_state
    _check_landmark = dynamic_ops._check_landmark
    _world_changed = dynamic_ops._world_changed

    def __init__(
        self,
        si: ob.SpaceInformation,
        name: str = "multi-trrt-star",
        seed: int = 0,
        options: MultiTrrtOptions | None = None,
    ) -> None:
        super().__init__(si, name, seed)
        self.options = options if options is not None else MultiTrrtOptions()
        for pname, kind, suggestion in _PARAMS:
            self.declare_typed_param(pname, kind, self._option_setter(pname), self._option_getter(pname), suggestion)
        self.add_progress_property("iterations INTEGER", lambda: self.iterations)
        self.add_progress_property("nodes INTEGER", lambda: self.forest.node_count if self.forest else 0)
        self.add_progress_property("pairs connected INTEGER", lambda: self._connected_pairs())
        self.add_progress_property("mean pair cost REAL", lambda: self._mean_tree_pair_cost())
        self._kept_paths: list[Any] = []
        self._reset_search()

    def _option_setter(self, name: str) -> Callable[[Any], None]:
        def set_option(value: Any) -> None:
            self.options = replace(self.options, **{name: value})
            if self.context is not None:
                self.context.options = self.options

        return set_option

    def _option_getter(self, name: str) -> Callable[[], Any]:
        return lambda: getattr(self.options, name)

    # ------------------------------------------------------------------ state

    def _reset_search(self) -> None:
        self.context: SearchContext | None = None
        self.landmarks = np.zeros((0, int(self.getSpaceInformation().getStateDimension())))
        self.iterations = 0
        self.edge_checks = 0
        self.solve_time_s = 0.0
        self.world_version = 0
        """Incremented by every :meth:`repair` (the world the trees are valid for)."""
        self._real_landmarks = 0
        self._goal_index = -1
        self._result_cache: MultiGoalResult | None = None
        self._assembler = ResultAssembler()
        self._step = 1.0
        self._checker: Any = None
        self._resolution = 1.0
        self._cost = CostFunctions(UniformCostMap(1.0), 0.0, 1.0, 1.0)
        self._pair_cache: tuple[int, FloatArray] | None = None

    @property
    def forest(self) -> Forest | None:
        return self.context.forest if self.context is not None else None

    @property
    def connections(self) -> ConnectionSet | None:
        return self.context.connections if self.context is not None else None

    @property
    def virtual_landmarks(self) -> list[int]:
        """Indices of the landmarks added by :meth:`add_virtual_landmark`."""
        return sorted(self.context.virtual) if self.context is not None else []

    def clear_planner(self) -> None:
        self._reset_search()

    def tree_arrays(self) -> list[TreeArrays]:
        forest = self.forest
        if forest is None:
            return []
        return [forest.tree_arrays(t, label=f"T{t}") for t in range(forest.tree_count)]

    def memory_bytes(self) -> int:
        """Bytes of every array and index the planner holds for its trees and connections."""
        if self.context is None:
            return 0
        return self.context.forest.memory_bytes() + self.context.connections.memory_bytes()

    def memory_breakdown(self) -> dict[str, int]:
        """:meth:`memory_bytes` per component (the forest's slot arrays, free list and index
        parts, and the connection records); the values sum to :meth:`memory_bytes`."""
        if self.context is None:
            return {}
        out = self.context.forest.memory_breakdown()
        out["connections"] = self.context.connections.memory_bytes()
        return out

    def invariant_violations(self) -> list[str]:
        """Broken tree invariants in words (empty when consistent), see ``Forest.invariant_violations``."""
        return self.context.forest.invariant_violations() if self.context is not None else []

    def _connected_pairs(self) -> int:
        ctx = self.context
        if ctx is None:
            return 0
        m = ctx.forest.tree_count
        if self.options.graph_paths:
            reach = ctx.connections.reachable(m, ctx.virtual)
        else:
            reach = ctx.connections.direct_matrix(m)
        return int(np.count_nonzero(reach[np.triu_indices(m, 1)]))

    def _pair_tree_costs(self) -> FloatArray:
        """Best tree cost of every pair (cached per iteration count and world version)."""
        key = self.iterations * 1000003 + self.world_version
        if self._pair_cache is not None and self._pair_cache[0] == key:
            return self._pair_cache[1]
        ctx = self.context
        assert ctx is not None
        m = ctx.forest.tree_count
        matrix = np.full((m, m), math.inf)
        np.fill_diagonal(matrix, 0.0)
        for (i, j), (cost, _) in self._pair_tree_paths().items():
            matrix[i, j] = matrix[j, i] = cost
        self._pair_cache = (key, matrix)
        return matrix

    def _mean_tree_pair_cost(self) -> float:
        if self.context is None:
            return math.inf
        costs = self._pair_tree_costs()
        upper = costs[np.triu_indices(len(costs), 1)]
        finite = upper[np.isfinite(upper)]
        return float(np.mean(finite)) if finite.size else math.inf

    # ------------------------------------------------------------------ input

    def _landmarks_from(self, starts: FloatArray) -> FloatArray:
        return landmark_input.landmarks_from(self.getProblemDefinition(), starts)

    def validate_starts(self, starts: FloatArray) -> tuple[str, str] | None:
        return landmark_input.check_starts(self, starts, TampPlanner.validate_starts(self, starts))

    # ------------------------------------------------------------------ setup of one solve

    def _cost_functions(self) -> CostFunctions:
        objective = self.getProblemDefinition().getOptimizationObjective()
        res = self._edge_resolution()
        if isinstance(objective, PathCostObjective):
            w_c = objective.cost_weight if self.options.cost_weight < 0 else self.options.cost_weight
            w_l = objective.length_weight if self.options.length_weight < 0 else self.options.length_weight
            if not math.isclose(w_c + w_l, 1.0, abs_tol=1e-9):
                raise InvalidInputError(f"cost weights: expected w_c + w_l = 1 (Eq. 4.1), got {w_c} + {w_l}")
            return CostFunctions(objective.cost_map, w_c, w_l, objective.resolution)
        if objective is not None:
            logger.warning(
                "%s: objective %s is not a PathCostObjective; optimising path length instead",
                self.getName(),
                type(objective).__name__,
            )
        return CostFunctions(UniformCostMap(1.0), 0.0, 1.0, res)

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

    def _states_valid(self, q: FloatArray) -> NDArray[np.bool_]:
        if len(q) == 0:
            return np.zeros(0, dtype=bool)
        low, high = space_bounds(self.getSpaceInformation())
        inside = np.all((q >= low) & (q <= high), axis=1)
        if self._checker is not None:
            return np.asarray(self._checker.is_valid_batch(q), dtype=bool) & inside
        from ompl_ext.spaces import array_to_state

        si = self.getSpaceInformation()
        return np.array([bool(si.isValid(array_to_state(si, p))) for p in q], dtype=bool) & inside

    def _geometry(self) -> tuple[float, float, float]:
        low, high = space_bounds(self.getSpaceInformation())
        extent = float(np.max(high - low))
        step = self.options.range if self.options.range > 0 else extent / 100.0
        eta = self.options.max_radius if self.options.max_radius > 0 else 2.0 * step
        return step, eta, float(np.prod(high - low))

    def _init_trees(self, marks: FloatArray) -> None:
        self._reset_search()
        self._bind_problem()
        self.landmarks = marks.copy()
        self._real_landmarks = len(marks)
        m, d = marks.shape
        forest = Forest(d)
        transition = TransitionTest(0, self.options.transition_options())
        root_costs = self._cost.states(marks)
        for k in range(m):
            forest.add_tree(marks[k], float(root_costs[k]))
            transition.add_tree()
            transition.record_node(k, float(root_costs[k]))
        step, eta, volume = self._geometry()
        self.context = SearchContext(
            forest,
            ConnectionSet(),
            transition,
            self._cost,
            self._edges_valid,
            self._states_valid,
            self.options,
            step,
            eta,
            volume,
        )
        goal = goal_state_array(self.getProblemDefinition(), d)
        self._goal_index = m - 1
        if goal is not None:
            hits = np.flatnonzero(np.all(np.isclose(marks, goal, rtol=0, atol=1e-12), axis=1))
            self._goal_index = int(hits[0]) if hits.size else m - 1

    def _bind_problem(self) -> None:
        self._checker = checker_of(self.getSpaceInformation())
        self._resolution = self._edge_resolution()
        self._cost = self._cost_functions()

    # ------------------------------------------------------------------ solve

    def solve_starts(self, starts: FloatArray, ptc: ob.PlannerTerminationCondition) -> str:
        marks = self._landmarks_from(starts)
        real = self.landmarks[: self._real_landmarks]
        if self.context is None or real.shape != marks.shape or not np.allclose(real, marks):
            self._init_trees(marks)
        else:
            self._bind_problem()
            logger.debug("%s: continuing the search on %d nodes", self.getName(), self.context.forest.node_count)
        ctx = self.context
        assert ctx is not None
        ctx.cost, ctx.options = self._cost, self.options
        ctx.step, ctx.eta, ctx.volume = self._geometry()
        self._step = ctx.step
        opts = self.options
        low, high = space_bounds(self.getSpaceInformation())
        started = time.perf_counter()
        iterations_here = 0
        rng = self.rng
        self._result_cache = None
        while True:
            m = ctx.forest.tree_count
            expanding = [0] if opts.single_tree else [t for t in range(m) if t not in ctx.blocked]
            if not expanding:
                break
            if opts.max_iterations and iterations_here >= opts.max_iterations:
                break
            if opts.stop_at_nodes and ctx.forest.node_count >= opts.stop_at_nodes:
                break
            if iterations_here % 16 == 0:
                if opts.stop_when_connected and self._connected_pairs() == m * (m - 1) // 2:
                    break
                if ptc.eval():
                    break
            if opts.max_nodes and iterations_here % opts.prune_refresh == 0:
                ctx.best_pair_cost = self._pair_tree_costs()
                if ctx.at_cap() and ctx.forest.capacity > max(ctx.forest.used, opts.max_nodes):
                    # at the cap the slots in use never exceed it (removed slots are reused):
                    # storage sized to the cap instead of the last doubling (thesis 5.4.3's memory bound)
                    ctx.forest.fit_capacity(opts.max_nodes)
                    ctx.connections.fit_slots(ctx.forest.capacity)
            tree = expanding[self.iterations % len(expanding)]  # Alg. 1 line 6, round robin
            self.iterations += 1
            iterations_here += 1
            self._iterate(tree, rng, low, high)
        self.solve_time_s += time.perf_counter() - started
        self.record_progress()
        self._result_cache = None
        m = ctx.forest.tree_count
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
        forest = self.forest
        assert forest is not None
        m = forest.tree_count
        if m > 1 and rng.random() < self.options.goal_bias:
            other = int(rng.integers(m - 1))
            other += other >= tree
            return np.array(forest.positions[forest.roots[other]])
        return low + rng.random(len(low)) * (high - low)

    def _iterate(
        self,
        tree: int,
        rng: np.random.Generator,
        low: FloatArray,
        high: FloatArray,
        sampler: Callable[[int], FloatArray | None] | None = None,
    ) -> None:
        """One iteration of Alg. 1 (lines 7-25) for ``tree``; ``sampler(tree)`` may replace
        line 7's sample (None from it: the usual sample), as the re-growth after a repair does."""
        ctx = self.context
        assert ctx is not None
        forest, step = ctx.forest, ctx.step
        q_rand = sampler(tree) if sampler is not None else None
        if q_rand is None:
            q_rand = self._sample(tree, rng, low, high)
        near_slot, dist = forest.nearest(tree, q_rand)  # line 8
        if near_slot < 0 or dist <= 1e-12:
            return
        q_near = forest.positions[near_slot]
        q_new = q_near + (q_rand - q_near) * (step / dist) if dist > step else q_rand.copy()  # line 9
        c_new = float(ctx.cost.states(q_new[None])[0])
        moved = min(dist, step)
        # line 10; the re-growth after a repair skips it: a cut pair has no path at all, and the
        # detour skirts the new obstacle, where the clearance cost rises (the test applies again
        # once planning continues)
        if not ctx.regrowing and not ctx.transition(
            tree, float(forest.state_costs[near_slot]), c_new, moved, float(rng.random())
        ):
            return
        # connectTrees (lines 20-25): every other tree whose nearest node is within range
        targets, forced = [tree], [near_slot]
        for other in range(forest.tree_count):
            if other == tree or other in ctx.blocked:
                continue
            slot, d_other = forest.nearest(other, q_new)
            if slot >= 0 and d_other <= step:
                targets.append(other)
                forced.append(slot)
        added = insert_state(ctx, q_new, c_new, targets, forced)
        mine = added.get(tree)
        if mine is None:
            return
        for other, slot in added.items():
            if other != tree:
                ctx.connections.add(tree, mine, other, slot)  # lines 22-23

    def parent_candidates(self, q_new: FloatArray, targets: list[int], forced: list[int]) -> Candidates:
        """Lines 11-13 for ``q_new`` in each tree of ``targets`` (see :func:`planners.insertion.parent_candidates`)."""
        if self.context is None:
            raise InvalidInputError("parent_candidates: the planner has no trees yet (call solve first)")
        return parent_candidates(self.context, np.asarray(q_new, dtype=np.float64), targets, forced)

    # ------------------------------------------------------------------ results

    def _pair_tree_paths(self) -> dict[tuple[int, int], tuple[float, Callable[[], FloatArray]]]:
        """(i < j) -> (tree cost, a function giving the states) of each connected pair's best path."""
        ctx = self.context
        assert ctx is not None
        if self.options.graph_paths:
            return graph_paths(ctx.forest, ctx.connections, ctx.virtual)
        return direct_paths(ctx.forest, ctx.connections, ctx.virtual)[1]

    def pair_tree_path(self, i: int, j: int) -> FloatArray | None:
        """The tree path (before shortcutting) of the best direct connection between landmarks i and j."""
        ctx = self.context
        assert ctx is not None
        _, best = ctx.connections.best_direct(ctx.forest.costs, ctx.forest.tree_count)
        conn = best.get((min(i, j), max(i, j)))
        if conn is None:
            return None
        path = tree_pair_path(ctx.forest, *conn)
        return path if i < j else np.ascontiguousarray(path[::-1])

    def tree_pair_paths(self) -> dict[tuple[int, int], tuple[float, FloatArray]]:
        """(i < j) -> (tree cost, states) of every connected pair's best path now, before
        shortcutting (read-only: the search and its generator are not touched; for snapshots)."""
        if self.context is None:
            return {}
        return {pair: (cost, make()) for pair, (cost, make) in self._pair_tree_paths().items()}

    def _assembly_options(self) -> AssemblyOptions:
        o = self.options
        return AssemblyOptions(o.shortcut, o.shortcut_random_rounds, o.refine_rounds, self._step, self.seed)

    def result(self) -> MultiGoalResult:
        """The current best paths and costs (shortcut, Alg. 1 line 28); anytime-monotone within a world."""
        if self._result_cache is not None:
            return self._result_cache
        ctx = self.context
        m = len(self.landmarks)
        tree_paths = self._pair_tree_paths() if ctx is not None else {}
        direct = ctx.connections.direct_matrix(m) if ctx is not None else np.zeros((m, m), dtype=bool)
        self._result_cache = self._assembler.assemble(
            self.landmarks,
            tree_paths,
            self._cost.segments,
            self._edges_valid,
            self._assembly_options(),
            direct,
            nodes=ctx.forest.node_count if ctx is not None else 0,
            iterations=self.iterations,
            time_s=self.solve_time_s,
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
