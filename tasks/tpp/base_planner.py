"""The DA-TPP base planner (thesis 5.3.1, Fig. 5.1): Multi-T-RRT* costs -> task plan -> paths.

The all-pairs result of Multi-T-RRT* (:class:`ompl_ext.multigoal.MultiGoalResult`) gives the
move costs; a task-planning engine (:mod:`tasks.tpp.engines`) orders the landmarks; every move
of the order gets its Multi-T-RRT* path back.  Landmarks without known paths are reported
(``TourPlan.unreachable``) and the rest are planned.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from ompl_ext.multigoal import MultiGoalResult
from tasks.tpp.engines import solve_tour
from tasks.tpp.problem import FloatArray, TourPlan, TourProblem

__all__ = ["move_paths", "path_length", "plan_length", "plan_tour", "tour_problem"]


def tour_problem(
    result: MultiGoalResult,
    base: int = 0,
    tasks: Sequence[int] | None = None,
    precedence: Sequence[tuple[int, int]] = (),
    start: int | None = None,
) -> TourProblem:
    """The task-planning problem over ``result``'s cost matrix (``start``: a virtual landmark index)."""
    return TourProblem(
        np.asarray(result.cost_matrix, dtype=np.float64),
        base=base,
        tasks=None if tasks is None else tuple(int(t) for t in tasks),
        start=-1 if start is None else int(start),
        precedence=tuple((int(a), int(b)) for a, b in precedence),
    )


def plan_tour(
    result: MultiGoalResult,
    base: int = 0,
    tasks: Sequence[int] | None = None,
    precedence: Sequence[tuple[int, int]] = (),
    start: int | None = None,
    engine: str = "auto",
    time_limit: float = 1.0,
    seed: int = 0,
) -> TourPlan:
    """Plan the tour on ``result``'s costs and attach the path of every move."""
    problem = tour_problem(result, base, tasks, precedence, start)
    plan = solve_tour(problem, engine, time_limit, seed)
    if not plan.solved:
        return plan
    return replace(plan, paths=move_paths(result, plan))


def move_paths(result: MultiGoalResult, plan: TourPlan) -> dict[tuple[int, int], FloatArray]:
    """The motion path of every move of ``plan`` from ``result``.

    A move from a landmark to itself (the tour ``(base, base)`` of a problem whose every task is
    unreachable) is the landmark's state twice: no motion, and no entry in the result's paths.
    """
    paths: dict[tuple[int, int], FloatArray] = {}
    for i, j in plan.moves():
        if i == j:
            here = np.asarray(result.landmarks[i], dtype=np.float64)
            paths[(i, j)] = np.vstack([here, here])
            continue
        states = result.path(i, j)
        if states is None:  # the cost matrix and the path table come from one result
            raise AssertionError(f"result has a cost but no path for move {i} -> {j}")
        paths[(i, j)] = states
    return paths


def path_length(states: FloatArray) -> float:
    """Euclidean length of a polyline (N, d)."""
    if len(states) < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(states, axis=0), axis=1)))


def plan_length(plan: TourPlan) -> float:
    """Total path length of a plan's moves."""
    return float(sum(path_length(plan.paths[m]) for m in plan.moves()))
