"""The scenario feasibility check of d-Cluster-RTSP's benchmark (tasks.rtsp.dynamic_feasibility):
a start inside the arm and a path through a part no joint moves aside are rejected, a far path is
kept; each verdict confirmed by an independent geometric test (the arm-obstacle distance of
other random postures, the home tool point inside the box)."""

from __future__ import annotations

import numpy as np
import pytest

from robots.arm.obstacle_distance import ObstacleDistance
from robots.world import Obstacle, Sphere
from tasks.rtsp.dynamic_feasibility import FeasibilityOptions, check_scenario, obstacle_poses
from tasks.rtsp.dynamic_scenario import scenario_from_dict


@pytest.fixture(scope="module")
def cell_a():  # type: ignore[no-untyped-def]
    from robots.arm.cells import load_cell

    return load_cell("A", points=6, seed=0)


def _scripted(shape: dict, waypoints: list[list[float]], speed: float = 0.25):  # type: ignore[no-untyped-def]
    data = {"obstacle": {"model": "scripted", "shape": shape, "speed": speed, "waypoints": waypoints}}
    return scenario_from_dict({**data, "sensing_period_s": 0.05}, "test")


def _check(cell, scenario):  # type: ignore[no-untyped-def]
    opts = FeasibilityOptions(postures=120, time_step_s=0.1, seed=1)
    return check_scenario(cell.arm, cell.checker, tuple(cell.obstacles), cell.home, scenario, opts)


def test_a_ball_through_the_first_link_is_rejected_and_no_posture_clears_it(cell_a) -> None:  # type: ignore[no-untyped-def]
    # the ball crosses the vertical axis at the height of joint a1-a2 (link 1 only turns about it)
    scenario = _scripted({"type": "sphere", "radius": 0.12}, [[0.0, -1.5, 0.42], [0.0, 1.5, 0.42]])
    verdict = _check(cell_a, scenario)
    assert not verdict.feasible and verdict.reason == "posture_clearance"
    assert verdict.time_s is not None
    # independent: at that instant 200 other random postures (another generator) all touch the
    # ball by the pinocchio distance of the moving links
    pose = obstacle_poses(scenario.obstacle, np.array([verdict.time_s]))[0]
    dist = ObstacleDistance(cell_a.arm, Obstacle("ball", Sphere(0.12)))
    dist.set_pose(pose)
    rng = np.random.default_rng(7)
    lo, hi = np.maximum(cell_a.arm.lower, -np.pi), np.minimum(cell_a.arm.upper, np.pi)
    q = rng.uniform(lo, hi, size=(200, cell_a.arm.dof))
    assert float(dist.distances(q).max()) <= 0.0
    # and the path crosses the axis: the ball centre comes within its radius of it
    xyz = obstacle_poses(scenario.obstacle, np.linspace(0.0, 12.0, 241))[:, :3, 3]
    assert float(np.min(np.hypot(xyz[:, 0], xyz[:, 1]))) < 0.12


def test_a_start_inside_the_arm_at_home_is_rejected(cell_a) -> None:  # type: ignore[no-untyped-def]
    tool = np.asarray(cell_a.arm.fk(cell_a.home))[:3, 3]
    away = tool + np.array([0.0, 1.0, 0.0])
    scenario = _scripted({"type": "box", "size": [0.2, 0.2, 0.2]}, [tool.tolist(), away.tolist()])
    verdict = _check(cell_a, scenario)
    assert not verdict.feasible and verdict.reason == "start_clearance" and verdict.time_s == 0.0
    # independent: the home tool point lies inside the box at t = 0
    center = obstacle_poses(scenario.obstacle, np.zeros(1))[0, :3, 3]
    assert bool(np.all(np.abs(tool - center) < 0.1))


def test_a_path_clear_of_the_arm_is_kept(cell_a) -> None:  # type: ignore[no-untyped-def]
    scenario = _scripted({"type": "sphere", "radius": 0.1}, [[3.0, -1.5, 0.5], [3.0, 1.5, 0.5]])
    verdict = _check(cell_a, scenario)
    assert verdict.feasible and verdict.reason == "" and verdict.instants > 100
    # independent: the arm at home stays farther than the whole path's nearest approach allows
    dist = ObstacleDistance(cell_a.arm, Obstacle("ball", Sphere(0.1)))
    for pose in obstacle_poses(scenario.obstacle, np.linspace(0.0, 12.0, 25)):
        dist.set_pose(pose)
        assert dist.distance(cell_a.home) > 1.0


def test_bad_options_are_refused() -> None:
    from robots.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="time_step_s"):
        FeasibilityOptions(time_step_s=0.0)
    with pytest.raises(InvalidInputError, match="postures"):
        FeasibilityOptions(postures=0)
