"""Compiled (Numba) point sampling along straight segments: the cost and validity samples of Eq. 4.1.

:func:`ompl_ext.objectives.segment_costs` and :func:`ompl_ext.validity.edge_sample_points` are
called once or twice per Multi-T-RRT* iteration with a handful of short segments; building their
sample points took about ten numpy calls each, most of the time of those functions (the profile
in ``docs/multigoal.md``).  These kernels compute the same points with the same operations in
the same order (IEEE double, no fast-math): segment length ``sqrt(sum (b - a)**2)`` summed over
the coordinates in order, ``n = max(1, ceil(L / resolution))`` samples at fractions
``(j + offset) / n``, point ``a + frac * (b - a)``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["COMPILED_MAX_DIM", "segment_samples"]

COMPILED_MAX_DIM = 8
"""The kernels serve states of fewer coordinates: from 8 on, numpy sums a row's squares in
unrolled blocks (pairwise), another rounding order than this kernel's loop."""


@njit(cache=True)
def segment_samples(a, b, resolution, offset):  # type: ignore[no-untyped-def]
    """Samples along each segment ``a[k] -> b[k]``: ``(points, counts, lengths)``.

    Segment k has ``counts[k] = max(1, ceil(L_k / resolution))`` samples at fractions
    ``(j + offset) / counts[k]``, j = 0 .. counts[k] - 1 (``offset`` 0.5: midpoints, 1.0: the
    validity samples that exclude the start and include the end).
    """
    e, d = a.shape
    lengths = np.empty(e, dtype=np.float64)
    counts = np.empty(e, dtype=np.intp)
    total = 0
    for k in range(e):
        s = 0.0
        for j in range(d):
            t = b[k, j] - a[k, j]
            s += t * t
        lengths[k] = np.sqrt(s)
        n = int(np.ceil(lengths[k] / resolution))
        counts[k] = max(1, n)
        total += counts[k]
    points = np.empty((total, d), dtype=np.float64)
    row = 0
    for k in range(e):
        n = counts[k]
        for i in range(n):
            frac = (i + offset) / n
            for j in range(d):
                points[row, j] = a[k, j] + frac * (b[k, j] - a[k, j])
            row += 1
    return points, counts, lengths
