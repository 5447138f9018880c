"""Anytime task planning (Eq. 5.1) on a scripted sequence of improving cost matrices."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ompl_ext.multigoal import MultiGoalResult
from robots.errors import InvalidInputError
from tasks.tpp.anytime import AnytimeOptions, AnytimeTaskPlanner, replan_triggered
from tasks.tpp.problem import tour_cost


class _ScriptedMotion:
    """Each improve() lowers a few random pair costs (as Multi-T-RRT*'s anytime result does)."""

    def __init__(self, m: int, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        self.marks = self.rng.random((m, 2)) * 100
        self.costs = np.linalg.norm(self.marks[:, None] - self.marks[None], axis=2) * 1.5
        self.decreases = 0

    def result(self) -> MultiGoalResult:
        m = len(self.marks)
        paths = {(i, j): np.vstack([self.marks[i], self.marks[j]]) for i in range(m) for j in range(m) if i != j}
        return MultiGoalResult(self.marks, self.costs.copy(), paths, "EXACT_SOLUTION")

    def improve(self, seconds: float) -> MultiGoalResult:
        if self.rng.random() < 0.7:
            i, j = self.rng.choice(len(self.marks), 2, replace=False)
            self.costs[i, j] = self.costs[j, i] = self.costs[i, j] * self.rng.uniform(0.9, 0.999)
            self.decreases += 1
        return self.result()


@pytest.mark.parametrize("engine", ["auto", "lkh"])
def test_anytime_never_makes_the_remaining_plan_worse(engine: str) -> None:
    motion = _ScriptedMotion(8, 1)
    planner = AnytimeTaskPlanner(motion, AnytimeOptions(eta_a=0.97, engine=engine))  # type: ignore[arg-type]
    planner.query()
    costs = [planner.plan.cost]
    for step in range(40):
        planner.improve(0.0)
        costs.append(planner.plan.cost)
        assert planner.plan.cost == pytest.approx(tour_cost(motion.costs, planner.plan.order))
        if step == 20:  # the robot reaches its next landmark
            planner.visited(planner.plan.order[1])
            costs.append(planner.plan.cost)
            assert planner.plan.order[0] == planner.start
    increases = [b - a for a, b in itertools.pairwise(costs) if b > a + 1e-9]
    # visiting a landmark drops the done moves (a decrease); nothing else may raise the cost
    assert not increases


def test_eta_one_replans_on_every_improvement_and_small_eta_never() -> None:
    motion = _ScriptedMotion(7, 2)
    eager = AnytimeTaskPlanner(motion, AnytimeOptions(eta_a=1.0))  # type: ignore[arg-type]
    eager.query()
    for _ in range(30):
        eager.improve(0.0)
    assert motion.decreases > 5
    assert eager.replans == motion.decreases
    lazy_motion = _ScriptedMotion(7, 2)
    lazy = AnytimeTaskPlanner(lazy_motion, AnytimeOptions(eta_a=0.05))  # type: ignore[arg-type]
    lazy.query()
    for _ in range(30):
        lazy.improve(0.0)
    assert lazy.replans == 0 and lazy_motion.decreases == motion.decreases


def test_trigger_counts_newly_connected_pairs_and_checks_its_input() -> None:
    before = np.array([[0.0, np.inf], [np.inf, 0.0]])
    after = np.array([[0.0, 5.0], [5.0, 0.0]])
    assert replan_triggered(after, before, [0, 1], 0.5)
    assert not replan_triggered(after, after, [0, 1], 1.0)
    with pytest.raises(InvalidInputError, match="eta_a"):
        AnytimeOptions(eta_a=1.5)


class _LateLandmark(_ScriptedMotion):
    """Landmark ``late`` has no paths until the ``connect_at``-th improve (a re-plan cut short)."""

    def __init__(self, m: int, seed: int, late: int, connect_at: int) -> None:
        super().__init__(m, seed)
        self.late, self.connect_at, self.calls = late, connect_at, 0
        self.true = self.costs.copy()
        self.costs[late, :] = self.costs[:, late] = np.inf
        self.costs[late, late] = 0.0

    def result(self) -> MultiGoalResult:
        out = super().result()
        finite = {k: v for k, v in out.paths.items() if np.isfinite(self.costs[k])}
        return MultiGoalResult(self.marks, self.costs.copy(), finite, "APPROXIMATE_SOLUTION")

    def improve(self, seconds: float) -> MultiGoalResult:
        self.calls += 1
        if self.calls == self.connect_at:
            self.costs[self.late, :] = self.true[self.late, :]
            self.costs[:, self.late] = self.true[:, self.late]
        return self.result()


def test_a_landmark_connected_later_comes_back_into_the_plan_although_it_costs_more() -> None:
    motion = _LateLandmark(7, 3, late=4, connect_at=3)
    planner = AnytimeTaskPlanner(motion, AnytimeOptions(eta_a=0.95))  # type: ignore[arg-type]
    planner.query()
    assert planner.pending == [4] and 4 not in planner.plan.order
    before = planner.plan.cost
    for _ in range(5):
        planner.improve(0.0)
    assert planner.pending == [] and 4 in planner.plan.order
    assert planner.plan.cost > before  # one more landmark to visit: covering it comes first
    assert planner.plan.cost == pytest.approx(tour_cost(motion.costs, planner.plan.order))
