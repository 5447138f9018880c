"""A planar range sensor (a laser range finder such as the thesis's Hokuyo URG-04LX) by ray casting.

Rays fan out over ``fov`` around the robot's heading and are cast against the TRUE world (every
obstacle, hidden or not, so walls occlude what is behind them) by sphere tracing: each ray
advances by the exact signed distance to the obstacle union (:func:`robots.disc_robot.
signed_distance_2d`), vectorised over all rays, until it is within ``hit_tolerance`` of a
surface or beyond ``range``.  Only obstacles whose bounding circle comes within ``range`` of the
origin take part (an exact cull: no ray point within range can reach the others), and every box
is measured in one array operation (session 8b: per-obstacle calls over the 213 boxes of
``clutter25_100`` made one scan ~0.13 s CPU and a tour take over 20 minutes).  An obstacle hit
by at least one ray is *seen*; the planner is told about the whole obstacle (its footprint, as an
object detector would deliver it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robots.errors import InvalidInputError
from robots.geometry2d import obstacle_signed_distance
from robots.world import Box, Cylinder, Obstacle, Polygon, Sphere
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
        near = _near_obstacles(start, obstacles, self.range + self.hit_tolerance)
        if not near:
            ends = start + dirs * self.range
            return Scan(start, ends, hits, ())
        distance = _union_distance(obstacles, near)
        for _ in range(self.max_steps):
            if not np.any(active):
                break
            idx = np.flatnonzero(active)
            points = start + dirs[idx] * travelled[idx, None]
            dist, owners = distance(points)
            nearest = np.argmin(dist, axis=1)
            step = dist[np.arange(len(idx)), nearest]
            landed = step <= self.hit_tolerance
            hits[idx[landed]] = True
            owner[idx[landed]] = owners[nearest[landed]]
            travelled[idx[~landed]] += step[~landed]
            gone = travelled[idx] >= self.range
            active[idx[landed | gone]] = False
        travelled = np.minimum(travelled, self.range)
        hits &= travelled < self.range
        ends = start + dirs * travelled[:, None]
        seen = tuple(sorted({int(k) for k in owner[hits]}))
        return Scan(start, ends, hits, seen)


def _bounding_radius(obstacle: Obstacle) -> float:
    """Radius of a circle about the obstacle's position that holds its footprint (inf: unknown)."""
    shape = obstacle.shape
    if isinstance(shape, Box):
        return math.hypot(shape.half_extents[0], shape.half_extents[1])
    if isinstance(shape, Sphere | Cylinder):
        return float(shape.radius)
    if isinstance(shape, Polygon):
        return float(np.max(np.linalg.norm(np.asarray(shape.vertices, dtype=np.float64), axis=1)))
    return math.inf


def _near_obstacles(origin: FloatArray, obstacles: Sequence[Obstacle], reach: float) -> list[int]:
    """Indices of the obstacles a ray of length ``reach`` from ``origin`` could touch."""
    return [
        k
        for k, o in enumerate(obstacles)
        if float(np.linalg.norm(np.asarray(o.pose, dtype=np.float64)[:2, 3] - origin)) - _bounding_radius(o) <= reach
    ]


def _union_distance(obstacles: Sequence[Obstacle], near: list[int]) -> Any:
    """``points (P, 2) -> (distances (P, N), obstacle index of each column (N,))`` over ``near``:
    the boxes in one batched operation, any other shape by :func:`obstacle_signed_distance`."""
    boxes = [k for k in near if isinstance(obstacles[k].shape, Box)]
    others = [k for k in near if not isinstance(obstacles[k].shape, Box)]
    owners = np.asarray(boxes + others, dtype=np.intp)
    if boxes:
        poses = np.stack([np.asarray(obstacles[k].pose, dtype=np.float64) for k in boxes])
        rots = poses[:, :2, :2]  # (B, 2, 2)
        offsets = np.einsum("bj,bjk->bk", poses[:, :2, 3], rots)  # c^T R per box
        half = np.asarray([obstacles[k].shape.half_extents[:2] for k in boxes], dtype=np.float64)  # type: ignore[union-attr]

    def distance(points: FloatArray) -> tuple[FloatArray, np.ndarray]:
        columns = []
        if boxes:
            local = np.einsum("pj,bjk->pbk", points, rots) - offsets[None]  # R^T (p - c), (P, B, 2)
            q = np.abs(local) - half[None]
            outside = np.linalg.norm(np.maximum(q, 0.0), axis=2)
            inside = np.minimum(np.max(q, axis=2), 0.0)
            columns.append(outside + inside)
        if others:
            columns.append(np.stack([obstacle_signed_distance(obstacles[k], points) for k in others], axis=1))
        return np.hstack(columns), owners

    return distance
