"""Tree-to-tree connections of Multi-T-RRT* as first-class records (thesis Algorithm 1 lines 20-25).

A connection is one state inserted into two trees: slot ``a`` of tree ``i`` and slot ``b`` of
tree ``j`` hold the same configuration, so ``root_i -> a == b -> root_j`` is a path between two
landmarks.  Connections are stored as parallel arrays (slots, trees, an alive flag) with a
per-slot reference count, so that

* a connection node is recognised in O(1) (:meth:`ConnectionSet.is_connection`: pruning must
  never delete one, thesis 5.4.3);
* removing a node purges every connection through it (:meth:`ConnectionSet.purge`), so a
  reused slot never inherits a link nobody checked;
* which pairs of trees are joined directly (:meth:`ConnectionSet.direct_matrix`) and which
  landmarks are reachable from each other through chains of trees
  (:meth:`ConnectionSet.components`) are array operations.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = ["ConnectionSet"]


class ConnectionSet:
    """Every connection between the trees of a forest (see the module docstring)."""

    def __init__(self, capacity: int = 64) -> None:
        self._a = np.zeros(capacity, dtype=np.intp)
        self._b = np.zeros(capacity, dtype=np.intp)
        self._ta = np.zeros(capacity, dtype=np.intp)
        self._tb = np.zeros(capacity, dtype=np.intp)
        self._alive = np.zeros(capacity, dtype=bool)
        self._n = 0
        self._per_slot = np.zeros(capacity, dtype=np.int32)
        """Alive connections through each forest slot (index = slot)."""
        self.version = 0
        """Incremented on every change (callers cache derived data against it)."""

    def __len__(self) -> int:
        return int(np.count_nonzero(self._alive[: self._n]))

    def _ensure_slot(self, slot: int) -> None:
        if slot >= len(self._per_slot):
            grown = np.zeros(max(2 * len(self._per_slot), slot + 1), dtype=np.int32)
            grown[: len(self._per_slot)] = self._per_slot
            self._per_slot = grown

    def add(self, tree_a: int, slot_a: int, tree_b: int, slot_b: int) -> int:
        """Record a connection (tree ids differ); returns its record index."""
        if tree_a == tree_b:
            raise InvalidInputError(f"connection: expected two different trees, got tree {tree_a} twice")
        if tree_a > tree_b:
            tree_a, slot_a, tree_b, slot_b = tree_b, slot_b, tree_a, slot_a
        if self._n == len(self._alive):
            for name in ("_a", "_b", "_ta", "_tb", "_alive"):
                arr = getattr(self, name)
                setattr(self, name, np.concatenate([arr, np.zeros_like(arr)]))
        k = self._n
        self._a[k], self._b[k], self._ta[k], self._tb[k] = slot_a, slot_b, tree_a, tree_b
        self._alive[k] = True
        self._n += 1
        for s in (slot_a, slot_b):
            self._ensure_slot(s)
            self._per_slot[s] += 1
        self.version += 1
        return k

    def is_connection(self, slot: int) -> bool:
        """True when ``slot`` is one end of an alive connection (O(1))."""
        return slot < len(self._per_slot) and bool(self._per_slot[slot] > 0)

    def connection_mask(self, slots: IntArray) -> NDArray[np.bool_]:
        """:meth:`is_connection` for many slots."""
        slots = np.asarray(slots, dtype=np.intp)
        out = np.zeros(len(slots), dtype=bool)
        inside = slots < len(self._per_slot)
        out[inside] = self._per_slot[slots[inside]] > 0
        return out

    def purge(self, slots: IntArray) -> int:
        """Drop every connection through any of ``slots`` (removed nodes); returns how many."""
        slots = np.asarray(slots, dtype=np.intp)
        if slots.size == 0 or self._n == 0:
            return 0
        mask = self.connection_mask(slots)
        if not np.any(mask):
            return 0
        gone = np.zeros(len(self._per_slot), dtype=bool)
        gone[slots[mask]] = True
        n = self._n
        hit = self._alive[:n] & (gone[self._a[:n]] | gone[self._b[:n]])
        k = np.flatnonzero(hit)
        self._alive[k] = False
        np.subtract.at(self._per_slot, self._a[k], 1)
        np.subtract.at(self._per_slot, self._b[k], 1)
        self.version += 1
        return len(k)

    def remove_tree(self, tree: int) -> int:
        """Drop the connections of ``tree`` and shift later tree ids down by one; returns how many."""
        n = self._n
        hit = self._alive[:n] & ((self._ta[:n] == tree) | (self._tb[:n] == tree))
        k = np.flatnonzero(hit)
        self._alive[k] = False
        np.subtract.at(self._per_slot, self._a[k], 1)
        np.subtract.at(self._per_slot, self._b[k], 1)
        self._ta[:n][self._ta[:n] > tree] -= 1
        self._tb[:n][self._tb[:n] > tree] -= 1
        self.version += 1
        return len(k)

    def arrays(self) -> tuple[IntArray, IntArray, IntArray, IntArray]:
        """(slot_a, slot_b, tree_a, tree_b) of the alive connections, tree_a < tree_b."""
        k = np.flatnonzero(self._alive[: self._n])
        return self._a[k], self._b[k], self._ta[k], self._tb[k]

    def direct_matrix(self, trees: int) -> NDArray[np.bool_]:
        """(trees, trees) bool: True where the two trees share at least one connection."""
        _, _, ta, tb = self.arrays()
        out = np.zeros((trees, trees), dtype=bool)
        out[ta, tb] = True
        out[tb, ta] = True
        return out

    def best_direct(self, costs: FloatArray, trees: int) -> tuple[FloatArray, dict[tuple[int, int], tuple[int, int]]]:
        """Per pair of trees, the cheapest direct connection under the current costs-to-root.

        Returns the (trees, trees) cost matrix (inf where no connection, 0 on the diagonal)
        and ``(i, j) -> (slot in tree i, slot in tree j)`` for i < j.
        """
        a, b, ta, tb = self.arrays()
        matrix = np.full((trees, trees), np.inf)
        np.fill_diagonal(matrix, 0.0)
        best: dict[tuple[int, int], tuple[int, int]] = {}
        if a.size == 0:
            return matrix, best
        total = costs[a] + costs[b]
        order = np.lexsort((total, tb, ta))
        first = np.ones(len(order), dtype=bool)
        first[1:] = (ta[order][1:] != ta[order][:-1]) | (tb[order][1:] != tb[order][:-1])
        for k in order[first].tolist():
            if np.isfinite(total[k]):
                i, j = int(ta[k]), int(tb[k])
                matrix[i, j] = matrix[j, i] = float(total[k])
                best[(i, j)] = (int(a[k]), int(b[k]))
        return matrix, best

    def reachable(self, trees: int, virtual: set[int] | None = None) -> NDArray[np.bool_]:
        """(trees, trees) bool: landmark pairs joined by a chain of connected trees.

        Trees in ``virtual`` (the robot's configuration as a landmark) may end a chain but never
        bridge two other trees (no pair's path runs through the robot's current position).
        """
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        _, _, ta, tb = self.arrays()
        skip = np.zeros(trees, dtype=bool)
        for v in virtual or set():
            if v < trees:
                skip[v] = True
        keep = ~skip[ta] & ~skip[tb]
        graph = coo_matrix((np.ones(int(keep.sum())), (ta[keep], tb[keep])), shape=(trees, trees))
        _, labels = connected_components(graph, directed=False)
        out = labels[:, None] == labels[None, :]
        out[skip, :] = False
        out[:, skip] = False
        for v in np.flatnonzero(skip).tolist():
            nbrs = np.concatenate([tb[ta == v], ta[tb == v]])
            nbrs = nbrs[~skip[nbrs]]
            row = np.isin(labels, labels[nbrs]) & ~skip if nbrs.size else np.zeros(trees, dtype=bool)
            out[v] = out[v] | row
            out[:, v] = out[:, v] | row
        np.fill_diagonal(out, True)
        return out

    def fit_slots(self, slots: int) -> None:
        """Size the per-slot reference counts to ``slots`` forest slots (never below the highest
        slot in use); they grow again on demand."""
        used = np.flatnonzero(self._per_slot)
        new = max(int(slots), int(used[-1]) + 1 if used.size else 1)
        grown = np.zeros(new, dtype=np.int32)
        keep = min(new, len(self._per_slot))
        grown[:keep] = self._per_slot[:keep]
        self._per_slot = grown

    def memory_bytes(self) -> int:
        """Bytes of the connection records (allocated) and the per-slot reference counts."""
        return int(sum(x.nbytes for x in (self._a, self._b, self._ta, self._tb, self._alive, self._per_slot)))
