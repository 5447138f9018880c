"""Coverage-gap exploration for Multi-T-RRT* (an extension, not in the thesis; issue 11).

Why: at a 20 s budget the forest of a 300 x 300 cluttered world covers the free space with
about 0.4 distinct nodes per unit area, uniformly on average but with holes of several steering
steps in pockets behind obstacles (narrow free strips along the world border, passages between
close obstacles).  A uniform sample inside such a hole is usually nearest to a node behind an
obstacle, so its edge collides and the hole stays empty.  A pair whose cheapest homotopy class
runs through a hole is then kept in a worse class (measured on clutter20_300 seed 2, pair
(1, 4): the grid-reference path passes up to 4.95 units from every forest node, the kept path
at most 1.44; docs/multigoal.md, session 9).

What: with probability ``gap_bias`` an iteration replaces Alg. 1 line 7's sample by the
**largest coverage gap** among ``gap_candidates`` valid uniform states: the candidate whose
distance to the nearest node of every tree is largest (a Monte-Carlo estimate of the centre of
the largest empty ball, the dispersion-reducing sample).  The tree whose nearest node is closest
to it then expands toward it through the ordinary iteration (steering, the T-RRT transition test,
parent choice, rewiring, connectTrees: lines 8-25 unchanged).  When that adds nothing (the edge
collides or the transition test rejects) the tree with the next-nearest node tries, up to
``GAP_TRIES`` trees: their nearest nodes lie at different places around the hole, so this is a
cheap visibility fallback.  Every expansion obeys the transition test, so the high-cost regions
the T-RRT avoids stay as hard to enter as before; only where the samples land changes.  The gap
iterations' rejections adapt the temperature (Eq. 4.3) like any other iteration's.

Variants tried in single pilot runs and left out (docs/multigoal.md, session 9): cells that stop
yielding gap samples after two failures, only holes whose state cost is below the trees' mean
node cost, and the temperature restored after each gap iteration; none did better than this.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from planners.insertion import SearchContext
from planners.tree_store import Forest

FloatArray = NDArray[np.float64]

__all__ = ["GAP_TRIES", "GapExplorer", "GapSample", "largest_gap"]

GAP_TRIES = 3
"""Trees (nearest node first) that try to expand toward one gap sample before it is dropped."""


class GapSample:
    """The chosen gap sample: the state, its distance to the forest, and the trees by distance."""

    __slots__ = ("distance", "state", "trees")

    def __init__(self, state: FloatArray, distance: float, trees: list[int]) -> None:
        self.state = state
        self.distance = distance
        self.trees = trees


def largest_gap(forest: Forest, candidates: FloatArray, trees: list[int]) -> GapSample | None:
    """The row of ``candidates`` farthest from every tree of ``trees`` (None: no candidate or tree).

    The distance of a candidate to the forest is the minimum over the trees of its nearest node
    (the per-tree compiled kd-trees); ``trees`` of the result is ``trees`` sorted by their
    nearest node to the chosen candidate.
    """
    if len(candidates) == 0 or not trees:
        return None
    dist = np.full((len(candidates), len(trees)), np.inf)
    for k, q in enumerate(candidates):
        for col, t in enumerate(trees):
            slot, d = forest.nearest(t, q)
            if slot >= 0:
                dist[k, col] = d
    gaps = dist.min(axis=1)
    best = int(np.argmax(gaps))
    if not np.isfinite(gaps[best]):
        return None
    order = np.argsort(dist[best], kind="stable")
    ranked = [trees[int(c)] for c in order if np.isfinite(dist[best, int(c)])]
    return GapSample(np.array(candidates[best]), float(gaps[best]), ranked)


class _Iterates(Protocol):
    def __call__(
        self,
        tree: int,
        rng: np.random.Generator,
        low: FloatArray,
        high: FloatArray,
        sampler: Callable[[int], FloatArray | None] | None = None,
    ) -> bool: ...


class GapExplorer:
    """The gap iterations of one search and their counters (for reports)."""

    def __init__(self) -> None:
        self.samples = 0
        """Gap iterations that had a gap sample."""
        self.expanded = 0
        """Of those, the ones where a tree got a node."""

    def iterate(
        self,
        ctx: SearchContext,
        iterate: _Iterates,
        rng: np.random.Generator,
        low: FloatArray,
        high: FloatArray,
        candidates: int,
    ) -> bool:
        """One gap iteration: draw ``candidates`` uniform states, keep the valid ones, expand toward
        the largest gap (module docstring).  Returns whether a node was added."""
        forest = ctx.forest
        trees = [0] if ctx.options.single_tree else [t for t in range(forest.tree_count) if t not in ctx.blocked]
        samples = low + rng.random((candidates, len(low))) * (high - low)
        gap = largest_gap(forest, samples[ctx.states_valid(samples)], trees)
        if gap is None:
            return False
        self.samples += 1
        state = gap.state
        if any(iterate(tree, rng, low, high, sampler=lambda _t: state) for tree in gap.trees[:GAP_TRIES]):
            self.expanded += 1
            return True
        return False
