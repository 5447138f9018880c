"""Compiled (Numba) lookups of :class:`robots.disc_robot.DistanceGrid`.

Every Multi-T-RRT* iteration reads the clearance cost of one new state and checks a few short
edges against the grid: batches of 1-30 points, where the dozen numpy calls of a vectorised
lookup cost far more than the arithmetic (the profile in ``docs/multigoal.md``).  These kernels
do the same arithmetic in the same order (IEEE double, no fast-math), so they return the same
numbers as the numpy expressions they replace.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["grid_interpolate", "grid_nearest_node"]


@njit(cache=True)
def grid_interpolate(points, values, low, spacing):  # type: ignore[no-untyped-def]
    """Bilinear interpolation of ``values`` (ny, nx) at each row of ``points`` (n, 2)."""
    ny, nx = values.shape
    out = np.empty(points.shape[0], dtype=np.float64)
    hx, hy = float(nx - 1), float(ny - 1)
    cx, cy = float(nx - 2), float(ny - 2)
    for k in range(points.shape[0]):
        rx = (points[k, 0] - low[0]) / spacing
        ry = (points[k, 1] - low[1]) / spacing
        rx = min(max(rx, 0.0), hx)
        ry = min(max(ry, 0.0), hy)
        x0 = int(min(np.floor(rx), cx))
        y0 = int(min(np.floor(ry), cy))
        fx = rx - x0
        fy = ry - y0
        top = values[y0, x0] * (1 - fx) + values[y0, x0 + 1] * fx
        bottom = values[y0 + 1, x0] * (1 - fx) + values[y0 + 1, x0 + 1] * fx
        out[k] = top * (1 - fy) + bottom * fy
    return out


@njit(cache=True)
def grid_nearest_node(points, values, low, spacing):  # type: ignore[no-untyped-def]
    """Value at each point's nearest grid node and the point-to-node distance."""
    ny, nx = values.shape
    value = np.empty(points.shape[0], dtype=np.float64)
    gap = np.empty(points.shape[0], dtype=np.float64)
    for k in range(points.shape[0]):
        ix = int(min(max(np.rint((points[k, 0] - low[0]) / spacing), 0.0), nx - 1))
        iy = int(min(max(np.rint((points[k, 1] - low[1]) / spacing), 0.0), ny - 1))
        dx = points[k, 0] - (low[0] + ix * spacing)
        dy = points[k, 1] - (low[1] + iy * spacing)
        value[k] = values[iy, ix]
        gap[k] = np.sqrt(dx * dx + dy * dy)
    return value, gap


@njit(cache=True)
def grid_validity(points, values, low, spacing, bound_low, bound_high, exact_band, radius, eps):  # type: ignore[no-untyped-def]
    """The grid's verdict on each point (n, 2): 0 invalid (out of bounds, not finite, or
    certainly in collision), 1 certainly free, 2 undecided (the caller asks the exact checker).

    Certain means: the signed distance at the nearest grid node (capped at ``exact_band``, beyond
    which only a lower bound is exact) differs from ``radius`` by more than the node's distance
    plus ``eps`` (:meth:`robots.disc_robot.DiscRobotChecker.is_valid_batch`).
    """
    ny, nx = values.shape
    verdict = np.zeros(points.shape[0], dtype=np.int8)
    for k in range(points.shape[0]):
        x, y = points[k, 0], points[k, 1]
        inside = x >= bound_low[0] and x <= bound_high[0] and y >= bound_low[1] and y <= bound_high[1]
        if not (inside and np.isfinite(x) and np.isfinite(y)):
            continue
        ix = int(min(max(np.rint((x - low[0]) / spacing), 0.0), nx - 1))
        iy = int(min(max(np.rint((y - low[1]) / spacing), 0.0), ny - 1))
        dx = x - (low[0] + ix * spacing)
        dy = y - (low[1] + iy * spacing)
        gap = np.sqrt(dx * dx + dy * dy)
        node_sd = min(values[iy, ix], exact_band)
        if node_sd - gap > radius + eps:
            verdict[k] = 1
        elif not (node_sd + gap < radius - eps):
            verdict[k] = 2
    return verdict
