"""Tree repair after the world changed (thesis 5.4.1-5.4.2, Algorithm 2 lines 5-7, Algorithm 3 lines 1-5).

The caller has already changed the validity checker (e.g. ``DiscRobotChecker.add_obstacles``)
and names the changed regions as axis-aligned boxes in state space.  For a forest:

1. **invalidateNodes**: nodes inside a region are re-checked (one batch); the edges whose
   swept segment meets a region (a vectorised slab test) are re-checked (one batch of exactly
   those edges).  Invalid nodes are removed (with their connections); a valid node whose edge
   to its parent became invalid is cut from its parent.
2. **cost field**: a new obstacle changes the clearance cost near it, not only validity.
   Every node's state cost and every edge cost is re-evaluated (vectorised: a few ms at
   30 000 nodes) and the costs-to-root of the subtrees whose edges changed are recomputed
   top-down (:meth:`planners.tree_store.Forest.recompute_costs`).
3. **updateOrphans**: the cut-off subtrees are orphans: cost-to-root ``inf``, out of the
   spatial index (never chosen as a parent).
4. **rewireTree** (RRTX's reduceInconsistency): a rewire queue, initially the rooted
   neighbours of the orphans (within ``orphan_radius_factor`` times the neighbour radius:
   any valid non-orphan node of the tree with a collision-free edge may adopt an orphan),
   ordered by cost-to-root, lowest first.  The front node is popped
   and every orphan among its neighbours is re-parented to it (the wave of the lowest-cost
   entries is costed and checked in one batch); each reconnected node, with its subtree,
   joins the queue.  Rooted nodes are not rewired here (the thesis's queue exists to reconnect
   the orphans; the rewiring of later insertions improves the rest).  Orphans left
   when the queue is empty cannot be reached from their root within the neighbour radius: they
   stay as orphans (cost ``inf``, never a parent), because their edges are valid and their
   connections still join other trees (the graph path search uses them), and the rewiring
   step of later insertions nearby re-adopts them (RRTX keeps its orphans the same way).

A tree whose root became invalid (a landmark covered by an obstacle) loses all its other
nodes and is marked blocked: its pairs have no path.
"""

from __future__ import annotations

import heapq
import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from planners.insertion import SearchContext, remove_nodes
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

logger = logging.getLogger(__name__)

__all__ = [
    "ForestRepair",
    "RepairReport",
    "check_regions",
    "points_in_boxes",
    "repair_forest",
    "segments_meet_boxes",
]


@dataclass(frozen=True)
class RepairReport:
    """What one repair changed (counts over every tree repaired)."""

    invalidated_nodes: int
    """Nodes found in collision and removed."""
    invalidated_edges: int
    """Edges (parent -> node, node valid) found in collision and cut."""
    orphans: int
    """Nodes cut off from their root (every node of every orphaned subtree)."""
    reconnected_orphans: int
    """Orphans re-parented by the rewire queue and the frontier bridges (nodes, subtrees included)."""
    removed_nodes: int
    """Nodes removed in total: invalid ones plus the orphans that could not be reconnected."""
    dropped_connections: int
    """Tree-to-tree connections through removed nodes."""
    invalid_pairs: tuple[tuple[int, int], ...] = ()
    """Landmark pairs (i < j) whose best path was invalidated by the change."""
    cost_changed_edges: int = 0
    """Edges whose Eq. 4.1 cost changed with the cost field."""
    checked_edges: int = 0
    """Edges collision-checked by the repair (invalidation and rewiring)."""
    rewired_nodes: int = 0
    """Rooted nodes whose parent the rewire queue improved."""
    blocked_trees: tuple[int, ...] = ()
    """Trees whose root (landmark) is now invalid."""
    bridged_orphans: int = 0
    """Frontier orphans re-parented through a bridge edge beyond the neighbour radius (step 5)."""
    orphans_left: int = 0
    """Orphans left after the rewire queue and the re-growth: kept with cost ``inf`` (never a
    parent; their valid edges and connections still serve paths through other trees, and the
    rewiring of later insertions nearby re-adopts them)."""
    regrowth_pairs: tuple[tuple[int, int], ...] = ()
    """Pairs the rewire queue left without a path (both trees unblocked): the re-growth's targets."""
    regrowth_reconnected: tuple[tuple[int, int], ...] = ()
    """Of those, the pairs the re-growth (:mod:`planners.regrowth`) reconnected within its budget."""
    regrowth_iterations: int = 0
    regrowth_time_s: float = 0.0
    time_s: float = 0.0
    """Wall-clock seconds of the whole repair, re-growth included."""


