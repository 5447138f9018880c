"""Task targets: a surface point with its outward normal becomes tool poses (free yaw, discretised).

A task point ``p`` with outward normal ``n`` is reached with the tool axis (TCP z) along
``-n`` (pointing into the surface) and the TCP at ``p + standoff * n``.  The rotation about
the tool axis is free (a 5-DoF target); as in the thesis (6.3.2, following RoboTSP) it is
discretised at ``yaw_step``: ``K = ceil(2 pi / yaw_step)`` poses at yaw ``0, yaw_step, ...``.
The yaw-zero x axis is the world axis least aligned with the tool axis, projected onto the
plane normal to it, so that the poses of a point are reproducible.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

__all__ = ["poses_for_target", "poses_for_targets", "yaw_angles"]


def yaw_angles(yaw_step: float) -> FloatArray:
    """The yaw samples (K,) in [0, 2 pi) for a step (rad); one sample when ``yaw_step >= 2 pi``."""
    step = float(yaw_step)
    if not math.isfinite(step) or step <= 0:
        raise InvalidInputError(f"yaw_step must be a positive number of radians, got {yaw_step}")
    count = max(1, math.ceil(2 * math.pi / step - 1e-9))
    return np.arange(count, dtype=np.float64) * step


def poses_for_targets(points: object, normals: object, yaw_step: float, standoff: float = 0.0) -> FloatArray:
    """Tool poses (N, K, 4, 4) for points (N, 3) with outward normals (N, 3)."""
    P = np.asarray(points, dtype=np.float64)
    Nn = np.asarray(normals, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or Nn.shape != P.shape:
        raise InvalidInputError(f"points and normals must both have shape (N, 3), got {P.shape} and {Nn.shape}")
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(Nn))):
        raise InvalidInputError("task points and normals must be finite (NaN or inf given)")
    if not math.isfinite(standoff):
        raise InvalidInputError(f"standoff must be finite, got {standoff}")
    norms = np.linalg.norm(Nn, axis=1)
    if np.any(norms < 1e-12):
        raise InvalidInputError(f"normal of task point {int(np.argmin(norms))} is zero")
    n = Nn / norms[:, None]
    z = -n
    helper = np.eye(3)[np.argmin(np.abs(z), axis=1)]
    x0 = helper - np.sum(helper * z, axis=1)[:, None] * z
    x0 /= np.linalg.norm(x0, axis=1)[:, None]
    y0 = np.cross(z, x0)
    yaw = yaw_angles(yaw_step)
    c, s = np.cos(yaw)[None, :, None], np.sin(yaw)[None, :, None]
    x = c * x0[:, None, :] + s * y0[:, None, :]
    y = -s * x0[:, None, :] + c * y0[:, None, :]
    out = np.zeros((P.shape[0], yaw.shape[0], 4, 4))
    out[..., :3, 0] = x
    out[..., :3, 1] = y
    out[..., :3, 2] = z[:, None, :]
    out[..., :3, 3] = (P + standoff * n)[:, None, :]
    out[..., 3, 3] = 1.0
    return out


def poses_for_target(point: object, normal: object, yaw_step: float, standoff: float = 0.0) -> FloatArray:
    """Tool poses (K, 4, 4) for one point (3,) with outward normal (3,); see the module doc."""
    p = np.asarray(point, dtype=np.float64).reshape(1, -1)
    n = np.asarray(normal, dtype=np.float64).reshape(1, -1)
    return poses_for_targets(p, n, yaw_step, standoff)[0]
