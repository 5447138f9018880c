"""The task-planning problem of DA-TPP (thesis 4.2, 5.2, appendix A) and its solution.

A mobile robot stands at ``start``, must visit the landmark of every task in ``tasks`` (each
once, in any order allowed by ``precedence``) and end at ``base``.  Moving from landmark i to j
costs ``costs[i, j]``: the Multi-T-RRT* path cost of the pair (Eq. 4.1), ``inf`` where no path is
known.  ``start == base`` is the closed tour of the thesis; after a global re-plan the robot's
position is a virtual landmark (``start != base``).

A landmark the robot cannot reach from ``start`` (or from which it cannot return to ``base``)
is *unreachable*: it is reported in the plan and the tour covers the others (an expected
planning outcome, not an exception).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import shortest_path

from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

__all__ = ["TourPlan", "TourProblem", "tour_cost", "validate_order"]


@dataclass(frozen=True)
class TourProblem:
    """Visit every task's landmark once from ``start``, end at ``base`` (indices into ``costs``)."""

    costs: FloatArray
    """(n, n) move costs, ``inf`` where no path is known; the diagonal is ignored."""
    base: int = 0
    tasks: tuple[int, ...] | None = None
    """Landmarks still to visit (each holds one undone task); None: every landmark but base and start."""
    start: int = -1
    """Where the robot is (-1: at ``base``)."""
    precedence: tuple[tuple[int, int], ...] = ()
    """Pairs ``(a, b)``: the task at landmark a is done before the one at landmark b."""

    def __post_init__(self) -> None:
        costs = np.asarray(self.costs, dtype=np.float64)
        if costs.ndim != 2 or costs.shape[0] != costs.shape[1] or costs.shape[0] < 1:
            raise InvalidInputError(f"costs: expected a square (n, n) matrix, got shape {costs.shape}")
        if np.any(np.isnan(costs)) or np.any(costs < 0):
            raise InvalidInputError("costs: expected non-negative numbers or inf (no NaN)")
        object.__setattr__(self, "costs", costs)
        n = costs.shape[0]
        if not 0 <= self.base < n:
            raise InvalidInputError(f"base: expected a landmark index in [0, {n}), got {self.base}")
        start = self.base if self.start < 0 else self.start
        if not 0 <= start < n:
            raise InvalidInputError(f"start: expected a landmark index in [0, {n}), got {self.start}")
        object.__setattr__(self, "start", start)
        if self.tasks is None:
            tasks = tuple(k for k in range(n) if k not in (self.base, start))
        else:
            tasks = tuple(int(t) for t in self.tasks)
        if len(set(tasks)) != len(tasks):
            raise InvalidInputError(f"tasks: expected distinct landmark indices, got {list(tasks)}")
        for t in tasks:
            if not 0 <= t < n or t in (self.base, start):
                raise InvalidInputError(
                    f"tasks: expected landmark indices in [0, {n}) other than base {self.base} "
                    f"and start {start}, got {t}"
                )
        object.__setattr__(self, "tasks", tasks)
        members = set(tasks)
        pairs = tuple((int(a), int(b)) for a, b in self.precedence)
        for a, b in pairs:
            if a not in members or b not in members or a == b:
                raise InvalidInputError(
                    f"precedence: expected pairs of distinct task landmarks {sorted(members)}, got ({a}, {b})"
                )
        object.__setattr__(self, "precedence", pairs)
        if _has_cycle(tasks, pairs):
            raise InvalidInputError(f"precedence: expected an acyclic order, got the cycle-forming pairs {list(pairs)}")

    @property
    def todo(self) -> tuple[int, ...]:
        """The tasks (resolved by ``__post_init__``)."""
        assert self.tasks is not None
        return self.tasks

    @property
    def size(self) -> int:
        return int(self.costs.shape[0])

    def reachable_tasks(self) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """(reachable, unreachable) tasks: reachable from ``start`` and back to ``base`` through known paths.

        A task is also unreachable when one of its required predecessors is.
        """
        graph = np.where(np.isfinite(self.costs), np.maximum(self.costs, 1e-12), 0.0)
        np.fill_diagonal(graph, 0.0)
        dist = shortest_path(graph, directed=True, indices=[self.start, self.base])
        to_base = shortest_path(graph.T, directed=True, indices=[self.base])[0]
        ok = {t for t in self.todo if math.isfinite(dist[0, t]) and math.isfinite(to_base[t])}
        changed = True
        while changed:  # a task whose predecessor is unreachable cannot be done either
            changed = False
            for a, b in self.precedence:
                if b in ok and a not in ok:
                    ok.discard(b)
                    changed = True
        reach = tuple(t for t in self.todo if t in ok)
        return reach, tuple(t for t in self.todo if t not in ok)

    def restricted(self, tasks: Sequence[int]) -> TourProblem:
        """The same problem over a subset of the tasks (precedence pairs among them kept)."""
        keep = set(tasks)
        pairs = tuple((a, b) for a, b in self.precedence if a in keep and b in keep)
        return TourProblem(self.costs, self.base, tuple(tasks), self.start, pairs)


