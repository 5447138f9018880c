"""Seeded, deterministic generators of 2-D worlds (thesis 4.4, 4.5.1 and 5.5.3).

* ``clutter``: random axis-aligned boxes covering a requested fraction of the square (the
  thesis uses 20 %, 25 % and 30 % at sizes 50, 100 and 300), measured on a raster of the
  union of the boxes, so overlaps are counted once;
* ``maze``: a perfect maze (one corridor between any two cells) on a coarse (variant 1) or a
  fine (variant 2) cell grid;
* ``mountain``: an open square with a smooth elevation map (sum of Gaussian hills), the
  continuous cost space of thesis 4.4 simulation 2;
* ``office``: rooms along a corridor with doors, plus furniture-like boxes that are hidden
  until the robot senses them (the dynamic experiments of 5.5.3).

Every world gets a disc robot radius and landmarks placed in free space, all in one connected
free component, pairwise apart.  The first landmark is the robot base.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from robots.errors import InvalidInputError, UnknownNameError
from robots.geometry2d import obstacle_reach, obstacle_signed_distance, signed_distance_2d
from robots.world import Box, HeightMap, Obstacle, World, pose_from_xyz_rpy

FloatArray = NDArray[np.float64]

logger = logging.getLogger(__name__)

__all__ = [
    "WORLD_KINDS",
    "extra_worlds",
    "generate_clutter",
    "generate_maze",
    "generate_mountain",
    "generate_office",
    "generate_world",
    "occupancy_fraction",
    "thesis_world",
    "thesis_world_names",
    "thesis_worlds",
]

WORLD_KINDS = ("clutter", "maze", "mountain", "office")
THESIS_SIZES = (50, 100, 300)
THESIS_OCCUPANCIES = (0.20, 0.25, 0.30)
CLUTTER_MIN_SIZE = 20.0
"""Smallest side of a clutter world: its 1.5-6 unit boxes must be small against the world."""
CLUTTER_MAX_SIZE = 1000.0
"""Largest side of a clutter world (its boxes are 1.5-6 units; the occupancy raster 1000 cells)."""


def _landmark_names(count: int, prefix: str) -> tuple[str, ...]:
    """``base``, then ``{prefix}1`` ... for ``count`` landmarks (none for 0)."""
    return tuple(["base"] + [f"{prefix}{i}" for i in range(1, count)])[:count]


def _box(name: str, cx: float, cy: float, sx: float, sy: float, hidden: bool = False) -> Obstacle:
    return Obstacle(name=name, shape=Box((sx / 2, sy / 2, 1.0)), pose=pose_from_xyz_rpy((cx, cy)), hidden=hidden)


def _raster(low: FloatArray, high: FloatArray, cells_per_side: int) -> tuple[FloatArray, FloatArray, float]:
    spacing = float(np.max(high - low)) / cells_per_side
    xs = low[0] + (np.arange(round((high[0] - low[0]) / spacing)) + 0.5) * spacing
    ys = low[1] + (np.arange(round((high[1] - low[1]) / spacing)) + 0.5) * spacing
    return xs, ys, spacing


def _footprint(
    xs: FloatArray, ys: FloatArray, obstacle: Obstacle, inflate: float = 0.0
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
    """Raster rows, columns and inside-mask of the cells whose centre is in ``obstacle``."""
    # a window around the obstacle keeps this O(obstacle area), not O(world area)
    reach = obstacle_reach(obstacle) + inflate
    cx, cy = obstacle.pose[0, 3], obstacle.pose[1, 3]
    ix = np.flatnonzero((xs >= cx - reach) & (xs <= cx + reach))
    iy = np.flatnonzero((ys >= cy - reach) & (ys <= cy + reach))
    if ix.size == 0 or iy.size == 0:
        return iy, ix, np.zeros((iy.size, ix.size), dtype=bool)
    gx, gy = np.meshgrid(xs[ix], ys[iy])
    pts = np.stack([gx.ravel(), gy.ravel()], axis=1)
    return iy, ix, (obstacle_signed_distance(obstacle, pts) <= inflate).reshape(gx.shape)


def _paint(mask: NDArray[np.bool_], xs: FloatArray, ys: FloatArray, obstacle: Obstacle, inflate: float = 0.0) -> None:
    """Mark the raster cells whose centre is inside ``obstacle`` (inflated by ``inflate``)."""
    iy, ix, inside = _footprint(xs, ys, obstacle, inflate)
    if inside.size:
        mask[np.ix_(iy, ix)] |= inside


def occupancy_fraction(world: World, cells_per_side: int = 1000, include_hidden: bool = True) -> float:
    """Fraction of the world's area covered by the union of its obstacles (raster estimate)."""
    xs, ys, _ = _raster(world.low, world.high, cells_per_side)
    mask = np.zeros((len(ys), len(xs)), dtype=bool)
    for obstacle in world.obstacles if include_hidden else world.known_obstacles:
        _paint(mask, xs, ys, obstacle)
    return float(mask.mean())


