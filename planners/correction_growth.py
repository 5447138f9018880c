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
from planners.local_correction import MergedTree, merge_pair_trees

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
    bad_nodes, bad_edges, bypass = removed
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
            side_tree = merge_pair_trees(
                forest,
                ctx.connections,
                trees[0],
                trees[-1],
                bad_nodes,
                bad_edges,
                bypass,
                root_slot=anchor,
                via_trees=trees,
            )
            side_pos = side_tree.forest.positions[: side_tree.forest.used]
    side_kd = cKDTree(side_pos) if len(side_pos) else None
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
        # try the robot and its side of the cut within the neighbour radius (one batch)
        radius = sub.radius(0)
        cands: list[int] = [-1] if np.linalg.norm(robot - q_new) <= radius else []
        if side_kd is not None:
            cands += sorted(side_kd.query_ball_point(q_new, radius))
        if not cands:
            continue
        ends = np.array([robot if c < 0 else side_pos[c] for c in cands])
        ok = ctx.edges_valid(np.repeat(q_new[None], len(ends), axis=0), ends)
        hits = np.flatnonzero(ok)
        if hits.size == 0:
            continue
        goal_part = mforest.positions[mforest.path_to_root(slot)]
        w = cands[int(hits[0])]
        if w < 0 or np.linalg.norm(robot - q_new) <= 1e-12:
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
