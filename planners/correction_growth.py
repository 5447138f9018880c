"""Short growth of the merged tree when it does not reach the robot (Algorithm 2's fallback).

After the local repair of the merged tree (:mod:`planners.local_correction`), the best-first
merge from the goal may not reach the robot's side of the change: the obstacle cut every edge
and connection between the two sides, and no bypass edge within the neighbour radius joins
them.  The two trees still cover the robot's side (that part of the merge is a valid tree of
its own), so a few new nodes usually bridge the cut.  Within a budget
(``correction_grow_time_s`` / ``correction_grow_iterations`` of
:class:`planners.multi_trrt_options.MultiTrrtOptions`) the merged tree grows
(RRT*-style insertion with the usual parent search, no transition test: the path must exist
first) with samples biased to the robot's side: near its frontier (its nodes nearest to the merged
tree), at the robot's configuration,
inside the changed regions grown by a few steps, or uniform.  After each new node the robot
and the robot's side within the neighbour radius are tried (one edge batch); the first
collision-free edge closes the path robot -> robot's side -> bridge -> merged tree -> goal.
Every edge of it is either a valid tree edge or checked here.

An event that cuts the old path in several places leaves valid nodes between the cuts that
belong to neither side.  When a new node reaches one of them by a checked edge, that node's
whole component (merged from there, :func:`~planners.tree_merge.merge_pair_trees`) is
hung below the new node in one operation (:meth:`planners.tree_store.Forest.add_subtree_bulk`)
and the robot is tried from every absorbed node, so the growth need not re-grow across it
(bench_repair's maze1_100 seed 0 event 1 failed for that reason before; 58-60 ms with it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from planners.insertion import SearchContext, insert_state
from planners.tree_merge import MergedTree, merge_pair_trees
from planners.tree_store import Forest

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = ["GrowthOutcome", "grow_to_robot"]

GROW_STEPS = 4.0
"""The changed regions are grown by this many steering steps for the region-biased samples."""
FRONTIER = 16
"""Nodes of the robot's side (the nearest to the merged tree) the biased samples are drawn near."""
FRONTIER_SPREAD = 2.0
"""Standard deviation of a frontier sample around its node, in steering steps."""
FRONTIER_REFRESH = 8
"""New merged nodes between two refreshes of the frontier."""
ATTACH_CANDIDATES = 16
"""The robot is tried against this many nearest nodes of its side of the cut (one batch)."""


@dataclass(frozen=True)
class GrowthOutcome:
    """What the short growth did; ``states`` is the path robot -> goal (None: budget spent)."""

    states: FloatArray | None
    iterations: int
    nodes_added: int
    time_s: float


