"""Collision checking: known configurations, batch == single, moving obstacles, protocol."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from robots.arm.cells import Cell, load_cell
from robots.arm.collision import ArmCollisionChecker, CollisionOptions
from robots.arm.ik import solve_task_points
from robots.arm.loading import load_arm
from robots.arm.moving_obstacle import random_walk_obstacle, scripted_obstacle
from robots.protocols import BatchCollisionChecker
from robots.world import Sphere


@pytest.fixture(scope="module", params=[pytest.param("erica", marks=pytest.mark.shared_data), "pipe"])
def erica(request: pytest.FixtureRequest) -> Cell:
    """The ERICA cell (meshes, shared data) and the built-in pipe cell with the built-in KR6."""
    if request.param == "erica":
        return load_cell("erica", points=50)
    return load_cell("pipe", robot="kr6", points=50)


def test_checker_implements_the_protocol(erica: Cell) -> None:
    assert isinstance(erica.checker, BatchCollisionChecker)
    assert erica.checker.dimension == 6


def test_home_is_free_and_a_tool_driven_into_a_pipe_collides(erica: Cell) -> None:
    checker = erica.checker
    assert checker.is_valid(erica.home)
    assert checker.clearance(erica.home) > 0
    if erica.name == "erica_pipe_cell":
        # TCP 3 cm inside the small pipe (axis at x 0.40, y -0.16, radius 0.0375)
        pipe, point, normal = "pipe_small", np.array([0.41, -0.16, 0.70]), np.array([1.0, 0.0, 0.0])
    else:
        pipe = "pipe_0"
        axis = next(o for o in erica.obstacles if o.name == pipe).pose[:3, 3]
        point = axis - np.array([0.01, 0.0, 0.0])  # on the robot's side of the axis, mid height
        normal = np.array([-1.0, 0.0, 0.0])
    inside = solve_task_points(erica.arm, None, point[None], normal[None], math.pi / 6, 0.0)[0]
    assert inside.shape[0] > 0
    assert not np.any(checker.is_valid_batch(inside))
    assert any(pipe in b for _a, b in checker.colliding_pairs(inside[0]))
    assert checker.clearance(inside[0]) <= 0


def test_batch_agrees_with_single_and_limits_are_enforced(erica: Cell) -> None:
    arm = erica.arm
    Q = np.random.default_rng(7).uniform(arm.lower, arm.upper, (60, 6))
    batch = erica.checker.is_valid_batch(Q)
    assert batch.dtype == np.bool_ and batch.shape == (60,)
    assert np.array_equal(batch, [erica.checker.is_valid(q) for q in Q])
    assert np.array_equal(batch, [not erica.checker.colliding_pairs(q) for q in Q])  # the pairwise path
    assert 0 < batch.sum() < 60
    outside = erica.home.copy()
    outside[0] = arm.upper[0] + 0.1
    assert not erica.checker.is_valid(outside)
    assert not erica.checker.is_valid_batch(outside[None])[0]


def test_early_exit_all_valid_agrees_with_the_batch(erica: Cell) -> None:
    from ompl_ext.validity import check_edges

    rng = np.random.default_rng(11)
    arm, checker = erica.arm, erica.checker
    free = [q for q in rng.uniform(arm.lower, arm.upper, (200, 6)) if checker.is_valid(q)]
    assert len(free) >= 8
    for k in range(0, len(free) - 1):
        q = np.linspace(free[k], free[k + 1], 12)
        assert checker.all_valid(q) == bool(checker.is_valid_batch(q).all())
    assert checker.all_valid(np.asarray(free))
    starts, ends = np.asarray(free[:-1]), np.asarray(free[1:])
    one_by_one = [bool(check_edges(checker, a[None], b[None], 0.02)[0]) for a, b in zip(starts, ends, strict=True)]
    assert one_by_one == check_edges(checker, starts, ends, 0.02).tolist()
    assert 0 < sum(one_by_one) < len(one_by_one)


def test_self_collision_of_a_folded_arm() -> None:
    ur5 = load_arm("ur5", lower=[-math.pi] * 6, upper=[math.pi] * 6)
    checker = ArmCollisionChecker(ur5, ())
    assert checker.is_valid(ur5.home)
    Q = np.random.default_rng(8).uniform(ur5.lower, ur5.upper, (300, 6))
    valid = checker.is_valid_batch(Q)
    assert not np.all(valid)  # some random configurations fold the arm into itself
    pairs = checker.colliding_pairs(Q[np.flatnonzero(~valid)[0]])
    assert pairs and all(not a.startswith("obstacle") and not b.startswith("obstacle") for a, b in pairs)


def test_moving_obstacles_follow_time() -> None:
    ur5 = load_arm("ur5")
    tcp = ur5.fk(ur5.home)[:3, 3]
    ball = scripted_obstacle(
        "ball", Sphere(0.05), [tcp + np.array([0.0, 0.0, 0.5]), tcp, tcp + np.array([0.0, 0.0, 0.5])], speed=0.5
    )
    checker = ArmCollisionChecker(ur5, [ball])
    assert checker.is_valid(ur5.home)
    checker.set_time(1.0)  # 0.5 m at 0.5 m/s: the ball sits on the TCP
    assert not checker.is_valid(ur5.home)
    assert not checker.is_valid_batch(ur5.home[None])[0]
    checker.set_time(2.0)
    assert checker.is_valid(ur5.home)
    walk = random_walk_obstacle("drone", Sphere(0.1), [0, 0, 0], [1, 1, 1], 0.5, 5.0, np.random.default_rng(0))
    offsets = np.array([walk.pose_at(t)[:3, 3] for t in np.linspace(0, 5, 30)])
    assert np.all(offsets >= -1e-9) and np.all(offsets <= 1 + 1e-9)
    assert np.ptp(offsets, axis=0).max() > 0.1


def test_obstacle_pose_update_keeps_the_pool_and_matches_a_rebuilt_checker() -> None:
    from dataclasses import replace

    cell = load_cell("D", points=4)
    checker = ArmCollisionChecker(cell.arm, cell.obstacles, CollisionOptions(threads=2, parallel_min_batch=64))
    Q = np.random.default_rng(5).uniform(cell.arm.lower, cell.arm.upper, (400, 6))
    before = checker.is_valid_batch(Q)  # builds the pool
    pool = checker._pool
    moved = list(cell.obstacles)
    for step, k in enumerate((len(moved) - 1, 0, len(moved) - 1)):  # move two obstacles, one twice
        pose = moved[k].pose.copy()
        pose[:3, 3] += [-0.08 * (step + 1), 0.05, 0.1]
        moved[k] = replace(moved[k], pose=pose)
        checker.set_obstacle_pose(moved[k].name, pose)
        assert checker._pool is pool  # updated in place, not rebuilt
        fresh = ArmCollisionChecker(cell.arm, moved, CollisionOptions(threads=2, parallel_min_batch=64))
        want = fresh.is_valid_batch(Q)
        assert np.array_equal(checker.is_valid_batch(Q), want)  # both threads' copies
        assert np.array_equal([checker.is_valid(q) for q in Q[:100]], want[:100])
    assert not np.array_equal(before, want)  # the moves changed answers


def test_checker_from_a_world_file(tmp_path: Path) -> None:

    ur5 = load_arm("ur5")
    tcp = ur5.fk(ur5.home)[:3, 3]
    world = {
        "name": "table",
        "dimension": 3,
        "bounds": {"low": [-2, -2, -1], "high": [2, 2, 2]},
        "obstacles": [
            {"type": "box", "center": [0.0, 0.0, -0.06], "size": [1.0, 1.0, 0.1]},
            {"type": "sphere", "center": list(tcp), "radius": 0.05, "hidden": True},
        ],
    }
    path = tmp_path / "table.json"
    path.write_text(json.dumps(world))
    checker = ArmCollisionChecker.from_world(ur5, str(path))
    assert checker.obstacle_names == ("box0",)  # the hidden sphere is unknown to the planner
    assert checker.is_valid(ur5.home)
    from robots.arm.collision import CollisionOptions

    sensed = ArmCollisionChecker.from_world(ur5, path, CollisionOptions(include_hidden=True))
    assert not sensed.is_valid(ur5.home)
