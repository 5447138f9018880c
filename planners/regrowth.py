"""Re-growth after a repair: the trees of the pairs a repair left without a path keep expanding.

The rewire queue of :mod:`planners.repair` reconnects an orphan only through a rooted node of
its own tree within reach.  An obstacle across a thin branch (a maze corridor, a gap between
two clutter obstacles) leaves whole subtrees with no such node: they stay orphans and the pairs
whose paths ran through them have none.  A way around may still exist; finding it needs new
nodes.  So, within a budget (``regrow_time_s``, ``regrow_iterations`` of
:class:`planners.multi_trrt_options.MultiTrrtOptions`), the planner continues Algorithm 1 on
the trees of those pairs only, with the sample of line 7 biased (``regrow_bias``) half to the
neighbourhood of an orphan of the expanding tree, one of the few nearest to the tree's rooted
part (the frontier of the cut: a node placed there re-adopts the orphans around it through
the insertion's rewiring, subtree and connections included) and half to the
changed regions grown by a few steps (where the way around is), until every such pair has a
path again or the budget is spent.  A pair whose every way is blocked keeps no path (``inf``):
the budget bounds the time spent finding that out.

Three more things make the budget go further: every few checks :func:`bridge_trees` tries
connectTrees between the existing nodes of two tree groups the change split (the trees overlap
where they grew side by side); each sample is followed by RRT-Connect's CONNECT (up to
``CONNECT_STEPS`` extensions toward it); and while re-growing, the transition test is skipped
and pruning at the node cap replaces the tree's least useful childless node even when the new
node is less useful (``SearchContext.regrowing``; a detour skirts the new obstacle, where the
clearance cost and Eq. 5.3's usefulness are high by nature).  The cap still holds, and no best
pair cost rises (a childless non-connection node carries no landmark path).

This is the thesis's "planning continues on the repaired trees" (5.4.2, Algorithm 3) made
part of the repair, with RRTX's choice of where to sample after a change (near the orphans).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ompl_ext.spaces import space_bounds
from planners.pruning import best_path_slots

if TYPE_CHECKING:
    from planners.multi_trrt_star import MultiTrrtStar

FloatArray = NDArray[np.float64]

logger = logging.getLogger(__name__)

__all__ = ["RegrowthReport", "disconnected_pairs", "regrow", "tree_pair_costs"]

FRONTIER = 16
"""Orphans nearest to their tree's rooted nodes that the orphan-biased samples are drawn near."""
FRONTIER_SPREAD = 2.0
"""Standard deviation of a frontier sample around its orphan, in steering steps."""
BRIDGE_BATCH = 64
"""Candidate node pairs checked per batch by :func:`bridge_trees`."""
BRIDGE_TRIES = 256
"""Candidate node pairs tried at most per two groups of trees."""
BRIDGE_EVERY = 4
"""Checks of the targets between two rounds of :func:`bridge_trees` during the re-growth."""
CONNECT_STEPS = 10
"""Extensions toward one sample at most (RRT-Connect's CONNECT), each an iteration of the budget."""
CHECK_EVERY = 32
"""Iterations between two checks of the targets (one Dijkstra over the forest per check)."""
GROW_STEPS = 4.0
"""The changed regions are grown by this many steering steps for the region-biased samples."""


@dataclass(frozen=True)
class RegrowthReport:
    """What the re-growth after one repair did."""

    target_pairs: tuple[tuple[int, int], ...]
    """Pairs (i < j) without a path after the repair, both trees unblocked: the targets."""
    reconnected_pairs: tuple[tuple[int, int], ...]
    """Targets that have a path again when the re-growth ended."""
    iterations: int
    """Iterations of Alg. 1 run (samples drawn)."""
    nodes_added: int
    """Net change of the node count (pruning at N_max may hold it at the cap)."""
    time_s: float
    budget_spent: bool
    """True when the re-growth stopped at its time or iteration budget (some target left)."""


def tree_pair_costs(planner: MultiTrrtStar) -> FloatArray:
    """The best tree cost of every landmark pair (inf: no path), without assembling the paths
    (no shortcutting): a cheap connectivity check between slices of growth."""
    return np.asarray(planner._pair_tree_costs(), dtype=np.float64)


def disconnected_pairs(planner: MultiTrrtStar) -> list[tuple[int, int]]:
    """Pairs (i < j) whose trees hold no path, neither tree blocked (a landmark in collision)."""
    ctx = planner.context
    assert ctx is not None
    costs = planner._pair_tree_costs()
    m = len(costs)
    return [
        (i, j)
        for i in range(m)
        for j in range(i + 1, m)
        if not math.isfinite(costs[i, j]) and i not in ctx.blocked and j not in ctx.blocked
    ]