def _place_landmarks(
    obstacles: list[Obstacle],
    low: FloatArray,
    high: FloatArray,
    count: int,
    radius: float,
    rng: np.random.Generator,
    min_separation: float,
    candidates: FloatArray | None = None,
) -> FloatArray:
    """``count`` landmarks with clearance, pairwise separation and free-space connectivity."""
    if count < 0:
        raise InvalidInputError(f"landmarks: expected a count >= 0, got {count}")
    if count == 0:
        return np.zeros((0, 2))
    cells = 400
    xs, ys, spacing = _raster(low, high, cells)
    margin = radius + 1.5 * spacing
    blocked = np.zeros((len(ys), len(xs)), dtype=bool)
    for obstacle in obstacles:
        _paint(blocked, xs, ys, obstacle, inflate=margin)
    # the robot's centre must also stay inside the bounds by its radius
    edge = math.ceil(margin / spacing)
    blocked[:edge, :] = blocked[-edge:, :] = True
    blocked[:, :edge] = blocked[:, -edge:] = True
    labels, n_components = ndimage.label(~blocked)
    if n_components == 0:
        raise InvalidInputError("landmarks: the world has no free space for the robot")
    sizes = ndimage.sum(np.ones_like(labels), labels, index=np.arange(1, n_components + 1))
    main = int(np.argmax(sizes)) + 1
    free_y, free_x = np.nonzero(labels == main)
    if candidates is not None:
        cand = np.asarray(candidates, dtype=np.float64)
        ix = np.clip(((cand[:, 0] - low[0]) / spacing).astype(int), 0, len(xs) - 1)
        iy = np.clip(((cand[:, 1] - low[1]) / spacing).astype(int), 0, len(ys) - 1)
        pool = cand[labels[iy, ix] == main]
    else:
        pool = np.stack([xs[free_x], ys[free_y]], axis=1)
    if len(pool) == 0:
        raise InvalidInputError("landmarks: no free candidate position")
    for separation in (min_separation, min_separation / 2, min_separation / 4, 0.0):
        chosen: list[FloatArray] = []
        order = rng.permutation(len(pool))
        for k in order:
            p = pool[k]
            if candidates is None:
                p = p + rng.uniform(-0.25, 0.25, 2) * spacing  # off the raster lattice
            if all(np.linalg.norm(p - c) >= separation for c in chosen):
                chosen.append(p)
                if len(chosen) == count:
                    break
        if len(chosen) == count:
            result = np.array(chosen)
            # exact clearance check (the raster is conservative, but keep it certain)
            sd = signed_distance_2d(obstacles, result) if obstacles else np.full(count, np.inf)
            if np.all(sd > radius):
                return result
    raise InvalidInputError(f"landmarks: could not place {count} landmarks in free space")


