"""d-Cluster-RTSP on Cluster-RTSP's staged plan (seeded, behavioural): with an obstacle that never
comes near, the executor visits Cluster-RTSP's sequence along the motions it planned into the
run's RTSPPlan with Cluster-RTSP's stage, and its re-planner keeps the plan's joint limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robots.errors import InvalidInputError
from robots.world import Obstacle, Sphere, pose_from_xyz_rpy
from tasks.rtsp.dynamic import DynamicOptions, DynamicRTSP
from tasks.rtsp.dynamic_plan import initial_plan
from tasks.rtsp.dynamic_scenario import DynamicScenario
from tasks.rtsp.motion import MotionOptions
from tasks.rtsp.pipeline import ClusterRTSP
from tasks.rtsp.plan import RTSPPlan

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

CLUSTER = ClusterRTSP(population="exact", seed=4, k_min=2)


@pytest.fixture(scope="module")
def cell():  # type: ignore[no-untyped-def]
    from robots.arm.cells import load_cell

    return load_cell("A", points=8, seed=4)


def _far() -> DynamicScenario:
    drone = Obstacle("drone", Sphere(0.05), pose_from_xyz_rpy((30.0, 0.0, 0.5)), hidden=True)
    return DynamicScenario(drone, 0.25, 0.05, "scripted", None)


def test_far_obstacle_executes_the_motions_planned_into_the_staged_plan(cell) -> None:  # type: ignore[no-untyped-def]
    plan = initial_plan(cell, CLUSTER)
    assert isinstance(plan.staged, RTSPPlan)
    opts = DynamicOptions(cluster=CLUSTER, planning_delay="none", seed=4)
    run = DynamicRTSP(cell, _far(), opts, plan=plan)
    result = run.run()
    assert result.collisions == 0
    # Cluster-RTSP's order, every cluster's motions in the run's RTSPPlan (its own stage)
    assert result.visited.tolist() == plan.sequence.tolist()
    staged = plan.staged
    assert sorted(staged.motions) == sorted(plan.tour)
    segments = [s for c in staged.visit_order() for s in staged.motions[c].segments]
    assert len(segments) == result.visited.size
    assert all(s.status != "failed" and s.verified for s in segments)
    # each visit interval is that segment's duration, rounded up to the control period
    period = opts.control_period_s
    gaps = np.diff(np.concatenate([[0.0], result.visit_times_s]))
    expected = np.array([math.ceil(s.duration_s / period - 1e-9) * period for s in segments])
    assert np.allclose(gaps, expected, atol=1e-6)
    # nothing but the planned motions before the last visit (no halt, stop, escape, hold, idle)
    last = dict(zip(result.activity_s, result.visit_activity_s[-1], strict=True))
    assert last["motion_planned"] == pytest.approx(result.visit_times_s[-1], abs=1e-6)


def test_replanner_keeps_the_motion_limits(cell) -> None:  # type: ignore[no-untyped-def]
    motion = MotionOptions(velocity_scale=0.3, acceleration_scale=0.4)
    plan = initial_plan(cell, CLUSTER)
    run = DynamicRTSP(cell, _far(), DynamicOptions(cluster=CLUSTER, motion=motion, seed=4), plan=plan)
    assert run.replanner.options.velocity_scale == 0.3
    assert run.replanner.options.acceleration_scale == 0.4
    assert run.replanner.options.time_limit < motion.time_limit  # the short budgets stay
    other = MotionOptions(velocity_scale=0.5)
    with pytest.raises(InvalidInputError, match=r"replan_motion\.velocity_scale"):
        DynamicRTSP(cell, _far(), DynamicOptions(cluster=CLUSTER, motion=motion, replan_motion=other), plan=plan)


def test_plan_subtask_refuses_a_configuration_that_is_not_stored(cell) -> None:  # type: ignore[no-untyped-def]
    plan = initial_plan(cell, CLUSTER)
    p = int(plan.sequence[0])
    off = plan.configurations[p] + 0.01
    with pytest.raises(InvalidInputError, match="not one of its stored IK solutions"):
        plan.row_of(p, off)
    assert plan.row_of(p, plan.configurations[p]) >= 0


def test_executed_duration_counts_the_control_ticks_of_the_simulator() -> None:
    from robots.arm.executor import control_times, executed_duration

    rng = np.random.default_rng(8)
    for duration in [*rng.uniform(0.001, 3.0, 40).tolist(), 0.008, 0.016, 1.0]:
        for period in (0.004, 0.008):
            ticks = control_times(duration, period).size - 1  # commands after the start
            assert executed_duration(duration, period) == pytest.approx(ticks * period)
            assert duration - 1e-9 <= executed_duration(duration, period) < duration + period
    assert executed_duration(0.0, 0.008) == 0.0
    with pytest.raises(InvalidInputError):
        executed_duration(1.0, 0.0)
