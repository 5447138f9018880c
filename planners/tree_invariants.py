"""The invariants of a :class:`planners.tree_store.Forest`, checked as a whole (tests, benchmarks)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from planners.tree_store import Forest

__all__ = ["forest_violations"]


def forest_violations(forest: Forest, tolerance: float = 1e-6) -> list[str]:
    """Every broken tree invariant, in words (empty: the forest is consistent).

    Checks: no NaN cost; cost-to-root = parent's + edge cost (relative ``tolerance``);
    rooted nodes have finite costs and reach their own tree's root; no orphan (or dead
    slot) is in a spatial index, so none can be chosen as a parent; child counts agree
    with the parent array.
    """
    problems: list[str] = []
    alive = forest.alive
    costs = forest.costs
    if np.any(np.isnan(costs[alive])):
        problems.append(f"{int(np.count_nonzero(np.isnan(costs[alive])))} NaN costs")
    rooted = np.flatnonzero(alive & ~forest.orphaned & (forest.parents >= 0))
    if rooted.size:
        expected = costs[forest.parents[rooted]] + forest.edge_costs[rooted]
        err = np.abs(costs[rooted] - expected) / (1.0 + np.abs(expected))
        bad = int(np.count_nonzero(~(err <= tolerance)))
        if bad:
            problems.append(f"{bad} nodes break cost = parent cost + edge cost")
        if np.any(forest.orphaned[forest.parents[rooted]]):
            problems.append("a rooted node has an orphan parent")
    if np.any(~np.isfinite(costs[alive & ~forest.orphaned])):
        problems.append("a rooted node has a non-finite cost")
    for tree, index in enumerate(forest.index_list()):
        slots = index.slots()
        if np.any(~alive[slots]) or np.any(forest.orphaned[slots]):
            problems.append(f"tree {tree}: an orphan or dead slot is in the spatial index")
        if np.any(forest.tree_ids[slots] != tree):
            problems.append(f"tree {tree}: its spatial index holds another tree's node")
    counts = np.bincount(forest.parents[alive & (forest.parents >= 0)], minlength=forest.used)[: forest.used]
    if np.any(counts != forest.child_counts):
        problems.append("child counts disagree with the parent array")
    # every rooted node's parent chain ends at its own root: walk all chains at once
    if rooted.size:
        cur = rooted.copy()
        for _ in range(forest.used + 1):
            up = forest.parents[cur]
            move = up >= 0
            if not np.any(move):
                break
            cur = np.where(move, up, cur)
        roots = np.array(forest.roots, dtype=np.intp)
        if np.any(cur != roots[forest.tree_ids[rooted]]):
            problems.append("a rooted node does not reach its own tree's root")
    return problems
