"""The landmarks of a multi-goal problem read from an OMPL ``ProblemDefinition``, and their checks."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob

from ompl_ext.multigoal import declared_landmarks
from ompl_ext.spaces import goal_state_array, space_bounds
from ompl_ext.validity import checker_of

FloatArray = NDArray[np.float64]

__all__ = ["check_starts", "landmarks_from"]


def landmarks_from(pdef: ob.ProblemDefinition, starts: FloatArray) -> FloatArray:
    """The landmarks of a problem: its start states, plus the goal when it is not one of them."""
    dim = starts.shape[1]
    goal = goal_state_array(pdef, dim)
    marks = starts
    if goal is not None and not np.any(np.all(np.isclose(starts, goal, rtol=0, atol=1e-12), axis=1)):
        marks = np.vstack([starts, goal[None]])
    return marks


def check_starts(planner: Any, starts: FloatArray, base_problem: tuple[str, str] | None) -> tuple[str, str] | None:
    """(status, message) when the landmarks are unusable, else None (``base_problem``: the
    planner base's generic start check, reported unless OMPL dropped a start first)."""
    self = planner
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
    if base_problem is not None:
        return base_problem
    marks = landmarks_from(pdef, starts)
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
