"""Contiguous slot arrays of rooted trees with intrusive children lists (the storage under
:class:`planners.tree_store.Forest`).

Every node lives in one slot of a set of arrays (no Python object per node): ``positions``
(capacity, d) float64, ``tree_ids``, ``parents`` (-1 at a root or an orphan), ``costs``
cost-to-root, ``edge_costs`` cost of the edge from the parent (the tree invariant ``costs[v] ==
costs[parents[v]] + edge_costs[v]``), ``state_costs`` (the transition test's ``c(q)``), ``alive``
and ``orphaned`` flags and ``child_counts`` (pruning condition 1, thesis 5.4.3).  The children
of a slot are an intrusive doubly linked list (``first_child``, ``next_sibling``,
``prev_sibling``): attaching, detaching and re-parenting a node are O(1), listing a subtree is
O(subtree).  Capacity doubles when full and a free-slot stack reuses removed slots without
compaction (pruning, 5.4.3; nodes invalidated by a sensed obstacle, 5.4.1).

This module knows slots and parent links only; trees, spatial indexes, orphans and cost
propagation are :class:`planners.tree_store.Forest`'s.
"""

from __future__ import annotations

import logging
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

logger = logging.getLogger(__name__)

__all__ = ["NONE", "SlotTree"]

NONE = -1
"""The empty slot link (no parent, child or sibling; no tree)."""
_NONE = NONE


class SlotTree:
    """Slot arrays of rooted trees over one d-dimensional state space, with children lists."""

    def __init__(self, dimension: int, capacity: int) -> None:
        if dimension < 1:
            raise InvalidInputError(f"dimension: expected an integer >= 1, got {dimension}")
        self.dimension = int(dimension)
        cap = int(capacity)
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
        self._child_count = np.zeros(cap, dtype=np.intp)
        self._orphan = np.zeros(cap, dtype=bool)
        self._used = 0
        """Slots [0, _used) have been handed out at least once."""
        self._free: list[int] = []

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
    def child_counts(self) -> IntArray:
        """Number of children of each slot (0 for dead slots)."""
        return self._child_count[: self._used]

    @property
    def orphaned(self) -> NDArray[np.bool_]:
        """True for alive nodes cut off from their root (cost ``inf``, not in the spatial index)."""
        return self._orphan[: self._used]

    @property
    def capacity(self) -> int:
        return len(self._alive)

    # ------------------------------------------------------------------ slots

    def _arrays(self) -> dict[str, np.ndarray]:
        """The per-slot arrays by attribute name, with the fill value of an unused slot."""
        return {
            "_pos": self._pos,
            "_tree": self._tree,
            "_parent": self._parent,
            "_cost": self._cost,
            "_edge_cost": self._edge_cost,
            "_state_cost": self._state_cost,
            "_alive": self._alive,
            "_first_child": self._first_child,
            "_next_sib": self._next_sib,
            "_prev_sib": self._prev_sib,
            "_child_count": self._child_count,
            "_orphan": self._orphan,
        }

    _FILL: ClassVar[dict[str, int]] = {
        "_tree": _NONE,
        "_parent": _NONE,
        "_first_child": _NONE,
        "_next_sib": _NONE,
        "_prev_sib": _NONE,
    }

    def _resize(self, new: int) -> None:
        keep = min(new, len(self._alive))
        for name, arr in self._arrays().items():
            out = np.full((new, *arr.shape[1:]), self._FILL.get(name, 0), dtype=arr.dtype)
            out[:keep] = arr[:keep]
            setattr(self, name, out)

    def _grow(self) -> None:
        cap = len(self._alive)
        self._resize(2 * cap)
        logger.debug("forest capacity %d -> %d", cap, 2 * cap)

    def fit_capacity(self, capacity: int) -> int:
        """Reallocate the slot arrays to ``max(capacity, used)`` slots; returns the new capacity.

        Doubling leaves up to half the slots unused; under a node cap (tree pruning, thesis
        5.4.3) the slots in use never exceed the cap (removed slots are reused), so the planner
        sizes its storage to the cap once it is reached.  A later growth doubles again.
        """
        new = max(int(capacity), self._used, 1)
        if new != len(self._alive):
            self._resize(new)
        return new

    def _alloc(self) -> int:
        if self._free:
            return self._free.pop()
        if self._used == len(self._alive):
            self._grow()
        slot = self._used
        self._used += 1
        return slot

    def _alloc_block(self, n: int) -> IntArray:
        """``n`` new slots: a contiguous block at the end when no slot is free (the usual case,
        a fresh forest), else free slots first."""
        slots = np.empty(n, dtype=np.intp)
        if not self._free:
            while self._used + n > len(self._alive):
                self._grow()
            slots[:] = np.arange(self._used, self._used + n)
            self._used += n
        else:
            for k in range(n):
                slots[k] = self._alloc()
        return slots

    def _link(self, child: int, parent: int) -> None:
        head = int(self._first_child[parent])
        self._next_sib[child] = head
        self._prev_sib[child] = _NONE
        if head != _NONE:
            self._prev_sib[head] = child
        self._first_child[parent] = child
        self._parent[child] = parent
        self._child_count[parent] += 1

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
        self._child_count[parent] -= 1
        self._parent[child] = _NONE
        self._next_sib[child] = _NONE
        self._prev_sib[child] = _NONE

    def _link_new(self, children: IntArray, parents: IntArray) -> None:
        """Children lists of new ``children`` (slots) under ``parents`` (slots without children
        yet): grouped by parent, siblings in the given order."""
        order = np.argsort(parents, kind="stable")
        grouped = parents[order]
        first = np.ones(len(order), dtype=bool)
        first[1:] = grouped[1:] != grouped[:-1]
        last = np.ones(len(order), dtype=bool)
        last[:-1] = grouped[:-1] != grouped[1:]
        cs = children[order]
        self._next_sib[cs] = np.where(last, _NONE, np.roll(cs, -1))
        self._prev_sib[cs] = np.where(first, _NONE, np.roll(cs, 1))
        self._first_child[grouped[first]] = cs[first]
        np.add.at(self._child_count, grouped, 1)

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

    def is_ancestor(self, u: int, v: int) -> bool:
        """True when ``u`` is an ancestor of ``v`` (re-parenting u under v would close a cycle)."""
        p = int(self.parents[v])
        while p >= 0:
            if p == u:
                return True
            p = int(self.parents[p])
        return False

    def _recompute_top_down(self, preorder: IntArray) -> None:
        """``cost = parent cost + edge cost`` over slots given parents first (a pre-order)."""
        parent, cost, edge = self._parent, self._cost, self._edge_cost
        for s in preorder.tolist():
            p = int(parent[s])
            if p != _NONE:
                cost[s] = cost[p] + edge[s]

    def slot_memory_bytes(self) -> int:
        """Bytes of the per-slot arrays (allocated capacity)."""
        return int(sum(int(a.nbytes) for a in self._arrays().values()))
