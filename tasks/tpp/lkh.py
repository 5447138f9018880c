"""LKH-3 (through elkai) on the asymmetric move-cost matrix: the fast task planner for large tours.

The tour ``start -> tasks -> base`` is an asymmetric TSP over ``{start} + tasks + {base}``: the
arc ``base -> start`` costs 0 and every other arc into ``start`` or out of ``base`` is forbidden,
so the optimal cycle, cut at that arc, is the optimal path (when ``start == base`` it is the
closed tour itself).  Costs are scaled to integers up to 1e5 as in :mod:`tasks.rtsp.tsp`;
unknown paths (inf) are forbidden arcs.  Precedence constraints are not expressible here:
such problems get the ``UNSUPPORTED`` status (the default engine sends them to Held-Karp).
"""

from __future__ import annotations

import math
import time

import numpy as np
from numpy.typing import NDArray

from tasks.tpp.problem import TourPlan, TourProblem, tour_cost, validate_order

__all__ = ["lkh_tour"]

_MAX_WEIGHT = 100_000
_FORBIDDEN = 10_000_000


def _atsp(weights: NDArray[np.int64], runs: int, seed: int) -> list[int]:
    from elkai import _elkai  # deferred: only this solver needs the extension

    n = weights.shape[0]
    header = (
        f"TYPE : ATSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EXPLICIT\n"
        "EDGE_WEIGHT_FORMAT : FULL_MATRIX\nEDGE_WEIGHT_SECTION\n"
    )
    body = "\n".join(" ".join(map(str, row)) for row in weights.tolist())
    params = f"RUNS = {runs}\nSEED = {seed}\nPROBLEM_FILE = :stdin:\n"
    return [int(v) - 1 for v in _elkai.solve_problem(params, header + body + "\nEOF\n")]


def lkh_tour(problem: TourProblem, runs: int = 3, seed: int = 1) -> TourPlan:
    """LKH-3's tour of the reachable tasks (``SOLVED``: near-optimal, no proof)."""
    started = time.perf_counter()
    if problem.precedence:
        return TourPlan("UNSUPPORTED", engine="lkh", message="lkh: precedence constraints are not supported")
    reach, unreachable = problem.reachable_tasks()
    closed = problem.start == problem.base
    ids = [problem.start, *reach] + ([] if closed else [problem.base])
    c = problem.costs
    if len(reach) <= 2:
        # at most two orders: compare them directly (LKH needs at least 3 nodes anyway)
        options = [(problem.start, *reach, problem.base), (problem.start, *reach[::-1], problem.base)]
        order = min(options, key=lambda o: tour_cost(c, o))
    else:
        sub = c[np.ix_(ids, ids)].copy()
        np.fill_diagonal(sub, 0.0)
        finite = sub[np.isfinite(sub)]
        top = float(finite.max()) if finite.size else 1.0
        scale = _MAX_WEIGHT / top if top > 0 else 1.0
        w = np.where(np.isfinite(sub), np.rint(sub * scale), _FORBIDDEN).astype(np.int64)
        if not closed:
            end = len(ids) - 1
            w[:, 0] = _FORBIDDEN
            w[end, :] = _FORBIDDEN
            w[end, 0] = 0
        np.fill_diagonal(w, 0)
        cycle = _atsp(w, runs, seed)
        k = cycle.index(0)
        cycle = cycle[k:] + cycle[:k]
        order = tuple(ids[v] for v in cycle) + ((problem.base,) if closed else ())
    order = tuple(int(v) for v in order)
    why = validate_order(problem.restricted(reach), order)
    elapsed = time.perf_counter() - started
    if why is not None:
        return TourPlan("NO_PLAN", (), math.inf, "lkh", elapsed, unreachable, f"lkh: {why}")
    return TourPlan("SOLVED", order, tour_cost(c, order), "lkh", elapsed, unreachable)
