"""Post-processing of a DRM path (thesis Table 3.3's *smooth* and *parameterise*): greedy
shortcutting against the current obstacles and TOPP-RA within the arm's limits."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ompl_ext.validity import check_edges
from planners.drm_options import SPLINE_CHECK_SPACING
from robots.arm.trajectory import time_parameterize

FloatArray = NDArray[np.float64]

__all__ = ["parameterise_path", "shortcut_greedy"]


def shortcut_greedy(path: FloatArray, checker: Any, res: float, budget: int) -> FloatArray:
    """Greedy shortcuts: from each kept waypoint, the farthest later one reachable straight
    (edges checked at ``res`` rad; at most ``budget`` checks, 0: none)."""
    if budget == 0 or len(path) <= 2:
        return path
    out = [path[0]]
    i = 0
    last = len(path) - 1
    while i < last:
        j = last
        moved = False
        while j > i + 1 and budget > 0:
            budget -= 1
            if bool(check_edges(checker, path[i][None], path[j][None], res)[0]):
                moved = True
                break
            j = (i + 1 + j) // 2 if j - i > 3 else j - 1
        i = j if moved else i + 1
        out.append(path[i])
    return np.asarray(out, dtype=np.float64)


def parameterise_path(
    path: FloatArray,
    checker: Any,
    resolution: float,
    velocity_limits: Any,
    acceleration_limits: Any,
    speed_scale: float = 0.5,
    gridpoints_per_segment: int = 10,
) -> Any:
    """TOPP-RA along ``path`` within ``speed_scale`` x the limits; when the spline leaves the checked
    polyline into a collision (checked as densely as the path), rest-to-rest straight moves instead.

    The post-processing every method of ``scripts/bench_drm.py`` shares."""
    from robots.arm.shortcut import SplicedTrajectory

    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    grid = max(40, gridpoints_per_segment * (len(path) - 1))
    traj = time_parameterize(path, velocity_limits, acceleration_limits, speed_scale, gridpoints=grid)
    if traj.ok and len(path) == 2:
        return traj
    if traj.ok:
        # the spline is sampled in time at the acceptance check's spacing (SPLINE_CHECK_SPACING
        # rad of path on average; profiled: sampling toppra's spline and checking the samples
        # was 64 % of a query at 2 samples per ``resolution``)
        count = max(2, math.ceil(length / max(resolution, SPLINE_CHECK_SPACING)))
        Q = traj.sample(np.linspace(0.0, traj.duration, count))[0]
        fine = checker.all_valid(Q) if hasattr(checker, "all_valid") else np.all(checker.is_valid_batch(Q))
        if bool(fine):
            return traj
    pieces = [
        time_parameterize(path[k : k + 2], velocity_limits, acceleration_limits, speed_scale)
        for k in range(len(path) - 1)
    ]
    return SplicedTrajectory.chain(pieces)
