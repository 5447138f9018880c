"""Nearest and radius queries over the changing node set of one tree (:mod:`planners.tree_store`)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from planners import search_kernels as kernels

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = ["SpatialIndex"]

_NONE = -1
_LEAF_SIZE = 12
"""Points per kd leaf (a leaf is scanned linearly; 8-16 is the usual sweet spot)."""


class SpatialIndex:
    """Nearest and radius queries over a changing set of node slots of one tree.

    A kd-tree over the slots present at the last rebuild (removed ones masked as dead) plus a
    contiguous buffer of slots added since, searched by brute force; both searched by one
    compiled call per query (:mod:`planners.search_kernels`).  The positions array is passed
    to every call (the forest reallocates it when it grows).
    """

    def __init__(self, dimension: int, rebuild_min: int, rebuild_ratio: float) -> None:
        self._dim = dimension
        self._rebuild_min = rebuild_min
        self._rebuild_ratio = rebuild_ratio
        self._set_kd(np.zeros(0, dtype=np.intp), np.zeros((0, dimension), dtype=np.float64))
        self._pending: IntArray = np.zeros(16, dtype=np.intp)
        self._pending_pos: FloatArray = np.zeros((16, dimension), dtype=np.float64)
        """Positions of the pending slots (a contiguous copy: no gather per query)."""
        self._n_pending = 0
        self.rebuilds = 0

    def _set_kd(self, slots: IntArray, points: FloatArray) -> None:
        """Index ``slots`` (positions ``points``) in a new kd-tree, in the reordered layout."""
        if len(slots):
            perm, lo, hi, dim, split, left, right = kernels.kd_build(np.ascontiguousarray(points), _LEAF_SIZE)
        else:
            perm = np.zeros(0, dtype=np.intp)
            lo = hi = dim = left = right = np.zeros(0, dtype=np.intp)
            split = np.zeros(0, dtype=np.float64)
        self._kd_order: IntArray = perm
        """Row of each kd entry in the array the tree was built from (sorts radius hits)."""
        self._kd_slots: IntArray = np.ascontiguousarray(slots[perm], dtype=np.intp)
        self._kd_pos: FloatArray = np.ascontiguousarray(points[perm], dtype=np.float64)
        self._kd_dead: NDArray[np.bool_] = np.zeros(len(slots), dtype=bool)
        self._kd_nodes = (lo, hi, dim, split, left, right)
        self._kd_live = len(slots)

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

    def insert_many(self, slots: IntArray, positions: FloatArray) -> None:
        """:meth:`insert` for many slots at once (one copy, at most one rebuild)."""
        slots = np.asarray(slots, dtype=np.intp)
        n = self._n_pending + len(slots)
        if n > len(self._pending):
            size = max(n, 2 * len(self._pending))
            pending = np.zeros(size, dtype=np.intp)
            pending_pos = np.zeros((size, self._dim), dtype=np.float64)
            pending[: self._n_pending] = self._pending[: self._n_pending]
            pending_pos[: self._n_pending] = self._pending_pos[: self._n_pending]
            self._pending, self._pending_pos = pending, pending_pos
        self._pending[self._n_pending : n] = slots
        self._pending_pos[self._n_pending : n] = positions[slots]
        self._n_pending = n
        if self._n_pending > max(self._rebuild_min, self._rebuild_ratio * self._kd_live):
            self.rebuild(positions)

    def remove(self, slot: int) -> None:
        """Mask ``slot`` out (a kd entry) or drop it (a pending one); a slot not indexed is ignored.

        The kd row is found by one vectorised scan of the slot column (a few microseconds at the
        sizes of these trees) rather than a slot -> row map: a map costs memory proportional to
        the index (a Python dict: ~100 bytes per entry, more than the kd-tree itself), which
        is what a node cap (tree pruning, thesis 5.4.3) is there to bound.
        """
        rows = np.flatnonzero((self._kd_slots == slot) & ~self._kd_dead)
        if rows.size:
            self._kd_dead[int(rows[0])] = True
            self._kd_live -= 1
            return
        pending = self._pending[: self._n_pending]
        hits = np.flatnonzero(pending == slot)
        if hits.size:
            k = int(hits[0])
            pending[k] = pending[self._n_pending - 1]
            self._pending_pos[k] = self._pending_pos[self._n_pending - 1]
            self._n_pending -= 1

    def remove_many(self, slots: IntArray) -> None:
        """:meth:`remove` for many slots at once (a repair orphans whole subtrees)."""
        slots = np.asarray(slots, dtype=np.intp)
        if slots.size == 0:
            return
        if slots.size < 8:
            for s in slots.tolist():
                self.remove(int(s))
            return
        hit = np.isin(self._kd_slots, slots) & ~self._kd_dead
        self._kd_dead |= hit
        self._kd_live -= int(np.count_nonzero(hit))
        n = self._n_pending
        if n:
            keep = ~np.isin(self._pending[:n], slots)
            k = int(np.count_nonzero(keep))
            if k < n:
                self._pending[:k] = self._pending[:n][keep]
                self._pending_pos[:k] = self._pending_pos[:n][keep]
                self._n_pending = k

    def bulk_load(self, slots: IntArray, positions: FloatArray) -> None:
        """Index ``slots`` at once (one kd-tree build), replacing the current content."""
        slots = np.asarray(slots, dtype=np.intp).copy()
        self._set_kd(slots, positions[slots])
        self._n_pending = 0
        self.rebuilds += 1

    def memory_bytes(self) -> int:
        """Bytes held: slot buffers, the kd-tree's point copy, order, dead mask and node arrays."""
        return int(sum(self.memory_breakdown().values()))

    def memory_breakdown(self) -> dict[str, int]:
        """:meth:`memory_bytes` per component (allocated sizes)."""
        return {
            "kd_points": int(self._kd_pos.nbytes),
            "kd_slots_order_dead": int(self._kd_slots.nbytes + self._kd_order.nbytes + self._kd_dead.nbytes),
            "kd_nodes": int(sum(int(a.nbytes) for a in self._kd_nodes)),
            "pending_buffer": int(self._pending.nbytes + self._pending_pos.nbytes),
        }

    def slots(self) -> IntArray:
        """Every indexed slot (kd live ones in build order, then pending)."""
        order = np.empty_like(self._kd_order)
        order[self._kd_order] = np.arange(len(self._kd_order))  # kd row of each build row
        live = self._kd_slots[order][~self._kd_dead[order]]
        return np.concatenate([live, self._pending[: self._n_pending]])

    def rebuild(self, positions: FloatArray) -> None:
        slots = self.slots()
        self._set_kd(slots, positions[slots])
        self._n_pending = 0
        self.rebuilds += 1

    def compact(self, positions: FloatArray) -> bool:
        """Rebuild now when any removed entry is left in the kd-tree; True when rebuilt.

        A repair removes whole clustered subtrees (orphans leave the index): queries near such
        a cluster would step over every dead entry until the lazy threshold of
        :meth:`_maybe_compact` is reached, so the repair compacts at once.
        """
        if len(self._kd_slots) == self._kd_live:
            return False
        self.rebuild(positions)
        return True

    def _maybe_compact(self, positions: FloatArray) -> None:
        dead = len(self._kd_slots) - self._kd_live
        # removals (pruning, repair) leave dead entries that every query must step over:
        # rebuild once they are a quarter of the live ones
        if dead > max(self._rebuild_min, self._kd_live // 4):
            self.rebuild(positions)

    def nearest(self, q: FloatArray, positions: FloatArray) -> tuple[int, float]:
        """(slot, distance) of the node nearest to ``q``; (-1, inf) when empty."""
        if len(self._kd_slots) - self._kd_live > self._rebuild_min:
            self._maybe_compact(positions)
        where, row, d2 = kernels.kd_nearest(
            q, self._kd_pos, self._kd_dead, *self._kd_nodes, self._pending_pos, self._n_pending
        )
        if where == 1:
            return int(self._pending[row]), math.sqrt(d2)
        if where == 2:
            return int(self._kd_slots[row]), math.sqrt(d2)
        return _NONE, math.inf

    def _near_rows(self, q: FloatArray, radius: float, sort: bool) -> tuple[IntArray, IntArray]:
        return kernels.kd_near(  # type: ignore[no-any-return]
            q,
            radius * radius,
            self._kd_pos,
            self._kd_dead,
            self._kd_order,
            *self._kd_nodes,
            self._pending_pos,
            self._n_pending,
            sort,
        )

    def near(self, q: FloatArray, radius: float, positions: FloatArray) -> IntArray:
        """Slots of the nodes within ``radius`` of ``q`` (unordered)."""
        if len(self._kd_slots) - self._kd_live > self._rebuild_min:
            self._maybe_compact(positions)
        kd_rows, pending_rows = self._near_rows(q, radius, False)
        if pending_rows.size == 0:
            return self._kd_slots[kd_rows]
        if kd_rows.size == 0:
            return self._pending[pending_rows]
        return np.concatenate([self._kd_slots[kd_rows], self._pending[pending_rows]])

    def near_many(self, qs: FloatArray, radius: float, positions: FloatArray) -> tuple[IntArray, IntArray]:
        """Radius queries for the rows of ``qs`` at once: (query row, slot) of every hit; the
        kd-indexed hits first (by query row, then build order), then the pending ones."""
        self._maybe_compact(positions)
        rows: list[IntArray] = []
        hits: list[IntArray] = []
        pending_rows: list[IntArray] = []
        pending_hits: list[IntArray] = []
        for i, q in enumerate(np.ascontiguousarray(qs, dtype=np.float64)):
            kd_rows, pend = self._near_rows(q, radius, True)
            if kd_rows.size:
                rows.append(np.full(len(kd_rows), i, dtype=np.intp))
                hits.append(self._kd_slots[kd_rows])
            if pend.size:
                pending_rows.append(np.full(len(pend), i, dtype=np.intp))
                pending_hits.append(self._pending[pend])
        rows += pending_rows
        hits += pending_hits
        if not rows:
            return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
        return np.concatenate(rows), np.concatenate(hits)
