"""Even subsets of task points over the surfaces they lie on (the thesis's pipe-cell sizes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ompl_tamp.errors import InvalidInputError
from tasks.rtsp.points import ERICA_SIZES, even_subset, read_points_csv, surface_groups


def _pipes() -> tuple[np.ndarray, np.ndarray]:
    """Three vertical pipes of different sizes, points column by column, bottom to top (as ERICA)."""
    pts, labels = [], []
    for k, (x, y, r, heights) in enumerate(((0.4, -0.2, 0.04, 14), (0.5, 0.25, 0.05, 9), (0.8, 0.0, 0.06, 24))):
        for a in np.linspace(-math.pi, math.pi, 21)[:-1]:
            for z in 0.6 + 0.02 * np.arange(heights):
                pts.append((x + r * math.cos(a), y + r * math.sin(a), z))
                labels.append(k)
    return np.array(pts), np.array(labels)


def test_surfaces_are_the_pipes_and_subsets_are_proportional_and_spread() -> None:
    points, truth = _pipes()
    groups = surface_groups(points)
    assert len(set(zip(groups.tolist(), truth.tolist(), strict=True))) == 3  # one label per pipe
    sizes = np.bincount(truth)
    for count in (1, 50, 151, 425, points.shape[0] - 1):
        picked = even_subset(points, count)
        assert picked.size == count == np.unique(picked).size
        assert np.array_equal(picked, even_subset(points, count))  # a rule, not a draw
        share = np.bincount(truth[picked], minlength=3)
        assert np.all(np.abs(share - count * sizes / sizes.sum()) < 1.0 + 1e-9)  # proportional
        for k in range(3):
            members = np.flatnonzero(truth == k)
            mine = np.searchsorted(members, picked[truth[picked] == k])
            if mine.size >= 2:  # evenly spaced along the surface's own order, ends included
                assert mine[0] == 0 and mine[-1] == members.size - 1
                gaps = np.diff(mine)
                assert gaps.max() - gaps.min() <= 1
    assert np.array_equal(even_subset(points, None), np.arange(points.shape[0]))
    assert np.array_equal(even_subset(points, 10**6), np.arange(points.shape[0]))
    with pytest.raises(InvalidInputError):
        even_subset(points, 5, groups=np.zeros(3))


@pytest.mark.shared_data
def test_erica_thesis_sizes_cover_all_four_pipes() -> None:
    from robots.arm.scenario import find_erica_folder

    points, _normals = read_points_csv(find_erica_folder() / "target_points_pipes.csv")
    groups = surface_groups(points)
    assert np.array_equal(np.bincount(groups), [294, 252, 504, 63])
    for size in ERICA_SIZES:
        picked = even_subset(points, size)
        assert picked.size == (points.shape[0] if size is None else size)
        assert np.all(np.bincount(groups[picked], minlength=4) > 0)
