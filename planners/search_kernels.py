"""Compiled (Numba) kernels of the Multi-T-RRT* inner loop: kd-tree build and queries, subtree walks.

Why compiled: the profile of one Multi-T-RRT* run on a cluttered 300 x 300 world (py-spy,
``docs/multigoal.md``) spent about a fifth of every iteration in nearest-neighbour queries, most
of it in the fixed per-call cost of ``scipy.spatial.cKDTree.query`` (13-16 us for one point) and
the numpy calls around it, not in the search itself.  A kd-tree whose build and queries are one
compiled call each answers a nearest query in about 1-2 us, and the numbers it computes are the
same: the same squared distances summed in the same order, the same ``<=`` radius test.

Layout: the points of one build are reordered so that every kd node covers a contiguous range
``[lo, hi)`` of the reordered arrays; inner nodes split at the median of the widest dimension
(points left of ``mid`` have a coordinate <= the split value, points right of it >=), leaves
hold at most ``leaf_size`` points.  Removed entries are masked (``dead``), never restructured.

Compilation is cached on disk (``cache=True``): the first process on a machine pays the JIT
(a few seconds), later ones load the machine code.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["kd_build", "kd_near", "kd_nearest", "subtree_shift"]

_STACK = 256
"""Size of the traversal stacks: a depth-first walk that pushes both children holds at most
depth + 1 entries, and a median split halves the range (depth <= log2(n))."""


@njit(cache=True)
def _select(perm, points, k, a, b, kth):  # type: ignore[no-untyped-def]
    """Reorder ``perm[a:b]`` so that ``perm[kth]`` holds the point of rank ``kth - a`` along
    coordinate ``k``, none before it larger and none after it smaller (Hoare's quickselect with
    a median-of-three pivot: O(b - a) on average, where a full sort per node was O(n log n))."""
    lo, hi = a, b - 1
    while hi > lo:
        m = (lo + hi) // 2
        x, y, z = points[perm[lo], k], points[perm[m], k], points[perm[hi], k]
        pivot = max(min(x, y), min(max(x, y), z))
        i, j = lo, hi
        while i <= j:
            while points[perm[i], k] < pivot:
                i += 1
            while points[perm[j], k] > pivot:
                j -= 1
            if i <= j:
                perm[i], perm[j] = perm[j], perm[i]
                i += 1
                j -= 1
        if kth <= j:
            hi = j
        elif kth >= i:
            lo = i
        else:
            break


@njit(cache=True)
def kd_build(points, leaf_size):  # type: ignore[no-untyped-def]
    """Build a kd-tree over the rows of ``points`` (n, d).

    Returns ``(perm, lo, hi, dim, split, left, right)``: ``points[perm]`` is the reordered point
    set; node ``k`` covers rows ``[lo[k], hi[k])`` of it; ``dim[k] == -1`` marks a leaf.
    """
    n, d = points.shape
    perm = np.arange(n)
    # a node of more than leaf_size points splits in halves: every leaf but one holds at least
    # (leaf_size + 1) // 2 points, and a binary tree has fewer than twice as many nodes as leaves
    cap = 2 * (n // max((leaf_size + 1) // 2, 1) + 1) + 1
    lo = np.zeros(cap, dtype=np.intp)
    hi = np.zeros(cap, dtype=np.intp)
    dim = np.full(cap, -1, dtype=np.intp)
    split = np.zeros(cap, dtype=np.float64)
    left = np.full(cap, -1, dtype=np.intp)
    right = np.full(cap, -1, dtype=np.intp)
    stack = np.zeros(cap, dtype=np.intp)
    lo[0], hi[0] = 0, n
    count = 1
    top = 0
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        a, b = lo[node], hi[node]
        if b - a <= leaf_size:
            continue
        best_dim, best_spread = -1, 0.0
        for k in range(d):
            vmin, vmax = np.inf, -np.inf
            for r in range(a, b):
                v = points[perm[r], k]
                vmin = min(vmin, v)
                vmax = max(vmax, v)
            if vmax - vmin > best_spread:
                best_spread, best_dim = vmax - vmin, k
        if best_dim < 0:  # all points equal: a leaf, whatever its size
            continue
        mid = (a + b) // 2
        _select(perm, points, best_dim, a, b, mid)
        dim[node] = best_dim
        split[node] = points[perm[mid], best_dim]
        lo[count], hi[count] = a, mid
        lo[count + 1], hi[count + 1] = mid, b
        left[node], right[node] = count, count + 1
        stack[top] = count
        stack[top + 1] = count + 1
        top += 2
        count += 2
    return (
        perm,
        lo[:count].copy(),
        hi[:count].copy(),
        dim[:count].copy(),
        split[:count].copy(),
        left[:count].copy(),
        right[:count].copy(),
    )


@njit(cache=True)
def kd_nearest(q, pts, dead, lo, hi, dim, split, left, right, pending, n_pending):  # type: ignore[no-untyped-def]
    """Nearest live point to ``q``: ``(where, index, squared distance)``.

    ``where`` is 1 for a pending row (``index`` into ``pending``), 2 for a kd row (``index``
    into ``pts``), 0 when both sets are empty.  The pending rows are scanned first and a kd row
    replaces the best one only when strictly nearer (the order of the former numpy + cKDTree
    search).
    """
    d = q.shape[0]
    where, index, best = 0, -1, np.inf
    for r in range(n_pending):
        s = 0.0
        for k in range(d):
            t = pending[r, k] - q[k]
            s += t * t
        if s < best:
            where, index, best = 1, r, s
    if pts.shape[0] == 0 or lo.shape[0] == 0:
        return where, index, best
    kd_best, kd_index = np.inf, -1
    nodes = np.empty(_STACK, dtype=np.intp)
    bounds = np.empty(_STACK, dtype=np.float64)
    nodes[0], bounds[0] = 0, 0.0
    top = 1
    while top > 0:
        top -= 1
        node, bound = nodes[top], bounds[top]
        if bound >= kd_best:
            continue
        k = dim[node]
        if k < 0:
            for r in range(lo[node], hi[node]):
                if dead[r]:
                    continue
                s = 0.0
                for j in range(d):
                    t = pts[r, j] - q[j]
                    s += t * t
                if s < kd_best:
                    kd_best, kd_index = s, r
            continue
        diff = q[k] - split[node]
        near_child, far_child = (left[node], right[node]) if diff < 0.0 else (right[node], left[node])
        nodes[top], bounds[top] = far_child, max(bound, diff * diff)
        nodes[top + 1], bounds[top + 1] = near_child, bound
        top += 2
    if kd_index >= 0 and np.sqrt(kd_best) < np.sqrt(best):
        return 2, kd_index, kd_best
    return where, index, best


@njit(cache=True)
def kd_near(q, r2, pts, dead, order, lo, hi, dim, split, left, right, pending, n_pending, sort):  # type: ignore[no-untyped-def]
    """Rows within squared radius ``r2`` of ``q``: ``(kd rows, pending rows)``.

    With ``sort`` the kd rows come sorted by ``order`` (their row in the array the tree was built
    from: the order of a cKDTree's sorted ball query), else in traversal order; the pending rows
    in their order.
    """
    d = q.shape[0]
    out = np.empty(32, dtype=np.intp)
    n_out = 0
    if pts.shape[0] > 0 and lo.shape[0] > 0:
        nodes = np.empty(_STACK, dtype=np.intp)
        bounds = np.empty(_STACK, dtype=np.float64)
        nodes[0], bounds[0] = 0, 0.0
        top = 1
        while top > 0:
            top -= 1
            node, bound = nodes[top], bounds[top]
            if bound > r2:
                continue
            k = dim[node]
            if k < 0:
                for r in range(lo[node], hi[node]):
                    if dead[r]:
                        continue
                    s = 0.0
                    for j in range(d):
                        t = pts[r, j] - q[j]
                        s += t * t
                    if s <= r2:
                        if n_out == out.shape[0]:
                            grown = np.empty(2 * n_out, dtype=np.intp)
                            grown[:n_out] = out
                            out = grown
                        out[n_out] = r
                        n_out += 1
                continue
            diff = q[k] - split[node]
            near_child, far_child = (left[node], right[node]) if diff < 0.0 else (right[node], left[node])
            nodes[top], bounds[top] = far_child, max(bound, diff * diff)
            nodes[top + 1], bounds[top + 1] = near_child, bound
            top += 2
    kd_rows = out[:n_out].copy()
    if sort and n_out > 1:
        keys = np.empty(n_out, dtype=np.intp)
        for r in range(n_out):
            keys[r] = order[kd_rows[r]]
        kd_rows = kd_rows[np.argsort(keys)]
    hits = np.empty(n_pending, dtype=np.intp)
    n_hits = 0
    for r in range(n_pending):
        s = 0.0
        for j in range(d):
            t = pending[r, j] - q[j]
            s += t * t
        if s <= r2:
            hits[n_hits] = r
            n_hits += 1
    return kd_rows, hits[:n_hits].copy()


@njit(cache=True)
def subtree_shift(first_child, next_sibling, costs, slot, delta):  # type: ignore[no-untyped-def]
    """Add ``delta`` to the cost of ``slot`` and of every descendant; returns how many."""
    stack = np.empty(64, dtype=np.intp)
    stack[0] = slot
    top = 1
    count = 0
    while top > 0:
        top -= 1
        v = stack[top]
        costs[v] += delta
        count += 1
        child = first_child[v]
        while child >= 0:
            if top == stack.shape[0]:
                grown = np.empty(2 * top, dtype=np.intp)
                grown[:top] = stack
                stack = grown
            stack[top] = child
            top += 1
            child = next_sibling[child]
    return count
