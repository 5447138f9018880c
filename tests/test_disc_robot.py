"""The 2-D disc robot checker: analytic values, batch equals single, dynamic insertion."""

from __future__ import annotations

import numpy as np
import pytest

from robots.disc_robot import DiscRobotChecker, signed_distance_2d
from robots.generators import thesis_world
from robots.world import Box, Obstacle, pose_from_xyz_rpy
from robots.world_file import world_from_dict


def test_clearance_matches_analytic_values(box_world_dict: dict) -> None:
    world = world_from_dict(box_world_dict)
    checker = DiscRobotChecker(world)  # radius 0.5
    # box [4, 6]^2: a point at (5, 2.5) is 1.5 below the box (the triangle is 2.46 away),
    # so the clearance is 1.5 - 0.5
    assert checker.clearance(np.array([5.0, 2.5])) == pytest.approx(1.0, abs=1e-4)
    # the disc of radius 0.8 at (2, 7): from (2, 9) the distance is 1.2
    assert checker.clearance(np.array([2.0, 9.0])) == pytest.approx(0.7, abs=1e-4)
    assert checker.clearance_batch(np.array([[5.0, 2.5], [2.0, 9.0]])) == pytest.approx([1.0, 0.7], abs=1e-9)
    assert checker.is_valid(np.array([5.0, 3.4]))  # 0.6 below the box: free
    assert not checker.is_valid(np.array([5.0, 3.6]))  # 0.4 below: the disc touches
    assert not checker.is_valid(np.array([5.0, 5.0]))
    assert not checker.is_valid(np.array([-0.1, 5.0]))  # out of bounds


@pytest.mark.parametrize("radius", [0.0, 0.5, 1.3])
def test_batch_agrees_with_single_state_coal_checks(box_world_dict: dict, radius: float) -> None:
    world = world_from_dict(box_world_dict)
    checker = DiscRobotChecker(world, radius=radius)
    states = np.random.default_rng(3).uniform(-0.5, 10.5, (4000, 2))
    batch = checker.is_valid_batch(states)
    single = np.array([checker.is_valid(q) for q in states])
    np.testing.assert_array_equal(batch, single)
    assert 0.1 < batch.mean() < 0.95
    free = batch
    exact = checker.clearance_batch(states[free])
    coal_values = np.array([checker.clearance(q) for q in states[free][:300]])
    np.testing.assert_allclose(exact[:300], coal_values, atol=1e-4)
    assert np.all(exact > 0)


def test_batch_agrees_on_a_generated_300_world() -> None:
    world = thesis_world("clutter30_300")
    checker = DiscRobotChecker(world)
    states = np.random.default_rng(0).uniform(world.low, world.high, (3000, 2))
    np.testing.assert_array_equal(checker.is_valid_batch(states), [checker.is_valid(q) for q in states])


def test_states_near_a_boundary_are_decided_exactly(box_world_dict: dict) -> None:
    world = world_from_dict(box_world_dict)
    checker = DiscRobotChecker(world, radius=0.5)
    # 1e-7 on either side of the inflated boundary y = 3.5 below the box
    states = np.array([[5.0, 3.5 - 1e-7], [5.0, 3.5 + 1e-7]])
    np.testing.assert_array_equal(checker.is_valid_batch(states), [True, False])


def test_interpolated_clearance_is_close_to_exact(box_world_dict: dict) -> None:
    world = world_from_dict(box_world_dict)
    checker = DiscRobotChecker(world)
    states = np.random.default_rng(1).uniform(0, 10, (2000, 2))
    smooth = checker.interpolated_clearance(states)
    exact = checker.clearance_batch(states)
    near = exact < checker.exact_band - checker.radius
    assert np.max(np.abs(smooth - exact)[near]) <= checker.grid_spacing


def test_added_obstacle_changes_answers(box_world_dict: dict) -> None:
    world = world_from_dict(box_world_dict)
    checker = DiscRobotChecker(world)
    q = np.array([8.0, 8.0])
    assert checker.is_valid(q) and checker.is_valid_batch(q[None])[0]
    checker.add_obstacles([Obstacle("sensed", Box((0.5, 0.5, 1.0)), pose_from_xyz_rpy((8.0, 8.0)))])
    assert not checker.is_valid(q)
    assert not checker.is_valid_batch(q[None])[0]
    states = np.random.default_rng(2).uniform(0, 10, (1500, 2))
    np.testing.assert_array_equal(checker.is_valid_batch(states), [checker.is_valid(s) for s in states])


def test_signed_distance_is_negative_inside() -> None:
    world = world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": [4, 4]},
            "obstacles": [{"type": "box", "center": [2, 2], "size": [2, 2], "yaw": 0.5}],
        }
    )
    sd = signed_distance_2d(world.obstacles, np.array([[2.0, 2.0], [2.0, 3.9]]))
    assert sd[0] == pytest.approx(-1.0)
    assert sd[1] > 0
