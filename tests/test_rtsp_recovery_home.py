"""Recovery of the move home (tasks.rtsp.home_recovery): when the move home fails from the last
point (session 8: RoboTSP's plan of cell D, 328 points, seed 1, was partial for this alone), the
arm plays its own verified moves back and the move home is tried again from the earlier
configurations, as a deferred point is tried again from another arm configuration.

The moves are answered by a scripted planner (which moves exist is the input) with real
straight-line trajectories, so the chained move home is checked for what it must be: continuous,
from the last point to home, through moves the script allows."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from robots.arm.trajectory import time_parameterize
from tasks.rtsp.home_recovery import HomeRecovery, ReversedTrajectory, recover_return
from tasks.rtsp.result import SegmentResult

LIMITS = np.ones(3)
HOME = np.zeros(3)
CONFIGS = [np.array([1.0, 0.0, 0.0]), np.array([1.0, 1.0, 0.0]), np.array([2.0, 1.0, 0.5])]
POINTS = [10, 11, 12]


class ScriptedPlanner:
    """A move ``a -> b`` exists when ``reachable(a, b)``; found moves are straight, time-optimal."""

    def __init__(self, reachable: Any) -> None:
        self.reachable = reachable
        self.calls: list[np.ndarray] = []

    def plan(self, a: np.ndarray, b: np.ndarray) -> SegmentResult:
        self.calls.append(np.array(a))
        if not self.reachable(a, b):
            return SegmentResult("failed", np.vstack([a, b]), float("nan"), 0.01, 0.0, False)
        traj = time_parameterize(np.vstack([a, b]), LIMITS, LIMITS, scale=1.0)
        return SegmentResult("direct", np.vstack([a, b]), float(traj.duration), 0.01, 0.0, True, traj)

    def _verify(self, trajectory: Any) -> tuple[bool, str]:
        return True, ""


def _moves() -> tuple[SegmentResult, ...]:
    chain = [HOME, *CONFIGS]
    free = ScriptedPlanner(lambda a, b: True)
    return tuple(free.plan(a, b) for a, b in itertools.pairwise(chain))


def home_only_from_the_first_point(a: np.ndarray, b: np.ndarray) -> bool:
    return not np.allclose(b, HOME) or np.allclose(a, CONFIGS[0])


def test_reversed_trajectory_plays_the_same_states_backwards() -> None:
    move = _moves()[2]
    rev = ReversedTrajectory(move.trajectory)
    t = np.linspace(0.0, rev.duration, 50)
    q, qd, _ = rev.sample(t)
    q0, qd0, _ = move.trajectory.sample(rev.duration - t)
    assert np.allclose(q, q0) and np.allclose(qd, -qd0)
    assert np.allclose(q[0], CONFIGS[2]) and np.allclose(q[-1], CONFIGS[1])


def test_move_home_found_from_an_earlier_configuration() -> None:
    moves = _moves()
    full, short = ScriptedPlanner(home_only_from_the_first_point), ScriptedPlanner(home_only_from_the_first_point)
    failed = full.plan(CONFIGS[2], HOME)
    segment, record = recover_return(full, short, moves, POINTS, HOME, failed, postures=2)
    assert record == HomeRecovery((12, 11, 10), 2, record.planning_time_s) and record.recovered
    assert record.planning_time_s == pytest.approx(0.02)  # the two failed moves home
    # the nearest earlier configuration with the full planner, the next with the recovery planner
    assert len(full.calls) == 2 and np.allclose(full.calls[1], CONFIGS[1])
    assert len(short.calls) == 1 and np.allclose(short.calls[0], CONFIGS[0])
    assert segment.status == "planned" and segment.verified
    # one continuous motion from the last point home: the two moves back, then the new one
    t = np.linspace(0.0, segment.duration_s, 4001)
    q, _, _ = segment.trajectory.sample(t)
    assert np.allclose(q[0], CONFIGS[2]) and np.allclose(q[-1], HOME)
    assert np.max(np.abs(np.diff(q, axis=0))) < 0.01
    expected = moves[2].duration_s + moves[1].duration_s + full.plan(CONFIGS[0], HOME).duration_s
    assert segment.duration_s == pytest.approx(expected)
    assert np.allclose(segment.waypoints[0], CONFIGS[2]) and np.allclose(segment.waypoints[-1], HOME)
    assert HomeRecovery.from_dict(record.to_dict()) == record


def test_move_home_left_failed_when_no_earlier_configuration_within_the_limit_reaches_it() -> None:
    planner = ScriptedPlanner(home_only_from_the_first_point)
    failed = planner.plan(CONFIGS[2], HOME)
    segment, record = recover_return(planner, None, _moves(), POINTS, HOME, failed, postures=0)
    assert segment is failed and not record.recovered
    assert record.tried == (12, 11) and record.backtracked == -1


def test_plan_with_a_failed_move_home_is_complete_and_records_it(tmp_path: Any, monkeypatch: Any) -> None:
    """The whole pipeline (real segment planner) with the move home refused from the last point:
    the plan is complete, its move home starts at the last point, and the record is in the JSON."""
    import json
    import sys
    from pathlib import Path

    import jsonschema

    sys.path.insert(0, str(Path(__file__).parent))
    from test_rtsp_pipeline import BallChecker, FakeArm, _points, fake_ik

    from ompl_tamp.output import load_schema
    from tasks.rtsp.motion import SegmentPlanner
    from tasks.rtsp.motion_options import MotionOptions
    from tasks.rtsp.pipeline import ClusterRTSP, plan_stages
    from tasks.rtsp.plan import RTSPPlan

    real = SegmentPlanner.plan
    last: list[np.ndarray] = []

    def refusing(self: Any, a: Any, b: Any) -> SegmentResult:
        if last and np.allclose(b, FakeArm.home) and np.allclose(a, last[0]):
            return SegmentResult("failed", np.vstack([a, b]), float("nan"), 0.0, 0.0, False)
        return real(self, a, b)

    pts, nrm = _points(12, 2)
    arm, free = FakeArm(), BallChecker([5.0, 5.0, 5.0], 0.1)
    motion = MotionOptions(time_limit=0.5, first_time_limit=None, shortcut_iterations=0, improve_queries=0)
    opts = ClusterRTSP(seed=1, motion=motion, plan_motion=False)
    last.append(plan_stages(arm, free, pts, nrm, opts, ik=fake_ik).configurations()[-1])
    monkeypatch.setattr(SegmentPlanner, "plan", refusing)
    plan = plan_stages(arm, free, pts, nrm, ClusterRTSP(seed=1, motion=motion), ik=fake_ik)
    assert np.allclose(plan.configurations()[-1], last[0])  # the same tour, motion or not
    assert plan.return_recovery is not None and plan.return_recovery.backtracked == 1
    assert plan.return_recovery.tried == (int(plan.sequence()[-1]), int(plan.sequence()[-2]))
    assert plan.to_result(1.0).status == "success"
    home = plan.return_segment
    assert home is not None and home.verified and np.allclose(home.trajectory.sample([0.0])[0][0], last[0])
    summary = plan.recovery_summary()
    assert summary["failed_moves"] == summary["recovered"] == 1 and summary["home"]["backtracked"] == 1
    path = tmp_path / "plan.json"
    plan.save_json(path)
    jsonschema.validate(json.loads(path.read_text()), load_schema("rtsp_plan.schema.json"))
    assert RTSPPlan.load_json(path).return_recovery == plan.return_recovery