@dataclass
class ForestRepair:
    """Counters of one :func:`repair_forest` call (turned into a :class:`RepairReport` by the caller)."""

    invalidated_nodes: int = 0
    invalidated_edges: int = 0
    orphans: int = 0
    reconnected_orphans: int = 0
    removed_nodes: int = 0
    dropped_connections: int = 0
    cost_changed_edges: int = 0
    checked_edges: int = 0
    rewired_nodes: int = 0
    blocked_trees: tuple[int, ...] = ()
    orphans_left: int = 0
    bypass_edges: int = 0
    """New valid edges between neighbours near the regions (the local correction's rewiring)."""
    bridged_orphans: int = 0
    """Frontier orphans re-parented through a bridge edge beyond the neighbour radius."""


def check_regions(regions: object, low: FloatArray, high: FloatArray) -> FloatArray:
    """Validate changed regions (k, 2, d) [low, high] and clip them to the bounds.

    Raises :class:`InvalidInputError` for a wrong shape, non-finite values, low > high or a
    region entirely outside the state-space bounds.
    """
    arr = np.asarray(regions, dtype=np.float64)
    d = len(low)
    if arr.ndim == 2 and arr.shape == (2, d):
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (2, d):
        raise InvalidInputError(
            f"regions: expected an array of shape (k, 2, {d}) of [low, high] boxes, got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError("regions: expected finite coordinates")
    bad = np.flatnonzero(np.any(arr[:, 0] > arr[:, 1], axis=1))
    if bad.size:
        k = int(bad[0])
        raise InvalidInputError(
            f"region {k}: expected low <= high, got low {arr[k, 0].tolist()} high {arr[k, 1].tolist()}"
        )
    outside = np.flatnonzero(np.any((arr[:, 1] < low) | (arr[:, 0] > high), axis=1))
    if outside.size:
        k = int(outside[0])
        raise InvalidInputError(
            f"region {k} {arr[k, 0].tolist()}..{arr[k, 1].tolist()} "
            f"is outside the bounds {low.tolist()}..{high.tolist()}"
        )
    return np.stack([np.maximum(arr[:, 0], low), np.minimum(arr[:, 1], high)], axis=1)


def segments_meet_boxes(a: FloatArray, b: FloatArray, boxes: FloatArray) -> NDArray[np.bool_]:
    """True for each segment ``a[e] -> b[e]`` that meets any box ``boxes[k] = [low, high]`` (slab test)."""
    if len(a) == 0 or len(boxes) == 0:
        return np.zeros(len(a), dtype=bool)
    hit = np.zeros(len(a), dtype=bool)
    seg_lo, seg_hi = np.minimum(a, b), np.maximum(a, b)
    for lo, hi in boxes:
        # bounding boxes first (cheap), the slab test only where they overlap
        k = np.flatnonzero(np.all((seg_hi >= lo) & (seg_lo <= hi), axis=1))
        if k.size == 0:
            continue
        p, direction = a[k], b[k] - a[k]
        tiny = np.abs(direction) < 1e-15
        safe = np.where(tiny, 1.0, direction)
        t1 = (lo - p) / safe
        t2 = (hi - p) / safe
        t_lo = np.where(tiny, -np.inf, np.minimum(t1, t2))
        t_hi = np.where(tiny, np.inf, np.maximum(t1, t2))
        inside_flat = ~tiny | ((p >= lo) & (p <= hi))
        enter = np.max(t_lo, axis=1)
        leave = np.min(t_hi, axis=1)
        hit[k] |= np.all(inside_flat, axis=1) & (enter <= leave) & (leave >= 0.0) & (enter <= 1.0)
    return hit


def points_in_boxes(q: FloatArray, boxes: FloatArray) -> NDArray[np.bool_]:
    inside = np.zeros(len(q), dtype=bool)
    for lo, hi in boxes:
        inside |= np.all((q >= lo) & (q <= hi), axis=1)
    return inside


def repair_forest(ctx: SearchContext, regions: FloatArray, trees: list[int] | None = None) -> ForestRepair:
    """Algorithm 3 lines 1-5 (or Algorithm 2 lines 5-7 on a merged tree) for the trees listed
    (default: all).  ``regions`` are checked boxes (see :func:`check_regions`)."""
    forest = ctx.forest
    out = ForestRepair()
    chosen = list(range(forest.tree_count)) if trees is None else list(trees)
    in_scope = np.zeros(forest.tree_count, dtype=bool)
    in_scope[chosen] = True
    n = forest.used
    alive = forest.alive & in_scope[np.maximum(forest.tree_ids, 0)]
    slots = np.flatnonzero(alive)
    # 1. invalidateNodes: nodes in a region, then the edges whose segment meets a region
    pos = forest.positions
    candidates = slots[points_in_boxes(pos[slots], regions)]
    invalid_nodes = candidates[~ctx.states_valid(pos[candidates])] if candidates.size else candidates
    roots = np.array(forest.roots, dtype=np.intp)
    dead_roots = np.intersect1d(invalid_nodes, roots)
    blocked: list[int] = []
    for r in dead_roots.tolist():
        tree = int(forest.tree_ids[r])
        blocked.append(tree)
        ctx.blocked.add(tree)
    invalid_nodes = np.setdiff1d(invalid_nodes, roots)
    if blocked:
        extra = slots[np.isin(forest.tree_ids[slots], blocked) & ~np.isin(slots, roots)]
        invalid_nodes = np.union1d(invalid_nodes, extra)
    is_invalid = np.zeros(n, dtype=bool)
    is_invalid[invalid_nodes] = True
    child = slots[(forest.parents[slots] >= 0) & ~is_invalid[slots]]
    child = child[~is_invalid[forest.parents[child]]]
    swept = child[segments_meet_boxes(pos[forest.parents[child]], pos[child], regions)]
    bad_edges = swept[~ctx.edges_valid(pos[forest.parents[swept]], pos[swept])] if swept.size else swept
    out.checked_edges += len(swept)
    out.invalidated_nodes = len(invalid_nodes)
    out.invalidated_edges = len(bad_edges)
    out.blocked_trees = tuple(sorted(blocked))
    for s in bad_edges.tolist():
        if forest.parents[s] >= 0:
            forest.detach(s)
    _, dropped = remove_nodes(ctx, invalid_nodes)
    out.dropped_connections += dropped
    out.removed_nodes += len(invalid_nodes)
    # 2. the cost field: re-evaluate state and edge costs, recompute costs-to-root top-down
    out.cost_changed_edges = _refresh_costs(ctx, in_scope)
    # 3. updateOrphans: every node of a cut-off subtree (cost inf, out of the spatial index)
    orphan_slots = np.flatnonzero(forest.alive & forest.orphaned & in_scope[np.maximum(forest.tree_ids, 0)])
    out.orphans = len(orphan_slots)
    # 4. rewireTree
    if orphan_slots.size:
        reconnected, rewired, checked = _rewire_queue(ctx, orphan_slots)
        out.reconnected_orphans, out.rewired_nodes = reconnected, rewired
        out.checked_edges += checked
        # 5. orphans beyond the queue's reach: bridge the frontier of each cut with one longer
        # collision-free edge, then let the queue spread from it (a few rounds)
        for _ in range(BRIDGE_ROUNDS):
            left = np.flatnonzero(forest.alive & forest.orphaned & in_scope[np.maximum(forest.tree_ids, 0)])
            if left.size == 0:
                break
            bridged, checked = _bridge_frontier(ctx, left)
            out.checked_edges += checked
            if bridged.size == 0:
                break
            out.bridged_orphans += len(bridged)
            reconnected = int(np.count_nonzero(~forest.orphaned[left]))
            rest = left[forest.alive[left] & forest.orphaned[left]]
            if rest.size:
                more, rewired, checked = _rewire_queue(ctx, rest)
                out.rewired_nodes += rewired
                out.checked_edges += checked
                reconnected += more
            out.reconnected_orphans += reconnected
    # orphans the queue could not reach stay (cost inf, never a parent): their edges are valid,
    # their connections still join other trees, and later insertions nearby re-adopt them
    out.orphans_left = int(np.count_nonzero(forest.alive & forest.orphaned))
    # the removed nodes and orphans are clustered around the regions: compact the indices
    # now, or every nearest query there (the re-growth samples there) steps over them
    for t in chosen:
        forest.index_of(t).compact(forest.positions)
    return out


def _refresh_costs(ctx: SearchContext, in_scope: NDArray[np.bool_]) -> int:
    forest = ctx.forest
    slots = np.flatnonzero(forest.alive & in_scope[np.maximum(forest.tree_ids, 0)])
    if slots.size == 0:
        return 0
    pos = forest.positions
    new_state = ctx.cost.states(pos[slots])
    forest.state_costs[slots] = new_state
    for t in np.flatnonzero(in_scope).tolist():
        if t < forest.tree_count:
            ctx.transition.set_statistics(t, forest.state_costs[forest.tree_slots(t)])
    child = slots[forest.parents[slots] >= 0]
    if child.size == 0:
        return 0
    new_edge = ctx.cost.segments(pos[forest.parents[child]], pos[child])
    old_edge = forest.edge_costs[child]
    changed = child[np.abs(new_edge - old_edge) > 1e-12 * (1.0 + np.abs(old_edge))]
    if changed.size:
        forest.set_edge_costs(child, new_edge)
        forest.recompute_costs(changed)
    return len(changed)


BRIDGE_ROUNDS = 4
"""Rounds of frontier bridging and rewire queue after the first queue (each round bridges every
cut's frontier once)."""
BRIDGE_FRONTIER = 16
"""Orphans per tree (the nearest to its rooted part) offered a bridge edge per round."""
BRIDGE_NEAREST = 8
"""Rooted nodes tried per frontier orphan (nearest first, within ``orphan_bridge_steps``)."""


def _bridge_frontier(ctx: SearchContext, orphan_slots: IntArray) -> tuple[IntArray, int]:
    """Re-parent, per tree, the frontier orphans (those nearest to the rooted part) to a rooted
    node farther than the neighbour radius but within ``orphan_bridge_steps`` steering steps,
    through one collision-free edge each (one batch per tree), cheapest cost-to-root first.

    The rewire queue reconnects an orphan only within the neighbour radius; when a subtree was
    cut by an obstacle the rooted side often ends a few steps away (the cut edge's parent side
    was pruned or removed), so a short bridge usually exists.  Returns (bridged slots, edges
    checked).
    """
    forest = ctx.forest
    pos = forest.positions
    reach = ctx.options.orphan_bridge_steps * ctx.step
    bridged: list[int] = []
    checked = 0
    tree_of = forest.tree_ids[orphan_slots]
    for t in np.unique(tree_of).tolist():
        orphans = orphan_slots[tree_of == t]
        rooted = forest.tree_slots(t)
        rooted = rooted[~forest.orphaned[rooted]]
        if rooted.size == 0 or reach <= 0:
            continue
        kd = cKDTree(pos[rooted])
        gap, _ = kd.query(pos[orphans])
        front = orphans[np.argsort(gap)[:BRIDGE_FRONTIER]]
        front = front[np.sort(gap)[: len(front)] <= reach]
        if front.size == 0:
            continue
        k = min(BRIDGE_NEAREST, len(rooted))
        dist, idx = kd.query(pos[front], k=k, distance_upper_bound=reach)
        dist, idx = dist.reshape(len(front), k), idx.reshape(len(front), k)
        row, col = np.nonzero(np.isfinite(dist))
        u, v = front[row], rooted[idx[row, col]]
        edge = ctx.cost.segments(pos[v], pos[u])
        through = forest.costs[v] + edge
        ok = ctx.edges_valid(pos[v], pos[u])
        checked += len(u)
        for j in np.flatnonzero(ok)[np.argsort(through[ok], kind="stable")].tolist():
            a, b = int(u[j]), int(v[j])
            if not forest.orphaned[a] or forest.orphaned[b] or not forest.alive[b]:
                continue  # bridged already (through a cheaper edge) or its parent side moved
            forest.set_parent(a, b, float(edge[j]))
            bridged.append(a)
    return np.array(bridged, dtype=np.intp), checked


def _rewire_queue(ctx: SearchContext, orphan_slots: IntArray, batch: int = 32) -> tuple[int, int, int]:
    """The rewire queue of thesis 5.4.1; returns (orphans reconnected, rooted nodes rewired, edges checked).

    The queue is processed in waves of the ``batch`` lowest-cost entries: their neighbourhoods
    are costed and collision-checked in one vectorised call each, and the improvements applied
    in ascending order of the cost they give (re-tested against the current costs).  A node
    improved by the wave joins the queue, so what one wave misses the next one does.
    """
    forest = ctx.forest
    pos = forest.positions
    orphan_tree = forest.tree_ids[orphan_slots]
    kd: dict[int, tuple[cKDTree, IntArray]] = {}
    for t in np.unique(orphan_tree).tolist():
        members = orphan_slots[orphan_tree == t]
        kd[t] = (cKDTree(pos[members]), members)
    # initial queue: rooted neighbours of every orphan
    heap: list[tuple[float, int]] = []
    seeds: set[int] = set()
    for t, (_, members) in kd.items():
        _, near = forest.near_many(t, pos[members], ctx.radius(t) * ctx.options.orphan_radius_factor)
        for v in np.unique(near).tolist():
            if v not in seeds:
                seeds.add(v)
                heap.append((float(forest.costs[v]), v))
    heapq.heapify(heap)
    reconnected = rewired = checked = 0
    while heap:
        wave: list[int] = []
        while heap and len(wave) < batch:
            cost_v, v = heapq.heappop(heap)
            if not forest.alive[v] or forest.orphaned[v]:
                continue
            if cost_v != forest.costs[v]:  # an ancestor's re-parenting moved it: queue it at its cost now
                heapq.heappush(heap, (float(forest.costs[v]), v))
                continue
            wave.append(v)
        if not wave:
            continue
        owners: list[IntArray] = []
        cands: list[IntArray] = []
        wave_arr = np.array(list(dict.fromkeys(wave)), dtype=np.intp)
        wave_tree = forest.tree_ids[wave_arr]
        rooted_too = ctx.options.repair_rewire_rooted
        for t in np.unique(wave_tree).tolist():
            group = wave_arr[wave_tree == t]
            radius = ctx.radius(t) * ctx.options.orphan_radius_factor
            if rooted_too:  # else only orphans can be re-parented: the rooted neighbours are not needed
                rows, hit = forest.near_many(t, pos[group], radius)
                owners.append(group[rows])
                cands.append(hit)
            if t in kd:
                tree_kd, members = kd[t]
                lists = tree_kd.query_ball_point(pos[group], radius)
                for row, found in enumerate(lists):
                    if found:
                        owners.append(np.full(len(found), group[row], dtype=np.intp))
                        cands.append(members[np.asarray(found, dtype=np.intp)])
        if not cands:
            continue
        cand = np.concatenate(cands)
        owner = np.concatenate(owners)
        # thesis 5.4.1: the queue reconnects orphans; with ``repair_rewire_rooted`` a rooted
        # neighbour whose cost drops through the popped node is re-parented too (RRTX's
        # rewireNeighbors inside reduceInconsistency).  Without it, only the candidates still
        # orphaned are costed: the segment costs (clearance integrals) of the others were 80 %
        # of a global re-plan's repair in the office tour (profiled, docs/tpp.md)
        keep = (cand != owner) & forest.alive[cand] & (forest.orphaned[cand] | rooted_too)
        cand, owner = cand[keep], owner[keep]
        if cand.size == 0:
            continue
        edge = ctx.cost.segments(pos[owner], pos[cand])
        through = forest.costs[owner] + edge
        drop = through < forest.costs[cand] - 1e-9 * (1.0 + through)
        better = np.isfinite(through) & (forest.orphaned[cand] | (drop if rooted_too else False))
        cand, owner, edge, through = cand[better], owner[better], edge[better], through[better]
        if cand.size == 0:
            continue
        ok = ctx.edges_valid(pos[owner], pos[cand])
        checked += len(cand)
        order = np.flatnonzero(ok)[np.argsort(through[ok], kind="stable")]
        for k in order.tolist():
            u, v, e = int(cand[k]), int(owner[k]), float(edge[k])
            if not forest.alive[u] or forest.orphaned[v] or not forest.costs[v] + e < forest.costs[u]:
                continue
            if not forest.orphaned[u]:
                # a rooted node (or an orphan reconnected earlier in this wave): rewire it when
                # its cost still drops and v is not below it
                if not rooted_too or not forest.costs[v] + e < forest.costs[u] - 1e-9 * (1.0 + forest.costs[u]):
                    continue
                if forest.is_ancestor(u, v):
                    continue
                forest.set_parent(u, v, e)
                rewired += 1
                heapq.heappush(heap, (float(forest.costs[u]), u))
                continue
            forest.set_parent(u, v, e)
            sub = forest.subtree(u)
            reconnected += len(sub)
            for w in sub.tolist():
                heapq.heappush(heap, (float(forest.costs[w]), w))
    return reconnected, rewired, checked
