"""DA-TPP base planner: PDDL round trips, the exact solver against brute force, engines, errors."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from ompl_ext.multigoal import MultiGoalResult
from robots.errors import InvalidInputError, UnknownNameError
from tasks.tpp import engines as engines_module
from tasks.tpp.base_planner import plan_length, plan_tour
from tasks.tpp.engines import ENGINES, EngineUnavailableError, solve_tour
from tasks.tpp.exact import held_karp
from tasks.tpp.lkh import lkh_tour
from tasks.tpp.pddl import domain_text, problem_text
from tasks.tpp.problem import TourProblem, tour_cost, validate_order


def _instance(m: int, seed: int, asymmetric: bool = True) -> np.ndarray:
    rng = np.random.default_rng(seed)
    points = rng.random((m, 2)) * 100.0
    costs = np.linalg.norm(points[:, None] - points[None], axis=2)
    if asymmetric:
        costs = costs * (1.0 + 0.3 * rng.random((m, m)))
    np.fill_diagonal(costs, 0.0)
    return costs


def _brute_force(problem: TourProblem) -> float:
    best = math.inf
    for perm in itertools.permutations(problem.tasks):
        order = (problem.start, *perm, problem.base)
        if validate_order(problem, order) is None:
            best = min(best, tour_cost(problem.costs, order))
    return best


@pytest.mark.parametrize("m", [2, 3, 5, 8])
@pytest.mark.parametrize("seed", [0, 1])
def test_held_karp_matches_brute_force(m: int, seed: int) -> None:
    costs = _instance(m, seed)
    rng = np.random.default_rng(seed + 10)
    tasks = list(range(1, m))
    precedence = ()
    if m >= 5:
        a, b, c = rng.choice(tasks, 3, replace=False)
        precedence = ((int(a), int(b)), (int(b), int(c)))
    for start in (0, m - 1) if m > 2 else (0,):
        problem = TourProblem(costs, base=0, start=start, precedence=precedence if start == 0 else ())
        plan = held_karp(problem)
        assert plan.optimal
        assert validate_order(problem, plan.order) is None
        assert plan.cost == pytest.approx(_brute_force(problem), rel=1e-12)


def test_auto_and_lkh_equal_the_optimum_on_small_instances() -> None:
    for seed in range(4):
        problem = TourProblem(_instance(9, seed))
        optimum = held_karp(problem).cost
        assert solve_tour(problem, "auto").cost == pytest.approx(optimum, rel=1e-9)
        assert lkh_tour(problem).cost == pytest.approx(optimum, rel=1e-6)
    with_virtual = TourProblem(_instance(9, 7), base=0, start=8)
    assert lkh_tour(with_virtual).cost == pytest.approx(held_karp(with_virtual).cost, rel=1e-6)


def test_pddl_problem_lists_only_known_moves_and_the_domain_ships() -> None:
    costs = _instance(4, 3)
    costs[1, 2] = math.inf
    text = problem_text(TourProblem(costs, precedence=((3, 1),)))
    assert "(can-move w1 w2)" not in text and "(can-move w2 w1)" in text
    assert "(precedes t3 t1)" in text and "(at robot1 w0)" in text
    assert "move_to_landmark" in domain_text("classical") and ":durative-actions" in domain_text("durative")


PDDL_ENGINES = ["fast-downward-opt", "lama", "lpg"]


@pytest.mark.parametrize("engine", PDDL_ENGINES)
def test_pddl_round_trip_gives_a_valid_tour(engine: str) -> None:
    costs = _instance(5, 4)
    problem = TourProblem(costs, base=0)
    limit = 0.3 if engine == "lpg" else 3.0  # LPG-td searches for its whole time limit
    plan = solve_tour(problem, engine, time_limit=limit, seed=3)
    assert plan.solved, plan.message
    assert validate_order(problem, plan.order) is None
    assert plan.cost == pytest.approx(tour_cost(costs, plan.order))
    if engine == "fast-downward-opt":
        assert plan.optimal
        assert plan.cost == pytest.approx(held_karp(problem).cost, rel=1e-3)  # integer-scaled costs
    # the robot's position as a virtual landmark: start elsewhere, end at base
    virtual = TourProblem(costs, base=0, start=4)
    plan = solve_tour(virtual, engine, time_limit=limit, seed=3)
    assert plan.solved and plan.order[0] == 4 and plan.order[-1] == 0
    assert validate_order(virtual, plan.order) is None


def test_precedence_round_trip_with_lama_and_unsupported_elsewhere() -> None:
    costs = _instance(6, 5)
    problem = TourProblem(costs, precedence=((4, 1), (1, 2)))
    plan = solve_tour(problem, "lama", time_limit=3.0)
    assert plan.solved and validate_order(problem, plan.order) is None
    assert solve_tour(problem, "auto").cost == pytest.approx(_brute_force(problem))
    for engine in ("lkh", "lpg", "fast-downward-opt"):
        assert solve_tour(problem, engine).status == "UNSUPPORTED"


@pytest.mark.parametrize("engine", ["auto", "lkh", "lama"])
def test_unreachable_landmarks_are_reported_and_the_rest_planned(engine: str) -> None:
    costs = _instance(6, 6)
    costs[3, :] = math.inf  # no path leaves landmark 3
    costs[3, 3] = 0.0
    problem = TourProblem(costs)
    plan = solve_tour(problem, engine, time_limit=3.0)
    assert plan.unreachable == (3,)
    assert plan.solved and sorted(plan.order[1:-1]) == [1, 2, 4, 5]


def test_base_planner_attaches_the_path_of_every_move() -> None:
    rng = np.random.default_rng(2)
    marks = rng.random((5, 2)) * 10
    costs = np.linalg.norm(marks[:, None] - marks[None], axis=2)
    paths = {
        (i, j): np.vstack([marks[i], (marks[i] + marks[j]) / 2, marks[j]]) for i in range(5) for j in range(5) if i != j
    }
    result = MultiGoalResult(marks, costs, paths, "EXACT_SOLUTION")
    plan = plan_tour(result, engine="auto")
    assert [m for m in plan.paths] == plan.moves()
    assert plan_length(plan) == pytest.approx(plan.cost)


def test_a_tour_with_every_task_unreachable_stays_at_the_base() -> None:
    # base 0 reaches no landmark: the plan is (0, 0), every task reported unreachable, no motion
    marks = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 5.0]])
    costs = np.full((3, 3), np.inf)
    np.fill_diagonal(costs, 0.0)
    costs[1, 2] = costs[2, 1] = 5.0
    paths = {(1, 2): marks[[1, 2]], (2, 1): marks[[2, 1]]}
    result = MultiGoalResult(marks, costs, paths, "APPROXIMATE_SOLUTION")
    plan = plan_tour(result, engine="auto")
    assert plan.solved and plan.order == (0, 0) and set(plan.unreachable) == {1, 2}
    assert list(plan.paths) == plan.moves() == [(0, 0)]
    np.testing.assert_array_equal(plan.paths[(0, 0)], marks[[0, 0]])
    assert plan_length(plan) == 0.0


def test_bad_input_gives_clear_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    costs = _instance(4, 0)
    with pytest.raises(UnknownNameError, match="available: auto"):
        solve_tour(TourProblem(costs), "metric-ff")
    with pytest.raises(InvalidInputError, match="acyclic"):
        TourProblem(costs, precedence=((1, 2), (2, 1)))
    with pytest.raises(InvalidInputError, match="base"):
        TourProblem(costs, base=7)
    monkeypatch.setattr(engines_module, "lpg_binary", lambda: "/nonexistent/lpg")
    with pytest.raises(EngineUnavailableError, match="/nonexistent/lpg"):
        solve_tour(TourProblem(costs), "lpg")
    assert set(ENGINES) >= {"auto", "held-karp", "lkh", "fast-downward-opt", "lama", "lpg"}


def test_lpg_engine_is_registered_in_unified_planning() -> None:
    from unified_planning.shortcuts import get_environment

    engines_module._up_environment()
    assert "lpg" in get_environment().factory.engines  # up-lpg is visible (setuptools < 81)
    assert "lpg-td" in get_environment().factory.engines
