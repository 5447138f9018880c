"""A forest of search trees (one tree per landmark, thesis Algorithm 1) over slot arrays.

The nodes live in the contiguous slot arrays of :class:`planners.slot_tree.SlotTree`
(positions, parents, costs-to-root, edge and state costs, alive and orphan flags, child counts,
intrusive children lists, capacity doubling and a free-slot stack).  On top of them a
:class:`Forest` keeps the trees: their roots and sizes, one
:class:`planners.spatial_index.SpatialIndex` per tree (a compiled kd-tree,
:mod:`planners.search_kernels`, rebuilt geometrically plus a brute-force buffer of the nodes
added since the last rebuild, with removals masked out), and the orphans (a node cut off from
its root: cost ``inf``, out of the spatial index so it is never chosen as a parent).

Tree repair (5.4.1) builds on: orphaning the subtrees of removed nodes
(:meth:`Forest.remove_nodes`), re-parenting with cost propagation (:meth:`Forest.set_parent`:
a finite delta for a node of the tree, a top-down recompute for an orphan, which has cost
``inf``), top-down recomputation after edge costs change (:meth:`Forest.recompute_costs`),
adding and removing a whole tree (:meth:`Forest.add_tree`, :meth:`Forest.remove_tree`, the
robot's configuration as a virtual landmark).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ompl_ext.planner_base import TreeArrays
from planners import search_kernels as kernels
from planners.slot_tree import NONE, SlotTree
from planners.spatial_index import SpatialIndex
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

logger = logging.getLogger(__name__)

__all__ = ["Forest", "ForestOptions", "SpatialIndex"]

_NONE = NONE


@dataclass(frozen=True)
class ForestOptions:
    """Storage tuning of a :class:`Forest`."""

    initial_capacity: int = 1024
    """Number of node slots allocated at first (doubled when full)."""
    rebuild_min: int = 64
    """Pending (not yet kd-indexed) nodes of one tree before its kd-tree is first rebuilt."""
    rebuild_ratio: float = 0.1
    """Rebuild a tree's kd-tree when its pending nodes exceed this fraction of its indexed nodes."""

    def __post_init__(self) -> None:
        if self.initial_capacity < 1:
            raise InvalidInputError(f"initial_capacity: expected an integer >= 1, got {self.initial_capacity}")
        if self.rebuild_min < 1:
            raise InvalidInputError(f"rebuild_min: expected an integer >= 1, got {self.rebuild_min}")
        if not self.rebuild_ratio > 0:
            raise InvalidInputError(f"rebuild_ratio: expected a number > 0, got {self.rebuild_ratio}")