def generate_clutter(
    size: float = 100.0,
    occupancy: float = 0.25,
    landmarks: int = 5,
    seed: int = 0,
    robot_radius: float | None = None,
) -> World:
    """A square world of side ``size`` with random boxes covering ``occupancy`` of its area."""
    if not size > 0:
        raise InvalidInputError(f"size: expected a number > 0, got {size}")
    if not 0.0 <= occupancy <= 0.6:
        raise InvalidInputError(f"occupancy: expected a fraction in [0, 0.6], got {occupancy}")
    if size < CLUTTER_MIN_SIZE:
        raise InvalidInputError(
            f"size: expected at least {CLUTTER_MIN_SIZE:g} for a clutter world (its boxes are 1.5-6 units), "
            f"got {size:g}"
        )
    if size > CLUTTER_MAX_SIZE:
        # boxes are 1.5-6 units and the occupancy raster has 1000 cells per side: beyond this a
        # box covers no raster cell and the target could never be reached
        raise InvalidInputError(f"size: expected at most {CLUTTER_MAX_SIZE:g} for a clutter world, got {size:g}")
    rng = np.random.default_rng(seed)
    low = np.zeros(2)
    high = np.full(2, float(size))
    radius = 0.5 if robot_radius is None else float(robot_radius)
    xs, ys, _ = _raster(low, high, 1000)
    mask = np.zeros((len(ys), len(xs)), dtype=bool)
    obstacles: list[Obstacle] = []
    # boxes with sides of 1.5-6 units whatever the world size (the thesis works in arbitrary
    # units with a unit steering step): a 300 x 300 world holds ~100x the boxes of a 50 x 50
    # one.  Each box adds at most 36 units of area, so the union stops within a fraction of a
    # percent of the target.
    tolerance = 0.004
    total = mask.size
    covered = 0
    attempts = 0
    while covered < occupancy * total and attempts < 200000:
        attempts += 1
        sx, sy = rng.uniform(1.5, 6.0, 2)
        cx, cy = rng.uniform(0, size, 2)
        box = _box(f"box{len(obstacles)}", cx, cy, sx, sy)
        iy, ix, inside = _footprint(xs, ys, box)
        window = np.ix_(iy, ix)
        added = int(np.count_nonzero(inside & ~mask[window]))
        if covered + added > (occupancy + tolerance) * total:
            continue
        mask[window] |= inside
        covered += added
        obstacles.append(box)
    if covered < (occupancy - tolerance) * total:
        raise InvalidInputError(
            f"occupancy: could not cover {occupancy:.3f} of a {size:g} x {size:g} world with 1.5-6 unit boxes "
            f"(reached {covered / total:.3f} after {attempts} boxes tried)"
        )
    marks = _place_landmarks(obstacles, low, high, landmarks, radius, rng, min_separation=size / 4)
    name = f"clutter{round(occupancy * 100)}_{size:g}_s{seed}"
    return World(
        name=name,
        dimension=2,
        low=low,
        high=high,
        obstacles=tuple(obstacles),
        landmarks=marks,
        landmark_names=_landmark_names(len(marks), "l"),
        robot_radius=radius,
        metadata={"kind": "clutter", "size": size, "occupancy": occupancy, "seed": seed},
    )


def generate_maze(
    size: float = 100.0,
    variant: int = 1,
    landmarks: int = 5,
    seed: int = 0,
    robot_radius: float | None = None,
) -> World:
    """A perfect maze (randomised depth-first search): exactly one corridor between two cells.

    ``variant`` 1 has 5 x 5 cells, variant 2 has 8 x 8 cells (narrower corridors).
    """
    cells_by_variant = {1: 5, 2: 8}
    if variant not in cells_by_variant:
        raise InvalidInputError(f"variant: expected 1 or 2, got {variant}")
    if not size > 0:
        raise InvalidInputError(f"size: expected a number > 0, got {size}")
    n = cells_by_variant[variant]
    rng = np.random.default_rng(seed)
    cell = size / n
    wall = cell / 8
    radius = 0.5 if robot_radius is None else float(robot_radius)
    # walls between horizontally (right) and vertically (up) adjacent cells, all present at first
    right = np.ones((n, n), dtype=bool)
    up = np.ones((n, n), dtype=bool)
    visited = np.zeros((n, n), dtype=bool)
    stack = [(int(rng.integers(n)), int(rng.integers(n)))]
    visited[stack[0]] = True
    while stack:
        i, j = stack[-1]
        options = [
            (i + di, j + dj) for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)) if 0 <= i + di < n and 0 <= j + dj < n
        ]
        options = [o for o in options if not visited[o]]
        if not options:
            stack.pop()
            continue
        ni, nj = options[int(rng.integers(len(options)))]
        if ni != i:
            right[min(i, ni), j] = False
        else:
            up[i, min(j, nj)] = False
        visited[ni, nj] = True
        stack.append((ni, nj))
    obstacles: list[Obstacle] = []
    for i in range(n):
        for j in range(n):
            if right[i, j] and i < n - 1:
                obstacles.append(_box(f"wall{len(obstacles)}", (i + 1) * cell, (j + 0.5) * cell, wall, cell + wall))
            if up[i, j] and j < n - 1:
                obstacles.append(_box(f"wall{len(obstacles)}", (i + 0.5) * cell, (j + 1) * cell, cell + wall, wall))
    low = np.zeros(2)
    high = np.full(2, float(size))
    centres = np.array([((i + 0.5) * cell, (j + 0.5) * cell) for i in range(n) for j in range(n)])
    marks = _place_landmarks(obstacles, low, high, landmarks, radius, rng, min_separation=size / 3, candidates=centres)
    return World(
        name=f"maze{variant}_{size:g}_s{seed}",
        dimension=2,
        low=low,
        high=high,
        obstacles=tuple(obstacles),
        landmarks=marks,
        landmark_names=_landmark_names(len(marks), "l"),
        robot_radius=radius,
        metadata={"kind": "maze", "size": size, "variant": variant, "cells": n, "seed": seed},
    )


