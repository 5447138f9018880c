"""Trajectories: TOPP-RA limits, Ruckig target switching, the execution simulator, OMPL space."""

from __future__ import annotations

import numpy as np
import pytest

from ompl_tamp.errors import InvalidInputError
from robots.arm.executor import ExecutionSimulator
from robots.arm.loading import load_arm
from robots.arm.model import ArmModel
from robots.arm.online import OnlineTrajectoryGenerator, point_to_point
from robots.arm.trajectory import time_parameterize


@pytest.fixture(scope="module")
def kr6() -> ArmModel:
    return load_arm("kr6")


def test_toppra_respects_limits_within_one_percent(kr6: ArmModel) -> None:
    rng = np.random.default_rng(11)
    path = kr6.home + rng.uniform(-0.4, 0.4, (6, 6))
    scale = 0.5
    traj = time_parameterize(path, kr6.velocity_limits, kr6.acceleration_limits, scale)
    assert traj.ok and traj.duration > 0
    q, v, a = traj.sample(np.linspace(0.0, traj.duration, 3000))
    assert np.allclose(q[0], path[0]) and np.allclose(q[-1], path[-1], atol=1e-9)
    assert np.all(np.abs(v) <= 1.01 * scale * kr6.velocity_limits)
    assert np.all(np.abs(a) <= 1.01 * scale * kr6.acceleration_limits)
    q0, v0, _a0 = traj.sample(0.0)
    assert q0.shape == (6,) and np.allclose(v0, 0.0, atol=1e-6)


def test_toppra_edge_cases(kr6: ArmModel) -> None:
    single = time_parameterize(kr6.home[None], kr6.velocity_limits, kr6.acceleration_limits)
    assert single.ok and single.duration == 0.0
    assert np.allclose(single.sample(1.0)[0], kr6.home)
    with pytest.raises(InvalidInputError):
        time_parameterize(np.full((2, 6), np.nan), kr6.velocity_limits, kr6.acceleration_limits)
    with pytest.raises(InvalidInputError):
        time_parameterize(np.zeros((2, 6)), -kr6.velocity_limits, kr6.acceleration_limits)


def test_smoothed_path_is_rechecked_for_collisions(kr6: ArmModel) -> None:
    class RejectFar:
        dimension = 6

        def is_valid_batch(self, qs: np.ndarray) -> np.ndarray:
            return np.asarray(np.abs(qs[:, 0]) < 0.3)

    path = np.array([kr6.home, kr6.home + np.array([0.5, 0, 0, 0, 0, 0])])
    traj = time_parameterize(path, kr6.velocity_limits, kr6.acceleration_limits, checker=RejectFar())
    assert traj.status == "collision"


def test_ruckig_switch_keeps_velocity_continuous(kr6: ArmModel) -> None:
    dt = 0.004
    gen = OnlineTrajectoryGenerator(kr6, dt, scale=0.5)
    a_max = 0.5 * kr6.acceleration_limits
    target_b = kr6.home + np.array([0.6, -0.2, 0.3, 0.5, 0.2, 0.8])
    target_c = kr6.home + np.array([-0.4, 0.1, -0.2, -0.5, 0.1, -0.6])
    gen.set_target(target_b)
    velocities = [gen.state.velocity]
    for _ in range(150):
        velocities.append(gen.step().velocity)
    assert np.linalg.norm(velocities[-1]) > 0.05  # moving when the target switches
    gen.set_target(target_c)
    for _ in range(5000):
        velocities.append(gen.step().velocity)
        if gen.finished:
            break
    assert gen.finished and np.allclose(gen.state.position, target_c, atol=1e-6)
    jumps = np.abs(np.diff(np.array(velocities), axis=0))
    assert np.all(jumps <= a_max * dt * 1.01 + 1e-9)
    assert np.all(np.abs(np.array(velocities)) <= 0.5 * kr6.velocity_limits * 1.01)
    duration, pos, _vel, _acc = point_to_point(kr6, gen.state, target_b)
    assert duration > 0 and np.allclose(pos[-1], target_b, atol=1e-3)


def test_execution_simulator(kr6: ArmModel) -> None:
    path = np.array([kr6.home, kr6.home + 0.3, kr6.home + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])])
    traj = time_parameterize(path, kr6.velocity_limits, kr6.acceleration_limits)
    sim = ExecutionSimulator(kr6, control_period=0.012)
    log = sim.run_trajectory(traj)
    assert log.reached and log.collision_time is None
    assert np.allclose(log.times[1] - log.times[0], 0.012)
    assert np.allclose(log.positions[-1], path[-1], atol=1e-6)
    followed = sim.follow_waypoints(kr6.home, path[1:], switch_distance=0.05)
    assert followed.reached and np.allclose(followed.positions[-1], path[-1], atol=1e-6)
    assert np.max(np.abs(np.diff(followed.velocities, axis=0))) <= np.max(kr6.acceleration_limits) * 0.5 * 0.012 * 1.01


def test_ompl_joint_space_plans_in_a_cell() -> None:
    from ompl import base as ob
    from ompl import geometric as og

    from ompl_ext.arm import make_arm_space_information
    from ompl_ext.spaces import array_to_state, path_to_array
    from robots.arm.cells import load_cell

    cell = load_cell("B", robot="ur5", points=4)
    si = make_arm_space_information(cell.arm, cell.checker, 0.05)
    assert si.isSetup() and si.getStateDimension() == 6
    goal_q = cell.home + np.array([0.8, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert cell.checker.is_valid(goal_q)
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(array_to_state(si, cell.home), array_to_state(si, goal_q))
    planner = og.RRTConnect(si)
    planner.setProblemDefinition(pdef)
    planner.setup()
    assert planner.solve(5.0)
    states = path_to_array(pdef.getSolutionPath(), si)
    assert np.allclose(states[0], cell.home) and np.allclose(states[-1], goal_q)
    assert np.all(cell.checker.is_valid_batch(states))


def test_execution_stops_at_a_moving_obstacle(kr6: ArmModel) -> None:
    from robots.arm.collision import ArmCollisionChecker
    from robots.arm.moving_obstacle import scripted_obstacle
    from robots.world import Sphere

    tcp = kr6.fk(kr6.home)[:3, 3]
    ball = scripted_obstacle("drone", Sphere(0.05), [tcp + np.array([0.0, 0.6, 0.0]), tcp], speed=0.6)
    checker = ArmCollisionChecker(kr6, [ball])
    path = np.array([kr6.home, kr6.home + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.3])])  # wrist roll only
    traj = time_parameterize(path, kr6.velocity_limits, kr6.acceleration_limits, scale=0.05)
    assert traj.duration > 1.0
    log = ExecutionSimulator(kr6, control_period=0.01, checker=checker).run_trajectory(traj)
    assert not log.reached and log.collision_time is not None
    assert 0.5 < log.collision_time <= 1.0 + 1e-9
