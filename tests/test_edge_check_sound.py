"""The sampled edge check is sound for the disc robot (issue 12): a swept disc that grazes an
obstacle between two samples is refused, and every accepted edge is free by an exact
segment-to-box distance computed here, independently of the checker."""

from __future__ import annotations

import math

import numpy as np

from ompl_ext.spaces import array_to_state
from ompl_ext.validity import check_edges, edge_sample_points
from ompl_ext.world_setup import setup_for_world
from robots.disc_robot import DiscRobotChecker
from robots.world import Box, Obstacle, World, pose_from_xyz_rpy

RADIUS = 0.5
SPACING = 0.3  # the default edge resolution of the 300 x 300 worlds


def _box_world(boxes: list[tuple[float, float, float, float]], size: float = 10.0) -> World:
    """A square world with axis-aligned boxes given as (x_min, y_min, x_max, y_max)."""
    obstacles = tuple(
        Obstacle(
            f"b{k}",
            Box(((x1 - x0) / 2, (y1 - y0) / 2, 1.0)),
            pose_from_xyz_rpy(((x0 + x1) / 2, (y0 + y1) / 2, 0.0)),
        )
        for k, (x0, y0, x1, y1) in enumerate(boxes)
    )
    return World(
        name="edge-check",
        dimension=2,
        low=np.zeros(2),
        high=np.full(2, size),
        obstacles=obstacles,
        robot_radius=RADIUS,
    )


def _corner_grazing_edge(depth: float) -> tuple[np.ndarray, np.ndarray]:
    """An edge passing the lower-left corner (4, 4) of the box [4, 6]^2 at ``RADIUS - depth``,
    perpendicular to the corner's diagonal, with the corner midway between two samples at
    spacing just under ``SPACING``."""
    corner = np.array([4.0, 4.0])
    closest = corner - (RADIUS - depth) * np.array([1.0, 1.0]) / math.sqrt(2.0)
    along = np.array([1.0, -1.0]) / math.sqrt(2.0)
    half = 1.5 * SPACING * (1.0 - 1e-6)  # three steps: samples at -1.5, -0.5, 0.5, 1.5 spacings
    return closest - half * along, closest + half * along


def _segment_box_distance(a: np.ndarray, b: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    """Exact distance from each segment a[k]b[k] to an axis-aligned box (0 when they meet).

    Two disjoint convex sets in the plane are nearest at a vertex of one of them: the minimum
    over the segment's end points to the box and the box's corners to the segment.  Whether
    they meet is decided by clipping the segment against the box (Liang-Barsky)."""
    x0, y0, x1, y1 = box
    low, high = np.array([x0, y0]), np.array([x1, y1])

    def point_box(p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(np.maximum(np.maximum(low - p, p - high), 0.0), axis=1)

    d = b - a
    best = np.minimum(point_box(a), point_box(b))
    for cx, cy in ((x0, y0), (x0, y1), (x1, y0), (x1, y1)):
        c = np.array([cx, cy])
        t = np.clip(np.einsum("ij,ij->i", c - a, d) / np.maximum(np.einsum("ij,ij->i", d, d), 1e-300), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(a + t[:, None] * d - c, axis=1))
    t_in, t_out = np.zeros(len(a)), np.ones(len(a))
    for axis in range(2):
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (low[axis] - a[:, axis]) / d[:, axis]
            tb = (high[axis] - a[:, axis]) / d[:, axis]
        parallel = d[:, axis] == 0
        inside = (a[:, axis] >= low[axis]) & (a[:, axis] <= high[axis])
        lo = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(ta, tb))
        hi = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(ta, tb))
        t_in, t_out = np.maximum(t_in, lo), np.minimum(t_out, hi)
    return np.where(t_in <= t_out, 0.0, best)


def test_an_edge_grazing_a_corner_between_samples_is_refused() -> None:
    world = _box_world([(4.0, 4.0, 6.0, 6.0)])
    checker = DiscRobotChecker(world)
    a, b = _corner_grazing_edge(depth=0.01)
    # independently: the swept disc enters the box by 0.01
    assert abs(_segment_box_distance(a[None], b[None], (4.0, 4.0, 6.0, 6.0))[0] - (RADIUS - 0.01)) < 1e-12
    # the plain sampled check (every sample and the start at radius r) accepts it
    points, counts = edge_sample_points(a[None], b[None], SPACING)
    assert counts.tolist() == [3]
    assert checker.is_valid(a) and bool(np.all(checker.is_valid_batch(points)))
    assert all(checker.is_valid(p) for p in points)
    # the sound check refuses it, in a batch, alone, and through OMPL's motion validator
    assert not check_edges(checker, a[None], b[None], SPACING)[0]
    assert check_edges(checker, np.stack([a, a]), np.stack([b, a + np.array([-0.3, 0.0])]), SPACING).tolist() == [
        False,
        True,
    ]
    setup = setup_for_world(world, edge_resolution=SPACING)
    assert setup.si.isValid(array_to_state(setup.si, a)) and setup.si.isValid(array_to_state(setup.si, b))
    assert not setup.si.checkMotion(array_to_state(setup.si, a), array_to_state(setup.si, b))
    # the same edge moved out to clearance 0.03 (> the margin 0.022) is accepted
    far_a, far_b = _corner_grazing_edge(depth=-0.03)
    assert check_edges(checker, far_a[None], far_b[None], SPACING)[0]


def test_margin_is_the_swept_disc_bound() -> None:
    checker = DiscRobotChecker(_box_world([(4.0, 4.0, 6.0, 6.0)]))
    assert checker.swept_margin(SPACING) == math.sqrt(RADIUS**2 + (SPACING / 2) ** 2) - RADIUS
    # about h^2 / (8 r)
    assert abs(checker.swept_margin(0.125) - 0.125**2 / (8 * RADIUS)) < 1e-4


def test_every_accepted_random_edge_is_free_by_exact_distance() -> None:
    rng = np.random.default_rng(12)
    boxes: list[tuple[float, float, float, float]] = []
    for _ in range(12):
        x, y = rng.uniform(1.0, 8.0, 2)
        w, h = rng.uniform(0.3, 1.5, 2)
        boxes.append((float(x), float(y), float(x + w), float(y + h)))
    world = _box_world(boxes)
    checker = DiscRobotChecker(world)
    starts = rng.uniform(RADIUS, 10.0 - RADIUS, (6000, 2))
    ends = np.clip(starts + rng.normal(0.0, 1.0, starts.shape), RADIUS, 10.0 - RADIUS)
    accepted = check_edges(checker, starts, ends, SPACING)
    distance = np.min([_segment_box_distance(starts, ends, box) for box in boxes], axis=0)
    assert accepted.sum() > 1000  # the property is not vacuous
    assert np.all(distance[accepted] >= RADIUS)
    # the plain check (samples and start at radius r), which the sound one replaces, accepts
    # edges that are not free on this seed
    points, counts = edge_sample_points(starts, ends, SPACING)
    plain = np.logical_and.reduceat(checker.is_valid_batch(points), np.cumsum(counts) - counts)
    plain &= checker.is_valid_batch(starts)
    assert np.all(accepted <= plain)
    assert np.any(plain & (distance < RADIUS))