def generate_mountain(size: float = 100.0, landmarks: int = 5, seed: int = 0, resolution: int = 101) -> World:
    """An open square with an elevation map of Gaussian hills (thesis 4.4 simulation 2)."""
    if not size > 0:
        raise InvalidInputError(f"size: expected a number > 0, got {size}")
    if resolution < 2:
        raise InvalidInputError(f"resolution: expected at least 2 nodes per side, got {resolution}")
    rng = np.random.default_rng(seed)
    grid = np.linspace(0.0, size, resolution)
    gx, gy = np.meshgrid(grid, grid)
    height = np.zeros_like(gx)
    for _ in range(7):
        cx, cy = rng.uniform(0.1, 0.9, 2) * size
        spread = rng.uniform(0.08, 0.2) * size
        peak = rng.uniform(0.5, 1.0)
        height += peak * np.exp(-((gx - cx) ** 2 + (gy - cy) ** 2) / (2 * spread**2))
    low = np.zeros(2)
    high = np.full(2, float(size))
    marks = _place_landmarks([], low, high, landmarks, 0.005 * size, rng, min_separation=size / 4)
    return World(
        name=f"mountain_{size:g}_s{seed}",
        dimension=2,
        low=low,
        high=high,
        landmarks=marks,
        landmark_names=_landmark_names(len(marks), "l"),
        robot_radius=0.005 * size,
        height_map=HeightMap(values=height, low=(0.0, 0.0), high=(float(size), float(size))),
        metadata={"kind": "mountain", "size": size, "seed": seed},
    )


def generate_office(seed: int = 0, landmarks: int = 6, hidden_obstacles: int = 8) -> World:
    """A 60 x 40 office: two rows of rooms on a corridor, doors, and hidden furniture.

    Landmarks are in the rooms (one per room up to ``landmarks``, the first in the corridor as
    the robot base).  Hidden boxes stand in rooms and in the corridor, away from doors and
    landmarks; the robot senses them within ``sensing_range`` (5 units).
    """
    rng = np.random.default_rng(seed)
    width, depth = 60.0, 40.0
    wall = 0.3
    door = 3.0
    corridor_low, corridor_high = 17.0, 23.0
    rooms_per_row = 4
    room_w = width / rooms_per_row
    obstacles: list[Obstacle] = []

    def add(cx: float, cy: float, sx: float, sy: float, hidden: bool = False) -> None:
        obstacles.append(_box(f"{'hidden' if hidden else 'wall'}{len(obstacles)}", cx, cy, sx, sy, hidden))

    door_centres: list[tuple[float, float]] = []
    for y_wall in (corridor_low, corridor_high):
        for r in range(rooms_per_row):
            x0 = r * room_w
            door_x = x0 + room_w / 2 + rng.uniform(-0.25, 0.25) * room_w
            door_centres.append((door_x, y_wall))
            left_len = door_x - door / 2 - x0
            right_len = x0 + room_w - (door_x + door / 2)
            add(x0 + left_len / 2, y_wall, left_len, wall)
            add(door_x + door / 2 + right_len / 2, y_wall, right_len, wall)
    for r in range(1, rooms_per_row):
        x = r * room_w
        add(x, corridor_low / 2, wall, corridor_low)
        add(x, (corridor_high + depth) / 2, wall, depth - corridor_high)
    room_centres = [
        ((r + 0.5) * room_w, y) for y in (corridor_low / 2, (corridor_high + depth) / 2) for r in range(rooms_per_row)
    ]
    base = np.array([[2.5, (corridor_low + corridor_high) / 2]])
    picks = rng.permutation(len(room_centres))[: max(0, landmarks - 1)]
    marks = np.vstack([base] + [np.array(room_centres[k])[None] for k in picks])
    # hidden furniture: not within 3 units of a door or a landmark, not blocking the corridor
    # completely (at most 2/3 of its width)
    placed = 0
    tries = 0
    while placed < hidden_obstacles and tries < 2000:
        tries += 1
        in_corridor = placed % 3 == 0
        sx, sy = rng.uniform(1.0, 3.0, 2)
        if in_corridor:
            sy = min(sy, (corridor_high - corridor_low) * 0.4)
            cx = rng.uniform(6.0, width - 3.0)
            cy = rng.choice([corridor_low + sy / 2 + wall, corridor_high - sy / 2 - wall])
        else:
            cx = rng.uniform(2.0, width - 2.0)
            cy = rng.choice([rng.uniform(2.0, corridor_low - 2.0), rng.uniform(corridor_high + 2.0, depth - 2.0)])
        centre = np.array([cx, cy])
        if any(np.linalg.norm(centre - np.array(d)) < 3.0 + max(sx, sy) for d in door_centres):
            continue
        if np.any(np.linalg.norm(marks - centre, axis=1) < 3.0 + max(sx, sy)):
            continue
        add(float(cx), float(cy), float(sx), float(sy), hidden=True)
        placed += 1
    return World(
        name=f"office_s{seed}",
        dimension=2,
        low=np.zeros(2),
        high=np.array([width, depth]),
        obstacles=tuple(obstacles),
        landmarks=marks,
        landmark_names=_landmark_names(len(marks), "room"),
        robot_radius=0.4,
        sensing_range=5.0,
        metadata={"kind": "office", "seed": seed},
    )


