"""World generators: occupancy, landmarks in free space, determinism, mazes, office."""

from __future__ import annotations

import numpy as np
import pytest

from robots.disc_robot import DiscRobotChecker
from robots.generators import (
    generate_clutter,
    generate_maze,
    generate_mountain,
    generate_office,
    occupancy_fraction,
    thesis_world,
    thesis_world_names,
)
from robots.world_file import world_from_dict, world_to_dict


@pytest.mark.parametrize("size", [50, 100])
@pytest.mark.parametrize("occupancy", [0.20, 0.25, 0.30])
def test_clutter_occupancy_within_one_percent(size: int, occupancy: float) -> None:
    world = generate_clutter(size, occupancy, landmarks=5, seed=11)
    assert abs(occupancy_fraction(world, cells_per_side=1500) - occupancy) < 0.01


def test_thesis_family_has_15_worlds_with_free_separated_landmarks() -> None:
    names = thesis_world_names()
    assert len(names) == 15 and len(set(names)) == 15
    for name in ("clutter25_300", "maze2_100", "clutter20_50"):
        world = thesis_world(name)
        checker = DiscRobotChecker(world)
        assert world.landmarks.shape == (5, 2)
        assert checker.is_valid_batch(world.landmarks).all()
        gaps = np.linalg.norm(world.landmarks[:, None] - world.landmarks[None], axis=2)
        assert np.min(gaps[np.triu_indices(5, 1)]) > 0.05 * float(world.extent[0])


def test_clutter_300_is_within_one_percent() -> None:
    world = thesis_world("clutter25_300")
    assert abs(occupancy_fraction(world) - 0.25) < 0.01


def test_generators_are_deterministic_and_seed_dependent() -> None:
    a = world_to_dict(generate_clutter(50, 0.2, 4, seed=5))
    b = world_to_dict(generate_clutter(50, 0.2, 4, seed=5))
    c = world_to_dict(generate_clutter(50, 0.2, 4, seed=6))
    assert a == b
    assert a != c


@pytest.mark.parametrize(("variant", "cells"), [(1, 5), (2, 8)])
def test_maze_is_perfect(variant: int, cells: int) -> None:
    world = generate_maze(100, variant, landmarks=4, seed=2)
    # a perfect maze is a spanning tree of the cell grid: of the 2 n (n - 1) inner walls,
    # n^2 - 1 are removed
    assert len(world.obstacles) == 2 * cells * (cells - 1) - (cells * cells - 1)
    assert DiscRobotChecker(world).is_valid_batch(world.landmarks).all()


def test_mountain_and_office() -> None:
    mountain = generate_mountain(100, landmarks=4, seed=1)
    assert mountain.height_map is not None and mountain.height_map.values.shape == (101, 101)
    office = generate_office(seed=3)
    assert len(office.hidden_obstacles) >= 4
    known = DiscRobotChecker(office)
    everything = DiscRobotChecker(office, include_hidden=True)
    assert known.is_valid_batch(office.landmarks).all()
    assert everything.is_valid_batch(office.landmarks).all()
    # the file form keeps the hidden flags
    again = world_from_dict(world_to_dict(office))
    assert len(again.hidden_obstacles) == len(office.hidden_obstacles)


def test_extra_worlds_have_valid_landmarks() -> None:
    from robots.generators import extra_worlds

    worlds = extra_worlds()
    assert len({w.name for w in worlds}) == len(worlds)
    assert max(len(w.landmarks) for w in worlds) >= 10
    for world in worlds:
        assert DiscRobotChecker(world).is_valid_batch(world.landmarks).all()
