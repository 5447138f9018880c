"""The repairing motion layer: one Multi-T-RRT* kept for the whole tour (thesis 5.4, Algorithms 2-3).

It calls the tree pruning and repair operations of the tree repair issue on the planner object:
``repair(regions)`` after obstacles were added to the checker (``DiscRobotChecker.add_obstacles``),
``local_path_correction(start_landmark, goal_landmark, robot_state)``,
``add_virtual_landmark(state)`` / ``remove_virtual_landmark(index)`` and pruning through the
``max_nodes`` parameter.  They are detected on the planner; a planner without them raises
:class:`MotionLayerUnavailableError` (no silent substitute: ``make_motion_layer("auto", ...)``
picks the re-planning-from-scratch layer instead and says so in its second return value).

Deviation from the thesis, on purpose: a sensed obstacle stays in the planner's checker after a
local correction that did not lead to a global re-plan (the checker has no removal); the local
correction repairs only the pair's merged tree inside the obstacle's region, and the trees
themselves are repaired (``repair``) before the next anytime expansion or global re-plan.

Re-growth (:mod:`planners.regrowth`) is not part of the repair here: the pairs a repair cut (and
the virtual landmark's pairs) are re-grown by the layer itself, only among the landmarks the
tour still needs, within the re-plan's deadline, and what is left of the budget
(``regrow_time_s`` per repair) in the slices of :meth:`RepairingMotionLayer.improve` while the
robot drives; then plain expansion (Alg. 1) goes on.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from ompl import base as ob

from ompl_ext.multigoal import MultiGoalResult
from planners.regrowth import RegrowthReport, disconnected_pairs, regrow, tree_pair_costs
from robots.errors import OmplTampError, UnknownNameError
from robots.world import Box, Obstacle, World
from tasks.tpp.motion import (
    Correction,
    MotionOptions,
    ScratchMotionLayer,
    coinciding_landmark,
    known_world,
    plan_all_pairs,
)
from tasks.tpp.problem import FloatArray

logger = logging.getLogger(__name__)

__all__ = [
    "REPAIR_OPERATIONS",
    "MotionLayerUnavailableError",
    "RepairingMotionLayer",
    "make_motion_layer",
    "repair_available",
]

REPAIR_OPERATIONS = ("repair", "local_path_correction", "add_virtual_landmark", "remove_virtual_landmark")


class MotionLayerUnavailableError(OmplTampError):
    """The requested motion layer needs planner operations this installation does not have."""


def repair_available() -> tuple[bool, list[str]]:
    """Whether Multi-T-RRT* has the tree repair operations, and the missing ones."""
    from planners.multi_trrt_star import MultiTrrtStar

    missing = [name for name in REPAIR_OPERATIONS if not callable(getattr(MultiTrrtStar, name, None))]
    return not missing, missing


def obstacle_regions(obstacles: Sequence[Obstacle], margin: float) -> FloatArray:
    """Axis-aligned boxes (k, 2, 2) around each obstacle's footprint, grown by ``margin``."""
    boxes = []
    for o in obstacles:
        centre = o.pose[:2, 3]
        shape = o.shape
        if isinstance(shape, Box):
            corners = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * np.asarray(shape.half_extents[:2])
            pts = corners @ o.pose[:2, :2].T + centre
            low, high = pts.min(axis=0), pts.max(axis=0)
        elif hasattr(shape, "radius"):
            r = float(shape.radius)  # type: ignore[union-attr]
            low, high = centre - r, centre + r
        else:
            pts = np.asarray(shape.vertices) @ o.pose[:2, :2].T + centre  # type: ignore[union-attr]
            low, high = pts.min(axis=0), pts.max(axis=0)
        boxes.append([low - margin, high + margin])
    return np.asarray(boxes, dtype=np.float64).reshape(len(boxes), 2, 2)


