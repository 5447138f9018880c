"""Exact 2-D geometry of world obstacles: signed distances and footprint reach (numpy, no OMPL).

Shared by the disc robot's collision checker (:mod:`robots.disc_robot`) and the world
generators (:mod:`robots.generators`), neither of which imports the other.  In a 2-D world
boxes, discs (spheres, cylinders) and convex polygons are prisms along z; their footprints are
exact here.  Meshes are not allowed in a 2-D world.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from robots.world import Box, Cylinder, Obstacle, Polygon, Sphere

FloatArray = NDArray[np.float64]

__all__ = ["as_points", "obstacle_reach", "obstacle_signed_distance", "signed_distance_2d"]


def as_points(points: FloatArray, what: str = "points") -> FloatArray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InvalidInputError(f"{what}: expected an array of shape (N, 2), got shape {np.shape(points)}")
    return arr


def obstacle_signed_distance(obstacle: Obstacle, points: FloatArray) -> FloatArray:
    """Exact signed distance (negative inside) from 2-D points to one obstacle's footprint."""
    pose = obstacle.pose
    rot = pose[:2, :2]
    local = (points - pose[:2, 3]) @ rot  # R^T (p - c), row-wise
    shape = obstacle.shape
    if isinstance(shape, Box):
        q = np.abs(local) - np.asarray(shape.half_extents[:2])
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(np.max(q, axis=1), 0.0)
        return np.asarray(outside + inside, dtype=np.float64)
    if isinstance(shape, Sphere | Cylinder):
        return np.asarray(np.linalg.norm(local, axis=1) - shape.radius, dtype=np.float64)
    if isinstance(shape, Polygon):
        verts = np.asarray(shape.vertices, dtype=np.float64)
        a = verts
        b = np.roll(verts, -1, axis=0)
        ab = b - a  # (K, 2)
        ap = local[:, None, :] - a[None, :, :]  # (N, K, 2)
        t = np.clip(np.einsum("nkj,kj->nk", ap, ab) / np.einsum("kj,kj->k", ab, ab), 0.0, 1.0)
        closest = a[None] + t[..., None] * ab[None]
        dist = np.min(np.linalg.norm(local[:, None, :] - closest, axis=2), axis=1)
        cross = ab[None, :, 0] * ap[..., 1] - ab[None, :, 1] * ap[..., 0]
        orientation = np.sign(
            np.sum(ab[:, 0] * np.roll(ab, -1, axis=0)[:, 1] - ab[:, 1] * np.roll(ab, -1, axis=0)[:, 0])
        )
        inside = np.all(cross * orientation >= 0.0, axis=1)
        return np.where(inside, -dist, dist)
    raise InvalidInputError(
        f"obstacle '{obstacle.name}': a 2-D world takes boxes, circles, cylinders and polygons, "
        f"not {type(shape).__name__}"
    )


def signed_distance_2d(obstacles: tuple[Obstacle, ...] | list[Obstacle], points: FloatArray) -> FloatArray:
    """Signed distance (negative inside) from each 2-D point to the union of ``obstacles``.

    Outside the obstacles this is the exact Euclidean distance; inside it is negative (the
    minimum of the per-obstacle signed distances, exact for a single obstacle).  ``inf`` when
    there are no obstacles.
    """
    pts = as_points(points)
    result = np.full(len(pts), np.inf)
    for obstacle in obstacles:
        np.minimum(result, obstacle_signed_distance(obstacle, pts), out=result)
    return result


def obstacle_reach(obstacle: Obstacle) -> float:
    """Radius around the obstacle's centre that contains its 2-D footprint."""
    shape = obstacle.shape
    if isinstance(shape, Box):
        return float(math.hypot(shape.half_extents[0], shape.half_extents[1]))
    radius = getattr(shape, "radius", None)
    if radius is not None:
        return float(radius)
    vertices = getattr(shape, "vertices", None)
    if vertices is not None:
        return float(np.max(np.linalg.norm(np.asarray(vertices), axis=1)))
    raise InvalidInputError(f"obstacle '{obstacle.name}': unsupported shape in a 2-D world")