def generate_world(
    kind: str,
    size: float = 100.0,
    occupancy: float = 0.25,
    landmarks: int = 5,
    seed: int = 0,
    variant: int = 1,
) -> World:
    """Dispatch to the generator of ``kind`` (one of :data:`WORLD_KINDS`)."""
    if kind == "clutter":
        return generate_clutter(size, occupancy, landmarks, seed)
    if kind == "maze":
        return generate_maze(size, variant, landmarks, seed)
    if kind == "mountain":
        return generate_mountain(size, landmarks, seed)
    if kind == "office":
        return generate_office(seed, landmarks=landmarks)
    raise UnknownNameError("world kind", kind, WORLD_KINDS)


def thesis_world_names() -> list[str]:
    """Names of the 15 worlds of thesis 4.5.1 (clutter 20/25/30 % and two mazes, at 50/100/300)."""
    names = []
    for size in THESIS_SIZES:
        names += [f"clutter{round(o * 100)}_{size}" for o in THESIS_OCCUPANCIES]
        names += [f"maze1_{size}", f"maze2_{size}"]
    return names


def thesis_world(name: str, landmarks: int = 5, seed: int = 0) -> World:
    """One of :func:`thesis_world_names` (e.g. ``"clutter25_300"``), deterministic per seed."""
    names = thesis_world_names()
    if name not in names:
        raise UnknownNameError("thesis world", name, names)
    kind_part, size_part = name.split("_")
    size = float(size_part)
    # a per-name seed offset so that worlds of one family differ from each other
    offset = names.index(name) * 1000
    if kind_part.startswith("clutter"):
        world = generate_clutter(size, int(kind_part[len("clutter") :]) / 100, landmarks, seed + offset)
    else:
        world = generate_maze(size, int(kind_part[len("maze") :]), landmarks, seed + offset)
    return replace(world, name=name if seed == 0 else f"{name}_s{seed}")


def thesis_worlds(landmarks: int = 5, seed: int = 0) -> list[World]:
    """The 15 worlds of thesis 4.5.1, in the order of :func:`thesis_world_names`."""
    return [thesis_world(name, landmarks, seed) for name in thesis_world_names()]


def extra_worlds() -> list[World]:
    """Worlds beyond the thesis family, so that results do not rest on one lucky layout:
    other seeds of the 100 and 300 clutter worlds, and more landmarks (8 and 10)."""
    worlds = [thesis_world("clutter25_100", landmarks=5, seed=s) for s in (1, 2, 3)]
    worlds.append(thesis_world("clutter25_300", landmarks=5, seed=1))
    worlds.append(replace(thesis_world("clutter20_100", landmarks=8, seed=4), name="clutter20_100_m8"))
    worlds.append(replace(thesis_world("maze2_300", landmarks=10, seed=5), name="maze2_300_m10"))
    return worlds