class RepairingMotionLayer:
    """DA-TPP's motion layer proper: repair, local correction and virtual landmarks on one planner."""

    def __init__(self, world: World, seed: int = 0, options: MotionOptions | None = None) -> None:
        ok, missing = repair_available()
        if not ok:
            raise MotionLayerUnavailableError(
                "motion layer 'repair': Multi-T-RRT* lacks the tree repair operations "
                f"{', '.join(missing)} (the tree pruning and repair issue); use the 'scratch' motion layer"
            )
        self.world = world
        self.seed = seed
        self.options = options or MotionOptions()
        self.landmarks = np.asarray(world.landmarks, dtype=np.float64)
        self._problem: Any = None
        self._planner: Any = None
        self._virtual: int | None = None
        self._unrepaired: list[Obstacle] = []
        self.repair_reports: list[Any] = []
        self.regrowth_reports: list[RegrowthReport] = []
        self._focus: set[int] | None = None
        """Landmarks the tour still needs (None: all): re-growth targets only pairs among them."""
        self._regrow_regions: FloatArray | None = None
        """Boxes of the repairs whose cut pairs are still being re-grown (None: nothing to re-grow)."""
        self._regrow_left_s = 0.0
        self._prepared_s = 0.0
        self.replan_phases: list[dict[str, Any]] = []
        """Where the CPU time (``time.process_time``, like every duration and deadline of this
        layer: the machine may be shared) of every :meth:`replan` went (s): ``repair``, ``virtual_landmark``,
        ``growth`` (re-growth and expansion slices), ``checks`` (connectivity between slices), and
        how it ended (``all_connected``, ``deadline_s``)."""

    def plan(self) -> MultiGoalResult:
        self._problem, self._planner, result = plan_all_pairs(
            known_world(self.world), self.landmarks, self.seed, self.options
        )
        return result

    def improve(self, seconds: float) -> MultiGoalResult:
        started = time.process_time()
        self._repair_pending()  # obstacles kept after a local correction: repair before growing on
        self._expand(seconds - (time.process_time() - started))
        return self.result()

    def _expand(self, seconds: float) -> None:
        """Grow the trees for ``seconds``: re-growth of the cut pairs while they and its budget
        last, else Algorithm 1 on every tree."""
        if seconds <= 0:
            return
        pairs = self._cut_pairs()
        if pairs and self._regrow_regions is not None:
            budget = min(seconds, self._regrow_left_s)
            report = regrow(self._planner, self._regrow_regions, pairs, budget)
            self.regrowth_reports.append(report)
            self._regrow_left_s -= report.time_s
            if len(report.reconnected_pairs) == len(pairs) or self._regrow_left_s <= 0:
                self._regrow_regions = None  # all reconnected, or the budget spent: plain growth on
            seconds -= report.time_s
        if seconds > 1e-4:
            self._planner.solve(ob.timedPlannerTerminationCondition(seconds))

    def _cut_pairs(self) -> list[tuple[int, int]]:
        """Pairs without a path among the landmarks the tour needs (none when no re-growth is due)."""
        if self._regrow_regions is None or self._regrow_left_s <= 0:
            return []
        focus = self._focus
        pairs = disconnected_pairs(self._planner)
        return [p for p in pairs if focus is None or (p[0] in focus and p[1] in focus)]

    def _regions(self) -> FloatArray:
        return obstacle_regions(self._unrepaired, float(self.world.robot_radius) + 1e-6)

    def _repair_pending(self) -> None:
        """Repair the trees for the obstacles added since the last repair; the pairs it cut are
        re-grown later (:meth:`_expand`), within ``regrow_time_s`` per repair."""
        if self._unrepaired:
            regions = self._regions()
            self.repair_reports.append(self._planner.repair(regions, regrow_time_s=0.0))
            self._unrepaired = []
            old = self._regrow_regions
            self._regrow_regions = regions if old is None else np.concatenate([old, regions])
            self._regrow_left_s = float(self._planner.options.regrow_time_s)

    def result(self) -> MultiGoalResult:
        result: MultiGoalResult = self._planner.result()
        return result

    @property
    def nodes(self) -> int:
        return int(self._planner.result().nodes)

    def path_cost(self, states: FloatArray) -> float:
        return float(self._problem.objective.path_cost(states)) if len(states) > 1 else 0.0

    def _add(self, obstacles: Sequence[Obstacle]) -> None:
        fresh = [o for o in obstacles if all(o.name != k.name for k in self._problem.checker.obstacles)]
        if fresh:
            self._problem.checker.add_obstacles(fresh)
            self._unrepaired.extend(fresh)

    def correct(
        self,
        robot_state: FloatArray,
        origin: int,
        goal: int,
        path: FloatArray,
        obstacles: Sequence[Obstacle],
        deadline_s: float | None = None,
    ) -> Correction:
        clock = time.process_time  # the deadline is CPU time (the machine may be shared)
        started = clock()
        old_cost = self.path_cost(path)  # in the world before the new obstacles (their clearance cost)
        self._add(obstacles)
        # Algorithm 2 on the pair's merged tree, repaired inside the new obstacles' regions only;
        # the whole correction (repair, bypass, growth, shortcut) stops at the deadline
        left = None if deadline_s is None else deadline_s - (clock() - started)
        fix = self._planner.local_path_correction(
            origin,
            goal,
            np.asarray(robot_state, dtype=np.float64),
            regions=self._regions(),
            old_path=path,
            deadline_s=left,
            clock=clock,
        )
        elapsed = clock() - started
        states = np.asarray(fix.path, dtype=np.float64)
        if fix.status != "EXACT_SOLUTION" or len(states) < 2:
            return Correction(
                "FAILED", old_cost=old_cost, time_s=elapsed, message=fix.message, deadline_hit=fix.deadline_hit
            )
        return Correction("CORRECTED", states, float(fix.new_cost), old_cost, elapsed, fix.message, fix.deadline_hit)

    def prepare_replan(self, obstacles: Sequence[Obstacle]) -> None:
        started = time.process_time()
        self._add(obstacles)
        self._repair_pending()  # Algorithm 3 lines 1-5 (re-growth in replan, for the needed pairs only)
        self._prepared_s += time.process_time() - started

    def replan(
        self,
        robot_state: FloatArray,
        obstacles: Sequence[Obstacle],
        remaining: Sequence[int],
        deadline_s: float | None = None,
    ) -> int:
        started = time.process_time()
        soon = math.inf if deadline_s is None else started + max(0.0, deadline_s)
        self._add(obstacles)
        self._repair_pending()  # Algorithm 3 lines 1-5 (re-growth below, for the needed pairs only)
        repaired = time.process_time()
        # the robot may stand on any landmark of the trees (visited ones too): then no virtual one
        standing = coinciding_landmark(
            self.landmarks, robot_state, [k for k in range(len(self.landmarks)) if k != self._virtual]
        )
        if self._virtual is not None:
            self._planner.remove_virtual_landmark(self._virtual)
            self._virtual = None
        if standing is None:  # else the robot stands on a landmark (the base, before leaving)
            self._virtual = int(self._planner.add_virtual_landmark(np.asarray(robot_state, dtype=np.float64)))
        self.landmarks = np.asarray(self._planner.landmarks, dtype=np.float64)
        phases: dict[str, Any] = {
            "deadline_s": deadline_s,
            "repair": repaired - started + self._prepared_s,
            "virtual_landmark": time.process_time() - repaired,
            "growth": 0.0,
            "checks": 0.0,
        }
        # connect the virtual landmark (and whatever the repair disconnected) to the landmarks the
        # task query needs: expand in slices until every pair among them has a path (or the cap);
        # past the caller's deadline, as soon as the robot has somewhere to go (a path to one of
        # them): the rest is connected by the anytime expansion while the robot drives
        start = standing if standing is not None else int(self._virtual)  # type: ignore[arg-type]
        needed = np.asarray(sorted({start, *remaining}), dtype=np.intp)
        self._focus = {int(k) for k in needed}
        if self._regrow_regions is None and self._virtual is not None:
            # the virtual landmark's pairs are re-grown like cut ones (near the new obstacles)
            self._regrow_regions = obstacle_regions(obstacles, float(self.world.robot_radius) + 1e-6)
            self._regrow_left_s = float(self._planner.options.regrow_time_s)
        # "somewhere to go": a remaining task (the last of ``remaining`` is the base, where the
        # tour ends: going home first would only mean coming back), or the base when none is left
        goals = [int(k) for k in (remaining[:-1] if len(remaining) > 1 else remaining) if k != start]
        others = np.isin(needed, goals)
        cap = time.process_time() + self.options.connect_time_s
        connected = False
        while (now := time.process_time()) < cap:
            costs = tree_pair_costs(self._planner)[np.ix_(needed, needed)]
            phases["checks"] += time.process_time() - now
            if np.all(np.isfinite(costs)):
                connected = True
                break
            row = costs[needed.searchsorted(start)]
            if now >= soon and np.any(np.isfinite(row[others])):
                logger.info(
                    "replan: deadline reached with %d of %d needed pairs connected; the rest while driving",
                    int(np.count_nonzero(np.isfinite(costs))),
                    costs.size,
                )
                break
            # up to the deadline exactly; past it (nowhere to go yet) in slices of 0.05 s
            grow_started = time.process_time()
            self._expand(min(0.25, cap - now, soon - now if soon - now > 1e-3 else 0.05))
            phases["growth"] += time.process_time() - grow_started
        phases["all_connected"] = connected
        phases["total"] = time.process_time() - started + self._prepared_s
        self._prepared_s = 0.0
        self.replan_phases.append(phases)
        return start

    def finish_visit(self, landmark: int) -> None:
        return None


def make_motion_layer(kind: str, world: World, seed: int, options: MotionOptions) -> tuple[Any, str]:
    """``repair``, ``scratch`` or ``auto`` (repair when available); returns (layer, the name used)."""
    if kind == "repair" or (kind == "auto" and repair_available()[0]):
        return RepairingMotionLayer(world, seed, options), "repair"
    if kind in ("scratch", "auto"):
        if kind == "auto":
            logger.warning("tree repair operations not available: re-planning from scratch (recorded as 'scratch')")
        return ScratchMotionLayer(world, seed, options), "scratch"
    raise UnknownNameError("motion layer", kind, ["auto", "repair", "scratch"])
