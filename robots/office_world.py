"""An indoor office like the thesis's dynamic re-planning experiment (Fig. 5.12), in metres, and
unknown-obstacle variants of any world (:func:`with_unknown_obstacles`, e.g. the thesis worlds).

Two rooms joined by two doors in a partition wall, a corridor strip along the right room,
desks and cabinets (known: mapped beforehand, as with SLAM in the thesis) and boxes and chairs
placed after mapping (``hidden``: the robot senses them).  Seeded variants move the furniture a
little, choose which landmarks are used and where the unknown obstacles stand: some on the
straight line between two landmarks, one at a door (so that a detour through the other door
may change the best task order).  Every variant keeps all landmarks in one free component of
the true world (checked on a raster against the disc robot), so every landmark is reachable.

The robot is a Pioneer 3-DX sized disc (radius 0.25 m); the range sensor defaults follow the
thesis's Hokuyo URG-04LX scaled to the 10 x 7 m office (``sensing_range`` 3 m; 240 degrees).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from robots.disc_robot import signed_distance_2d
from robots.errors import InvalidInputError
from robots.world import Box, Obstacle, Sphere, World, pose_from_xyz_rpy

__all__ = ["OFFICE_SIZE", "all_connected", "office_world", "with_unknown_obstacles"]

OFFICE_SIZE = (10.0, 7.0)
_ROBOT_RADIUS = 0.25
_SENSING_RANGE = 3.0


def _box(name: str, cx: float, cy: float, sx: float, sy: float, hidden: bool = False) -> Obstacle:
    return Obstacle(name, Box((sx / 2, sy / 2, 1.0)), pose_from_xyz_rpy((cx, cy)), hidden)


def _disc(name: str, cx: float, cy: float, radius: float, hidden: bool = True) -> Obstacle:
    return Obstacle(name, Sphere(radius), pose_from_xyz_rpy((cx, cy)), hidden)


def all_connected(
    obstacles: list[Obstacle],
    low: np.ndarray,
    high: np.ndarray,
    points: np.ndarray,
    radius: float,
    spacing: float = 0.05,
) -> bool:
    """Whether every point lies in one free component for a disc of ``radius`` (raster check)."""
    xs = np.arange(low[0] + spacing / 2, high[0], spacing)
    ys = np.arange(low[1] + spacing / 2, high[1], spacing)
    gx, gy = np.meshgrid(xs, ys)
    sd = signed_distance_2d(obstacles, np.stack([gx.ravel(), gy.ravel()], axis=1)).reshape(gx.shape)
    edge = np.minimum.reduce([gx - low[0], high[0] - gx, gy - low[1], high[1] - gy])
    free = (sd > radius + spacing) & (edge > radius)
    labels, _ = ndimage.label(free)
    ix = np.clip(((points[:, 0] - low[0]) / spacing).astype(int), 0, len(xs) - 1)
    iy = np.clip(((points[:, 1] - low[1]) / spacing).astype(int), 0, len(ys) - 1)
    found = labels[iy, ix]
    return bool(np.all(found > 0) and np.all(found == found[0]))


def office_world(seed: int = 0, landmarks: int = 8, unknown: int = 5, block_door: bool | None = None) -> World:
    """A seeded office variant with ``landmarks`` landmarks (the first is the base) and
    ``unknown`` hidden obstacles (``block_door``: one of them closes a door; None: by the seed)."""
    if not 2 <= landmarks <= 10:
        raise InvalidInputError(f"office landmarks: expected 2..10, got {landmarks}")
    if unknown < 0:
        raise InvalidInputError(f"office unknown obstacles: expected a count >= 0, got {unknown}")
    rng = np.random.default_rng(seed)
    width, depth = OFFICE_SIZE
    low, high = np.zeros(2), np.array([width, depth])
    wall = 0.12
    doors = (1.8 + rng.uniform(-0.3, 0.3), 5.0 + rng.uniform(-0.3, 0.3))
    door_w = 1.0
    known: list[Obstacle] = []
    # partition wall at x = 5 with two doors
    edges = [0.0, doors[0] - door_w / 2, doors[0] + door_w / 2, doors[1] - door_w / 2, doors[1] + door_w / 2, depth]
    for k, (a, b) in enumerate(((edges[0], edges[1]), (edges[2], edges[3]), (edges[4], edges[5]))):
        known.append(_box(f"partition{k}", 5.0, (a + b) / 2, wall, b - a))
    # right room: a wall separating a corridor strip (y < 2.4) from an inner area, open at both ends
    known.append(_box("corridor_wall", 7.6, 2.4, 3.0, wall))
    # furniture (known), jittered
    j = lambda s: float(rng.uniform(-s, s))  # noqa: E731
    known += [
        _box("desk_a", 1.5 + j(0.2), 5.6 + j(0.1), 1.6, 0.8),
        _box("desk_b", 3.4 + j(0.2), 3.6 + j(0.2), 0.8, 1.6),
        _box("cabinet", 0.3, 2.6 + j(0.3), 0.6, 1.2),
        _box("desk_c", 7.3 + j(0.3), 5.8 + j(0.1), 1.8, 0.8),
        _box("shelf", 9.7, 4.2 + j(0.3), 0.6, 1.4),
        _box("table", 7.5 + j(0.2), 4.0 + j(0.1), 1.0, 0.6),
    ]
    candidates = np.array(
        [
            [0.8, 0.8],
            [2.2, 1.3],
            [1.4, 4.1],
            [3.0, 6.4],
            [4.3, 1.0],
            [2.4, 2.8],
            [6.2, 6.4],
            [9.3, 6.3],
            [6.0, 1.2],
            [9.3, 0.8],
            [8.8, 3.3],
            [6.1, 3.5],
            [4.2, 5.3],
        ]
    )
    base = np.array([[0.7, 0.7]])
    pool = candidates[1:]
    marks: np.ndarray = base
    for _ in range(200):
        pick = rng.permutation(len(pool))[: landmarks - 1]
        trial = np.vstack([base, pool[pick] + rng.uniform(-0.15, 0.15, (landmarks - 1, 2))])
        clear = signed_distance_2d(known, trial) > _ROBOT_RADIUS + 0.15
        if np.all(clear) and all_connected(known, low, high, trial, _ROBOT_RADIUS):
            marks = trial
            break
    else:  # pragma: no cover - the candidate spots are free by design
        raise InvalidInputError(f"office seed {seed}: no free landmark set found")
    hidden: list[Obstacle] = []
    want_door = bool(rng.random() < 0.5) if block_door is None else block_door
    tries = 0
    while len(hidden) < unknown and tries < 500:
        tries += 1
        if want_door and not any(o.name == "box_door" for o in hidden):
            d = doors[int(rng.integers(2))]
            candidate = _box("box_door", 5.0 + rng.choice([-0.45, 0.45]), d, 0.5, door_w + 0.3, hidden=True)
        else:
            a, b = rng.choice(len(marks), 2, replace=False)
            t = rng.uniform(0.3, 0.7)
            centre = marks[a] + t * (marks[b] - marks[a])
            name = f"unknown{len(hidden)}"
            if rng.random() < 0.5:
                candidate = _disc(name, float(centre[0]), float(centre[1]), float(rng.uniform(0.2, 0.35)))
            else:
                sx, sy = rng.uniform(0.4, 0.9, 2)
                candidate = _box(name, float(centre[0]), float(centre[1]), float(sx), float(sy), hidden=True)
        reach = 0.7
        if np.any(signed_distance_2d([candidate], marks) < _ROBOT_RADIUS + reach):
            continue
        if np.any(signed_distance_2d(known + hidden, candidate.pose[:2, 3][None]) < 0.3):
            continue
        if not all_connected(known + hidden + [candidate], low, high, marks, _ROBOT_RADIUS):
            continue
        hidden.append(candidate)
    names = ["base"] + [f"desk{k}" for k in range(1, len(marks))]
    return World(
        name=f"office_fig5_12_s{seed}",
        dimension=2,
        low=low,
        high=high,
        obstacles=tuple(known + hidden),
        landmarks=marks,
        landmark_names=tuple(names),
        robot_radius=_ROBOT_RADIUS,
        sensing_range=_SENSING_RANGE,
        metadata={
            "kind": "office_fig5_12",
            "seed": seed,
            "fov_deg": 240.0,
            "door_blocked": want_door,
            "note": "thesis Fig. 5.12-like office; hidden obstacles are placed after mapping",
        },
    )


def with_unknown_obstacles(world: World, count: int, seed: int = 0) -> World:
    """``world`` with ``count`` of its obstacles made hidden (unknown until sensed).

    They are drawn (seeded) among the obstacles that cross the straight line between two
    landmarks, so that they are likely to meet planned paths; the true world is unchanged, so
    every landmark stays reachable.
    """
    if count < 0:
        raise InvalidInputError(f"unknown obstacles: expected a count >= 0, got {count}")
    rng = np.random.default_rng(seed)
    marks = np.asarray(world.landmarks, dtype=np.float64)
    t = np.linspace(0.0, 1.0, 50)[:, None]
    crossing: list[int] = []
    for k, obstacle in enumerate(world.obstacles):
        if obstacle.hidden:
            continue
        for i in range(len(marks)):
            for j in range(i + 1, len(marks)):
                line = marks[i] + t * (marks[j] - marks[i])
                if np.min(signed_distance_2d([obstacle], line)) <= world.robot_radius:
                    crossing.append(k)
                    break
            else:
                continue
            break
    chosen = set(rng.permutation(crossing)[:count].tolist()) if crossing else set()
    obstacles = tuple(
        Obstacle(o.name, o.shape, o.pose, True, o.trajectory) if k in chosen else o
        for k, o in enumerate(world.obstacles)
    )
    return World(**{**world.__dict__, "name": f"{world.name}_u{count}s{seed}", "obstacles": obstacles})
