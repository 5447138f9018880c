"""d-Cluster-RTSP parts: configuration reassignment (Algorithm 6) by brute force, the scenario
file and its errors, the stop along a path and the obstacle distance."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from robots.errors import DynamicScenarioError, OmplTampError
from robots.world import Box, Obstacle, pose_from_xyz_rpy
from tasks.rtsp.assignment import similarity
from tasks.rtsp.dynamic_scenario import load_dynamic_scenario, scenario_from_dict
from tasks.rtsp.reassignment import population_centroids, reassign_configurations


@pytest.fixture(scope="module")
def cell_a():  # type: ignore[no-untyped-def]
    from robots.arm.cells import load_cell

    return load_cell("A", points=12, seed=3)


@pytest.fixture(scope="module")
def ik_sets(cell_a):  # type: ignore[no-untyped-def]
    from robots.arm.ik import solve_task_points

    return solve_task_points(cell_a.arm, cell_a.checker, cell_a.points, cell_a.normals, yaw_step=cell_a.yaw_step)


def _checker_with_box(cell, center, half):  # type: ignore[no-untyped-def]
    from robots.arm.collision import ArmCollisionChecker

    return ArmCollisionChecker(cell.arm, (*cell.obstacles, Obstacle("drone", Box(half), pose_from_xyz_rpy(center))))


def test_reassignment_picks_the_most_similar_free_solution_by_brute_force(cell_a, ik_sets) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(0)
    weights = np.array([1.0, 0.9, 0.6, 0.3, 0.2, 0.1])
    reached = [i for i, s in enumerate(ik_sets) if len(s)]
    assigned = np.array([ik_sets[i][0] for i in reached])
    labels = rng.integers(0, 3, size=len(reached))
    centers, counts = population_centroids(assigned, labels)
    compared = free_seen = blocked_seen = 0
    for center in ([0.45, 0.0, 0.35], [0.5, 0.25, 0.2], [0.4, -0.3, 0.5]):
        checker = _checker_with_box(cell_a, center, (0.12, 0.12, 0.05))
        res = reassign_configurations([ik_sets[i] for i in reached], checker, centers, counts, cell_a.home, weights)
        for pos, i in enumerate(reached):
            Q = ik_sets[i]
            free = np.array([checker.is_valid(q) for q in Q])  # one by one: the independent check
            assert res.feasible[pos] == free.sum()
            if not free.any():
                assert res.choice[pos] == -1 and np.all(np.isnan(res.configurations[pos]))
                blocked_seen += 1
                continue
            free_seen += int(free.sum() < len(Q))
            phi = np.array([similarity(q[None], centers, counts, cell_a.home, weights, 0.9, 0.1)[0] for q in Q])
            phi[~free] = np.inf
            assert res.choice[pos] == int(np.argmin(phi))
            assert checker.is_valid(res.configurations[pos])  # never a colliding one
            np.testing.assert_allclose(res.configurations[pos], Q[res.choice[pos]])
            compared += 1
    assert compared > 8 and free_seen > 0  # some sets lost members to the box, some points kept some


def test_reassignment_of_no_point_and_of_empty_sets(cell_a) -> None:  # type: ignore[no-untyped-def]
    res = reassign_configurations(
        [np.zeros((0, 6))], cell_a.checker, cell_a.home[None], np.ones(1), cell_a.home, np.ones(6)
    )
    assert res.choice.tolist() == [-1] and res.unreachable.tolist() == [0]
    empty = reassign_configurations([], cell_a.checker, cell_a.home[None], np.ones(1), cell_a.home, np.ones(6))
    assert empty.choice.size == 0


_GOOD = {
    "obstacle": {
        "model": "random_walk",
        "shape": {"type": "box", "size": [0.3, 0.3, 0.1]},
        "speed": 0.3,
        "region": {"low": [0.4, -0.5, 0.1], "high": [1.0, 0.5, 0.9]},
        "seed": 4,
        "duration_s": 60.0,
    },
    "sensing_period_s": 0.05,
}


def test_scenario_random_walk_stays_in_its_region_at_its_speed() -> None:
    sc = scenario_from_dict(_GOOD)
    times = np.arange(0.0, 60.0, 0.1)
    xyz = np.array([sc.obstacle.pose_at(t)[:3, 3] for t in times])
    assert np.all(xyz >= np.array([0.4, -0.5, 0.1]) - 1e-9) and np.all(xyz <= np.array([1.0, 0.5, 0.9]) + 1e-9)
    speeds = np.linalg.norm(np.diff(xyz, axis=0), axis=1) / 0.1
    assert speeds.max() <= 0.3 + 1e-9 and sc.speed == 0.3 and sc.obstacle.hidden


def test_scenario_scripted_from_a_yaml_file(tmp_path: Path) -> None:
    path = tmp_path / "drone.yaml"
    path.write_text(
        "obstacle:\n  model: scripted\n  shape: {type: sphere, radius: 0.1}\n  speed: 0.5\n"
        "  waypoints: [[1.0, 0.0, 0.5], [0.5, 0.0, 0.5]]\nsensing_period_s: 0.1\n"
    )
    sc = load_dynamic_scenario(path)
    np.testing.assert_allclose(sc.obstacle.pose_at(0.0)[:3, 3], [1.0, 0.0, 0.5])
    np.testing.assert_allclose(sc.obstacle.pose_at(1.0)[:3, 3], [0.5, 0.0, 0.5])
    np.testing.assert_allclose(sc.obstacle.pose_at(5.0)[:3, 3], [0.5, 0.0, 0.5])


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"colour": "red"}, "colour"),
        ({"obstacle": {**_GOOD["obstacle"], "wings": 4}}, "obstacle.wings"),
        ({"sensing_period_s": 0.0}, "sensing_period_s"),
        ({"sensing_period_s": -1}, "sensing_period_s"),
        ({"obstacle": {**_GOOD["obstacle"], "shape": {"type": "box", "size": [2.0, 0.3, 0.1]}}}, "obstacle.shape"),
        (
            {"obstacle": {**_GOOD["obstacle"], "shape": {"type": "box", "size": [0.3, -1, 0.1]}}},
            "obstacle.shape.size[1]",
        ),
        ({"obstacle": {**_GOOD["obstacle"], "model": "teleport"}}, "obstacle.model"),
        ({"obstacle": {**_GOOD["obstacle"], "waypoints": [[0, 0, 0]]}}, "obstacle.waypoints"),
        ({"obstacle": {**_GOOD["obstacle"], "speed": 0}}, "obstacle.speed"),
    ],
)
def test_scenario_errors_name_the_field(change: dict, field: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(DynamicScenarioError) as err:
        scenario_from_dict({**_GOOD, **change}, "drone.yaml")
    assert err.value.field == field and "drone.yaml" in str(err.value)
    assert isinstance(err.value, OmplTampError)


def test_scenario_obstacle_larger_than_the_cell(cell_a) -> None:  # type: ignore[no-untyped-def]
    big = {**_GOOD, "obstacle": {**_GOOD["obstacle"], "model": "scripted", "waypoints": [[0.5, 0, 0.5]]}}
    big["obstacle"].pop("region")
    big["obstacle"].pop("seed")
    big["obstacle"].pop("duration_s")
    big["obstacle"]["shape"] = {"type": "sphere", "radius": 2.0}
    sc = scenario_from_dict(big)
    with pytest.raises(DynamicScenarioError, match="smaller than the cell"):
        sc.check_fits(np.array([-1.0, -1.0, 0.0]), np.array([1.0, 1.0, 1.5]))


def test_scenario_file_errors(tmp_path: Path) -> None:
    with pytest.raises(DynamicScenarioError, match="existing"):
        load_dynamic_scenario(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"obstacle": 3, "sensing_period_s": 0.1}))
    with pytest.raises(DynamicScenarioError, match="obstacle"):
        load_dynamic_scenario(bad)


def test_braked_motion_keeps_velocity_and_stops_on_the_path(cell_a) -> None:  # type: ignore[no-untyped-def]
    from robots.arm.trajectory import time_parameterize
    from tasks.rtsp.dynamic_guard import BrakedMotion, TimedMotion, brake_time

    arm = cell_a.arm
    a = cell_a.home
    b = a + np.array([0.8, -0.3, 0.4, 0.5, -0.4, 0.6])
    base = TimedMotion(time_parameterize(np.vstack([a, b]), arm.velocity_limits, arm.acceleration_limits, scale=0.5))
    tau = 0.4 * base.duration
    q0, qd0 = base.sample(tau)
    stop = BrakedMotion(base, tau, brake_time(qd0, arm.acceleration_limits * 0.5))
    q1, qd1 = stop.sample(0.0)
    np.testing.assert_allclose(q1, q0, atol=1e-12)
    np.testing.assert_allclose(qd1, qd0, atol=1e-12)  # no velocity jump at the halt
    qe, qde = stop.sample(stop.duration)
    assert np.all(np.abs(qde) < 1e-9)
    direction = (b - a) / np.linalg.norm(b - a)
    off_path = (qe - a) - np.dot(qe - a, direction) * direction
    assert np.linalg.norm(off_path) < 1e-6  # stopped on the straight segment it was following
    dt = 0.004
    vel = np.array([stop.sample(t)[1] for t in np.arange(0.0, stop.duration, dt)])
    assert np.max(np.abs(np.diff(vel, axis=0))) / dt <= np.max(arm.acceleration_limits) * 1.5


def test_obstacle_distance_against_the_boolean_checker(cell_a) -> None:  # type: ignore[no-untyped-def]
    from robots.arm.obstacle_distance import ObstacleDistance

    ob = Obstacle("drone", Box((0.1, 0.1, 0.05)), pose_from_xyz_rpy((0.55, 0.0, 0.45)))
    checker = _checker_with_box(cell_a, (0.55, 0.0, 0.45), (0.1, 0.1, 0.05))
    dist = ObstacleDistance(cell_a.arm, ob)
    rng = np.random.default_rng(1)
    Q = cell_a.home + rng.normal(0.0, 0.4, size=(60, 6))
    Q = Q[np.asarray(cell_a.checker.is_valid_batch(Q))]
    d = dist.distances(Q)
    hit = ~np.asarray(checker.is_valid_batch(Q))
    assert hit.any() and (~hit).any()
    assert np.all(d[hit] <= 2e-3) and np.all(d[~hit] > -1e-9)


def test_ruckig_move_to_the_current_position_from_rounding_noise_speeds() -> None:
    from tasks.rtsp.dynamic_guard import RuckigMotion

    # the state of the session-9 benchmark's crash: a stop left 1e-16 rad/s, the target is here
    q = np.array([-1.6, -1.047197551196598, 2.094395102393195, -1.82e-17, -1.047197551196598, 2.87e-18])
    qd = np.array([3.05e-16, -8.33e-17, 5.55e-17, 0.0, 2.22e-16, -6.94e-18])
    target = np.array([-1.6, -1.047197551196598, 2.094395102393195, 0.0, -1.047197551196598, 0.0])
    vmax = np.array([6.283185, 5.235988, 6.283185, 6.649704, 6.771877, 10.733775])
    amax = np.array([2.955, 3.03, 5.607, 6.0, 18.75, 3.0])
    move = RuckigMotion(q, qd, target, vmax, amax, amax * 10)
    assert move.ok and move.duration < 1e-3
    assert np.allclose(move.sample(move.duration)[0], target, atol=1e-9)