def grow_to_robot(
    ctx: SearchContext,
    sub: SearchContext,
    merged: MergedTree,
    trees: tuple[int, ...],
    robot: FloatArray,
    removed: tuple[IntArray | None, IntArray | None, tuple[IntArray, IntArray, FloatArray] | None],
    regions: FloatArray | None,
    bounds: tuple[FloatArray, FloatArray],
    rng: np.random.Generator,
    deadline: float = math.inf,
    clock: Callable[[], float] = time.perf_counter,
) -> GrowthOutcome:
    """Grow ``merged`` (the context ``sub``) until it reaches the robot (see the module docstring).

    ``ctx`` is the planner's context (its forest holds the merged ``trees``, start and goal
    among them); ``removed`` = (invalid nodes, invalid edges, bypass edges) of the local repair.
    ``deadline``: a ``clock()`` instant the growth stops at too (the robot waits for the
    correction, or drives on its free prefix meanwhile; the budget ``correction_grow_time_s``,
    in the same clock, holds in any case).
    """
    started = clock()
    opts = ctx.options
    forest = ctx.forest
    mforest = merged.forest
    low, high = bounds
    d = forest.dimension
    step = ctx.step
    nodes_before = mforest.node_count
    # the robot's side: the pair's valid nodes the merge from the goal did not reach, as a
    # tree rooted at the node the robot attaches to
    bad_nodes = removed[0]

    def merge_from(root_slot: int) -> MergedTree:
        """The pair's valid trees (after the local repair) merged from ``root_slot``."""
        return merge_pair_trees(
            forest, ctx.connections, trees[0], trees[-1], *removed, root_slot=root_slot, via_trees=trees
        )

    reached = np.zeros(forest.used, dtype=bool)
    reached[merged.source_slot[merged.source_slot >= 0]] = True
    side = forest.alive & np.isin(forest.tree_ids, list(trees)) & ~reached
    if bad_nodes is not None:
        side[bad_nodes] = False
    side_slots = np.flatnonzero(side)
    side_pos = np.zeros((0, d))
    side_tree: MergedTree | None = None
    if side_slots.size:
        dist = np.linalg.norm(forest.positions[side_slots] - robot, axis=1)
        order = side_slots[np.argsort(dist)[:ATTACH_CANDIDATES]]
        ok = ctx.edges_valid(np.repeat(robot[None], len(order), axis=0), forest.positions[order])
        if np.any(ok):
            anchor = int(order[int(np.flatnonzero(ok)[0])])
            side_tree = merge_from(anchor)
            side_pos = side_tree.forest.positions[: side_tree.forest.used]
    side_kd = cKDTree(side_pos) if len(side_pos) else None
    # the nodes between two cuts: unreached by the merge from the goal and not on the robot's
    # side either (an event that cuts the old path in several places leaves such components);
    # the growth absorbs a component when it touches it, so it need not grow across it
    middle = side.copy()
    if side_tree is not None:
        middle[side_tree.source_slot[side_tree.source_slot >= 0]] = False
    middle_slots = np.flatnonzero(middle)
    middle_kd = cKDTree(forest.positions[middle_slots]) if middle_slots.size else None
    absorbed = np.zeros(forest.used, dtype=bool)
    # the frontier: the robot side's nodes nearest to the merged tree (refreshed as it grows)
    frontier = side_pos
    frontier_at = -1
    grown = None
    if regions is not None and len(regions):
        grown = np.stack(
            [np.maximum(regions[:, 0] - GROW_STEPS * step, low), np.minimum(regions[:, 1] + GROW_STEPS * step, high)],
            axis=1,
        )
    iterations = 0
    while iterations < opts.correction_grow_iterations or not opts.correction_grow_iterations:
        now = clock()
        if now - started >= opts.correction_grow_time_s or now >= deadline:
            break
        iterations += 1
        if len(side_pos) and (frontier_at < 0 or mforest.node_count >= frontier_at + FRONTIER_REFRESH):
            gap, _ = cKDTree(mforest.positions[: mforest.used][mforest.alive]).query(side_pos)
            frontier = side_pos[np.argsort(gap)[:FRONTIER]]
            frontier_at = mforest.node_count
        u = float(rng.random())
        if u < 0.5 and len(frontier):
            q_rand = frontier[int(rng.integers(len(frontier)))] + rng.normal(0.0, FRONTIER_SPREAD * step, d)
        elif u < 0.65:
            q_rand = robot.copy()
        elif u < 0.85 and grown is not None:
            box = grown[int(rng.integers(len(grown)))]
            q_rand = box[0] + rng.random(d) * (box[1] - box[0])
        else:
            q_rand = low + rng.random(d) * (high - low)
        q_rand = np.clip(q_rand, low, high)
        near, dist_near = mforest.nearest(0, q_rand)
        if near < 0 or dist_near <= 1e-12:
            continue
        q_near = mforest.positions[near]
        q_new = q_near + (q_rand - q_near) * (step / dist_near) if dist_near > step else q_rand
        if not bool(ctx.states_valid(q_new[None])[0]):
            continue
        c_new = float(ctx.cost.states(q_new[None])[0])
        added = insert_state(sub, q_new, c_new, [0], [near], rewire=True)
        slot = added.get(0)
        if slot is None:
            continue
        radius = sub.radius(0)
        new_slots = [slot]
        if middle_kd is not None:
            touched = _touch_middle(ctx, q_new, radius, middle_kd, middle_slots, absorbed)
            if touched >= 0:
                comp = merge_from(touched)
                new_slots += _absorb(ctx, mforest, slot, comp, absorbed)
        # try the robot and its side of the cut within the neighbour radius (one batch)
        closed = _close(ctx, mforest, np.array(new_slots, dtype=np.intp), robot, radius, side_kd, side_pos)
        if closed is None:
            continue
        slot, w = closed
        goal_part = mforest.positions[mforest.path_to_root(slot)]
        if w < 0 or np.linalg.norm(robot - mforest.positions[slot]) <= 1e-12:
            states = np.vstack([robot[None], goal_part])
        else:
            assert side_tree is not None
            robot_part = side_tree.forest.positions[side_tree.forest.path_to_root(w)[::-1]]
            states = np.vstack([robot[None], robot_part, goal_part])
        keep = np.concatenate([[True], np.linalg.norm(np.diff(states, axis=0), axis=1) > 1e-12])
        return GrowthOutcome(
            np.asarray(states[keep], dtype=np.float64),
            iterations,
            mforest.node_count - nodes_before,
            clock() - started,
        )
    return GrowthOutcome(None, iterations, mforest.node_count - nodes_before, clock() - started)


