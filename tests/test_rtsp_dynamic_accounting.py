"""d-Cluster-RTSP's executed-time accounting: the hold for a re-plan before a new motion is booked
to ``replan_wait`` (execution time the obstacle costs), the wait for a sub-task's plan to ``idle``;
both are ``idle_time_s``; the clock option and the halt lead are checked."""

from __future__ import annotations

import math

import pytest

from robots.errors import InvalidInputError
from robots.world import Obstacle, Sphere, pose_from_xyz_rpy
from tasks.rtsp.dynamic import DynamicOptions, DynamicRTSP, replanning_motion_options
from tasks.rtsp.dynamic_scenario import DynamicScenario
from tasks.rtsp.pipeline import ClusterRTSP

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def test_replan_holds_are_booked_apart_from_the_idle_waits() -> None:
    from robots.arm.cells import load_cell

    cell = load_cell("A", points=8, seed=2)
    far = Obstacle("drone", Sphere(0.05), pose_from_xyz_rpy((3.0, 3.0, 3.0)), hidden=True)
    options = DynamicOptions(
        cluster=ClusterRTSP(population="exact", seed=2, k_min=2),
        motion=replanning_motion_options(),
        planning_delay="measured",
        clock="cpu",
        max_time_s=200.0,
        seed=2,
    )
    run = DynamicRTSP(cell, DynamicScenario(far, 0.3, 0.05, "scripted", None), options)
    run.step(1.0)
    run.replan_subtask()  # Algorithm 7's re-sequencing: the arm holds for its computation
    result = run.run()
    assert result.collisions == 0
    period = options.control_period_s
    # every hold lasts whole control periods: ceil(duration / period) of them
    replans = [e for e in result.events if e.kind in ("subtask_replan", "trajectory_replan") and e.duration_s > 0]
    assert replans
    expected = sum(math.ceil(e.duration_s / period - 1e-9) * period for e in replans)
    assert result.activity_s["replan_wait"] == pytest.approx(expected, abs=period * len(replans))
    # idle_time_s is both waits for a plan; the activities split it
    assert result.idle_time_s == pytest.approx(result.activity_s["idle"] + result.activity_s["replan_wait"], abs=1e-9)
    assert sum(result.activity_s.values()) == pytest.approx(result.execution_time_s, abs=1e-6)


def test_clock_and_halt_lead_options_are_checked() -> None:
    with pytest.raises(InvalidInputError, match="clock"):
        DynamicOptions(clock="sundial")
    with pytest.raises(InvalidInputError, match="halt_lead_s"):
        DynamicOptions(halt_lead_s=-0.1)
    assert DynamicOptions(halt_lead_s=None).halt_lead_s is None