def regrow(
    planner: MultiTrrtStar, regions: FloatArray, pairs: list[tuple[int, int]], time_s: float | None = None
) -> RegrowthReport:
    """Expand the trees of ``pairs`` (biased, see the module docstring) until they all have a
    path again or the budget is spent.

    ``time_s``: budget (s, in the options' ``repair_clock``: wall or CPU time); None: the
    options' ``regrow_time_s``.  A caller with a
    deadline (a global re-plan while the robot drives, :mod:`tasks.tpp.repairing`) passes what is
    left of it and continues later with another call."""
    ctx = planner.context
    assert ctx is not None
    opts = planner.options
    budget = opts.regrow_time_s if time_s is None else max(0.0, float(time_s))
    clock = opts.repair_clock_fn()
    started = clock()
    nodes_before = ctx.forest.node_count
    targets = [p for p in pairs if p[0] not in ctx.blocked and p[1] not in ctx.blocked]
    if not targets or budget <= 0:
        return RegrowthReport(tuple(targets), (), 0, 0, 0.0, bool(targets))
    low, high = space_bounds(planner.getSpaceInformation())
    rng = planner.rng
    forest, step = ctx.forest, ctx.step
    d = forest.dimension
    grown = np.stack(
        [np.maximum(regions[:, 0] - GROW_STEPS * step, low), np.minimum(regions[:, 1] + GROW_STEPS * step, high)],
        axis=1,
    )
    bias = opts.regrow_bias

    frontier: dict[int, tuple[int, FloatArray]] = {}

    def frontier_of(tree: int) -> FloatArray:
        # the orphans nearest to the tree's rooted nodes (refreshed as orphans are re-adopted):
        # sampling near them grows the rooted part across the cut; a sample near a far orphan
        # mostly pulls a rooted node against a wall
        orphans = forest.orphans_of(tree)
        cached = frontier.get(tree)
        if cached is not None and cached[0] == len(orphans):
            return cached[1]
        points = np.zeros((0, d))
        rooted = forest.tree_slots(tree)
        rooted = rooted[~forest.orphaned[rooted]]
        if orphans.size and rooted.size:
            # the orphaned subtrees that hold a connection to another tree are the ones that
            # reconnect pairs: their frontier first (all orphans when none holds one)
            useful = [
                sub
                for sub in (forest.subtree(r) for r in orphans[forest.parents[orphans] < 0].tolist())
                if np.any(ctx.connections.connection_mask(sub))
            ]
            pool = np.concatenate(useful) if useful else orphans
            gap, _ = cKDTree(forest.positions[rooted]).query(forest.positions[pool])
            points = forest.positions[pool[np.argsort(gap)[:FRONTIER]]]
        frontier[tree] = (len(orphans), points)
        return points

    def sampler(tree: int) -> FloatArray | None:
        u = float(rng.random())
        if u >= bias:
            return None  # the usual sample: uniform or another root (goal bias)
        if u < 0.5 * bias:
            points = frontier_of(tree)
            if len(points):
                q = points[int(rng.integers(len(points)))] + rng.normal(0.0, FRONTIER_SPREAD * step, d)
                return np.asarray(np.clip(q, low, high), dtype=np.float64)
        box = grown[int(rng.integers(len(grown)))]
        return np.asarray(box[0] + rng.random(d) * (box[1] - box[0]), dtype=np.float64)

    ctx.regrowing = True
    ctx.regrow_born = np.zeros(forest.capacity, dtype=bool)
    try:
        left, iterations, budget_spent = _grow(planner, sampler, targets, started, budget, clock)
    finally:
        ctx.regrowing = False
        ctx.regrow_born = np.zeros(0, dtype=bool)
        ctx.best_path_mask, ctx.best_path_for = None, None
    planner._pair_cache = None
    planner._result_cache = None
    if opts.max_nodes and iterations:  # pruning's reference costs (Eq. 5.3) after the growth
        ctx.best_pair_cost = planner._pair_tree_costs()
    reconnected = tuple(p for p in targets if p not in left)
    report = RegrowthReport(
        tuple(targets),
        reconnected,
        iterations,
        ctx.forest.node_count - nodes_before,
        clock() - started,
        budget_spent,
    )
    logger.debug("%s: re-growth %s", planner.getName(), report)
    return report


