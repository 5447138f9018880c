"""The motion layer under DA-TPP: Multi-T-RRT* trees over the landmarks the robot must visit.

:class:`MotionLayer` is what the task layer needs (thesis Fig. 5.3b): all-pairs costs and paths
(:class:`~ompl_ext.multigoal.MultiGoalResult`, indexed by the world's landmark indices, plus one
virtual landmark for the robot after a global re-plan), anytime improvement, local path
correction to the current goal (Algorithm 2) and global re-planning with newly sensed obstacles
and the robot's position as a virtual landmark (Algorithm 3).  Two implementations:

* :class:`ScratchMotionLayer` answers every event with a NEW planner on the world as now known
  (the issue's baseline (a)): a single-pair T-RRT* for a local correction, a new Multi-T-RRT*
  over the remaining landmarks for a global re-plan;
* :class:`tasks.tpp.repairing.RepairingMotionLayer` keeps one Multi-T-RRT* and repairs it
  (the tree repair operations of thesis 5.4).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from ompl import base as ob

from ompl_ext.multigoal import MultiGoalResult, make_disc_problem
from robots.errors import InvalidInputError
from robots.world import Obstacle, World
from tasks.tpp.problem import FloatArray

logger = logging.getLogger(__name__)

__all__ = [
    "Correction",
    "MotionLayer",
    "MotionOptions",
    "ScratchMotionLayer",
    "coinciding_landmark",
    "known_world",
    "plan_all_pairs",
]


@dataclass(frozen=True)
class MotionOptions:
    """Budgets and parameters of the Multi-T-RRT* runs of a motion layer."""

    connect_time_s: float = 30.0
    """Time cap (s) of a (re-)plan: Multi-T-RRT* stops as soon as every pair is connected."""
    extra_time_s: float = 0.0
    """Improvement (s) after all pairs are connected, before the plan is used."""
    correction_time_s: float = 5.0
    """Time cap (s) of a local path correction."""
    max_nodes: int = 0
    """Tree pruning bound N_max (0: none; needs the pruning of the tree repair issue)."""
    range: float = 0.0
    """Multi-T-RRT* steering range (0: the planner's default, 1 % of the extent)."""

    def __post_init__(self) -> None:
        for name in ("connect_time_s", "correction_time_s"):
            if not getattr(self, name) > 0:
                raise InvalidInputError(f"MotionOptions.{name}: expected a time > 0 s, got {getattr(self, name)}")
        if self.extra_time_s < 0 or self.max_nodes < 0 or self.range < 0:
            raise InvalidInputError("MotionOptions: extra_time_s, max_nodes and range must be >= 0")


@dataclass(frozen=True)
class Correction:
    """Outcome of a local path correction (Algorithm 2) from the robot to its current goal."""

    status: str
    """``CORRECTED`` or ``FAILED`` (no collision-free path found within the budget)."""
    path: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    new_cost: float = math.inf
    old_cost: float = math.inf
    time_s: float = 0.0
    """CPU time (s) of the correction (``time.process_time``: what the robot's wait is charged from)."""
    message: str = ""
    """Why it failed, or how it was found (the planner's message)."""
    deadline_hit: str = ""
    """The step its deadline stopped (empty: it ran to its end; see
    :attr:`planners.local_correction.PathCorrection.deadline_hit`)."""


class MotionLayer(Protocol):
    """What the DA-TPP task layer asks of the motion planner (landmark indices of the world)."""

    def plan(self) -> MultiGoalResult:
        """Initial all-pairs planning over the world's landmarks (known obstacles only)."""
        ...

    def improve(self, seconds: float) -> MultiGoalResult:
        """Anytime expansion of the trees for ``seconds`` (thesis 5.3.2)."""
        ...

    def result(self) -> MultiGoalResult: ...

    def path_cost(self, states: FloatArray) -> float:
        """Eq. 4.1 cost of a path in the world as currently known."""
        ...

    def correct(
        self,
        robot_state: FloatArray,
        origin: int,
        goal: int,
        path: FloatArray,
        obstacles: Sequence[Obstacle],
        deadline_s: float | None = None,
    ) -> Correction:
        """Algorithm 2: a collision-free path from ``robot_state`` (on the move from landmark
        ``origin``) to landmark ``goal`` avoiding
        ``obstacles`` (sensed; forgotten afterwards unless :meth:`replan` makes them permanent).
        ``path`` is the remaining current path (its cost is ``old_cost``).  ``deadline_s``:
        CPU seconds the whole correction may take (the robot drives on its free prefix and then
        waits meanwhile; None: the layer's own budget)."""
        ...

    def prepare_replan(self, obstacles: Sequence[Obstacle]) -> None:
        """Algorithm 3 lines 1-5 ahead of :meth:`replan`: make ``obstacles`` permanent and repair
        the trees, before the robot's virtual landmark is chosen (the robot drives meanwhile, so
        the landmark is placed knowing how long this took)."""
        ...

    def replan(
        self,
        robot_state: FloatArray,
        obstacles: Sequence[Obstacle],
        remaining: Sequence[int],
        deadline_s: float | None = None,
    ) -> int:
        """Algorithm 3: make ``obstacles`` permanent, repair or re-plan every path needed for the
        ``remaining`` landmarks (tasks and base), add the robot as a virtual landmark; returns its index.

        ``deadline_s``: wall-clock seconds the caller can wait; past it the layer may return as
        soon as the robot's landmark has a path to at least one of ``remaining`` but the last (the
        base, where the tour ends; the base itself when it is the only one); the others are
        connected later by :meth:`improve`.  None: until every needed pair is connected (capped)."""
        ...

    def finish_visit(self, landmark: int) -> None:
        """The robot reached ``landmark`` (a virtual landmark may be dropped)."""
        ...


def known_world(world: World, sensed: Sequence[Obstacle] = ()) -> World:
    """``world`` with its known obstacles plus ``sensed`` ones (made not hidden); hidden ones dropped."""
    extra = tuple(replace(o, hidden=False) for o in sensed)
    return replace(world, obstacles=tuple(world.known_obstacles) + extra)


def coinciding_landmark(landmarks: FloatArray, state: FloatArray, candidates: Sequence[int]) -> int | None:
    """The landmark among ``candidates`` at ``state`` (within 1e-9), if any."""
    for k in candidates:
        if float(np.linalg.norm(np.asarray(landmarks[k]) - np.asarray(state))) <= 1e-9:
            return int(k)
    return None


def _expand(result: MultiGoalResult, ids: Sequence[int], size: int, landmarks: FloatArray) -> MultiGoalResult:
    """A result over ``ids`` (landmark k of ``result`` is global landmark ids[k]) in global indices."""
    matrix = np.full((size, size), math.inf)
    np.fill_diagonal(matrix, 0.0)
    index = np.asarray(ids, dtype=np.intp)
    matrix[np.ix_(index, index)] = result.cost_matrix
    paths = {(ids[i], ids[j]): states for (i, j), states in result.paths.items()}
    return replace(result, landmarks=landmarks.copy(), cost_matrix=matrix, paths=paths, tree_costs=None)


def plan_all_pairs(
    world: World,
    landmarks: FloatArray,
    seed: int,
    options: MotionOptions,
    planner_name: str = "multi-trrt-star",
) -> tuple[Any, Any, MultiGoalResult]:
    """A new Multi-T-RRT* over ``landmarks`` in ``world`` (known obstacles): (problem, planner, result)."""
    from planners.registry import allocate_planner

    problem = make_disc_problem(world, landmarks=landmarks)
    planner = allocate_planner(planner_name, problem.si, seed)
    if options.range > 0:
        planner.set_param("range", options.range)
    if options.max_nodes:
        planner.set_param("max_nodes", options.max_nodes)
    planner.set_param("stop_when_connected", len(landmarks) > 1)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    planner.solve(ob.timedPlannerTerminationCondition(options.connect_time_s))
    if options.extra_time_s > 0:
        planner.set_param("stop_when_connected", False)
        planner.solve(ob.timedPlannerTerminationCondition(options.extra_time_s))
    planner.set_param("stop_when_connected", False)
    result = planner.result()
    if result.landmark_count != len(landmarks):
        raise InvalidInputError(f"Multi-T-RRT* rejected the landmarks: {planner.last_message}")
    return problem, planner, result


class ScratchMotionLayer:
    """Every event answered by new planners on the world as now known (baseline (a))."""

    def __init__(self, world: World, seed: int = 0, options: MotionOptions | None = None) -> None:
        self.world = world
        self.seed = seed
        self.options = options or MotionOptions()
        self.sensed: list[Obstacle] = []
        self.landmarks = np.asarray(world.landmarks, dtype=np.float64)
        self._problem: Any = None
        self._planner: Any = None
        self._ids: list[int] = list(range(len(self.landmarks)))
        self._result: MultiGoalResult | None = None
        self._calls = 0

    def _next_seed(self) -> int:
        self._calls += 1
        return self.seed + 7919 * self._calls

    def plan(self) -> MultiGoalResult:
        self._ids = list(range(len(self.world.landmarks)))
        self.landmarks = np.asarray(self.world.landmarks, dtype=np.float64)
        self._problem, self._planner, result = plan_all_pairs(
            known_world(self.world, self.sensed), self.landmarks, self._next_seed(), self.options
        )
        self._result = result
        return result

    def improve(self, seconds: float) -> MultiGoalResult:
        if self._planner is None:
            raise InvalidInputError("improve: call plan() first")
        if seconds > 0:
            self._planner.solve(ob.timedPlannerTerminationCondition(seconds))
        self._result = _expand(self._planner.result(), self._ids, len(self.landmarks), self.landmarks)
        return self._result

    def set_max_nodes(self, max_nodes: int) -> None:
        """Cap the current planner's nodes over all trees from now on (tree pruning, thesis
        5.4.3): the anytime phase prunes at N_max while the initial plan was made without it."""
        if self._planner is None:
            raise InvalidInputError("set_max_nodes: call plan() first")
        if max_nodes < 0:
            raise InvalidInputError(f"set_max_nodes: expected max_nodes >= 0, got {max_nodes}")
        self._planner.set_param("max_nodes", int(max_nodes))

    def result(self) -> MultiGoalResult:
        if self._result is None:
            raise InvalidInputError("result: call plan() first")
        return self._result

    def path_cost(self, states: FloatArray) -> float:
        if self._problem is None or len(states) < 2:
            return 0.0
        return float(self._problem.objective.path_cost(states))

    @property
    def nodes(self) -> int:
        return int(self._planner.result().nodes) if self._planner is not None else 0

    def correct(
        self,
        robot_state: FloatArray,
        origin: int,
        goal: int,
        path: FloatArray,
        obstacles: Sequence[Obstacle],
        deadline_s: float | None = None,
    ) -> Correction:
        # ``deadline_s`` is not used: a new T-RRT* (the scratch layer) needs its whole budget
        del deadline_s
        started = time.process_time()
        old_cost = self.path_cost(path)
        world = known_world(self.world, [*self.sensed, *obstacles])
        pair = np.vstack([np.asarray(robot_state, dtype=np.float64)[None], self.landmarks[goal][None]])
        opts = replace(self.options, connect_time_s=self.options.correction_time_s, extra_time_s=0.0, max_nodes=0)
        problem, _planner, result = plan_all_pairs(world, pair, self._next_seed(), opts, "trrt-star")
        states = result.path(0, 1)
        elapsed = time.process_time() - started
        if states is None:
            return Correction("FAILED", old_cost=old_cost, time_s=elapsed)
        return Correction("CORRECTED", states, float(problem.objective.path_cost(states)), old_cost, elapsed)

    def prepare_replan(self, obstacles: Sequence[Obstacle]) -> None:
        self.sensed.extend(o for o in obstacles if all(o.name != k.name for k in self.sensed))

    def replan(
        self,
        robot_state: FloatArray,
        obstacles: Sequence[Obstacle],
        remaining: Sequence[int],
        deadline_s: float | None = None,
    ) -> int:
        # ``deadline_s`` is not used: re-planning from scratch (baseline (a) of the benchmark) is a
        # new Multi-T-RRT* that has nothing to offer until it has connected its landmarks
        del deadline_s
        self.prepare_replan(obstacles)
        m = len(self.world.landmarks)
        virtual = coinciding_landmark(self.world.landmarks, robot_state, remaining)
        if virtual is not None:  # the robot stands on a landmark (the base, before leaving): no virtual one
            self.landmarks = np.asarray(self.world.landmarks, dtype=np.float64)
            self._ids = sorted(set(remaining) | {virtual})
            self._problem, self._planner, result = plan_all_pairs(
                known_world(self.world, self.sensed), self.landmarks[self._ids], self._next_seed(), self.options
            )
            self._result = _expand(result, self._ids, len(self.landmarks), self.landmarks)
            return virtual
        virtual = m
        self.landmarks = np.vstack([np.asarray(self.world.landmarks, dtype=np.float64), np.asarray(robot_state)[None]])
        self._ids = [virtual, *sorted(set(remaining))]
        marks = self.landmarks[self._ids]
        self._problem, self._planner, result = plan_all_pairs(
            known_world(self.world, self.sensed), marks, self._next_seed(), self.options
        )
        self._result = _expand(result, self._ids, len(self.landmarks), self.landmarks)
        return virtual

    def finish_visit(self, landmark: int) -> None:
        return None
