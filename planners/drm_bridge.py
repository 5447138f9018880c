"""Bridges between the components of a DRM's valid roadmap that the start and the goal reach.

When the obstacles split the valid roadmap so that start and goal reach different components,
straight connections between the two sides (nearest pairs first) are checked online, else an
RRT-Connect grown from every node of each side at once
(:func:`robots.arm.roadmap_connect.forest_rrt_connect`) only has to cross the gap.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ompl_ext.validity import check_edges
from planners.drm_options import DrmOptions

FloatArray = NDArray[np.float64]

__all__ = ["Bridge", "find_bridge"]

logger = logging.getLogger(__name__)

Bridge = tuple[int, int, float, FloatArray | None]
"""(u, v, length, interior waypoints from u to v or None for a straight one)."""


def find_bridge(
    nodes: FloatArray,
    labels: NDArray[np.int32],
    start: FloatArray,
    goal: FloatArray,
    checker: Any,
    res: float,
    dense: float,
    options: DrmOptions,
    longest_edge: float,
    bounds: tuple[FloatArray, FloatArray],
    rng: np.random.Generator,
) -> Bridge | None:
    """A free connection between what the start (vertex n = ``len(nodes)``) reaches in the
    usable graph and what the goal (n + 1) reaches (``labels`` over the n + 2 vertices: roadmap
    nodes, or the start/goal themselves): straight, nearest pairs first, at most
    ``bridge_attempts`` checks; else an RRT-Connect motion of at most ``bridge_iterations``
    within the joint ``bounds`` (lower, upper); None when neither."""
    from scipy.spatial import cKDTree

    opts = options
    n = len(nodes)
    side_s, side_g = np.flatnonzero(labels[:n] == labels[n]), np.flatnonzero(labels[:n] == labels[n + 1])
    ids_s = np.append(side_s, n)  # the start itself may bridge too
    ids_g = np.append(side_g, n + 1)
    pts_s = np.vstack([nodes[side_s], start[None]])
    pts_g = np.vstack([nodes[side_g], goal[None]])
    limit = opts.bridge_max_length or longest_edge
    k = min(4, len(ids_g))
    dist, idx = cKDTree(pts_g).query(pts_s, k=k, distance_upper_bound=limit)
    dist, idx = np.asarray(dist).reshape(len(ids_s), -1), np.asarray(idx).reshape(len(ids_s), -1)
    rows = np.repeat(np.arange(len(ids_s)), dist.shape[1])
    dist, idx = dist.ravel(), idx.ravel()
    keep = np.isfinite(dist)
    rows, dist, idx = rows[keep], dist[keep], idx[keep]
    # the direct start -> goal move was tried already by A*
    order = np.argsort(dist, kind="stable")
    tried = 0
    for j in order:
        u, v = int(ids_s[rows[j]]), int(ids_g[idx[j]])
        if u == n and v == n + 1:
            continue
        if tried >= opts.bridge_attempts:
            break
        tried += 1
        if bool(check_edges(checker, pts_s[rows[j]][None], pts_g[idx[j]][None], res)[0]):
            logger.debug("DRM: bridged %d -> %d (%.3f rad) after %d checks", u, v, dist[j], tried)
            return u, v, float(dist[j]), None
    if opts.bridge_iterations == 0:
        return None
    # no straight bridge: RRT-Connect across the gap, from every node of each side at once
    from robots.arm.roadmap_connect import ConnectOptions, forest_rrt_connect, shortcut_path

    lower, upper = bounds
    rrt = ConnectOptions(step=opts.bridge_step, resolution=res, max_iterations=opts.bridge_iterations)
    found = forest_rrt_connect(checker, lower, upper, pts_s, pts_g, rng, rrt)
    if found is None:
        return None
    motion, root_s, root_g = found
    motion = shortcut_path(checker, motion, res)
    if not bool(check_edges(checker, motion[:-1], motion[1:], dense).all()):
        return None  # checked at the edge resolution only, and something lies between the samples
    u, v = int(ids_s[root_s]), int(ids_g[root_g])
    length = float(np.sum(np.linalg.norm(np.diff(motion, axis=0), axis=1)))
    logger.debug("DRM: RRT-Connect bridged %d -> %d (%d waypoints, %.3f rad)", u, v, len(motion), length)
    return u, v, length, np.asarray(motion[1:-1], dtype=np.float64)
