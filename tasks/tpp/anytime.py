"""Anytime task planning (thesis 5.3.2, Fig. 5.2, Eq. 5.1).

While the robot executes, the motion layer keeps expanding its trees; after every slice of
expansion the task layer looks at the cost matrix and re-plans the remaining tasks when some
path cost fell below ``eta_a`` times its cost at the previous task query (Eq. 5.1,
``C_u = eta_a * c_p(sigma_ij)_prev``; a newly connected pair counts, its previous cost being
inf).  The plan is replaced only when the new one is no worse than the current plan evaluated
on the new costs, so the remaining plan's cost never increases (the costs of Multi-T-RRT*'s
result only decrease, and a stochastic engine may return a worse order) - unless the new plan
covers tasks the current one had to leave out (not yet connected, e.g. after a global re-plan
cut short so that the robot does not wait): covering more tasks comes first.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ompl_ext.multigoal import MultiGoalResult
from robots.errors import InvalidInputError
from tasks.tpp.base_planner import move_paths, plan_tour
from tasks.tpp.engines import ENGINES
from tasks.tpp.motion import MotionLayer
from tasks.tpp.problem import FloatArray, TourPlan, tour_cost

logger = logging.getLogger(__name__)

__all__ = ["AnytimeOptions", "AnytimeRecord", "AnytimeTaskPlanner", "replan_triggered"]


@dataclass(frozen=True)
class AnytimeOptions:
    """Anytime planning parameters."""

    eta_a: float = 0.95
    """Anytime bound constant of Eq. 5.1 (0 < eta_a <= 1; thesis run: 0.95)."""
    engine: str = "auto"
    """Task-planning engine (see :mod:`tasks.tpp.engines`)."""
    task_time_s: float = 1.0
    """Time limit of one task query (s; the thesis gave LPG-td 0.5 s)."""
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0.0 < self.eta_a <= 1.0:
            raise InvalidInputError(f"eta_a: expected a number in (0, 1], got {self.eta_a}")
        if self.engine not in ENGINES:
            from robots.errors import UnknownNameError

            raise UnknownNameError("task-planning engine", self.engine, list(ENGINES))
        if not self.task_time_s > 0:
            raise InvalidInputError(f"task_time_s: expected a time > 0 s, got {self.task_time_s}")


@dataclass(frozen=True)
class AnytimeRecord:
    """One point of the plan-cost-over-time curve (thesis Fig. 5.9)."""

    time_s: float
    cost: float
    replans: int
    nodes: int


def replan_triggered(costs: FloatArray, reference: FloatArray, nodes: list[int], eta_a: float) -> bool:
    """Eq. 5.1 over the pairs among ``nodes``: some cost < eta_a x its cost at the last query."""
    idx = np.asarray(nodes, dtype=np.intp)
    now = costs[np.ix_(idx, idx)]
    before = reference[np.ix_(idx, idx)]
    off = ~np.eye(len(idx), dtype=bool)
    finite_now = np.isfinite(now) & off
    newly = finite_now & ~np.isfinite(before)
    better = finite_now & np.isfinite(before) & (now < eta_a * before)
    return bool(np.any(newly) or np.any(better))


@dataclass
class AnytimeTaskPlanner:
    """The current best plan for the remaining tasks, kept up to date while the trees improve."""

    motion: MotionLayer
    options: AnytimeOptions = field(default_factory=AnytimeOptions)
    base: int = 0
    tasks: list[int] | None = None
    """Landmarks still to visit (None: every landmark but the base and the start)."""
    start: int = -1
    """Where the robot is (or will be when the remaining plan starts); -1: the base."""
    plan: TourPlan = field(default_factory=lambda: TourPlan("NO_PLAN"))
    replans: int = 0
    """Task queries triggered by Eq. 5.1 (not counting the initial one and explicit queries)."""
    history: list[AnytimeRecord] = field(default_factory=list)
    task_time_total_s: float = 0.0
    _reference: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    _clock: float = field(default_factory=time.perf_counter)

    def query(self, result: MultiGoalResult | None = None) -> TourPlan:
        """A task query now (initial plan, a task completed, a global re-plan)."""
        result = result if result is not None else self.motion.result()
        start = self.base if self.start < 0 else self.start
        if self.tasks is None:
            self.tasks = [k for k in range(result.landmark_count) if k not in (self.base, start)]
        plan = plan_tour(
            result, self.base, self.tasks, (), start, self.options.engine, self.options.task_time_s, self.options.seed
        )
        self.task_time_total_s += plan.time_s
        self.plan = plan
        self._reference = np.array(result.cost_matrix, copy=True)
        self._record(result)
        return plan

    def _nodes(self) -> list[int]:
        start = self.base if self.start < 0 else self.start
        return sorted({start, self.base, *(self.tasks or [])})

    def _record(self, result: MultiGoalResult) -> None:
        self.history.append(
            AnytimeRecord(time.perf_counter() - self._clock, self.plan.cost, self.replans, result.nodes)
        )

    def improve(self, seconds: float) -> bool:
        """Expand the trees for ``seconds``, then re-plan if Eq. 5.1 holds; True when the plan changed."""
        result = self.motion.improve(seconds)
        costs = np.asarray(result.cost_matrix)
        changed = False
        if self._reference.shape != costs.shape:
            self.query(result)
            return True
        if replan_triggered(costs, self._reference, self._nodes(), self.options.eta_a):
            self.replans += 1
            current = tour_cost(costs, self.plan.order) if self.plan.solved else math.inf
            start = self.base if self.start < 0 else self.start
            candidate = plan_tour(
                result,
                self.base,
                self.tasks,
                (),
                start,
                self.options.engine,
                self.options.task_time_s,
                self.options.seed + self.replans,
            )
            self.task_time_total_s += candidate.time_s
            self._reference = np.array(costs, copy=True)
            covers_more = candidate.solved and len(candidate.unreachable) < len(self.plan.unreachable)
            if candidate.solved and (covers_more or candidate.cost <= current * (1.0 + 1e-12)):
                changed = tuple(candidate.order) != tuple(self.plan.order)
                self.plan = candidate
            elif self.plan.solved:
                # keep the order; its moves now have cheaper paths
                self.plan = replace(self.plan, cost=current, paths=move_paths(result, self.plan))
        elif self.plan.solved:
            current = tour_cost(costs, self.plan.order)
            self.plan = replace(self.plan, cost=current, paths=move_paths(result, self.plan))
        self._record(result)
        return changed

    @property
    def pending(self) -> list[int]:
        """Tasks still to do that the current plan leaves out (no known path to them yet)."""
        order = set(self.plan.order) if self.plan.solved else set()
        return [t for t in (self.tasks or []) if t not in order]

    def visited(self, landmark: int) -> None:
        """The robot reached ``landmark``: it is the new start and no longer a task."""
        if self.tasks is not None and landmark in self.tasks:
            self.tasks.remove(landmark)
        self.start = landmark
        order = list(self.plan.order)
        if landmark in order:
            suffix = order[order.index(landmark) :]
            moves = list(itertools.pairwise(suffix))
            costs = np.asarray(self.motion.result().cost_matrix)
            self.plan = replace(
                self.plan,
                order=tuple(suffix),
                cost=tour_cost(costs, suffix),
                paths={m: self.plan.paths[m] for m in moves},
            )
