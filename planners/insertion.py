"""Inserting one state into several trees at once (thesis Algorithm 1 lines 11-19, connectTrees).

One new state ``q_new`` goes into its own tree and into every other tree it reaches: one
neighbour cost call, one batch of first-choice parent checks and one batch of rewire checks
for all those trees.  At the node cap N_max each insertion first needs a less useful node of
the same tree to replace (:mod:`planners.pruning`, thesis 5.4.3).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from planners.connections import ConnectionSet
from planners.multi_trrt_options import CostFunctions, MultiTrrtOptions, shrinking_ball_radius
from planners.transition_test import TransitionTest
from planners.tree_store import Forest

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
EdgesValid = Callable[[FloatArray, FloatArray], NDArray[np.bool_]]
StatesValid = Callable[[FloatArray], NDArray[np.bool_]]

__all__ = ["Candidates", "SearchContext", "insert_state", "parent_candidates", "remove_nodes"]


@dataclass
class SearchContext:
    """Everything one Multi-T-RRT* search shares between its operations."""

    forest: Forest
    connections: ConnectionSet
    transition: TransitionTest
    cost: CostFunctions
    edges_valid: EdgesValid
    states_valid: StatesValid
    options: MultiTrrtOptions
    step: float
    eta: float
    volume: float
    best_pair_cost: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    """Current best tree cost per landmark pair (Eq. 5.3's c_p(sigma_k)_best), refreshed by the planner."""
    pruned: int = 0
    """Nodes deleted by pruning so far; ``pruned_by[c]`` per condition (1-3)."""
    pruned_by: list[int] = field(default_factory=lambda: [0, 0, 0, 0])
    prune_rejected: int = 0
    """Insertions rejected at the cap for want of a less useful node."""
    blocked: set[int] = field(default_factory=set)
    """Trees whose root became invalid (a landmark covered by an obstacle): never expanded."""
    virtual: set[int] = field(default_factory=set)
    """Trees rooted at virtual landmarks (the robot's configuration, thesis 5.4.2)."""
    usefulness_cache: dict[object, object] = field(default_factory=dict)
    """Eq. 5.3's per-tree reference data (:func:`planners.pruning.usefulness`), valid for one
    ``best_pair_cost`` array."""
    regrowing: bool = False
    """True during the re-growth after a repair (:mod:`planners.regrowth`): at the node cap,
    pruning condition 3 then deletes the tree's least useful childless node even when it is
    more useful than the new node (the re-growth must reach into the detour), but never a node
    the re-growth added (``regrow_born``) nor an orphan (what the re-growth reconnects)."""
    regrow_born: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """Per slot: added during the current re-growth (empty outside one)."""
    best_path_mask: NDArray[np.bool_] | None = None
    """Per slot: on the current best path of some landmark pair
    (:func:`planners.pruning.best_path_slots`), or added since it was computed; while set,
    pruning may delete a childless connection node off it (None: connection nodes are never
    deleted, thesis 5.4.3).  Set during the re-growth, and with ``prune_connection_leaves``."""
    best_path_for: object = None
    """The ``best_pair_cost`` array ``best_path_mask`` was computed with (a refresh replaces it)."""

    def keep_new_slot(self, slot: int) -> None:
        """A node added after ``best_path_mask`` was computed may carry a path found since: kept."""
        mask = self.best_path_mask
        if mask is not None and slot < len(mask):
            mask[slot] = True

    def mark_regrow_born(self, slot: int) -> None:
        """Record that the re-growth added ``slot`` (pruning leaves it alone until the re-growth ends)."""
        if slot >= len(self.regrow_born):
            grown = np.zeros(max(2 * len(self.regrow_born), slot + 1, self.forest.capacity), dtype=bool)
            grown[: len(self.regrow_born)] = self.regrow_born
            self.regrow_born = grown
        self.regrow_born[slot] = True

    def is_regrow_born(self, slots: IntArray) -> NDArray[np.bool_]:
        """Which of ``slots`` the current re-growth added."""
        born = self.regrow_born
        if born.size == 0:
            return np.zeros(len(slots), dtype=bool)
        inside = slots < len(born)
        out = np.zeros(len(slots), dtype=bool)
        out[inside] = born[slots[inside]]
        return out

    def radius(self, tree: int) -> float:
        o = self.options
        return shrinking_ball_radius(
            self.forest.tree_size(tree), self.forest.dimension, self.volume, o.rewire_factor, self.eta
        )

    def at_cap(self) -> bool:
        n_max = self.options.max_nodes
        return bool(n_max) and self.forest.node_count >= n_max


def remove_nodes(ctx: SearchContext, slots: IntArray) -> tuple[IntArray, int]:
    """Remove nodes everywhere they are known: forest (orphaning children), connections and the
    transition test's statistics.  Returns (orphaned subtree roots, connections dropped)."""
    forest = ctx.forest
    slots = np.unique(np.asarray(slots, dtype=np.intp))
    slots = slots[forest.alive[slots]]
    if slots.size == 0:
        return np.zeros(0, dtype=np.intp), 0
    trees = forest.tree_ids[slots].copy()
    state_costs = forest.state_costs[slots].copy()
    dropped = ctx.connections.purge(slots)
    orphans = forest.remove_nodes(slots)
    transition = ctx.transition
    for t, c in zip(trees.tolist(), state_costs.tolist(), strict=True):
        # the tree's remaining costs are needed only when the node held c_lo or c_hi
        held = c <= transition.cost_low[t] or c >= transition.cost_high[t]
        transition.forget_node(t, c, forest.state_costs[forest.tree_slots(t)] if held else None)
    return orphans, dropped


@dataclass(frozen=True)
class Candidates:
    """Sorted parent candidates of one new state in several trees (see :func:`parent_candidates`)."""

    cand: IntArray
    """Candidate slots, grouped by target tree, ascending path cost within a group."""
    edge: FloatArray
    """Edge cost candidate -> new state."""
    through: FloatArray
    """Cost-to-root through the candidate."""
    pos: FloatArray
    starts_at: IntArray
    ends_at: IntArray
    parent_at: IntArray
    """Index into ``cand`` of each target's parent (-1: none found or not searched)."""
    checked: int
    """Edges collision-checked by the parent search."""


def parent_candidates(
    ctx: SearchContext, q_new: FloatArray, targets: list[int], forced: list[int], stop_early: bool = True
) -> Candidates:
    """Lines 11-13 for ``q_new`` in each tree of ``targets``: neighbours, sorted, best parents.

    ``forced[k]`` (the nearest node) is always a candidate of ``targets[k]``.  With
    ``stop_early`` the parent search stops (``parent_at[0] == -1``) when the first target has
    no valid parent.
    """
    forest = ctx.forest
    groups: list[IntArray] = []
    labels: list[IntArray] = []
    for k, (t, must) in enumerate(zip(targets, forced, strict=True)):
        nbrs = forest.near(t, q_new, ctx.radius(t))  # line 11
        if not (nbrs == must).any():
            nbrs = np.append(nbrs, must)
        groups.append(nbrs)
        labels.append(np.full(len(nbrs), k, dtype=np.intp))
    cand = np.concatenate(groups)
    group = np.concatenate(labels)
    pos = forest.positions[cand]
    edge = ctx.cost.segments(pos, np.repeat(q_new[None], len(pos), axis=0))
    through = forest.costs[cand] + edge
    order = np.lexsort((through, group))  # line 12: per tree, ascending path cost
    cand, group, edge, through, pos = cand[order], group[order], edge[order], through[order], pos[order]
    starts_at = np.searchsorted(group, np.arange(len(targets)))
    ends_at = np.searchsorted(group, np.arange(len(targets)), side="right")
    # line 13, getParent: check candidate r of every unresolved tree in one batch; the first
    # valid one in sorted order is the best parent, worse ones are never checked
    parent_at = np.full(len(targets), -1, dtype=np.intp)
    cursor = starts_at.copy()
    pending = np.arange(len(targets))
    checked = 0
    while pending.size:
        probe = cursor[pending]
        ok = ctx.edges_valid(pos[probe], np.repeat(q_new[None], len(probe), axis=0))
        checked += len(probe)
        parent_at[pending[ok]] = probe[ok]
        cursor[pending[~ok]] += 1
        pending = pending[~ok]
        pending = pending[cursor[pending] < ends_at[pending]]
        if stop_early and parent_at[0] < 0 and (pending.size == 0 or pending[0] != 0):
            break  # the expanding tree has no collision-free parent: nothing will be added
    return Candidates(cand, edge, through, pos, starts_at, ends_at, parent_at, checked)


def insert_state(
    ctx: SearchContext,
    q_new: FloatArray,
    c_new: float,
    targets: list[int],
    forced: list[int],
    require_first: bool = True,
    rewire: bool | None = None,
) -> dict[int, int]:
    """Lines 11-19 for ``q_new`` in each of ``targets`` at once; returns tree -> new slot.

    With ``require_first`` nothing is added when the first target (the expanding tree) finds
    no parent or, at the node cap, no node to replace.  ``rewire`` defaults to the options'.
    """
    from planners.pruning import make_room

    forest = ctx.forest
    found = parent_candidates(ctx, q_new, targets, forced, stop_early=require_first)
    if require_first and found.parent_at[0] < 0:
        return {}
    rewire = ctx.options.rewire if rewire is None else rewire
    cand, edge = found.cand, found.edge
    starts_at, ends_at, parent_at = found.starts_at, found.ends_at, found.parent_at
    added: dict[int, int] = {}
    owners: list[IntArray] = []
    nodes: list[IntArray] = []
    edges: list[FloatArray] = []
    for k, t in enumerate(targets):
        at = int(parent_at[k])
        if at < 0:
            continue
        parent = int(cand[at])
        if not forest.alive[parent] or forest.tree_ids[parent] != t or forest.orphaned[parent]:
            # pruning for an earlier target of this insertion deleted it (the re-growth's pruning
            # may take its node from another tree; the slot may even hold another tree's node now)
            continue
        adopt = -1
        if ctx.at_cap():
            span = np.arange(starts_at[k], ends_at[k])
            room = make_room(ctx, t, q_new, c_new, parent, float(found.through[at]), cand[span])
            if room is None:
                ctx.prune_rejected += 1
                if k == 0 and require_first:
                    return {}
                continue
            adopt = room
        slot = forest.add_node(t, q_new, parent, float(edge[at]), c_new)  # line 14
        ctx.transition.record_node(t, c_new)
        if ctx.regrowing:
            ctx.mark_regrow_born(slot)
        ctx.keep_new_slot(slot)
        added[t] = slot
        if adopt >= 0:  # condition 1: the deleted node's child hangs from q_new now
            e = float(ctx.cost.segments(q_new[None], forest.positions[adopt][None])[0])
            forest.set_parent(adopt, slot, e)
        if rewire:
            # lines 15-16: neighbours whose cost improves through q_new (edge costs are symmetric)
            span = np.arange(starts_at[k], ends_at[k])
            span = span[(span != at) & forest.alive[cand[span]]]
            if span.size:
                new_cost = forest.costs[slot]
                better = new_cost + edge[span] < forest.costs[cand[span]] - 1e-12 * (1.0 + new_cost)
                span = span[better]
                if span.size:
                    owners.append(np.full(len(span), slot, dtype=np.intp))
                    nodes.append(cand[span])
                    edges.append(edge[span])
        orphans = (
            forest.orphans_near(t, q_new, ctx.radius(t) * ctx.options.orphan_radius_factor)
            if forest.orphans_of(t).size
            else None
        )
        if orphans is not None and orphans.size:
            # orphans left by a repair (cost inf) are re-adopted by the rewiring of a node nearby
            owners.append(np.full(len(orphans), slot, dtype=np.intp))
            nodes.append(orphans)
            edges.append(ctx.cost.segments(forest.positions[orphans], np.repeat(q_new[None], len(orphans), axis=0)))
    if nodes:
        node_arr = np.concatenate(nodes)
        owner_arr = np.concatenate(owners)
        edge_arr = np.concatenate(edges)
        ok = ctx.edges_valid(forest.positions[node_arr], np.repeat(q_new[None], len(node_arr), axis=0))
        for node, new_slot, e in zip(node_arr[ok].tolist(), owner_arr[ok].tolist(), edge_arr[ok].tolist(), strict=True):
            if not forest.alive[node] or not forest.alive[new_slot] or forest.orphaned[new_slot]:
                continue
            if node == new_slot or forest.tree_ids[node] != forest.tree_ids[new_slot]:
                continue  # the slot was pruned and reused within this insertion
            # line 17; re-test: an earlier rewire in this batch may have lowered this cost already
            if forest.costs[new_slot] + e < forest.costs[node] - 1e-12 * (1.0 + forest.costs[new_slot]):
                if forest.orphaned[node] and forest.is_ancestor(node, new_slot):
                    continue
                forest.set_parent(node, new_slot, e)
    return added
