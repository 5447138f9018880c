"""A planar range sensor (a laser range finder such as the thesis's Hokuyo URG-04LX) by ray casting.

Rays fan out over ``fov`` around the robot's heading and are cast against the TRUE world (every
obstacle, hidden or not, so walls occlude what is behind them) by sphere tracing: each ray
advances by the exact signed distance to the obstacle union (:func:`robots.disc_robot.
signed_distance_2d`), vectorised over all rays, until it is within ``hit_tolerance`` of a
surface or beyond ``range``.  An obstacle hit by at least one ray is *seen*; the planner is told
about the whole obstacle (its footprint, as an object detector would deliver it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robots.errors import InvalidInputError
from robots.geometry2d import obstacle_signed_distance
from robots.world import Obstacle
from tasks.tpp.problem import FloatArray

__all__ = ["RangeSensor", "Scan"]


@dataclass(frozen=True)
class Scan:
    """One sweep: ray end points (R, 2), hit flags (R,) and the indices of the obstacles seen."""

    origin: FloatArray
    ends: FloatArray
    hits: np.ndarray
    seen: tuple[int, ...]


@dataclass(frozen=True)
class RangeSensor:
    """Range sensor parameters (world units and radians)."""

    range: float
    """Maximum range (thesis Hokuyo: 5.6 m; scale it to the world)."""
    fov: float = math.radians(240.0)
    """Field of view centred on the heading (thesis Hokuyo: 240 degrees)."""
    rays: int = 121
    """Number of rays over the field of view."""
    hit_tolerance: float = 1e-3
    max_steps: int = 64

    def __post_init__(self) -> None:
        if not (self.range > 0 and math.isfinite(self.range)):
            raise InvalidInputError(f"sensor range: expected a finite distance > 0, got {self.range}")
        if not 0 < self.fov <= 2 * math.pi:
            raise InvalidInputError(f"sensor field of view: expected (0, 2 pi] rad, got {self.fov}")
        if self.rays < 2:
            raise InvalidInputError(f"sensor rays: expected at least 2, got {self.rays}")

    def directions(self, heading: float) -> FloatArray:
        angles = heading + np.linspace(-self.fov / 2, self.fov / 2, self.rays)
        return np.stack([np.cos(angles), np.sin(angles)], axis=1)

    def scan(self, origin: FloatArray, heading: float, obstacles: Sequence[Obstacle]) -> Scan:
        """Cast every ray from ``origin`` (2,) against ``obstacles``."""
        start = np.asarray(origin, dtype=np.float64).reshape(2)
        dirs = self.directions(heading)
        travelled = np.zeros(self.rays)
        active = np.ones(self.rays, dtype=bool)
        hits = np.zeros(self.rays, dtype=bool)
        owner = np.full(self.rays, -1, dtype=np.intp)
        if not obstacles:
            ends = start + dirs * self.range
            return Scan(start, ends, hits, ())
        for _ in range(self.max_steps):
            if not np.any(active):
                break
            idx = np.flatnonzero(active)
            points = start + dirs[idx] * travelled[idx, None]
            dist = np.stack([obstacle_signed_distance(o, points) for o in obstacles], axis=1)
            nearest = np.argmin(dist, axis=1)
            step = dist[np.arange(len(idx)), nearest]
            landed = step <= self.hit_tolerance
            hits[idx[landed]] = True
            owner[idx[landed]] = nearest[landed]
            travelled[idx[~landed]] += step[~landed]
            gone = travelled[idx] >= self.range
            active[idx[landed | gone]] = False
        travelled = np.minimum(travelled, self.range)
        hits &= travelled < self.range
        ends = start + dirs * travelled[:, None]
        seen = tuple(sorted({int(k) for k in owner[hits]}))
        return Scan(start, ends, hits, seen)
