"""Polyline routes of the disc robot: resampling, driving along, free prefixes, blocking tests."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from robots.disc_robot import signed_distance_2d
from robots.world import Obstacle
from tasks.tpp.base_planner import path_length
from tasks.tpp.problem import FloatArray

__all__ = ["advance_along", "free_prefix", "point_at", "resample_route", "route_blocked", "route_from"]


def resample_route(route: FloatArray, spacing: float) -> FloatArray:
    """Points along a polyline at most ``spacing`` apart (vertices included)."""
    if len(route) < 2:
        return route
    seg = np.diff(route, axis=0)
    lengths = np.linalg.norm(seg, axis=1)
    counts = np.maximum(1, np.ceil(lengths / spacing).astype(int))
    parts = [route[k] + seg[k] * (np.arange(counts[k])[:, None] / counts[k]) for k in range(len(seg))]
    return np.vstack([*parts, route[-1:]])


def advance_along(route: FloatArray, distance: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Move ``distance`` along ``route`` (route[0] is the robot).

    Returns the new position, the rest of the route (starting there) and the points passed
    (the route's vertices crossed, then the new position), so that the executed polyline is the
    driven one.
    """
    left = distance
    for k in range(len(route) - 1):
        seg = route[k + 1] - route[k]
        length = float(np.linalg.norm(seg))
        if length >= left:
            if length - left <= 1e-12:
                return route[k + 1].copy(), route[k + 1 :].copy(), route[1 : k + 2].copy()
            point = route[k] + seg * (left / length)
            return point, np.vstack([point[None], route[k + 1 :]]), np.vstack([route[1 : k + 1], point[None]])
        left -= length
    return route[-1].copy(), route[-1:].copy(), route[1:].copy()


def point_at(route: FloatArray, distance: float) -> tuple[FloatArray, FloatArray]:
    """The point at arc length ``distance`` and the route up to it."""
    point, rest, _ = advance_along(route, distance)
    travelled = len(route) - len(rest) + 1
    return point, np.vstack([route[:travelled], point[None]])


def free_prefix(route: FloatArray, obstacles: Sequence[Obstacle], radius: float, spacing: float) -> float:
    """Arc length along ``route`` to its first sample (``spacing`` apart) that touches ``obstacles``."""
    samples = resample_route(route, spacing)
    touching = np.flatnonzero(signed_distance_2d(list(obstacles), samples) <= radius + 1e-6)
    end = samples if not touching.size else samples[: int(touching[0]) + 1]
    return path_length(end)


def route_blocked(route: FloatArray, obstacle: Obstacle, radius: float, spacing: float) -> bool:
    samples = resample_route(route, spacing)
    return bool(np.min(signed_distance_2d([obstacle], samples)) <= radius + 1e-6)


def route_from(route: FloatArray, distance: float) -> FloatArray:
    """The rest of ``route`` from arc length ``distance`` (starting at that point)."""
    _, rest, _ = advance_along(route, distance)
    return rest
