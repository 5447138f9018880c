"""Simulated moving obstacles for dynamic scenarios (the thesis' quadrotor flying through the cell).

Both builders return a :class:`robots.world.Obstacle` with a scripted
:class:`robots.world.Trajectory` (translation offsets at times, linear in between), so the
obstacle is placed at any time with ``obstacle.pose_at(t)`` and an
:class:`~robots.arm.collision.ArmCollisionChecker` follows it with ``set_time(t)``:

- :func:`scripted_obstacle` flies through given waypoints at a constant speed (optionally
  looping back to the start);
- :func:`random_walk_obstacle` flies a seeded random walk inside a box: every ``dt`` seconds
  the heading turns by a random angle (normal, ``turn_sigma`` rad) and reflects at the box;
- :func:`predicted_box` bounds where a sensed box goes over a short horizon (the volume a
  re-planner keeps the arm out of);
- :func:`speed_envelope` bounds how fast a sensed obstacle may move next from its recent
  sensings (a box that stalls against a wall resumes at its former speed).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from robots.world import Box, Obstacle, Shape, Trajectory, pose_from_xyz_rpy

FloatArray = NDArray[np.float64]

__all__ = ["predicted_box", "random_walk_obstacle", "scripted_obstacle", "speed_envelope"]


def scripted_obstacle(name: str, shape: Shape, waypoints: object, speed: float, loop: bool = False) -> Obstacle:
    """An obstacle flying through ``waypoints`` (K, 3) (m) at ``speed`` (m/s)."""
    W = np.asarray(waypoints, dtype=np.float64)
    if W.ndim != 2 or W.shape[1] != 3 or W.shape[0] < 1 or not np.all(np.isfinite(W)):
        raise InvalidInputError(f"waypoints must be a finite (K, 3) array, got shape {W.shape}")
    if not (math.isfinite(speed) and speed > 0):
        raise InvalidInputError(f"speed must be > 0 m/s, got {speed}")
    if loop and W.shape[0] > 1:
        W = np.vstack([W, W[:1]])
    seg = np.linalg.norm(np.diff(W, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    W = W[keep]
    times = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1)) / speed])
    offsets = W - W[0]
    traj = Trajectory(
        tuple(float(t) for t in times), tuple(tuple(float(v) for v in o) for o in offsets), loop=loop and W.shape[0] > 1
    )
    return Obstacle(name, shape, pose_from_xyz_rpy(W[0]), trajectory=traj)


def random_walk_obstacle(
    name: str,
    shape: Shape,
    low: object,
    high: object,
    speed: float,
    duration: float,
    rng: np.random.Generator,
    dt: float = 0.1,
    turn_sigma: float = 0.5,
) -> Obstacle:
    """An obstacle on a random walk inside the box [low, high] (m) at ``speed`` for ``duration`` s."""
    lo = np.asarray(low, dtype=np.float64).reshape(3)
    hi = np.asarray(high, dtype=np.float64).reshape(3)
    if np.any(hi <= lo):
        raise InvalidInputError(f"high must exceed low, got low={lo} high={hi}")
    if not (speed > 0 and duration > 0 and dt > 0):
        raise InvalidInputError("speed, duration and dt must be > 0")
    steps = max(1, math.ceil(duration / dt))
    pos = rng.uniform(lo, hi)
    heading = rng.normal(size=3)
    heading /= np.linalg.norm(heading)
    points = [pos.copy()]
    for _ in range(steps):
        heading = heading + turn_sigma * rng.normal(size=3)
        heading /= np.linalg.norm(heading)
        pos = pos + speed * dt * heading
        for k in range(3):  # reflect at the walls of the box
            if pos[k] < lo[k] or pos[k] > hi[k]:
                pos[k] = np.clip(2 * np.clip(pos[k], lo[k], hi[k]) - pos[k], lo[k], hi[k])
                heading[k] = -heading[k]
        points.append(pos.copy())
    W = np.asarray(points)
    times = tuple(float(k * dt) for k in range(W.shape[0]))
    offsets = tuple(tuple(float(v) for v in o) for o in W - W[0])
    return Obstacle(name, shape, pose_from_xyz_rpy(W[0]), trajectory=Trajectory(times, offsets, loop=False))


def speed_envelope(velocities: object) -> FloatArray:
    """Per-axis speed bound (3,) (m/s) from recent velocity sensings (K, 3): the largest
    horizontal speed on x and y (the obstacle may turn anywhere in the table plane), the largest
    vertical speed on z; zeros without sensings.

    The measured velocity alone under-predicts a random walk that reflects at a wall: the
    difference of two sensings nearly vanishes there and then the box moves on at full speed
    (measured, session 7: a UR5 waiting next to such a stalled box was hit 47 times in one run)."""
    V = np.asarray(velocities, dtype=np.float64).reshape(-1, 3)
    if V.shape[0] == 0:
        return np.zeros(3)
    if not np.all(np.isfinite(V)):
        raise InvalidInputError("velocity sensings must be finite")
    horizontal = float(np.max(np.linalg.norm(V[:, :2], axis=1)))
    return np.array([horizontal, horizontal, float(np.max(np.abs(V[:, 2])))])


def predicted_box(
    name: str,
    half_extents: object,
    centre: object,
    velocity: object,
    horizon: float,
    margin: object = 0.0,
) -> Obstacle:
    """The axis-aligned box covering a sensed box (``half_extents``, m, at ``centre``) over the
    next ``horizon`` s at constant ``velocity`` (m/s), grown by ``margin`` (m; a number, or (3,)
    per axis) on every side.

    The swept volume of a translating box is the box stretched along its motion (a Minkowski
    sum with the segment ``[0, horizon * velocity]``); its axis-aligned bound is this box:
    centre shifted by half the travel, half extents grown by half the travel per axis."""
    half = np.asarray(half_extents, dtype=np.float64).reshape(3)
    c = np.asarray(centre, dtype=np.float64).reshape(3)
    v = np.asarray(velocity, dtype=np.float64).reshape(3)
    if not (math.isfinite(horizon) and horizon >= 0):
        raise InvalidInputError(f"horizon must be >= 0 s, got {horizon}")
    grow = np.broadcast_to(np.asarray(margin, dtype=np.float64), (3,))
    if not (np.all(np.isfinite(grow)) and np.all(grow >= 0)):
        raise InvalidInputError(f"margin must be >= 0 m, got {margin}")
    if np.any(half <= 0) or not np.all(np.isfinite(np.concatenate([half, c, v]))):
        raise InvalidInputError(f"need finite positive half extents and finite centre/velocity, got {half}, {c}, {v}")
    travel = v * horizon
    grown = half + 0.5 * np.abs(travel) + grow
    middle = c + 0.5 * travel
    return Obstacle(name, Box((float(grown[0]), float(grown[1]), float(grown[2]))), pose_from_xyz_rpy(tuple(middle)))
