"""Array storage of a forest of search trees (one tree per landmark, thesis Algorithm 1).

Every node of every tree lives in one set of contiguous arrays (no Python object per node):

* ``positions`` (capacity, d) float64, ``tree_ids`` (capacity,) int, ``parents`` (capacity,)
  int (-1 at a root or an orphan), ``costs`` cost-to-root, ``edge_costs`` cost of the edge
  from the parent (so ``costs[v] == costs[parents[v]] + edge_costs[v]``, the tree invariant),
  ``state_costs`` the state cost ``c(q)`` used by the transition test, ``alive`` flags;
* a children lookup as intrusive doubly linked lists (``first_child``, ``next_sibling``,
  ``prev_sibling``): attaching, detaching and re-parenting a node are O(1), listing a subtree
  is O(subtree);
* capacity doubling and a free-slot stack, so removed nodes (pruning, thesis 5.4.3; nodes
  invalidated by a sensed obstacle, 5.4.1) are reused without compaction;
* one :class:`SpatialIndex` per tree: a scipy ``cKDTree`` rebuilt geometrically plus a
  brute-force buffer of the nodes added since the last rebuild, with removals masked out.

Later work builds on these operations: orphaning the children of an invalidated node
(:meth:`Forest.remove_nodes`), re-parenting with cost propagation (:meth:`Forest.set_parent`),
moving a subtree to another tree (:meth:`Forest.move_subtree`, the tree merge of 5.4.1) and
adding a root for the robot's current configuration (:meth:`Forest.add_tree`).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from ompl_ext.planner_base import TreeArrays
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

logger = logging.getLogger(__name__)

__all__ = ["Forest", "ForestOptions", "SpatialIndex"]

_NONE = -1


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


class SpatialIndex:
    """Nearest and radius queries over a changing set of node slots of one tree.

    A kd-tree over the slots present at the last rebuild (removed ones masked as dead) plus a
    contiguous buffer of slots added since, searched by brute force.  The positions array is
    passed to every call (the forest reallocates it when it grows).
    """

    def __init__(self, dimension: int, rebuild_min: int, rebuild_ratio: float) -> None:
        self._dim = dimension
        self._rebuild_min = rebuild_min
        self._rebuild_ratio = rebuild_ratio
        self._kd: cKDTree | None = None
        self._kd_slots: IntArray = np.zeros(0, dtype=np.intp)
        self._kd_dead: NDArray[np.bool_] = np.zeros(0, dtype=bool)
        self._kd_live = 0
        self._where: dict[int, int] = {}
        """slot -> position in the kd arrays (only for slots indexed by the kd-tree)."""
        self._pending: IntArray = np.zeros(16, dtype=np.intp)
        self._pending_pos: FloatArray = np.zeros((16, dimension), dtype=np.float64)
        """Positions of the pending slots (a contiguous copy: no gather per query)."""
        self._n_pending = 0
        self.rebuilds = 0

    def __len__(self) -> int:
        return self._kd_live + self._n_pending

    def insert(self, slot: int, positions: FloatArray) -> None:
        if self._n_pending == len(self._pending):
            self._pending = np.concatenate([self._pending, np.zeros_like(self._pending)])
            self._pending_pos = np.concatenate([self._pending_pos, np.zeros_like(self._pending_pos)])
        self._pending[self._n_pending] = slot
        self._pending_pos[self._n_pending] = positions[slot]
        self._n_pending += 1
        if self._n_pending > max(self._rebuild_min, self._rebuild_ratio * self._kd_live):
            self.rebuild(positions)

    def remove(self, slot: int) -> None:
        where = self._where.pop(slot, None)
        if where is not None:
            self._kd_dead[where] = True
            self._kd_live -= 1
            return
        pending = self._pending[: self._n_pending]
        hits = np.flatnonzero(pending == slot)
        if hits.size:
            k = int(hits[0])
            pending[k] = pending[self._n_pending - 1]
            self._pending_pos[k] = self._pending_pos[self._n_pending - 1]
            self._n_pending -= 1

    def slots(self) -> IntArray:
        """Every indexed slot (kd live ones, then pending)."""
        live = self._kd_slots[~self._kd_dead]
        return np.concatenate([live, self._pending[: self._n_pending]])

    def rebuild(self, positions: FloatArray) -> None:
        slots = self.slots()
        self._kd_slots = slots.copy()
        self._kd_dead = np.zeros(len(slots), dtype=bool)
        self._kd_live = len(slots)
        self._where = {int(s): i for i, s in enumerate(slots)}
        self._kd = cKDTree(positions[slots]) if len(slots) else None
        self._n_pending = 0
        self.rebuilds += 1

    def _maybe_compact(self, positions: FloatArray) -> None:
        dead = len(self._kd_slots) - self._kd_live
        if dead > max(self._rebuild_min, self._kd_live):
            self.rebuild(positions)

    def nearest(self, q: FloatArray, positions: FloatArray) -> tuple[int, float]:
        """(slot, distance) of the node nearest to ``q``; (-1, inf) when empty."""
        self._maybe_compact(positions)
        best_slot, best_dist = _NONE, np.inf
        if self._n_pending:
            diff = self._pending_pos[: self._n_pending] - q
            d2 = np.einsum("ij,ij->i", diff, diff)
            k = int(np.argmin(d2))
            best_slot, best_dist = int(self._pending[k]), math.sqrt(float(d2[k]))
        if self._kd is not None and self._kd_live:
            n = len(self._kd_slots)
            if self._kd_live == n:
                dd, ii = self._kd.query(q)
                if dd < best_dist:
                    best_slot, best_dist = int(self._kd_slots[ii]), float(dd)
                return best_slot, best_dist
            k = min(n, 1 + (n - self._kd_live))  # enough to pass every dead entry in the worst case
            dist, idx = self._kd.query(q, k=k)
            dist = np.atleast_1d(dist)
            idx = np.atleast_1d(idx)
            live = np.flatnonzero((idx < n) & ~self._kd_dead[np.minimum(idx, n - 1)])
            if live.size and dist[live[0]] < best_dist:
                best_slot, best_dist = int(self._kd_slots[idx[live[0]]]), float(dist[live[0]])
        return best_slot, best_dist

    def near(self, q: FloatArray, radius: float, positions: FloatArray) -> IntArray:
        """Slots of the nodes within ``radius`` of ``q`` (unordered)."""
        self._maybe_compact(positions)
        parts: list[IntArray] = []
        if self._kd is not None and self._kd_live:
            hits = np.asarray(self._kd.query_ball_point(q, radius), dtype=np.intp)
            if hits.size:
                hits = hits[~self._kd_dead[hits]]
                parts.append(self._kd_slots[hits])
        if self._n_pending:
            diff = self._pending_pos[: self._n_pending] - q
            d2 = np.einsum("ij,ij->i", diff, diff)
            parts.append(self._pending[: self._n_pending][d2 <= radius * radius])
        if not parts:
            return np.zeros(0, dtype=np.intp)
        return parts[0] if len(parts) == 1 else np.concatenate(parts)


class Forest:
    """Contiguous storage of several rooted trees over one d-dimensional state space."""

    def __init__(self, dimension: int, options: ForestOptions | None = None) -> None:
        if dimension < 1:
            raise InvalidInputError(f"dimension: expected an integer >= 1, got {dimension}")
        self.dimension = int(dimension)
        self.options = options if options is not None else ForestOptions()
        cap = self.options.initial_capacity
        self._pos = np.zeros((cap, self.dimension), dtype=np.float64)
        self._tree = np.full(cap, _NONE, dtype=np.intp)
        self._parent = np.full(cap, _NONE, dtype=np.intp)
        self._cost = np.zeros(cap, dtype=np.float64)
        self._edge_cost = np.zeros(cap, dtype=np.float64)
        self._state_cost = np.zeros(cap, dtype=np.float64)
        self._alive = np.zeros(cap, dtype=bool)
        self._first_child = np.full(cap, _NONE, dtype=np.intp)
        self._next_sib = np.full(cap, _NONE, dtype=np.intp)
        self._prev_sib = np.full(cap, _NONE, dtype=np.intp)
        self._used = 0
        """Slots [0, _used) have been handed out at least once."""
        self._free: list[int] = []
        self.roots: list[int] = []
        """Root slot of each tree (index = tree id)."""
        self._index: list[SpatialIndex] = []
        self._sizes: list[int] = []

    # ------------------------------------------------------------------ array views

    @property
    def used(self) -> int:
        """Number of slots handed out so far (alive or freed); arrays below have this length."""
        return self._used

    @property
    def positions(self) -> FloatArray:
        return self._pos[: self._used]

    @property
    def tree_ids(self) -> IntArray:
        return self._tree[: self._used]

    @property
    def parents(self) -> IntArray:
        return self._parent[: self._used]

    @property
    def costs(self) -> FloatArray:
        return self._cost[: self._used]

    @property
    def edge_costs(self) -> FloatArray:
        return self._edge_cost[: self._used]

    @property
    def state_costs(self) -> FloatArray:
        return self._state_cost[: self._used]

    @property
    def alive(self) -> NDArray[np.bool_]:
        return self._alive[: self._used]

    @property
    def tree_count(self) -> int:
        return len(self.roots)

    @property
    def node_count(self) -> int:
        """Alive nodes over all trees."""
        return int(sum(self._sizes))

    def tree_size(self, tree: int) -> int:
        return self._sizes[tree]

    def index_of(self, tree: int) -> SpatialIndex:
        return self._index[tree]

    # ------------------------------------------------------------------ growth

    def _grow(self) -> None:
        cap = len(self._alive)
        new = 2 * cap

        def grow(arr: np.ndarray, fill: float | int) -> np.ndarray:
            out = np.full((new, *arr.shape[1:]), fill, dtype=arr.dtype)
            out[:cap] = arr
            return out

        self._pos = grow(self._pos, 0.0)
        self._tree = grow(self._tree, _NONE)
        self._parent = grow(self._parent, _NONE)
        self._cost = grow(self._cost, 0.0)
        self._edge_cost = grow(self._edge_cost, 0.0)
        self._state_cost = grow(self._state_cost, 0.0)
        self._alive = grow(self._alive, False)
        self._first_child = grow(self._first_child, _NONE)
        self._next_sib = grow(self._next_sib, _NONE)
        self._prev_sib = grow(self._prev_sib, _NONE)
        logger.debug("forest capacity %d -> %d", cap, new)

    def _alloc(self) -> int:
        if self._free:
            return self._free.pop()
        if self._used == len(self._alive):
            self._grow()
        slot = self._used
        self._used += 1
        return slot

    def _link(self, child: int, parent: int) -> None:
        head = int(self._first_child[parent])
        self._next_sib[child] = head
        self._prev_sib[child] = _NONE
        if head != _NONE:
            self._prev_sib[head] = child
        self._first_child[parent] = child
        self._parent[child] = parent

    def _unlink(self, child: int) -> None:
        parent = int(self._parent[child])
        if parent == _NONE:
            return
        prev, nxt = int(self._prev_sib[child]), int(self._next_sib[child])
        if prev != _NONE:
            self._next_sib[prev] = nxt
        else:
            self._first_child[parent] = nxt
        if nxt != _NONE:
            self._prev_sib[nxt] = prev
        self._parent[child] = _NONE
        self._next_sib[child] = _NONE
        self._prev_sib[child] = _NONE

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
        self._alive[slot] = True
        self._sizes[tree] += 1
        self._index[tree].insert(slot, self._pos)
        return slot

    def add_node(self, tree: int, q: FloatArray, parent: int, edge_cost: float, state_cost: float) -> int:
        """Add ``q`` to ``tree`` as a child of ``parent`` (a slot of the same tree)."""
        if not self._alive[parent] or self._tree[parent] != tree:
            raise InvalidInputError(f"add_node: parent slot {parent} is not an alive node of tree {tree}")
        slot = self._new_slot(tree, q, state_cost)
        self._link(slot, parent)
        self._edge_cost[slot] = edge_cost
        self._cost[slot] = self._cost[parent] + edge_cost
        return slot

    # ------------------------------------------------------------------ structure

    def children(self, slot: int) -> IntArray:
        out: list[int] = []
        child = int(self._first_child[slot])
        while child != _NONE:
            out.append(child)
            child = int(self._next_sib[child])
        return np.array(out, dtype=np.intp)

    def subtree(self, slot: int) -> IntArray:
        """``slot`` and all its descendants (pre-order)."""
        out: list[int] = []
        stack = [int(slot)]
        first, nxt = self._first_child, self._next_sib
        while stack:
            v = stack.pop()
            out.append(v)
            child = int(first[v])
            while child != _NONE:
                stack.append(child)
                child = int(nxt[child])
        return np.array(out, dtype=np.intp)

    def path_to_root(self, slot: int) -> IntArray:
        """Slots from ``slot`` up to its tree's root (inclusive)."""
        out = [int(slot)]
        parent = int(self._parent[slot])
        while parent != _NONE:
            out.append(parent)
            parent = int(self._parent[parent])
            if len(out) > self._used:  # pragma: no cover - a cycle would be a bug
                raise InvalidInputError("path_to_root: cycle in the parent links")
        return np.array(out, dtype=np.intp)

    def set_parent(self, slot: int, parent: int, edge_cost: float) -> int:
        """Re-parent ``slot`` (RRT* rewire) and propagate the cost change to its subtree.

        Returns the number of nodes whose cost-to-root changed.  The caller guarantees that
        ``parent`` is not in the subtree of ``slot``.
        """
        self._unlink(slot)
        self._link(slot, parent)
        self._edge_cost[slot] = edge_cost
        delta = self._cost[parent] + edge_cost - self._cost[slot]
        if delta == 0.0:
            return 0
        sub = self.subtree(slot)
        self._cost[sub] += delta
        return len(sub)

    def remove_nodes(self, slots: IntArray) -> IntArray:
        """Remove nodes (invalidated or pruned); their surviving children become orphans.

        Orphans keep their tree id, get parent -1 and cost-to-root ``inf`` (until a rewire
        queue re-parents them, thesis 5.4.1).  Returns the orphaned slots.  Roots cannot be
        removed.
        """
        doomed = np.unique(np.asarray(slots, dtype=np.intp))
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
            self._alive[s] = False
            tree = int(self._tree[s])
            self._index[tree].remove(s)
            self._sizes[tree] -= 1
            self._tree[s] = _NONE
            self._free.append(s)
        for o in orphans:
            self._cost[self.subtree(o)] = np.inf
        return np.array(orphans, dtype=np.intp)

    def move_subtree(self, slot: int, tree: int) -> IntArray:
        """Relabel the subtree of ``slot`` as part of ``tree`` (the caller links it there)."""
        sub = self.subtree(slot)
        for s in sub.tolist():
            old = int(self._tree[s])
            self._index[old].remove(s)
            self._sizes[old] -= 1
            self._tree[s] = tree
            self._sizes[tree] += 1
            self._index[tree].insert(s, self._pos)
        return sub

    # ------------------------------------------------------------------ queries

    def tree_slots(self, tree: int) -> IntArray:
        """Alive slots of ``tree`` in ascending order."""
        return np.flatnonzero(self._alive[: self._used] & (self._tree[: self._used] == tree))

    def nearest(self, tree: int, q: FloatArray) -> tuple[int, float]:
        return self._index[tree].nearest(q, self._pos)

    def near(self, tree: int, q: FloatArray, radius: float) -> IntArray:
        return self._index[tree].near(q, radius, self._pos)

    def invariant_error(self) -> float:
        """Largest |cost - (parent cost + edge cost)| over alive non-root, non-orphan nodes."""
        alive = np.flatnonzero(self.alive & (self.parents >= 0))
        if alive.size == 0:
            return 0.0
        expected = self._cost[self._parent[alive]] + self._edge_cost[alive]
        return float(np.max(np.abs(self._cost[alive] - expected)))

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