class Forest(SlotTree):
    """Several rooted trees over one d-dimensional state space, in one set of slot arrays."""

    def __init__(self, dimension: int, options: ForestOptions | None = None) -> None:
        self.options = options if options is not None else ForestOptions()
        super().__init__(dimension, self.options.initial_capacity)
        self.roots: list[int] = []
        """Root slot of each tree (index = tree id)."""
        self._index: list[SpatialIndex] = []
        self._sizes: list[int] = []
        self._orphans_of: dict[int, IntArray] = {}
        """Cache: orphan slots per tree (cleared whenever an orphan flag changes)."""

    @property
    def tree_count(self) -> int:
        return len(self.roots)

    @property
    def node_count(self) -> int:
        """Alive nodes over all trees."""
        return int(sum(self._sizes))

    def tree_size(self, tree: int) -> int:
        return self._sizes[tree]

    def index_list(self) -> list[SpatialIndex]:
        """The spatial index of every tree (index = tree id)."""
        return list(self._index)

    def index_of(self, tree: int) -> SpatialIndex:
        return self._index[tree]

    # ------------------------------------------------------------------ growth

    def add_tree(self, root: FloatArray, state_cost: float = 0.0) -> int:
        """A new tree holding only ``root`` (cost-to-root 0); returns its tree id."""
        tree = len(self.roots)
        self._index.append(SpatialIndex(self.dimension, self.options.rebuild_min, self.options.rebuild_ratio))
        self._sizes.append(0)
        slot = self._new_slot(tree, root, state_cost)
        self._cost[slot] = 0.0
        self.roots.append(slot)
        return tree

    def _new_slot(self, tree: int, q: FloatArray, state_cost: float) -> int:
        slot = self._alloc()
        self._pos[slot] = q
        self._tree[slot] = tree
        self._parent[slot] = _NONE
        self._first_child[slot] = _NONE
        self._next_sib[slot] = _NONE
        self._prev_sib[slot] = _NONE
        self._edge_cost[slot] = 0.0
        self._state_cost[slot] = state_cost
        self._child_count[slot] = 0
        self._orphan[slot] = False
        self._alive[slot] = True
        self._sizes[tree] += 1
        self._index[tree].insert(slot, self._pos)
        return slot

    def add_node(self, tree: int, q: FloatArray, parent: int, edge_cost: float, state_cost: float) -> int:
        """Add ``q`` to ``tree`` as a child of ``parent`` (a slot of the same tree)."""
        if not self._alive[parent] or self._tree[parent] != tree or self._orphan[parent]:
            raise InvalidInputError(f"add_node: parent slot {parent} is not a rooted node of tree {tree}")
        slot = self._new_slot(tree, q, state_cost)
        self._link(slot, parent)
        self._edge_cost[slot] = edge_cost
        self._cost[slot] = self._cost[parent] + edge_cost
        return slot

    def add_tree_bulk(
        self,
        positions: FloatArray,
        parents: IntArray,
        edge_costs: FloatArray,
        state_costs: FloatArray,
        costs: FloatArray,
    ) -> IntArray:
        """A new tree from arrays in one go (row 0 the root, ``parents`` local row indices, -1
        at the root): the children lists are linked and the spatial index built once.  Returns
        the slots of the rows.  ``costs`` must satisfy the tree invariant (they are stored)."""
        n = len(positions)
        tree = self.add_tree(positions[0], float(state_costs[0]))
        slots = np.empty(n, dtype=np.intp)
        slots[0] = self.roots[tree]
        slots[1:] = self._alloc_block(n - 1)
        rest = slots[1:]
        self._pos[rest] = positions[1:]
        self._tree[rest] = tree
        self._edge_cost[rest] = edge_costs[1:]
        self._state_cost[rest] = state_costs[1:]
        self._cost[slots] = costs
        self._alive[rest] = True
        self._orphan[rest] = False
        self._first_child[rest] = _NONE
        par = np.where(parents >= 0, slots[np.maximum(parents, 0)], _NONE)
        self._parent[slots] = par
        self._sizes[tree] += n - 1
        self._first_child[slots] = _NONE
        self._child_count[slots] = 0
        child = np.flatnonzero(parents >= 0)
        self._link_new(slots[child], par[child])
        self._index[tree].bulk_load(slots, self._pos)
        return slots

    def add_subtree_bulk(
        self,
        tree: int,
        parent: int,
        positions: FloatArray,
        parents: IntArray,
        edge_costs: FloatArray,
        state_costs: FloatArray,
        costs: FloatArray,
    ) -> IntArray:
        """Hang a whole subtree below ``parent`` (a rooted node of ``tree``) in one go.

        ``parents`` are local row indices, -1 for the rows that hang from ``parent`` itself;
        ``edge_costs`` the cost of each row's edge from its parent and ``costs`` its cost-to-root,
        which must satisfy the tree invariant (they are stored).  The rows enter the spatial index
        as one batch.  Returns the slots of the rows (a local correction's growth absorbs a cut-off
        component of the trees this way, :mod:`planners.correction_growth`)."""
        if not self._alive[parent] or self._tree[parent] != tree or self._orphan[parent]:
            raise InvalidInputError(f"add_subtree_bulk: parent slot {parent} is not a rooted node of tree {tree}")
        n = len(positions)
        parents = np.asarray(parents, dtype=np.intp)
        if not (len(parents) == len(edge_costs) == len(state_costs) == len(costs) == n):
            raise InvalidInputError(f"add_subtree_bulk: expected {n} rows in every array")
        if n == 0:
            return np.zeros(0, dtype=np.intp)
        slots = self._alloc_block(n)
        self._pos[slots] = positions
        self._tree[slots] = tree
        self._edge_cost[slots] = edge_costs
        self._state_cost[slots] = state_costs
        self._cost[slots] = costs
        self._alive[slots] = True
        self._orphan[slots] = False
        self._first_child[slots] = _NONE
        self._next_sib[slots] = _NONE
        self._prev_sib[slots] = _NONE
        self._child_count[slots] = 0
        self._parent[slots] = np.where(parents >= 0, slots[np.maximum(parents, 0)], parent)
        self._sizes[tree] += n
        inner = np.flatnonzero(parents >= 0)
        self._link_new(slots[inner], self._parent[slots[inner]])
        for r in np.flatnonzero(parents < 0).tolist():
            self._parent[slots[r]] = _NONE
            self._link(int(slots[r]), parent)
        self._index[tree].insert_many(slots, self._pos)
        return slots

    # ------------------------------------------------------------------ structure

    def set_parent(self, slot: int, parent: int, edge_cost: float) -> int:
        """Re-parent ``slot`` (RRT* rewire, or reconnecting an orphan) and update its subtree.

        A rooted node's subtree shifts by the finite cost difference.  An orphan (cost ``inf``:
        a difference would be ``inf - inf = NaN``) gets its subtree recomputed top-down from the
        new parent, leaves the orphan state and re-enters the spatial index.  Returns the number
        of nodes whose cost-to-root changed.  The caller guarantees that ``parent`` is not in the
        subtree of ``slot``; ``parent`` must be a rooted node of the same tree.
        """
        if not self._alive[parent] or self._orphan[parent] or self._tree[parent] != self._tree[slot]:
            raise InvalidInputError(f"set_parent: slot {parent} is not a rooted node of the tree of slot {slot}")
        was_orphan = bool(self._orphan[slot])
        if was_orphan:
            self._orphans_of.clear()
        self._unlink(slot)
        self._link(slot, parent)
        self._edge_cost[slot] = edge_cost
        if was_orphan:
            sub = self.subtree(slot)
            self._recompute_top_down(sub)
            self._orphan[sub] = False
            index = self._index[int(self._tree[slot])]
            for s in sub.tolist():
                index.insert(s, self._pos)
            return len(sub)
        delta = self._cost[parent] + edge_cost - self._cost[slot]
        if delta == 0.0:
            return 0
        # the subtree walk of every RRT* rewire: compiled (planners.search_kernels)
        return int(kernels.subtree_shift(self._first_child, self._next_sib, self._cost, int(slot), float(delta)))

    def set_edge_costs(self, slots: IntArray, edge_costs: FloatArray) -> None:
        """Store new edge costs (parent -> slot); call :meth:`recompute_costs` afterwards."""
        self._edge_cost[np.asarray(slots, dtype=np.intp)] = edge_costs

    def recompute_costs(self, slots: IntArray) -> int:
        """Top-down cost-to-root recompute of the subtrees of ``slots`` (after edge costs changed,
        e.g. a new obstacle changed the clearance cost field near it).  Returns the nodes updated."""
        slots = np.asarray(slots, dtype=np.intp)
        if slots.size == 0:
            return 0
        # only the topmost marked nodes: a marked ancestor's pass covers its marked descendants
        marked = np.zeros(self._used, dtype=bool)
        marked[slots] = True
        done = 0
        for s in slots.tolist():
            p = int(self._parent[s])
            top = True
            while p != _NONE:
                if marked[p]:
                    top = False
                    break
                p = int(self._parent[p])
            if top and not self._orphan[s]:
                sub = self.subtree(s)
                self._recompute_top_down(sub)
                done += len(sub)
        return done

    def remove_nodes(self, slots: IntArray) -> IntArray:
        """Remove nodes (invalidated or pruned); their surviving children become orphans.

        Orphans keep their tree id and get parent -1; every node of an orphaned subtree gets
        cost-to-root ``inf``, the orphan flag and leaves the spatial index (so it is never
        chosen as a parent) until :meth:`set_parent` reconnects it (the rewire queue of thesis
        5.4.1).  Returns the orphaned subtree roots.  Roots cannot be removed.
        """
        doomed = np.unique(np.asarray(slots, dtype=np.intp))
        self._orphans_of.clear()
        if np.any(np.isin(doomed, np.array(self.roots, dtype=np.intp))):
            raise InvalidInputError("remove_nodes: a tree root cannot be removed")
        is_doomed = np.zeros(self._used, dtype=bool)
        is_doomed[doomed] = True
        orphans: list[int] = []
        for s in doomed.tolist():
            if not self._alive[s]:
                continue
            for c in self.children(s).tolist():
                self._unlink(c)
                if not is_doomed[c]:
                    orphans.append(c)
            self._unlink(s)
        for s in doomed.tolist():
            if not self._alive[s]:
                continue
            tree = int(self._tree[s])
            if not self._orphan[s]:
                self._index[tree].remove(s)
            self._alive[s] = False
            self._orphan[s] = False
            self._child_count[s] = 0
            self._sizes[tree] -= 1
            self._tree[s] = _NONE
            self._free.append(s)
        for o in orphans:
            self._orphan_subtree(o)
        return np.array(orphans, dtype=np.intp)

    def _orphan_subtree(self, slot: int) -> None:
        self._orphans_of.clear()
        sub = self.subtree(slot)
        self._index[int(self._tree[slot])].remove_many(sub[~self._orphan[sub]])
        self._orphan[sub] = True
        self._cost[sub] = np.inf

    def detach(self, slot: int) -> IntArray:
        """Cut ``slot`` from its parent and orphan its subtree (an invalidated edge); returns the subtree."""
        if self._parent[slot] == _NONE:
            raise InvalidInputError(f"detach: slot {slot} is a root or already an orphan")
        self._unlink(int(slot))
        self._orphan_subtree(int(slot))
        return self.subtree(int(slot))

    def remove_tree(self, tree: int) -> IntArray:
        """Remove a whole tree (its root too); later trees' ids shift down by one.  Returns its slots."""
        if not 0 <= tree < len(self.roots):
            raise InvalidInputError(f"remove_tree: expected a tree id in [0, {len(self.roots)}), got {tree}")
        slots = np.flatnonzero(self.alive & (self.tree_ids == tree))
        self._orphans_of.clear()
        for s in slots.tolist():
            self._unlink(s)
        self._alive[slots] = False
        self._orphan[slots] = False
        self._child_count[slots] = 0
        self._tree[slots] = _NONE
        self._free.extend(slots.tolist())
        used = self._tree[: self._used]
        used[used > tree] -= 1
        self.roots.pop(tree)
        self._index.pop(tree)
        self._sizes.pop(tree)
        return slots

    # ------------------------------------------------------------------ queries

    def tree_slots(self, tree: int) -> IntArray:
        """Alive slots of ``tree`` in ascending order."""
        return np.flatnonzero(self._alive[: self._used] & (self._tree[: self._used] == tree))

    def near_many(self, tree: int, qs: FloatArray, radius: float) -> tuple[IntArray, IntArray]:
        """(query row, slot) of the nodes of ``tree`` within ``radius`` of each row of ``qs``."""
        return self._index[tree].near_many(qs, radius, self._pos)

    def orphans_of(self, tree: int) -> IntArray:
        """Orphan slots of ``tree`` (cached until an orphan flag changes)."""
        cached = self._orphans_of.get(tree)
        if cached is None:
            n = self._used
            cached = np.flatnonzero(self._alive[:n] & self._orphan[:n] & (self._tree[:n] == tree))
            self._orphans_of[tree] = cached
        return cached

    def orphans_near(self, tree: int, q: FloatArray, radius: float) -> IntArray:
        """Orphans of ``tree`` within ``radius`` of ``q`` (brute force: orphans are few and
        transient; they are offered to rewiring, never as parents)."""
        orphans = self.orphans_of(tree)
        if orphans.size == 0:
            return orphans
        diff = self._pos[orphans] - q
        return orphans[np.einsum("ij,ij->i", diff, diff) <= radius * radius]

    def nearest(self, tree: int, q: FloatArray) -> tuple[int, float]:
        return self._index[tree].nearest(q, self._pos)

    def near(self, tree: int, q: FloatArray, radius: float) -> IntArray:
        return self._index[tree].near(q, radius, self._pos)

    def invariant_error(self) -> float:
        """Largest |cost - (parent cost + edge cost)| over alive rooted non-root nodes (inf on a NaN)."""
        alive = np.flatnonzero(self.alive & ~self.orphaned & (self.parents >= 0))
        if np.any(np.isnan(self._cost[: self._used][self.alive])):
            return math.inf
        if alive.size == 0:
            return 0.0
        expected = self._cost[self._parent[alive]] + self._edge_cost[alive]
        return float(np.max(np.abs(self._cost[alive] - expected)))

    def invariant_violations(self, tolerance: float = 1e-6) -> list[str]:
        """Every broken tree invariant, in words (see :func:`planners.tree_invariants.forest_violations`)."""
        from planners.tree_invariants import forest_violations

        return forest_violations(self, tolerance)

    def memory_bytes(self) -> int:
        """Bytes of every array and spatial index this forest holds (allocated capacity)."""
        return int(sum(self.memory_breakdown().values()))

    def memory_breakdown(self) -> dict[str, int]:
        """:meth:`memory_bytes` per component: the per-slot arrays (allocated capacity), the
        free-slot list and each part of the spatial indexes summed over the trees."""
        out = {"slot_arrays": self.slot_memory_bytes(), "free_list": 8 * len(self._free)}
        for index in self._index:
            for key, value in index.memory_breakdown().items():
                out[f"index_{key}"] = out.get(f"index_{key}", 0) + value
        return out

    def tree_arrays(self, tree: int, label: str = "") -> TreeArrays:
        """One tree as :class:`TreeArrays` with local indices (root first)."""
        slots = self.tree_slots(tree)
        root = self.roots[tree]
        slots = np.concatenate([[root], slots[slots != root]]).astype(np.intp)
        local = np.full(self._used, _NONE, dtype=np.intp)
        local[slots] = np.arange(len(slots))
        parents = self._parent[slots]
        local_parents = np.where(parents >= 0, local[np.maximum(parents, 0)], _NONE)
        return TreeArrays(
            nodes=self._pos[slots].copy(),
            parents=local_parents.astype(np.intp),
            costs=self._cost[slots].copy(),
            root=0,
            label=label,
        )
