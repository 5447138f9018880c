"""The operations that make Multi-T-RRT* dynamic (thesis 5.4), as methods of the OMPL planner.

The functions below are methods of :class:`planners.multi_trrt_star.MultiTrrtStar` (assigned
in its class body: nanobind types take a single base, so no mixin class):

* :func:`repair`: every tree after the world changed (Algorithm 3 lines 1-5);
* :func:`local_path_correction`: Algorithm 2 for the pair being executed;
* :func:`global_replanning`: both of the above for Algorithm 3's motion layer;
* :func:`add_virtual_landmark` / :func:`remove_virtual_landmark`:
  the robot's configuration as a landmark (Algorithm 3 line 7), incrementally: one more tree,
  one more row and column of the cost matrix, nothing rebuilt.

Bad input (a region outside the bounds, a robot configuration in collision, an unknown
landmark, no trees yet) raises :class:`robots.errors.InvalidInputError`; an expected planning
failure (no path) is a status or an ``inf`` cost.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ompl_ext.spaces import space_bounds
from planners.insertion import SearchContext, insert_state
from planners.local_correction import PathCorrection, correct_path
from planners.regrowth import disconnected_pairs, regrow
from planners.repair import RepairReport, check_regions, repair_forest
from planners.shortcut import ShortcutOptions, shortcut_path
from robots.errors import InvalidInputError

if TYPE_CHECKING:
    from planners.multi_trrt_star import MultiTrrtStar

FloatArray = NDArray[np.float64]

logger = logging.getLogger(__name__)

__all__ = [
    "GlobalReplanning",
    "add_virtual_landmark",
    "global_replanning",
    "local_path_correction",
    "planner_statistics",
    "remove_virtual_landmark",
    "repair",
]


def _require_context(self: MultiTrrtStar, what: str) -> SearchContext:
    if self.context is None:
        raise InvalidInputError(f"{what}: the planner has no trees yet (call setup() and solve() first)")
    return self.context


def _check_state(self: MultiTrrtStar, state: ArrayLike, what: str) -> FloatArray:
    q = np.asarray(state, dtype=np.float64).reshape(-1)
    low, high = space_bounds(self.getSpaceInformation())
    if q.shape != low.shape or not np.all(np.isfinite(q)):
        raise InvalidInputError(f"{what}: expected {len(low)} finite coordinates, got {np.asarray(state).tolist()}")
    if np.any((q < low) | (q > high)):
        raise InvalidInputError(f"{what} {q.tolist()} is outside the bounds {low.tolist()}..{high.tolist()}")
    if not bool(self._states_valid(q[None])[0]):
        raise InvalidInputError(f"{what} {q.tolist()} is in collision")
    return q


def _check_landmark(self: MultiTrrtStar, index: int, what: str) -> int:
    m = len(self.landmarks)
    if not isinstance(index, (int, np.integer)) or not 0 <= int(index) < m:
        raise InvalidInputError(f"{what}: expected a landmark index in [0, {m}), got {index}")
    return int(index)


def _world_changed(self: MultiTrrtStar) -> list[tuple[int, int]]:
    self.world_version += 1
    self._pair_cache = None
    self._result_cache = None
    return self._assembler.world_changed(self._cost.segments, self._edges_valid)


def repair(self: MultiTrrtStar, regions: ArrayLike, regrow_time_s: float | None = None) -> RepairReport:
    """Repair every tree after the validity checker changed inside ``regions`` (Algorithm 3).

    ``regions``: float64 (k, 2, d) axis-aligned boxes [low, high] in state space (a single
    (2, d) box is accepted).  ``regrow_time_s``: budget (s) of the re-growth of the pairs the
    repair cut (None: the options' ``regrow_time_s``; 0: none, e.g. a caller with a deadline
    that re-grows the pairs it needs itself with :func:`planners.regrowth.regrow`).  Afterwards
    :meth:`result` holds the repaired cost matrix and paths (``inf`` / no path where the trees
    hold no valid one).  The budget and ``RepairReport.time_s`` count in the options'
    ``repair_clock`` (wall or this process's CPU time).
    """
    ctx = self._require_context("repair")
    low, high = space_bounds(self.getSpaceInformation())
    boxes = check_regions(regions, low, high)
    clock = self.options.repair_clock_fn()
    started = clock()
    self._bind_problem()
    ctx.cost = self._cost
    checks_before = self.edge_checks
    fixed = repair_forest(ctx, boxes)
    invalid_pairs = tuple(sorted(self._world_changed()))
    if self.options.max_nodes:
        ctx.best_pair_cost = self._pair_tree_costs()
    # re-growth: the pairs the rewire queue left without a path, within the options' budget
    grown = regrow(self, boxes, disconnected_pairs(self), regrow_time_s)
    report = RepairReport(
        invalidated_nodes=fixed.invalidated_nodes,
        invalidated_edges=fixed.invalidated_edges,
        orphans=fixed.orphans,
        reconnected_orphans=fixed.reconnected_orphans,
        removed_nodes=fixed.removed_nodes,
        dropped_connections=fixed.dropped_connections,
        invalid_pairs=invalid_pairs,
        cost_changed_edges=fixed.cost_changed_edges,
        checked_edges=self.edge_checks - checks_before,
        rewired_nodes=fixed.rewired_nodes,
        blocked_trees=fixed.blocked_trees,
        bridged_orphans=fixed.bridged_orphans,
        orphans_left=int(np.count_nonzero(ctx.forest.alive & ctx.forest.orphaned)),
        regrowth_pairs=grown.target_pairs,
        regrowth_reconnected=grown.reconnected_pairs,
        regrowth_iterations=grown.iterations,
        regrowth_time_s=grown.time_s,
        time_s=clock() - started,
    )
    logger.debug("%s: repair %s", self.getName(), report)
    return report


def local_path_correction(
    self: MultiTrrtStar,
    start_landmark: int,
    goal_landmark: int,
    robot_state: ArrayLike,
    regions: ArrayLike | None = None,
    old_path: ArrayLike | None = None,
    deadline_s: float | None = None,
    clock: Callable[[], float] | None = None,
) -> PathCorrection:
    """Algorithm 2: merge the pair's trees into one rooted at the goal, insert the robot, new path.

    ``regions`` (k, 2, d): boxes where the world changed since the trees were last repaired;
    the merged tree is repaired there (lines 5-7) while the planner's own trees stay as
    they are.  None: the trees are taken as valid for the current checker (e.g. right
    after :meth:`repair`).  ``old_path`` (N, d): the path being executed (default: the
    pair's current best path); its cost from the robot's configuration is ``old_cost``.
    ``deadline_s``: seconds (of ``clock``; e.g. ``time.process_time`` for CPU time) from now the
    whole correction stops at: local repair, bypass, the short growth of the merged tree and the
    final shortcut (:func:`planners.local_correction.correct_path`); None: no deadline (the
    growth's own ``correction_grow_time_s`` holds in any case).  ``clock``: the clock of the
    deadline, of that budget and of ``PathCorrection.time_s`` (None: the options' ``repair_clock``).
    """
    if clock is None:
        clock = self.options.repair_clock_fn()
    deadline = clock() + deadline_s if deadline_s is not None else float("inf")
    ctx = self._require_context("local_path_correction")
    i = self._check_landmark(start_landmark, "start_landmark")
    j = self._check_landmark(goal_landmark, "goal_landmark")
    if i == j:
        raise InvalidInputError(f"local_path_correction: expected two different landmarks, got {i} twice")
    q = self._check_state(robot_state, "robot configuration")
    low, high = space_bounds(self.getSpaceInformation())
    boxes = check_regions(regions, low, high) if regions is not None else None
    if old_path is None:
        previous = self._result_cache if self._result_cache is not None else self.result()
        old = previous.path(i, j)
    else:
        old = np.asarray(old_path, dtype=np.float64)
        if old.ndim != 2 or old.shape[1] != len(low):
            raise InvalidInputError(f"old_path: expected an array of shape (N, {len(low)}), got {old.shape}")

    def post(states: FloatArray) -> FloatArray:
        if not self.options.shortcut:
            return states
        # one triplet pass: correct_path repeats it up to its deadline
        return shortcut_path(states, self._cost.segments, self._edges_valid, ShortcutOptions(max_passes=1)).states

    return correct_path(ctx, i, j, q, old, boxes, post, (low, high), self.rng, deadline, clock)


def add_virtual_landmark(self: MultiTrrtStar, state: ArrayLike) -> int:
    """Insert ``state`` (the robot's configuration) as one more landmark; returns its index.

    One tree rooted at it; it is connected now to every tree whose neighbourhood holds a
    collision-free edge to it (the state becomes a leaf of that tree: no other pair's cost
    changes) and to more as planning continues (its tree expands like the others).  A
    virtual landmark ends paths but never carries another pair's path.
    """
    ctx = self._require_context("add_virtual_landmark")
    q = self._check_state(state, "virtual landmark")
    distance = np.linalg.norm(self.landmarks - q, axis=1)
    if np.any(distance <= 1e-9):
        k = int(np.argmin(distance))
        raise InvalidInputError(f"virtual landmark {q.tolist()} duplicates landmark {k}")
    forest = ctx.forest
    c = float(self._cost.states(q[None])[0])
    tree = forest.add_tree(q, c)
    ctx.transition.add_tree()
    ctx.transition.record_node(tree, c)
    ctx.virtual.add(tree)
    self.landmarks = np.vstack([self.landmarks, q[None]])
    targets, forced = [], []
    for other in range(forest.tree_count - 1):
        if other in ctx.blocked:
            continue
        slot, _ = forest.nearest(other, q)
        if slot >= 0:
            targets.append(other)
            forced.append(slot)
    if targets:
        added = insert_state(ctx, q, c, targets, forced, require_first=False, rewire=False)
        for other, slot in added.items():
            ctx.connections.add(tree, forest.roots[tree], other, slot)
    self._pair_cache = None
    self._result_cache = None
    return tree


def remove_virtual_landmark(self: MultiTrrtStar, index: int) -> None:
    """Remove a landmark added by :meth:`add_virtual_landmark` (later landmarks shift down by one)."""
    ctx = self._require_context("remove_virtual_landmark")
    index = self._check_landmark(index, "remove_virtual_landmark")
    if index not in ctx.virtual:
        raise InvalidInputError(
            f"remove_virtual_landmark: landmark {index} is not virtual (virtual: {sorted(ctx.virtual)})"
        )
    ctx.connections.remove_tree(index)
    ctx.forest.remove_tree(index)
    ctx.transition.remove_tree(index)

    def shift(values: set[int]) -> set[int]:
        return {v - 1 if v > index else v for v in values if v != index}

    ctx.virtual = shift(ctx.virtual)
    ctx.blocked = shift(ctx.blocked)
    self.landmarks = np.delete(self.landmarks, index, axis=0)
    self._assembler.forget_landmark(index)
    self._pair_cache = None
    self._result_cache = None


@dataclass(frozen=True)
class GlobalReplanning:
    """Result of :func:`global_replanning` (Algorithm 3, motion layer)."""

    repair: RepairReport
    robot_landmark: int
    """Index of the virtual landmark at the robot's configuration."""
    costs_from_robot: FloatArray
    """(m + 1,) cost from the robot to every landmark (inf where the trees hold no path)."""
    time_s: float


def global_replanning(self: MultiTrrtStar, regions: ArrayLike, robot_state: ArrayLike) -> GlobalReplanning:
    """Algorithm 3 (motion layer): repair every tree, then add the robot's configuration as a
    virtual landmark, giving the costs from the robot to every landmark (lines 1-7); ``time_s``
    in the options' ``repair_clock``."""
    clock = self.options.repair_clock_fn()
    started = clock()
    self._check_state(robot_state, "robot configuration")
    report = self.repair(regions)
    index = self.add_virtual_landmark(robot_state)
    costs = self.result().cost_matrix[index].copy()
    return GlobalReplanning(report, index, costs, clock() - started)


def planner_statistics(self: MultiTrrtStar) -> dict[str, Any]:
    """Counters of the dynamic operations (pruning per condition, world version)."""
    ctx = self.context
    if ctx is None:
        return {}
    return {
        "nodes": ctx.forest.node_count,
        "pruned": ctx.pruned,
        "pruned_by_condition": {"1": ctx.pruned_by[1], "2": ctx.pruned_by[2], "3": ctx.pruned_by[3]},
        "prune_rejected": ctx.prune_rejected,
        "world_version": self.world_version,
        "virtual_landmarks": sorted(ctx.virtual),
        "blocked_trees": sorted(ctx.blocked),
        "memory_bytes": self.memory_bytes(),
    }
