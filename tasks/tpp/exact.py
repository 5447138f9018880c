"""Exact task planning: Held-Karp dynamic programming over subsets, with precedence.

The judge of every engine on small instances (issue 13) and the default solver where it is
fast.  ``best[S, j]`` is the cheapest path from ``start`` through exactly the tasks of the bit
set S, ending at task j; a task may join S only when its predecessors are already in S.  The
subsets are processed by size, each layer as one array operation (in chunks, to bound
memory): O(2^n n^2) time, O(2^n n) memory for n tasks, asymmetric costs welcome.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.tpp.problem import TourPlan, TourProblem, tour_cost

__all__ = ["MAX_EXACT_TASKS", "held_karp"]

MAX_EXACT_TASKS = 20
"""Largest task count :func:`held_karp` accepts (2^20 x 20 x 8 bytes = 168 MB of tables)."""

_CHUNK_FLOATS = 1 << 22  # floats per array operation (32 MB): bounds the (subsets, last, next) block


def _layers(n: int) -> list[NDArray[np.int64]]:
    masks = np.arange(1 << n, dtype=np.int64)
    counts = np.zeros(1 << n, dtype=np.int64)
    for bit in range(n):
        counts += (masks >> bit) & 1
    return [masks[counts == k] for k in range(n + 1)]


def held_karp(problem: TourProblem, time_limit: float = math.inf) -> TourPlan:
    """The optimal tour of the reachable tasks (``SOLVED_OPTIMALLY``), ``NO_PLAN`` or ``TIMEOUT``."""
    started = time.perf_counter()
    reach, unreachable = problem.reachable_tasks()
    n = len(reach)
    if n > MAX_EXACT_TASKS:
        raise InvalidInputError(f"held-karp: expected at most {MAX_EXACT_TASKS} tasks, got {n}")
    c = problem.costs
    if n == 0:
        order: tuple[int, ...] = (problem.start, problem.base)
        cost = tour_cost(c, order) if problem.start != problem.base else 0.0
        status = "SOLVED_OPTIMALLY" if math.isfinite(cost) else "NO_PLAN"
        return TourPlan(
            status, order if math.isfinite(cost) else (), cost, "held-karp", time.perf_counter() - started, unreachable
        )
    idx = np.asarray(reach, dtype=np.intp)
    inner = c[np.ix_(idx, idx)].copy()
    np.fill_diagonal(inner, math.inf)
    first = c[problem.start, idx]
    last = c[idx, problem.base]
    position = {t: k for k, t in enumerate(reach)}
    need = np.zeros(n, dtype=np.int64)  # bit set of each task's predecessors
    for a, b in problem.precedence:
        if a in position and b in position:
            need[position[b]] |= 1 << position[a]
    best = np.full((1 << n, n), math.inf)
    parent = np.full((1 << n, n), -1, dtype=np.int8 if n < 127 else np.int16)
    bits = np.int64(1) << np.arange(n, dtype=np.int64)
    free = need == 0
    best[bits[free], np.flatnonzero(free)] = first[free]
    # only subsets closed under precedence can be visited prefixes (an order ideal): the others
    # are skipped, which is most of them when the constraints chain many tasks
    all_masks = np.arange(1 << n, dtype=np.int64)
    closed = np.ones(1 << n, dtype=bool)
    for task in np.flatnonzero(need):
        closed &= ((all_masks & bits[task]) == 0) | ((need[task] & ~all_masks) == 0)
    for size_layer in _layers(n)[1:n]:
        layer = size_layer[closed[size_layer]]
        if time.perf_counter() - started > time_limit:
            return TourPlan(
                "TIMEOUT",
                (),
                math.inf,
                "held-karp",
                time.perf_counter() - started,
                unreachable,
                f"time limit {time_limit} s reached",
            )
        chunk = max(1, _CHUNK_FLOATS // (n * n))
        for lo in range(0, len(layer), chunk):
            masks = layer[lo : lo + chunk]
            through = best[masks][:, :, None] + inner[None, :, :]  # (S, last, next)
            arg = np.argmin(through, axis=1)
            value = np.take_along_axis(through, arg[:, None, :], axis=1)[:, 0, :]
            allowed = ((masks[:, None] & bits[None, :]) == 0) & ((need[None, :] & ~masks[:, None]) == 0)
            allowed &= np.isfinite(value)
            rows, cols = np.nonzero(allowed)
            targets = masks[rows] | bits[cols]
            best[targets, cols] = value[rows, cols]
            parent[targets, cols] = arg[rows, cols]
    full = (1 << n) - 1
    closing = best[full] + last
    j = int(np.argmin(closing))
    if not math.isfinite(closing[j]):
        return TourPlan(
            "NO_PLAN",
            (),
            math.inf,
            "held-karp",
            time.perf_counter() - started,
            unreachable,
            "no order satisfies the precedence constraints over known paths",
        )
    seq: list[int] = []
    mask = full
    while j >= 0:
        seq.append(j)
        p = int(parent[mask, j])
        mask ^= 1 << j
        j = p if mask else -1
    order = (problem.start, *[reach[k] for k in reversed(seq)], problem.base)  # type: ignore[assignment]
    return TourPlan(
        "SOLVED_OPTIMALLY", order, tour_cost(c, order), "held-karp", time.perf_counter() - started, unreachable
    )
