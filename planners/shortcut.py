"""Cost-aware shortcutting of a piecewise-linear path (thesis 4.3.2, "shortcutting").

The thesis procedure looks at every triplet of consecutive states ``(q_A, q_B, q_C)`` and
removes ``q_B`` when ``c_p([q_A, q_B]) + c_p([q_B, q_C]) > c_p([q_A, q_C])`` (Eq. 4.1 segment
costs) and the edge ``q_A -> q_C`` is collision-free, repeating until no triplet improves.
Here one pass evaluates all triplets at once (vectorised segment costs), removes a
non-adjacent set of improving middle states whose shortcuts are valid (one batch edge check),
and passes repeat until none is left.

An optional extension (``random_rounds > 0``, not in the thesis) then tries shortcuts
between random non-consecutive states ``q_i -> q_j`` with the same acceptance rule.

Every accepted change replaces segments by a cheaper valid one, so the cost never rises.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
SegmentCosts = Callable[[FloatArray, FloatArray], FloatArray]
EdgesValid = Callable[[FloatArray, FloatArray], NDArray[np.bool_]]

logger = logging.getLogger(__name__)

__all__ = ["RefineOptions", "ShortcutOptions", "ShortcutResult", "refine_path", "shortcut_path"]


@dataclass(frozen=True)
class ShortcutOptions:
    """Parameters of :func:`shortcut_path`."""

    max_passes: int = 1000
    """Upper bound on triplet passes (each removes at least one state or ends the loop)."""
    random_rounds: int = 0
    """Rounds of random non-consecutive shortcuts after the triplet passes (0: thesis only)."""
    random_candidates: int = 32
    """Candidate (i, j) pairs evaluated per random round (one vectorised cost call)."""
    seed: int = 0
    """Seed of the random rounds' generator."""

    def __post_init__(self) -> None:
        if self.max_passes < 0:
            raise InvalidInputError(f"max_passes: expected an integer >= 0, got {self.max_passes}")
        if self.random_rounds < 0:
            raise InvalidInputError(f"random_rounds: expected an integer >= 0, got {self.random_rounds}")
        if self.random_candidates < 1:
            raise InvalidInputError(f"random_candidates: expected an integer >= 1, got {self.random_candidates}")


@dataclass(frozen=True)
class ShortcutResult:
    """A shortcut path: its states (N, d), its cost and what was done."""

    states: FloatArray
    cost: float
    initial_cost: float
    removed: int
    edge_checks: int


def _gain_tolerance(cost: float) -> float:
    return 1e-12 * (1.0 + abs(cost))


def shortcut_path(
    states: FloatArray,
    segment_costs: SegmentCosts,
    edges_valid: EdgesValid,
    options: ShortcutOptions | None = None,
) -> ShortcutResult:
    """Shortcut the path through ``states`` (N, d) without ever raising its cost.

    ``segment_costs(A, B)`` gives the Eq. 4.1 cost of each segment ``A[k] -> B[k]``;
    ``edges_valid(A, B)`` whether each is collision-free.
    """
    opts = options if options is not None else ShortcutOptions()
    path = np.array(states, dtype=np.float64)
    if path.ndim != 2:
        raise InvalidInputError(f"path: expected an array of shape (N, d), got {path.shape}")
    seg = segment_costs(path[:-1], path[1:]) if len(path) > 1 else np.zeros(0)
    initial = float(np.sum(seg))
    removed = 0
    checks = 0
    # thesis triplet passes (Algorithm 1, line 28)
    for _ in range(opts.max_passes):
        if len(path) < 3:
            break
        direct = segment_costs(path[:-2], path[2:])
        gain = seg[:-1] + seg[1:] - direct
        improving = gain > _gain_tolerance(initial)
        idx = np.zeros(0, dtype=np.intp)
        while idx.size == 0:
            candidates = np.flatnonzero(improving)
            if candidates.size == 0:
                break
            # a non-adjacent set of middles, best gains first: each shortcut is then independent
            chosen: list[int] = []
            taken = np.zeros(len(gain) + 2, dtype=bool)
            for k in candidates[np.argsort(-gain[candidates])].tolist():
                if not (taken[k] or taken[k + 2]):
                    chosen.append(k)
                    taken[k + 1] = True
            trial = np.array(sorted(chosen), dtype=np.intp)
            valid = edges_valid(path[trial], path[trial + 2])
            checks += len(trial)
            improving[trial] = False  # checked: valid ones are applied, blocked ones are dropped
            idx = trial[valid]
        if idx.size == 0:
            break
        keep = np.ones(len(path), dtype=bool)
        keep[idx + 1] = False
        new_seg = seg.copy()
        new_seg[idx] = direct[idx]
        seg_keep = np.ones(len(seg), dtype=bool)
        seg_keep[idx + 1] = False
        seg = new_seg[seg_keep]
        path = path[keep]
        removed += int(idx.size)
    # optional random shortcuts between non-consecutive states
    rng = np.random.default_rng(opts.seed)
    for _ in range(opts.random_rounds):
        n = len(path)
        if n < 3:
            break
        i = rng.integers(0, n - 2, size=opts.random_candidates)
        j = np.minimum(n - 1, i + 2 + rng.integers(0, max(1, n - 2), size=opts.random_candidates))
        prefix = np.concatenate([[0.0], np.cumsum(seg)])
        direct = segment_costs(path[i], path[j])
        gain = prefix[j] - prefix[i] - direct
        order = np.argsort(-gain)
        order = order[gain[order] > _gain_tolerance(initial)][:4]
        if order.size == 0:
            continue
        valid = edges_valid(path[i[order]], path[j[order]])
        checks += len(order)
        hits = order[valid]
        if hits.size == 0:
            continue
        k = int(hits[0])
        a, b = int(i[k]), int(j[k])
        path = np.concatenate([path[: a + 1], path[b:]])
        seg = np.concatenate([seg[:a], [direct[k]], seg[b:]])
        removed += b - a - 1
    cost = float(np.sum(seg))
    return ShortcutResult(states=path, cost=cost, initial_cost=initial, removed=removed, edge_checks=checks)


