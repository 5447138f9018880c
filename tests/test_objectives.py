"""Eq. 4.1 cost: by hand, through OMPL, and as the objective of OMPL's planners."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ompl import geometric as og

from ompl_ext.costmaps import ClearanceCostMap, ElevationCostMap, UniformCostMap
from ompl_ext.objectives import PathCostObjective, path_cost, segment_costs
from ompl_ext.spaces import array_to_path, array_to_state, make_real_vector_space, path_to_array
from ompl_ext.validity import install_validity
from ompl_ext.world_setup import setup_for_world
from ompl_tamp.errors import InvalidInputError
from robots.disc_robot import DiscRobotChecker
from robots.world import HeightMap
from robots.world_file import world_from_dict


def test_uniform_cost_is_weighted_length() -> None:
    # Eq. 4.1 with c = 2 everywhere: L * (w_c * 2 + w_l)
    states = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 10.0]])
    cost = path_cost(UniformCostMap(2.0), states, 0.7, 0.3, resolution=0.5)
    assert cost == pytest.approx(11.0 * (0.7 * 2.0 + 0.3))


def test_clearance_cost_matches_hand_computation() -> None:
    world = world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": [20, 20]},
            "obstacles": [{"type": "box", "center": [10, 0.5], "size": [20, 1]}],
        }
    )
    checker = DiscRobotChecker(world, radius=0.0, grid_spacing=0.05)
    cost_map = ClearanceCostMap(checker, min_clearance=0.01)
    # a segment from (2, 3) up to (2, 5): clearance is y - 1 exactly; midpoints at
    # resolution 0.5: y = 3.25, 3.75, 4.25, 4.75
    ys = np.array([3.25, 3.75, 4.25, 4.75])
    mean_cost = float(np.mean(1.0 / (ys - 1.0)))
    expected = 2.0 * (0.99 * mean_cost + 0.01)
    got = segment_costs(cost_map, [[2.0, 3.0]], [[2.0, 5.0]], 0.99, 0.01, 0.5)[0]
    assert got == pytest.approx(expected, rel=2e-3)
    # additive over segments and symmetric in direction
    whole = path_cost(cost_map, np.array([[2.0, 3.0], [2.0, 4.0], [2.0, 5.0]]), 0.99, 0.01, 0.5)
    assert whole == pytest.approx(got, rel=1e-9)
    back = segment_costs(cost_map, [[2.0, 5.0]], [[2.0, 3.0]], 0.99, 0.01, 0.5)[0]
    assert back == pytest.approx(got, rel=1e-12)


def test_elevation_cost_is_bilinear() -> None:
    values = np.array([[0.0, 1.0], [2.0, 3.0]])  # rows are y
    cost_map = ElevationCostMap(HeightMap(values, (0.0, 0.0), (1.0, 1.0)))
    got = cost_map.cost_batch(np.array([[0.5, 0.5], [0.0, 1.0], [1.0, 0.0], [0.25, 0.0]]))
    np.testing.assert_allclose(got, [1.5, 2.0, 1.0, 0.25])


def test_weights_must_sum_to_one() -> None:
    space = make_real_vector_space([0, 0], [1, 1])
    si = og.SimpleSetup(space).getSpaceInformation()
    with pytest.raises(InvalidInputError, match="w_c \\+ w_l = 1"):
        PathCostObjective(si, UniformCostMap(), 0.5, 0.6)


def test_ompl_path_cost_equals_numpy_cost_and_rrtstar_optimises_it(box_world_dict: dict) -> None:
    world = world_from_dict(box_world_dict)
    problem = setup_for_world(world)
    states = np.array([[1.0, 1.0], [3.0, 2.0], [9.0, 9.0]])
    path = array_to_path(problem.si, states)
    assert path.cost(problem.objective).value() == pytest.approx(problem.objective.path_cost(states), rel=1e-9)
    problem.set_pair(0, 1)
    planner = og.RRTstar(problem.si)
    problem.setup.setPlanner(planner)
    assert problem.setup.solve(0.5)
    found = path_to_array(problem.setup.getSolutionPath(), problem.si)
    assert problem.checker.is_valid_batch(found).all()
    cost = problem.objective.path_cost(found)
    straight = float(problem.objective.heuristic(found[0], found[-1]))
    assert cost >= straight - 1e-9
    assert problem.objective.motion_cost_calls > 0  # C++ called the Python objective
    assert math.isfinite(cost)


def test_install_validity_rejects_bad_resolution() -> None:
    world = world_from_dict({"bounds": {"low": [0, 0], "high": [1, 1]}})
    space = make_real_vector_space(world.low, world.high)
    si = og.SimpleSetup(space).getSpaceInformation()
    with pytest.raises(InvalidInputError):
        install_validity(si, DiscRobotChecker(world), 0.0)
    assert array_to_state(si, [0.5, 0.5]) is not None
