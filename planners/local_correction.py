"""Local path correction (thesis 5.4.1, Algorithm 2): one pair's trees merged, the robot re-attached.

The trees of the pair being executed, ``T_i`` (rooted at the start landmark) and ``T_j``
(rooted at the goal), are merged into one tree ``T_merge`` rooted at the goal: a best-first
expansion from ``l_j`` over both trees' nodes, where the next node added is always the one
with the lowest cost to ``l_j`` through the tree built so far (Dijkstra over both trees'
edges plus their shared connection states, which are one state held by both trees).  The
original trees are not touched (other pairs use them).  Rooting at the goal means the root
never moves while the robot does (thesis 2.1.2).  The merge itself is
:func:`planners.tree_merge.merge_pair_trees` (re-exported here).

The WHOLE correction is bounded by a deadline when one is given (the robot waits for it, or
drives on the known-free part of its route meanwhile).  No step starts once the deadline has
passed, and every step is bounded: the local repair's node and edge checks and the bypass
step's edge checks run in chunks of :data:`CHECK_CHUNK` with the deadline looked at before each
chunk (the first one too), a merge of the pair's trees (one scipy Dijkstra) starts only before
the deadline (then the robot is attached to it, a bounded batch of edge checks, whatever the
clock says: the merge's work is kept) and a later merge (after the bypass edges, or inside the
growth) only when the time left is at least what the first merge took, the growth looks at it
every iteration, and the final shortcut runs pass by pass (``post_process`` is one triplet
pass) with a look before each.  So a correction ends within its deadline plus one such step
(session 8 saw 51 ms against 50 ms: the merge after the last chunk and the whole shortcut were
not looked at).  The longest step is the first merge, which grows with the pair's trees (about
5 ms at 3000 merged nodes, 40-70 ms at 55 000 on a loaded machine): pruning (``max_nodes``)
bounds it.  A correction stopped by its deadline says so (``deadline_hit``, ``message``).

Then, when changed regions are given, Algorithm 2 lines 5-7 run on the merge, vectorised
(:func:`_local_repair`: invalid nodes and edges left out, bypass edges between valid neighbours
around the regions added, the best-first merge as the rewire queue), the robot's configuration
is inserted with the usual parent search (the cheapest neighbour with a
collision-free edge) and the new path runs from it down the tree to the goal (line 8).  The
new and old costs are returned; the caller applies Eq. 5.2 (global re-planning when the new
cost exceeds eta_d times the old one; Algorithm 2 line 10 writes the factor as 1 + eta).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from planners.connections import ConnectionSet
from planners.correction_growth import grow_to_robot
from planners.insertion import SearchContext, parent_candidates
from planners.repair import ForestRepair, points_in_boxes, segments_meet_boxes
from planners.transition_test import TransitionTest
from planners.tree_merge import MergedTree, merge_pair_trees

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

Clock = Callable[[], float]

__all__ = ["CHECK_CHUNK", "MergedTree", "PathCorrection", "correct_path", "merge_pair_trees", "remaining_path"]

CHECK_CHUNK = 256
"""Edges (or states) checked between two looks at the deadline (one chunk of a disc robot's checks takes a
few milliseconds: the granularity of a correction's deadline)."""


@dataclass(frozen=True)
class PathCorrection:
    """Result of :meth:`MultiTrrtStar.local_path_correction`."""

    status: str
    """``EXACT_SOLUTION`` (a new path), ``TIMEOUT`` (no collision-free edge from the robot's
    configuration to the merged tree: the trees hold no path; re-plan globally)."""
    path: FloatArray
    """(N, d) from the robot's configuration to the goal landmark (empty (0, d) without a path)."""
    new_cost: float
    """Eq. 4.1 cost of ``path`` (inf without a path)."""
    old_cost: float
    """Eq. 4.1 cost of the rest of the old path from the robot's configuration (inf without one)."""
    time_s: float
    merged_nodes: int = 0
    """Nodes of the merged tree (after its repair)."""
    repair: ForestRepair | None = None
    """What the repair of the merged tree changed (None when no region was given)."""
    message: str = ""
    grown_nodes: int = 0
    """Nodes added by the short growth of the merged tree (0: the merge reached the robot;
    see :mod:`planners.correction_growth`)."""
    grow_iterations: int = 0
    """Iterations of that growth (0: none was needed or allowed)."""
    deadline_hit: str = ""
    """The step the deadline stopped (``local_repair``, ``bypass``, ``growth``, ``shortcut``;
    empty: the correction ran to its end).  A ``bypass`` stop keeps the edges checked so far."""

    @property
    def exceeds(self) -> float:
        """new_cost / old_cost (Eq. 5.2's ratio; inf when the old cost is 0 or unknown)."""
        if not np.isfinite(self.old_cost) or self.old_cost <= 0:
            return float("inf")
        return float(self.new_cost / self.old_cost)


def _valid_until(
    check: Callable[..., NDArray[np.bool_]], arrays: tuple[FloatArray, ...], deadline: float, clock: Clock
) -> tuple[NDArray[np.bool_], int]:
    """``check(*arrays)`` in chunks of :data:`CHECK_CHUNK` rows, looking at ``deadline`` before
    every chunk (the first one too): (the validity of the first ``n`` rows, ``n``); ``n`` is
    short of the row count only when the deadline came."""
    n = len(arrays[0])
    if not math.isfinite(deadline):
        return (check(*arrays) if n else np.zeros(0, dtype=bool)), n
    ok = np.zeros(n, dtype=bool)
    done = 0
    while done < n and clock() < deadline:
        end = min(n, done + CHECK_CHUNK)
        ok[done:end] = check(*(x[done:end] for x in arrays))
        done = end
    return ok[:done], done


def _edges_valid_until(
    ctx: SearchContext, a: FloatArray, b: FloatArray, deadline: float, clock: Clock
) -> tuple[NDArray[np.bool_], int]:
    """``ctx.edges_valid`` in chunks up to ``deadline`` (:func:`_valid_until`)."""
    return _valid_until(ctx.edges_valid, (a, b), deadline, clock)


def _local_repair(
    ctx: SearchContext,
    trees: tuple[int, ...],
    regions: FloatArray,
    deadline: float = math.inf,
    clock: Clock = time.perf_counter,
) -> tuple[IntArray, IntArray, ForestRepair, bool]:
    """Algorithm 2 lines 5-7 for the merge, vectorised, without touching the planner's trees.

    invalidateNodes: the pair's nodes inside a region are re-checked (one batch) and the edges
    whose swept segment meets a region (one batch).  updateOrphans / rewireTree: the nodes cut
    off are those the best-first merge no longer reaches; what reconnects them are the bypass
    edges (:func:`_bypass_edges`, computed only when the merge without them does not reach the
    robot: most changes leave a way around in the trees, and the bypass batch is the bulk of a
    correction's collision checks).  The merge's best-first expansion (lowest cost to the goal
    first, relaxing every edge) then is the rewire queue ordered by cost-to-root of RRTX's
    reduceInconsistency, over the tree edges plus these new ones.

    The last value is False when ``deadline`` stopped the node or edge checks (the merge would not
    be safe).
    """
    forest = ctx.forest
    out = ForestRepair()
    members = np.flatnonzero(forest.alive & np.isin(forest.tree_ids, list(trees)))
    pos = forest.positions
    inside = members[points_in_boxes(pos[members], regions)]
    fine, checked = _valid_until(ctx.states_valid, (pos[inside],), deadline, clock)
    if checked < len(inside):
        return inside[:0], inside[:0], out, False
    bad_nodes = inside[~fine]
    roots = np.array([forest.roots[t] for t in trees], dtype=np.intp)
    bad_nodes = np.setdiff1d(bad_nodes, roots)
    is_bad = np.zeros(forest.used, dtype=bool)
    is_bad[bad_nodes] = True
    child = members[(forest.parents[members] >= 0) & ~is_bad[members]]
    child = child[~is_bad[forest.parents[child]]]
    swept = child[segments_meet_boxes(pos[forest.parents[child]], pos[child], regions)]
    ok, done = _edges_valid_until(ctx, pos[forest.parents[swept]], pos[swept], deadline, clock)
    bad_edges = swept[:done][~ok]
    out.invalidated_nodes = len(bad_nodes)
    out.invalidated_edges = len(bad_edges)
    out.checked_edges += done
    return bad_nodes, bad_edges, out, done == len(swept)


def _bypass_edges(
    ctx: SearchContext,
    trees: tuple[int, ...],
    regions: FloatArray,
    bad_nodes: IntArray,
    out: ForestRepair,
    deadline: float = math.inf,
    clock: Clock = time.perf_counter,
) -> tuple[tuple[IntArray, IntArray, FloatArray], bool]:
    """rewireTree's new edges: every pair of valid nodes of ``trees`` within the neighbour radius
    around the regions, checked (in chunks up to ``deadline``) and costed (counted in ``out``).
    The flag is False when the deadline stopped the checks: the edges checked so far are kept
    (each one is collision-free), the rest are not tried."""
    from scipy.spatial import cKDTree

    forest = ctx.forest
    pos = forest.positions
    members = np.flatnonzero(forest.alive & np.isin(forest.tree_ids, list(trees)))
    is_bad = np.zeros(forest.used, dtype=bool)
    is_bad[bad_nodes] = True
    radius = max(ctx.radius(t) for t in trees)
    grown = np.stack([regions[:, 0] - radius, regions[:, 1] + radius], axis=1)
    around = members[points_in_boxes(pos[members], grown) & ~is_bad[members]]
    bypass = (np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros(0))
    complete = True
    if len(around) > 1:
        pairs = cKDTree(pos[around]).query_pairs(radius, output_type="ndarray")
        if len(pairs):
            a, b = around[pairs[:, 0]], around[pairs[:, 1]]
            apart = np.linalg.norm(pos[a] - pos[b], axis=1) > 1e-12
            a, b = a[apart], b[apart]
            ok, done = _edges_valid_until(ctx, pos[a], pos[b], deadline, clock)
            complete = done == len(a)
            out.checked_edges += done
            a, b = a[:done][ok], b[:done][ok]
            bypass = (a, b, ctx.cost.segments(pos[a], pos[b]))
    out.bypass_edges = len(bypass[0])
    return bypass, complete


def _merge(
    ctx: SearchContext,
    start_tree: int,
    goal_tree: int,
    via: tuple[int, ...],
    removed: tuple[IntArray | None, IntArray | None, tuple[IntArray, IntArray, FloatArray] | None],
) -> tuple[MergedTree, SearchContext]:
    """The merged tree (left-out nodes and edges, bypass edges) and a search context over it."""
    merged = merge_pair_trees(ctx.forest, ctx.connections, start_tree, goal_tree, *removed, via_trees=via)
    sub = SearchContext(
        forest=merged.forest,
        connections=ConnectionSet(),
        transition=TransitionTest(1, ctx.transition.options),
        cost=ctx.cost,
        edges_valid=ctx.edges_valid,
        states_valid=ctx.states_valid,
        options=replace(ctx.options, max_nodes=0),
        step=ctx.step,
        eta=ctx.eta,
        volume=ctx.volume,
    )
    return merged, sub


def _attach(ctx: SearchContext, sub: SearchContext, robot_state: FloatArray) -> FloatArray | None:
    """Line 8: the robot joins the merged tree through its cheapest collision-free neighbour (or,
    failing that, the cheapest of a wider ball, bounded work); its path down to the goal, or None."""
    forest = sub.forest
    nearest, dist = forest.nearest(0, robot_state)
    if nearest < 0:
        return None
    if dist <= 1e-12:
        return np.asarray(forest.positions[forest.path_to_root(nearest)], dtype=np.float64)
    found = parent_candidates(sub, robot_state, [0], [nearest], stop_early=False)
    at = int(found.parent_at[0])
    if at >= 0:
        parent = int(found.cand[at])
    else:
        wider = forest.near(0, robot_state, max(2.0 * dist, 2.0 * sub.radius(0)))
        through = forest.costs[wider] + np.linalg.norm(forest.positions[wider] - robot_state, axis=1)
        order = wider[np.argsort(through)][:64]
        ok = ctx.edges_valid(np.repeat(robot_state[None], len(order), axis=0), forest.positions[order])
        hits = np.flatnonzero(ok)
        if hits.size == 0:
            return None
        parent = int(order[hits[0]])
    return np.vstack([robot_state[None], forest.positions[forest.path_to_root(parent)]])


def remaining_path(path: FloatArray, robot_state: FloatArray) -> FloatArray:
    """The rest of ``path`` from its point closest to ``robot_state``, starting at the robot."""
    a, b = path[:-1], path[1:]
    ab = b - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    t = np.clip(np.einsum("ij,ij->i", robot_state - a, ab) / denom, 0.0, 1.0)
    closest = a + t[:, None] * ab
    k = int(np.argmin(np.linalg.norm(closest - robot_state, axis=1)))
    rest = [robot_state[None]]
    if np.linalg.norm(closest[k] - robot_state) > 1e-12:
        rest.append(closest[k][None])
    rest.append(path[k + 1 :])
    out = np.vstack(rest)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(out, axis=0), axis=1) > 1e-12])
    return np.asarray(out[keep], dtype=np.float64)


