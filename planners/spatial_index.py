"""Nearest and radius queries over the changing node set of one tree (:mod:`planners.tree_store`)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = ["SpatialIndex"]

_NONE = -1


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

    def bulk_load(self, slots: IntArray, positions: FloatArray) -> None:
        """Index ``slots`` at once (one kd-tree build), replacing the current content."""
        self._kd_slots = np.asarray(slots, dtype=np.intp).copy()
        self._kd_dead = np.zeros(len(slots), dtype=bool)
        self._kd_live = len(slots)
        self._where = {int(s): i for i, s in enumerate(self._kd_slots)}
        self._kd = cKDTree(positions[self._kd_slots]) if len(slots) else None
        self._n_pending = 0
        self.rebuilds += 1

    def memory_bytes(self) -> int:
        """Bytes held: slot buffers, the kd-tree's point copy and index array, and its nodes
        (scipy's ``ckdtreenode`` is 7 words = 56 bytes; ``cKDTree.size`` counts them)."""
        total = self._kd_slots.nbytes + self._kd_dead.nbytes + self._pending.nbytes + self._pending_pos.nbytes
        total += 3 * 8 * len(self._where)  # dict entries: key, value, hash (a lower bound)
        if self._kd is not None:
            total += int(self._kd.data.nbytes) + int(self._kd.indices.nbytes) + 56 * int(self._kd.size)
        return int(total)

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

    def compact(self, positions: FloatArray) -> bool:
        """Rebuild now when any removed entry is left in the kd-tree; True when rebuilt.

        A repair removes whole clustered subtrees (orphans leave the index): queries near such
        a cluster would step over every dead entry (k-nearest queries of growing k) until the
        lazy threshold of :meth:`_maybe_compact` is reached, so the repair compacts at once.
        """
        if len(self._kd_slots) == self._kd_live:
            return False
        self.rebuild(positions)
        return True

    def _maybe_compact(self, positions: FloatArray) -> None:
        dead = len(self._kd_slots) - self._kd_live
        # removals (pruning, repair) leave dead entries that nearest() must step over: rebuild
        # once they are a quarter of the live ones (a rebuild is cheap next to many k-queries)
        if dead > max(self._rebuild_min, self._kd_live // 4):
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
            worst = min(n, 1 + (n - self._kd_live))  # enough to pass every dead entry
            k = min(worst, 8)
            while True:  # few dead entries are near any query: try a small k first, grow if needed
                dist, idx = self._kd.query(q, k=k)
                dist = np.atleast_1d(dist)
                idx = np.atleast_1d(idx)
                live = np.flatnonzero((idx < n) & ~self._kd_dead[np.minimum(idx, n - 1)])
                if live.size or k >= worst:
                    break
                k = min(worst, 4 * k)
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

    def near_many(self, qs: FloatArray, radius: float, positions: FloatArray) -> tuple[IntArray, IntArray]:
        """Radius queries for the rows of ``qs`` at once: (query row, slot) of every hit."""
        self._maybe_compact(positions)
        rows: list[IntArray] = []
        hits: list[IntArray] = []
        if self._kd is not None and self._kd_live and len(qs):
            lists = self._kd.query_ball_point(qs, radius)
            lengths = np.fromiter((len(x) for x in lists), dtype=np.intp, count=len(lists))
            if lengths.sum():
                flat = np.fromiter((i for x in lists for i in x), dtype=np.intp, count=int(lengths.sum()))
                owner = np.repeat(np.arange(len(qs)), lengths)
                live = ~self._kd_dead[flat]
                rows.append(owner[live])
                hits.append(self._kd_slots[flat[live]])
        if self._n_pending and len(qs):
            diff = self._pending_pos[None, : self._n_pending, :] - qs[:, None, :]
            r, c = np.nonzero(np.einsum("ijk,ijk->ij", diff, diff) <= radius * radius)
            rows.append(r.astype(np.intp))
            hits.append(self._pending[c])
        if not rows:
            return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
        return np.concatenate(rows), np.concatenate(hits)