def _components(costs: FloatArray, blocked: set[int]) -> list[list[int]]:
    """Groups of landmarks joined by finite pair costs (blocked trees left out)."""
    m = len(costs)
    label = list(range(m))

    def find(a: int) -> int:
        while label[a] != a:
            label[a] = label[label[a]]
            a = label[a]
        return a

    for i in range(m):
        for j in range(i + 1, m):
            if math.isfinite(costs[i, j]):
                label[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for t in range(m):
        if t not in blocked:
            groups.setdefault(find(t), []).append(t)
    return list(groups.values())


def bridge_trees(planner: MultiTrrtStar, targets: list[tuple[int, int]]) -> int:
    """connectTrees (Alg. 1 lines 20-25) between the existing nodes of two groups of trees that
    the repair split: for every two groups holding a target pair, the closest node pairs
    (rooted nodes of a tree of each group within the neighbour radius), cheapest first, are
    checked in batches; the first collision-free one is inserted into the first node's tree at
    the second node's state (the usual parent search and rewiring; pruning at the cap) and
    recorded as a connection.  The trees overlap where they grew side by side, so a cut pair
    is often one edge away from being joined again.  Returns the connections added.
    """
    from planners.insertion import insert_state

    ctx = planner.context
    assert ctx is not None
    forest = ctx.forest
    pos = forest.positions
    costs = planner._pair_tree_costs()
    groups = _components(costs, ctx.blocked | ctx.virtual)
    where = {t: g for g, members in enumerate(groups) for t in members}
    wanted = {
        (min(where[i], where[j]), max(where[i], where[j]))
        for i, j in targets
        if i in where and j in where and where[i] != where[j]
    }
    added = 0
    rooted = forest.alive & ~forest.orphaned
    for ga, gb in sorted(wanted):
        a_slots = np.flatnonzero(rooted & np.isin(forest.tree_ids, groups[ga]))
        b_slots = np.flatnonzero(rooted & np.isin(forest.tree_ids, groups[gb]))
        if a_slots.size == 0 or b_slots.size == 0:
            continue
        radius = max(ctx.radius(t) for t in groups[ga] + groups[gb])
        near = cKDTree(pos[a_slots]).sparse_distance_matrix(cKDTree(pos[b_slots]), radius, output_type="ndarray")
        logger.debug("bridge groups %s / %s: %d node pairs within %.3g", groups[ga], groups[gb], len(near), radius)
        if len(near) == 0:
            continue
        u, v, dist = a_slots[near["i"]], b_slots[near["j"]], near["v"]
        keep = dist > 1e-12
        u, v, dist = u[keep], v[keep], dist[keep]
        order = np.argsort(forest.costs[u] + dist + forest.costs[v], kind="stable")
        for start in range(0, min(len(order), BRIDGE_TRIES), BRIDGE_BATCH):
            k = order[start : start + BRIDGE_BATCH]
            ok = np.flatnonzero(ctx.edges_valid(pos[u[k]], pos[v[k]]))
            if ok.size == 0:
                continue
            a, b = int(u[k[ok[0]]]), int(v[k[ok[0]]])
            ta, tb = int(forest.tree_ids[a]), int(forest.tree_ids[b])
            if ta == tb:
                break
            q = np.array(pos[b])
            slot = insert_state(ctx, q, float(forest.state_costs[b]), [ta], [a]).get(ta)
            # (pruning at the cap may have taken b itself, and its slot may hold the new node)
            if slot is not None and slot != b and forest.alive[b] and forest.tree_ids[b] == tb:
                ctx.connections.add(ta, slot, tb, b)
                added += 1
            break
    if added:
        planner._pair_cache = None
    return added


def _constant(q: FloatArray) -> Callable[[int], FloatArray | None]:
    return lambda _tree: q


def _grow(
    planner: MultiTrrtStar,
    sampler: Callable[[int], FloatArray | None],
    targets: list[tuple[int, int]],
    started: float,
    budget_s: float,
    clock: Callable[[], float],
) -> tuple[list[tuple[int, int]], int, bool]:
    """The loop of :func:`regrow`; returns (targets left, iterations, budget spent)."""
    opts = planner.options
    low, high = space_bounds(planner.getSpaceInformation())
    rng = planner.rng
    assert planner.context is not None
    forest = planner.context.forest
    trees = sorted({t for p in targets for t in p})
    left = list(targets)
    iterations = 0
    rounds = 0
    checks = 0
    next_check = 0
    budget_spent = False

    def spent() -> bool:
        return clock() - started >= budget_s or bool(opts.regrow_iterations and iterations >= opts.regrow_iterations)

    while left:
        out_of_budget = spent()
        if out_of_budget or iterations >= next_check:
            next_check = iterations + CHECK_EVERY
            planner._pair_cache = None
            if checks % BRIDGE_EVERY == 0 and not out_of_budget:
                bridge_trees(planner, left)
            checks += 1
            costs = planner._pair_tree_costs()
            left = [p for p in left if not math.isfinite(costs[p])]
            if not left:
                break
            if out_of_budget:
                budget_spent = True
                break
            if opts.max_nodes:
                # at the cap most childless nodes are connection nodes (every state that reached
                # another tree is a leaf there): the ones off every best pair path may go now
                planner.context.best_path_mask = best_path_slots(planner.context)
            trees = sorted({t for p in left for t in p})
        tree = trees[rounds % len(trees)]
        rounds += 1
        q = sampler(tree)
        if q is None:
            q = planner._sample(tree, rng, low, high)
        # RRT-Connect's CONNECT: keep extending toward the same sample while it gets closer
        # (one sample then crosses a corridor, not one step of it)
        gap = math.inf
        for _ in range(CONNECT_STEPS):
            planner.iterations += 1
            iterations += 1
            planner._iterate(tree, rng, low, high, _constant(q))
            _, now = forest.nearest(tree, q)
            if now <= 1e-9 or now >= gap - 1e-9 or spent():
                break
            gap = now
    return left, iterations, budget_spent
