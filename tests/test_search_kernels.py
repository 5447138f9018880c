"""The compiled kernels compute what the numpy / scipy code they replaced computed (seeded).

The spatial index against scipy's cKDTree (the former index) with removals and duplicate
points; the grid lookups, the validity verdict and the segment samples against the former numpy
expressions, bit for bit; the rewire's subtree shift against a walk of the children lists.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from ompl_ext.validity import edge_sample_points
from planners.search_kernels import subtree_shift
from planners.spatial_index import SpatialIndex
from planners.tree_store import Forest
from robots.disc_robot import DistanceGrid


@pytest.mark.parametrize(("n", "dim"), [(1, 2), (7, 2), (900, 2), (600, 6)])
def test_spatial_index_matches_ckdtree(n: int, dim: int) -> None:
    rng = np.random.default_rng(n + dim)
    points = rng.random((n, dim)) * 50.0
    points[: n // 8] = points[0]  # duplicates: median splits over equal values
    index = SpatialIndex(dim, rebuild_min=16, rebuild_ratio=0.1)
    for slot in range(n):
        index.insert(slot, points)
    removed = set(rng.choice(n, n // 10, replace=False).tolist())
    for slot in removed:
        index.remove(int(slot))
    live = index.slots()
    assert sorted(live.tolist()) == sorted(set(range(n)) - removed)
    reference = cKDTree(points[live])
    for _ in range(300):
        q = rng.random(dim) * 60.0 - 5.0
        slot, dist = index.nearest(q, points)
        ref_dist, _ = reference.query(q)
        assert dist == ref_dist  # the same squared distances summed in the same order
        assert np.isclose(np.linalg.norm(points[slot] - q), dist)
        radius = float(rng.random() * 15.0)
        found = np.sort(index.near(q, radius, points))
        expected = np.sort(live[reference.query_ball_point(q, radius)])
        assert np.array_equal(found, expected)


def test_near_many_lists_every_hit_once() -> None:
    rng = np.random.default_rng(3)
    points = rng.random((400, 2)) * 20.0
    index = SpatialIndex(2, rebuild_min=16, rebuild_ratio=0.1)
    for slot in range(400):
        index.insert(slot, points)
    qs = rng.random((25, 2)) * 20.0
    rows, hits = index.near_many(qs, 2.0, points)
    got = sorted(zip(rows.tolist(), hits.tolist(), strict=True))
    tree = cKDTree(points)
    expected = sorted((i, j) for i, q in enumerate(qs) for j in tree.query_ball_point(q, 2.0))
    assert got == expected


def _interpolate_numpy(grid: DistanceGrid, points: np.ndarray) -> np.ndarray:
    ny, nx = grid.values.shape
    rel = np.clip((points - grid.low) / grid.spacing, 0.0, np.array([nx - 1, ny - 1], dtype=np.float64))
    i0 = np.minimum(np.floor(rel), np.array([nx - 2, ny - 2])).astype(np.intp)
    frac = rel - i0
    v = grid.values
    x0, y0 = i0[:, 0], i0[:, 1]
    top = v[y0, x0] * (1 - frac[:, 0]) + v[y0, x0 + 1] * frac[:, 0]
    bottom = v[y0 + 1, x0] * (1 - frac[:, 0]) + v[y0 + 1, x0 + 1] * frac[:, 0]
    return np.asarray(top * (1 - frac[:, 1]) + bottom * frac[:, 1])


def _nearest_node_numpy(grid: DistanceGrid, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ny, nx = grid.values.shape
    idx = np.rint((points - grid.low) / grid.spacing)
    ix = np.clip(idx[:, 0], 0, nx - 1).astype(np.intp)
    iy = np.clip(idx[:, 1], 0, ny - 1).astype(np.intp)
    node = grid.low + np.stack([ix, iy], axis=1) * grid.spacing
    return grid.values[iy, ix], np.linalg.norm(points - node, axis=1)


def test_grid_lookups_are_bit_identical_to_numpy() -> None:
    rng = np.random.default_rng(5)
    grid = DistanceGrid(values=rng.normal(size=(41, 53)), low=np.array([-1.5, 2.0]), spacing=0.25)
    points = rng.random((3000, 2)) * np.array([15.0, 12.0]) - np.array([3.0, 0.0])  # some outside the grid
    half = grid.low + (np.array([[3, 4], [7, 1]]) + 0.5) * grid.spacing  # rint ties: round half to even
    points = np.vstack([points, half])
    assert np.array_equal(grid.interpolate(points), _interpolate_numpy(grid, points))
    value, gap = grid.nearest_node(points)
    ref_value, ref_gap = _nearest_node_numpy(grid, points)
    assert np.array_equal(value, ref_value) and np.array_equal(gap, ref_gap)


@pytest.mark.parametrize("dim", [2, 3, 7, 9])
def test_edge_samples_are_bit_identical_to_numpy(dim: int) -> None:
    rng = np.random.default_rng(dim)
    a = rng.random((40, dim)) * 30.0
    b = a + rng.normal(size=(40, dim)) * 3.0
    b[4] = a[4]  # a zero-length edge: one sample, at its end
    lengths = np.linalg.norm(b - a, axis=1)
    counts = np.maximum(1, np.ceil(lengths / 0.37)).astype(np.intp)
    offsets = np.cumsum(counts) - counts
    edge_of = np.repeat(np.arange(len(a)), counts)
    frac = (np.arange(int(counts.sum())) - np.repeat(offsets, counts) + 1) / np.repeat(counts, counts)
    expected = a[edge_of] + frac[:, None] * (b[edge_of] - a[edge_of])
    points, got_counts = edge_sample_points(a, b, 0.37)
    assert np.array_equal(got_counts, counts) and np.array_equal(points, expected)


def test_subtree_shift_moves_exactly_the_subtree() -> None:
    rng = np.random.default_rng(11)
    forest = Forest(2)
    forest.add_tree(np.zeros(2))
    for _ in range(300):
        parent = int(rng.choice(np.flatnonzero(forest.alive)))
        forest.add_node(0, rng.random(2), parent, float(rng.random()), 0.0)
    slot = int(rng.integers(1, forest.used))
    before = forest.costs.copy()
    moved = subtree_shift(forest._first_child, forest._next_sib, forest._cost, slot, 0.5)
    members = forest.subtree(slot)
    assert moved == len(members)
    changed = np.flatnonzero(forest.costs != before)
    assert np.array_equal(np.sort(members), changed)
    assert np.array_equal(forest.costs[members], before[members] + 0.5)


def test_grid_validity_verdict_matches_the_numpy_rule() -> None:
    from robots.grid_kernels import grid_validity

    rng = np.random.default_rng(8)
    grid = DistanceGrid(values=rng.normal(size=(30, 40)) * 2.0, low=np.zeros(2), spacing=0.5)
    bound_low, bound_high = np.array([0.5, 0.5]), np.array([19.0, 14.0])
    points = rng.random((4000, 2)) * np.array([21.0, 16.0]) - 1.0
    points[:3] = [np.nan, 1.0], [np.inf, 2.0], [1.0, 1.0]
    band, radius, eps = 1.5, 0.4, 1e-9
    verdict = grid_validity(points, grid.values, grid.low, grid.spacing, bound_low, bound_high, band, radius, eps)
    inside = np.all((points >= bound_low) & (points <= bound_high), axis=1) & np.all(np.isfinite(points), axis=1)
    sd, gap = _nearest_node_numpy(grid, np.where(np.isfinite(points), points, 0.0))
    sd = np.minimum(sd, band)
    free = inside & (sd - gap > radius + eps)
    hit = sd + gap < radius - eps
    undecided = inside & ~free & ~hit
    assert np.array_equal(verdict == 1, free) and np.array_equal(verdict == 2, undecided)
    assert np.all(verdict[~inside] == 0)