def _has_cycle(tasks: tuple[int, ...], pairs: tuple[tuple[int, int], ...]) -> bool:
    succ: dict[int, list[int]] = {t: [] for t in tasks}
    indeg = dict.fromkeys(tasks, 0)
    for a, b in pairs:
        succ[a].append(b)
        indeg[b] += 1
    queue = [t for t in tasks if indeg[t] == 0]
    seen = 0
    while queue:
        t = queue.pop()
        seen += 1
        for s in succ[t]:
            indeg[s] -= 1
            if indeg[s] == 0:
                queue.append(s)
    return seen != len(tasks)


def tour_cost(costs: ArrayLike, order: Sequence[int]) -> float:
    """Sum of the move costs along ``order`` (inf when a move has no path)."""
    c = np.asarray(costs, dtype=np.float64)
    o = np.asarray(order, dtype=np.intp)
    if o.size < 2:
        return 0.0
    return float(np.sum(c[o[:-1], o[1:]]))


def validate_order(problem: TourProblem, order: Sequence[int], tasks: Sequence[int] | None = None) -> str | None:
    """Why ``order`` is not a valid tour of ``tasks`` (default: all) for ``problem``, or None."""
    wanted = list(problem.todo if tasks is None else tasks)
    seq = [int(v) for v in order]
    if len(seq) < 2 or seq[0] != problem.start or seq[-1] != problem.base:
        return f"expected a sequence from start {problem.start} to base {problem.base}, got {seq}"
    # passing through the base mid-tour is a legal move of the domain (move_to_base); the
    # tasks must still be visited exactly once
    inner = [v for v in seq[1:-1] if v != problem.base]
    if sorted(inner) != sorted(wanted):
        return f"expected each of the tasks {sorted(wanted)} once between start and base, got {inner}"
    position = {t: k for k, t in enumerate(inner)}
    for a, b in problem.precedence:
        if a in position and b in position and position[a] > position[b]:
            return f"precedence ({a}, {b}) violated in {seq}"
    if not math.isfinite(tour_cost(problem.costs, seq)):
        return f"a move of {seq} has no known path"
    return None


@dataclass(frozen=True)
class TourPlan:
    """A task plan: the landmark order (start first, base last) and what it cost to find."""

    status: str
    """``SOLVED_OPTIMALLY``, ``SOLVED`` (no optimality claim), ``NO_PLAN``, ``TIMEOUT``, ``UNSUPPORTED``."""
    order: tuple[int, ...] = ()
    cost: float = math.inf
    engine: str = ""
    time_s: float = 0.0
    unreachable: tuple[int, ...] = ()
    """Tasks left out because no known path reaches them (or returns from them)."""
    message: str = ""
    paths: dict[tuple[int, int], FloatArray] = field(default_factory=dict)
    """The motion path of every move of ``order`` (filled by :func:`tasks.tpp.base_planner.plan_tour`)."""

    @property
    def solved(self) -> bool:
        return self.status in ("SOLVED_OPTIMALLY", "SOLVED")

    @property
    def optimal(self) -> bool:
        return self.status == "SOLVED_OPTIMALLY"

    def moves(self) -> list[tuple[int, int]]:
        return list(zip(self.order[:-1], self.order[1:], strict=True))
