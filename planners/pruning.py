"""Multi-goal tree pruning (thesis 5.4.3): a node cap N_max over all trees of Multi-T-RRT*.

Below the cap expansion is unchanged.  At the cap a new node ``q_new`` of tree ``T_i`` is
accepted only in place of a less useful node of the same tree, searched in the thesis's order:

1. a neighbour of ``q_new`` with exactly one child whose cost-to-root drops by passing through
   ``q_new`` (and whose edge from ``q_new`` is collision-free): the neighbour is deleted and its
   child hangs from ``q_new``;
2. a childless neighbour whose state cost is higher than ``q_new``'s (the transition test's
   cost space);
3. a childless node anywhere in the tree whose usefulness (Eq. 5.3) is lower than ``q_new``'s:

   ``mu(q) = min_{k != i} (c_p(sigma(l_i, q)) + costToGo(q, l_k)) / c_p(sigma_k)_best``

   with the admissible straight-line cost-to-go of Eq. 4.1
   (:meth:`planners.multi_trrt_options.CostFunctions.cost_to_go`) and the current best cost
   of each pair.  ``mu`` is the best-case cost of a path through ``q`` relative to the best
   known one: a high ``mu`` is a node with little potential, so the node with the highest
   ``mu`` above ``q_new``'s is deleted.  A pair without a path has no best cost; the thesis's
   formula would give ``mu = 0`` for every node (nothing could ever be replaced, and a tree at
   the cap could not grow back toward a pair a repair cut): its admissible straight-line lower
   bound (root to root) stands in for it.  An orphan (cost-to-root ``inf``) has ``mu = inf``
   and goes first.

Connection nodes (:meth:`planners.connections.ConnectionSet.is_connection`) and roots are
never deleted; neither are ``q_new``'s parent and its ancestors (deleting one would cut
``q_new`` off, or make condition 1 close a cycle).  Deleting a childless non-connection node
changes no path between landmarks, and condition 1 only lowers costs, so pruning never raises
a best pair cost.

Two extensions (not the thesis's): with ``prune_connection_leaves`` a childless connection node
that lies on no pair's current best path (:func:`best_path_slots`) may go too (at the cap nearly
every childless node is a connection node); and during the re-growth after a repair
(:mod:`planners.regrowth`) every new node goes in, in place of the least useful childless node
of the largest tree, never one the re-growth added nor an orphan.  Every pair keeps its best
path either way.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planners.insertion import SearchContext, remove_nodes

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = ["make_room", "usefulness"]


def usefulness(ctx: SearchContext, tree: int, positions: FloatArray, costs_to_root: FloatArray) -> FloatArray:
    """Eq. 5.3 for states of ``tree`` with the given costs-to-root (shape (n,))."""
    forest = ctx.forest
    m = forest.tree_count
    best = ctx.best_pair_cost
    if m < 2 or best.shape != (m, m):
        return np.zeros(len(positions))
    roots, best_k = _reference(ctx, tree)
    to_go = ctx.cost.cost_to_go(positions[:, None, :], roots[None, :, :])  # (n, m-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (costs_to_root[:, None] + to_go) / best_k[None, :]
    return np.asarray(np.min(ratio, axis=1), dtype=np.float64)


def _reference(ctx: SearchContext, tree: int) -> tuple[FloatArray, FloatArray]:
    """The other trees' roots and the best costs of ``tree``'s pairs (Eq. 5.3's denominators),
    cached until the planner refreshes ``best_pair_cost`` (every ``prune_refresh`` iterations)."""
    forest = ctx.forest
    cache = ctx.usefulness_cache
    if cache.get("best") is not ctx.best_pair_cost or cache.get("roots") != forest.roots:
        cache.clear()
        cache["best"], cache["roots"] = ctx.best_pair_cost, list(forest.roots)
    hit = cache.get(tree)
    if hit is not None:
        return hit  # type: ignore[return-value]
    m = forest.tree_count
    others = [k for k in range(m) if k != tree]
    roots = forest.positions[np.array([forest.roots[k] for k in others], dtype=np.intp)]
    best_k = ctx.best_pair_cost[tree, others].copy()
    # a pair without a path has no best cost (Eq. 5.3 would give mu = 0 for every node, and at
    # the cap the tree could never grow toward it again, e.g. after a repair cut the pair):
    # its admissible straight-line lower bound stands in for it (our extension)
    bound = ctx.cost.cost_to_go(forest.positions[forest.roots[tree]][None, :], roots)
    best_k = np.where(np.isfinite(best_k) & (best_k > 0), best_k, np.maximum(bound, 1e-12))
    cache[tree] = (roots, best_k)
    return roots, best_k


def best_path_slots(ctx: SearchContext) -> NDArray[np.bool_]:
    """Per slot of the forest: True on the current best tree path of some landmark pair
    (the graph search's shortest paths with ``graph_paths``, else the best direct connections).

    Deleting a node off every such path cannot raise any best pair cost: each pair keeps its
    path.  The connection leaves are most of a tree's leaves at the cap (connectTrees inserts
    every state that reaches another tree as a leaf there), so protecting every connection
    node leaves pruning almost nothing to delete."""
    from planners.graph_search import forest_graph_distances

    forest, conns = ctx.forest, ctx.connections
    mask = np.zeros(forest.used, dtype=bool)
    m = forest.tree_count
    if m < 2 or len(conns) == 0:
        return mask
    if ctx.options.graph_paths:
        sources = [t for t in range(m) if t not in ctx.virtual]
        if not sources:
            return mask
        dist, pred = forest_graph_distances(forest, conns, sources, ctx.virtual)
        roots = np.asarray(forest.roots, dtype=np.intp)
        for row, i in enumerate(sources):
            source = int(roots[i])
            for j in range(m):
                v = int(roots[j])
                if j == i or not np.isfinite(dist[row, v]):
                    continue
                while v != source and v >= 0:  # the whole chain: predecessors differ per source
                    mask[v] = True
                    v = int(pred[row, v])
            mask[source] = True
        return mask
    _, best = conns.best_direct(forest.costs, m)
    for a, b in best.values():
        mask[forest.path_to_root(a)] = True
        mask[forest.path_to_root(b)] = True
    return mask


def _protected(ctx: SearchContext, slots: IntArray, parent: int) -> NDArray[np.bool_]:
    """Roots, connection nodes (with ``ctx.best_path_mask``: only those on a best path) and the
    new node's parent (orphans may go, usefulness inf, except during the re-growth)."""
    forest = ctx.forest
    conn = ctx.connections.connection_mask(slots)
    on_path = ctx.best_path_mask
    if on_path is not None:
        # a slot past the mask is newer than it: kept (it may carry a path found since)
        inside = slots < len(on_path)
        keep = np.ones(len(slots), dtype=bool)
        keep[inside] = on_path[slots[inside]]
        conn &= keep
    out = conn | (slots == parent)
    # a root is the one alive node without a parent that is not an orphan (O(1) per slot)
    out |= (forest.parents[slots] < 0) & ~forest.orphaned[slots]
    if ctx.regrowing:
        # the re-growth's own nodes are the detour it is building, and the orphans are what it
        # reconnects: deleting either (an orphan's usefulness is inf, so it went first) undid
        # the growth at the cap (clutter25_100: 7300 iterations at the cap reconnected no pair,
        # 1950 without a cap all six)
        out |= forest.orphaned[slots] | ctx.is_regrow_born(slots)
    return out


def make_room(
    ctx: SearchContext,
    tree: int,
    q_new: FloatArray,
    c_new: float,
    parent: int,
    cost_new: float,
    neighbours: IntArray,
) -> int | None:
    """Delete the least useful node for ``q_new`` (conditions 1-3 in order).

    Returns None when no node qualifies (``q_new`` is rejected), -1 when a node was deleted by
    condition 2 or 3, or the slot of the child that must hang from ``q_new`` (condition 1).
    ``cost_new`` is ``q_new``'s cost-to-root through ``parent``.
    """
    forest = ctx.forest
    if ctx.options.prune_connection_leaves and not ctx.regrowing and ctx.best_path_for is not ctx.best_pair_cost:
        # refreshed with the best costs (every prune_refresh iterations); the re-growth sets its own
        ctx.best_path_mask = best_path_slots(ctx)
        ctx.best_path_for = ctx.best_pair_cost
    nbrs = np.unique(np.asarray(neighbours, dtype=np.intp))
    nbrs = nbrs[forest.alive[nbrs] & (forest.tree_ids[nbrs] == tree)]
    free = nbrs[~_protected(ctx, nbrs, parent)] if nbrs.size else nbrs
    counts = forest.child_counts[free]
    # condition 1: one child, which would be cheaper through q_new
    single = free[counts == 1]
    if single.size:
        chain = set(forest.path_to_root(parent).tolist())
        single = np.array([s for s in single.tolist() if s not in chain], dtype=np.intp)
    if single.size:
        child = np.array([int(forest._first_child[s]) for s in single.tolist()], dtype=np.intp)
        child_pos = forest.positions[child]
        edge = ctx.cost.segments(np.repeat(q_new[None], len(child), axis=0), child_pos)
        gain = forest.costs[child] - (cost_new + edge)
        ok = gain > 1e-12 * (1.0 + cost_new)
        if np.any(ok):
            order = np.flatnonzero(ok)[np.argsort(-gain[ok])]
            for k in order.tolist():
                if bool(ctx.edges_valid(q_new[None], child_pos[k][None])[0]):
                    _delete(ctx, int(single[k]), 1)
                    return int(child[k])
    # condition 2: a childless neighbour of higher state cost
    leaves = free[counts == 0]
    if leaves.size:
        costly = leaves[forest.state_costs[leaves] > c_new]
        if costly.size:
            _delete(ctx, int(costly[np.argmax(forest.state_costs[costly])]), 2)
            return -1
    if ctx.regrowing:
        return _make_room_regrowing(ctx, tree, parent)
    # condition 3: the childless node of the tree with the lowest usefulness, if below q_new's
    slots = forest.tree_slots(tree)
    slots = slots[(forest.child_counts[slots] == 0)]
    slots = slots[~_protected(ctx, slots, parent)]
    if slots.size == 0:
        return None
    # q_new and the candidates in one evaluation (row 0: q_new; the rows are independent)
    mu_all = usefulness(
        ctx, tree, np.vstack([q_new[None], forest.positions[slots]]), np.concatenate([[cost_new], forest.costs[slots]])
    )
    mu_new, mu = float(mu_all[0]), mu_all[1:]
    k = int(np.argmax(mu))
    if mu[k] > mu_new:
        _delete(ctx, int(slots[k]), 3)
        return -1
    return None


def _make_room_regrowing(ctx: SearchContext, tree: int, parent: int) -> int | None:
    """Condition 3 during the re-growth after a repair (our extension): the new node goes in
    regardless of its usefulness (a detour around a new obstacle is costly by nature, its mu is
    high, but it is the only way to reconnect a cut pair), in place of the least useful
    childless node of the LARGEST tree (the cap is over all trees; a small tree cut off by the
    change would otherwise run out of its own deletable nodes and stop growing: clutter25_100
    seed 1, 7400 iterations at the cap reconnected none of six pairs).  A childless
    non-connection node carries no landmark path, so no best cost rises."""
    forest = ctx.forest
    trees = [t for t in range(forest.tree_count) if t not in ctx.blocked]
    for donor in sorted(trees, key=lambda t: (-forest.tree_size(t), t != tree)):
        slots = forest.tree_slots(donor)
        slots = slots[(forest.child_counts[slots] == 0)]
        slots = slots[~_protected(ctx, slots, parent)]
        if slots.size == 0:
            continue
        mu = usefulness(ctx, donor, forest.positions[slots], forest.costs[slots])
        _delete(ctx, int(slots[int(np.argmax(mu))]), 3)
        return -1
    return None


def _delete(ctx: SearchContext, slot: int, condition: int) -> None:
    remove_nodes(ctx, np.array([slot], dtype=np.intp))
    ctx.pruned += 1
    ctx.pruned_by[condition] += 1