def correct_path(
    ctx: SearchContext,
    start_tree: int,
    goal_tree: int,
    robot_state: FloatArray,
    old_path: FloatArray | None,
    regions: FloatArray | None,
    post_process: object = None,
    bounds: tuple[FloatArray, FloatArray] | None = None,
    rng: np.random.Generator | None = None,
    deadline: float = math.inf,
    clock: Clock = time.perf_counter,
) -> PathCorrection:
    """Algorithm 2 lines 4-9 on the planner's forest (see the module docstring).

    ``post_process(states) -> states``: one shortcut pass (the same states or fewer, never a
    costlier path), repeated until a pass removes no state or the deadline comes.

    ``bounds`` (low, high) and ``rng``: for the short growth of the merged tree when it does
    not reach the robot (:mod:`planners.correction_growth`; without them, no growth).
    ``deadline``: a ``clock()`` instant the whole correction stops at (local repair, bypass,
    growth and the final shortcut; ``clock`` is ``time.perf_counter`` unless given, e.g.
    ``time.process_time`` for a CPU-time budget).
    """
    started = clock()
    d = ctx.forest.dimension
    none = np.zeros((0, d))
    # the trees merged: the pair's two, plus, when paths may chain trees (graph_paths), every
    # other tree that can carry a path (not blocked, not virtual: thesis 4.4's joined trees)
    via: tuple[int, ...] = ()
    if ctx.options.graph_paths and ctx.options.correction_merge_all_trees:
        via = tuple(t for t in range(ctx.forest.tree_count) if t not in ctx.blocked and t not in ctx.virtual)
    trees = tuple(sorted({start_tree, goal_tree, *via}))
    old_cost = float("inf")
    if old_path is not None and len(old_path) >= 2:
        rest = remaining_path(old_path, robot_state)
        old_cost = float(np.sum(ctx.cost.segments(rest[:-1], rest[1:]))) if len(rest) > 1 else 0.0

    def stopped(
        step: str, message: str, nodes: int, fixed: ForestRepair | None, grown: int = 0, it: int = 0
    ) -> PathCorrection:
        return PathCorrection(
            "TIMEOUT", none, float("inf"), old_cost, clock() - started, nodes, fixed, message, grown, it, step
        )

    fixed = None
    removed: tuple[IntArray | None, IntArray | None, tuple[IntArray, IntArray, FloatArray] | None] = (None, None, None)
    if regions is not None and len(regions):
        bad_nodes, bad_edges, fixed, complete = _local_repair(ctx, trees, regions, deadline, clock)
        if not complete:
            return stopped(
                "local_repair",
                f"deadline reached in the local repair ({fixed.checked_edges} edges checked): re-plan globally",
                0,
                fixed,
            )
        removed = (bad_nodes, bad_edges, None)
    merge_from = clock()
    if merge_from >= deadline:  # the merge is the local repair's rewire queue (Algorithm 2 line 7)
        return stopped("local_repair", "deadline reached before the merge of the trees: re-plan globally", 0, fixed)
    merged, sub = _merge(ctx, start_tree, goal_tree, via, removed)
    merge_s = clock() - merge_from  # what a later merge over these trees will take, about
    # the robot's attachment is the end of the merge step (one batch of at most a few dozen edge
    # checks): a merge that ran past the deadline is not thrown away
    states = _attach(ctx, sub, robot_state)
    bypass_complete = True
    if states is None and fixed is not None and clock() < deadline:
        # the trees alone do not reach the robot any more: add the bypass edges (rewireTree)
        assert regions is not None and removed[0] is not None
        bypass, bypass_complete = _bypass_edges(ctx, trees, regions, removed[0], fixed, deadline, clock)
        if not bypass_complete or clock() + merge_s >= deadline:
            return stopped(
                "bypass",
                f"deadline reached in the bypass step ({fixed.checked_edges} edges checked, no time left "
                f"for a merge of {merge_s:.3f} s): re-plan globally",
                merged.forest.node_count,
                fixed,
            )
        removed = (removed[0], removed[1], bypass)
        merged, sub = _merge(ctx, start_tree, goal_tree, via, removed)
        states = _attach(ctx, sub, robot_state)
    if fixed is not None:
        members = int(np.count_nonzero(ctx.forest.alive & np.isin(ctx.forest.tree_ids, list(trees))))
        fixed.orphans = max(0, members - fixed.invalidated_nodes - merged.forest.node_count)
    forest = merged.forest
    if forest.node_count == 0:
        return PathCorrection(
            "TIMEOUT", none, float("inf"), old_cost, clock() - started, 0, fixed, "the merged tree is empty"
        )
    grown_nodes = grown_iterations = 0
    message = ""
    if states is None:
        # the merge does not reach the robot: a short growth of the merged tree, in budget (its
        # set-up merges the robot's side of the cut: not started without the time for a merge)
        message = "no collision-free edge from the robot's configuration to the merged tree"
        if clock() + merge_s >= deadline:
            step = "bypass" if fixed is not None else "local_repair"
            return stopped(
                step, f"{message}; deadline reached before the growth: re-plan globally", forest.node_count, fixed
            )
        if bounds is None or rng is None or ctx.options.correction_grow_time_s <= 0:
            return stopped("", message, forest.node_count, fixed)
        grown = grow_to_robot(ctx, sub, merged, trees, robot_state, removed, regions, bounds, rng, deadline, clock)
        grown_nodes, grown_iterations = grown.nodes_added, grown.iterations
        if grown.states is None:
            return stopped(
                "growth" if clock() >= deadline else "",
                f"{message}, nor after a short growth ({grown.iterations} iterations, "
                f"{grown.nodes_added} nodes, {grown.time_s:.3f} s): re-plan globally",
                forest.node_count,
                fixed,
                grown.nodes_added,
                grown.iterations,
            )
        states = grown.states
        message = f"reached by a short growth of the merged tree ({grown.nodes_added} nodes)"
    states = np.asarray(states, dtype=np.float64)
    hit = ""
    if callable(post_process):
        # the shortcut pass by pass (each one batch of edge checks), until a pass removes no
        # state or the deadline comes
        passes = 0
        while len(states) > 2:
            if clock() >= deadline:
                hit = "shortcut"
                message = (
                    message + "; " if message else ""
                ) + f"shortcut stopped by the deadline after {passes} passes"
                break
            shorter = np.asarray(post_process(states), dtype=np.float64)
            passes += 1
            if len(shorter) >= len(states):
                break
            states = shorter
    cost = float(np.sum(ctx.cost.segments(states[:-1], states[1:]))) if len(states) > 1 else 0.0
    return PathCorrection(
        "EXACT_SOLUTION",
        states,
        cost,
        old_cost,
        clock() - started,
        forest.node_count,
        fixed,
        message,
        grown_nodes,
        grown_iterations,
        hit,
    )
