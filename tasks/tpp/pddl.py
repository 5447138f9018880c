"""PDDL for DA-TPP (thesis 5.3.1, appendix A): the shipped domains, problem generation, plan parsing.

Two domain files ship in ``tasks/tpp/data``: ``robot_world_durative.pddl`` is Listing A.1
(durative actions, the cost fluent; for temporal planners such as LPG-td) and
``robot_world.pddl`` the same two actions as a classical domain with action costs and
precedence preconditions (for Fast Downward).  :func:`problem_text` writes Listing A.2 for a
:class:`~tasks.tpp.problem.TourProblem`: one waypoint per landmark (``w<i>``), one task per
landmark still to visit (``t<i>``), the robot at the start waypoint (the base, or the virtual
landmark of the robot's position after a re-plan), a ``can-move`` fact and a cost for every
pair with a known path (unknown pairs have neither), optional ``precedes`` facts.

Costs are written as integers (Fast Downward's action costs are integers): the Eq. 4.1 costs
times ``scale``; the plan is judged on the real costs after parsing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from importlib import resources

import numpy as np

from robots.errors import InvalidInputError
from tasks.tpp.problem import TourProblem

__all__ = ["DOMAINS", "cost_scale", "domain_text", "order_from_moves", "problem_text"]

DOMAINS = {"classical": "robot_world.pddl", "durative": "robot_world_durative.pddl"}

_MAX_COST = 100_000  # the largest move cost after scaling (integers; sums stay far below 2^31)


def domain_text(kind: str = "classical") -> str:
    """The text of a shipped domain file (``classical`` or ``durative``)."""
    if kind not in DOMAINS:
        raise InvalidInputError(f"domain kind: expected one of {sorted(DOMAINS)}, got '{kind}'")
    return resources.files("tasks.tpp").joinpath("data", DOMAINS[kind]).read_text(encoding="utf-8")


def cost_scale(problem: TourProblem) -> float:
    """Factor that maps the largest finite move cost to 1e5."""
    finite = problem.costs[np.isfinite(problem.costs)]
    top = float(finite.max()) if finite.size else 1.0
    return _MAX_COST / top if top > 0 else 1.0


def problem_text(
    problem: TourProblem, tasks: Sequence[int] | None = None, name: str = "robot-1", durative: bool = False
) -> str:
    """Listing A.2 for ``problem`` restricted to ``tasks`` (default: all of its tasks).

    ``durative``: for the durative domain (adds its ``task-pending`` facts).
    """
    todo = list(problem.todo if tasks is None else tasks)
    nodes = sorted({problem.start, problem.base, *todo})
    scale = cost_scale(problem)
    lines = [f"(define (problem {name})", "  (:domain robot-world)", "  (:objects robot1 - robot"]
    lines.append("    " + " ".join(f"w{i}" for i in nodes) + " - waypoint")
    if todo:
        lines.append("    " + " ".join(f"t{i}" for i in todo) + " - task")
    lines.append("  )")
    lines.append("  (:init (= (total-cost) 0)")
    lines.append(f"    (robot-base w{problem.base}) (at robot1 w{problem.start})")
    for t in todo:
        lines.append(f"    (task-at t{t} w{t})")
        if durative:
            lines.append(f"    (task-pending t{t})")
    keep = set(todo)
    for a, b in problem.precedence:
        if a in keep and b in keep:
            lines.append(f"    (precedes t{a} t{b})")
    targets = set(todo) | {problem.base}
    for i in nodes:
        for j in nodes:
            c = problem.costs[i, j]
            if i == j or j not in targets or not math.isfinite(c):
                continue
            lines.append(f"    (can-move w{i} w{j}) (= (cost w{i} w{j}) {max(1, round(c * scale))})")
    lines.append("  )")
    goal = " ".join(f"(task-done t{t})" for t in todo)
    lines.append(f"  (:goal (and {goal} (at robot1 w{problem.base})))")
    lines.append("  (:metric minimize (total-cost))")
    lines.append(")")
    return "\n".join(lines) + "\n"


def order_from_moves(problem: TourProblem, moves: Sequence[tuple[str, Sequence[str]]]) -> tuple[int, ...]:
    """The landmark order of a plan given as ``(action name, parameter names)`` moves.

    Each move's last parameter is its destination waypoint (``w<i>``); the order starts at the
    problem's start.  Raises InvalidInputError on an action this domain does not have.
    """
    order = [problem.start]
    for action, params in moves:
        if action.lower() not in ("move_to_landmark", "move_to_base"):
            raise InvalidInputError(f"plan: expected move_to_landmark or move_to_base actions, got '{action}'")
        target = str(params[-1]).lower()
        if not target.startswith("w") or not target[1:].isdigit():
            raise InvalidInputError(f"plan: expected a waypoint w<i> as the destination, got '{target}'")
        order.append(int(target[1:]))
    return tuple(order)