@dataclass(frozen=True)
class RefineOptions:
    """Parameters of :func:`refine_path` (an extension beyond the thesis' shortcutting)."""

    rounds: int = 30
    """Perturbation rounds (each moves every other interior state, then the others)."""
    max_segment: float = 1.0
    """Segments longer than this (state units) are first subdivided so that states can bend the path."""
    step: float = 0.0
    """Initial perturbation standard deviation (state units); 0: half of ``max_segment``."""
    decay: float = 0.9
    """Factor applied to the step after each round."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.rounds < 0:
            raise InvalidInputError(f"rounds: expected an integer >= 0, got {self.rounds}")
        if not self.max_segment > 0:
            raise InvalidInputError(f"max_segment: expected a number > 0, got {self.max_segment}")
        if not (self.step >= 0 and 0 < self.decay <= 1):
            raise InvalidInputError(
                f"step, decay: expected step >= 0 and decay in (0, 1], got {self.step}, {self.decay}"
            )


def _subdivide(path: FloatArray, max_segment: float) -> FloatArray:
    pieces = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / max_segment)))
        t = (np.arange(1, n + 1) / n)[:, None]
        pieces.append(a + t * (b - a))
    return np.vstack(pieces)


def refine_path(
    states: FloatArray,
    segment_costs: SegmentCosts,
    edges_valid: EdgesValid,
    options: RefineOptions | None = None,
) -> ShortcutResult:
    """Cost-aware local refinement: subdivide, then move interior states at random and keep
    every move that lowers the cost of its two segments with both segments collision-free,
    then shortcut (thesis triplets).  Alternate states move together (their segments are
    disjoint), so each round is two vectorised cost calls and two batch edge checks.

    Returns the input unchanged when the result would not be cheaper (the cost never rises).
    """
    opts = options if options is not None else RefineOptions()
    original = np.array(states, dtype=np.float64)
    if len(original) < 2:
        return ShortcutResult(original, 0.0, 0.0, 0, 0)
    initial = float(np.sum(segment_costs(original[:-1], original[1:])))
    path = _subdivide(original, opts.max_segment)
    seg = segment_costs(path[:-1], path[1:])
    rng = np.random.default_rng(opts.seed)
    step = opts.step if opts.step > 0 else 0.5 * opts.max_segment
    checks = 0
    n = len(path)
    for _ in range(opts.rounds):
        if n < 3:
            break
        for parity in (1, 2):
            idx = np.arange(parity, n - 1, 2)
            if idx.size == 0:
                continue
            proposal = path[idx] + rng.normal(0.0, step, (len(idx), path.shape[1]))
            before, after = path[idx - 1], path[idx + 1]
            new = segment_costs(np.vstack([before, proposal]), np.vstack([proposal, after]))
            left, right = new[: len(idx)], new[len(idx) :]
            better = left + right < seg[idx - 1] + seg[idx] - _gain_tolerance(initial)
            if not np.any(better):
                continue
            hit = idx[better]
            ok = edges_valid(
                np.vstack([before[better], proposal[better]]), np.vstack([proposal[better], after[better]])
            )
            checks += 2 * int(hit.size)
            ok = ok[: hit.size] & ok[hit.size :]
            hit = hit[ok]
            path[hit] = proposal[better][ok]
            seg[hit - 1] = left[better][ok]
            seg[hit] = right[better][ok]
        step *= opts.decay
    short = shortcut_path(path, segment_costs, edges_valid)
    if short.cost < initial:
        return ShortcutResult(short.states, short.cost, initial, max(0, len(original) - len(short.states)), checks)
    return ShortcutResult(original, initial, initial, 0, checks)