CLOSE_CANDIDATES = 64
"""Edges checked at most per attempt to close the path (cheapest first)."""


def _touch_middle(
    ctx: SearchContext,
    q_new: FloatArray,
    radius: float,
    middle_kd: cKDTree,
    middle_slots: IntArray,
    absorbed: NDArray[np.bool_],
) -> int:
    """The nearest node between the cuts, not yet absorbed, that ``q_new`` reaches by a
    collision-free edge within ``radius`` (-1: none)."""
    hits = np.asarray(middle_kd.query_ball_point(q_new, radius), dtype=np.intp)
    if hits.size == 0:
        return -1
    slots = middle_slots[hits]
    slots = slots[~absorbed[slots]]
    if slots.size == 0:
        return -1
    pos = ctx.forest.positions[slots]
    order = np.argsort(np.linalg.norm(pos - q_new, axis=1))[:CLOSE_CANDIDATES]
    ok = ctx.edges_valid(np.repeat(q_new[None], len(order), axis=0), pos[order])
    found = np.flatnonzero(ok)
    return int(slots[order[found[0]]]) if found.size else -1


def _absorb(ctx: SearchContext, mforest: Forest, at: int, comp: MergedTree, absorbed: NDArray[np.bool_]) -> list[int]:
    """Hang the component ``comp`` (a tree rooted at the touched node) below merged slot ``at``
    (the new node, whose edge to the touched node was checked) in one bulk operation; returns
    the new merged slots."""
    cforest = comp.forest
    root = cforest.roots[0]
    order = cforest.subtree(root)  # parents first
    local = np.full(cforest.used, -1, dtype=np.intp)
    local[order] = np.arange(len(order))
    parents = np.where(cforest.parents[order] >= 0, local[np.maximum(cforest.parents[order], 0)], -1)
    e = float(ctx.cost.segments(mforest.positions[at][None], cforest.positions[root][None])[0])
    edges = cforest.edge_costs[order].copy()
    edges[0] = e
    costs = mforest.costs[at] + e + cforest.costs[order]
    slots = mforest.add_subtree_bulk(0, at, cforest.positions[order], parents, edges, cforest.state_costs[order], costs)
    src = comp.source_slot[order]
    absorbed[src[src >= 0]] = True
    # the merge keeps one copy of a connection state: its twins (the same state in the other
    # trees) are absorbed with it, or a later touch of a twin would absorb the component again
    a, b, _, _ = ctx.connections.arrays()
    for _ in range(4):
        hit = absorbed[a] != absorbed[b]
        if not np.any(hit):
            break
        absorbed[a[hit]] = True
        absorbed[b[hit]] = True
    return list(slots.tolist())


def _close(
    ctx: SearchContext,
    mforest: Forest,
    slots: IntArray,
    robot: FloatArray,
    radius: float,
    side_kd: cKDTree | None,
    side_pos: FloatArray,
) -> tuple[int, int] | None:
    """A collision-free edge from one of the merged ``slots`` to the robot (-1) or to a node of
    the robot's side within ``radius``, cheapest first: (merged slot, side row) or None."""
    pos = mforest.positions[slots]
    pairs_m: list[IntArray] = []
    pairs_w: list[IntArray] = []
    near_robot = np.flatnonzero(np.linalg.norm(pos - robot, axis=1) <= radius)
    pairs_m.append(near_robot)
    pairs_w.append(np.full(len(near_robot), -1, dtype=np.intp))
    if side_kd is not None:
        for k, hits in enumerate(side_kd.query_ball_point(pos, radius)):
            if hits:
                pairs_m.append(np.full(len(hits), k, dtype=np.intp))
                pairs_w.append(np.asarray(sorted(hits), dtype=np.intp))
    rows = np.concatenate(pairs_m)
    ws = np.concatenate(pairs_w)
    if rows.size == 0:
        return None
    ends = np.repeat(robot[None, :], len(ws), axis=0)  # -1: the robot itself (side_pos may be empty)
    on_side = ws >= 0
    ends[on_side] = side_pos[ws[on_side]]
    if len(slots) > 1:  # several candidates (an absorbed component): the cheapest first
        through = mforest.costs[slots[rows]] + np.linalg.norm(ends - pos[rows], axis=1)
        order = np.argsort(through, kind="stable")[:CLOSE_CANDIDATES]
        rows, ws, ends = rows[order], ws[order], ends[order]
    ok = ctx.edges_valid(pos[rows], ends)
    hits = np.flatnonzero(ok)
    if hits.size == 0:
        return None
    h = int(hits[0])
    return int(slots[rows[h]]), int(ws[h])
