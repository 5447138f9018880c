"""Ruckig shortcutting of timed trajectories (robots.arm.shortcut) and its use by the RTSP motion stage."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from ompl_tamp.errors import InvalidInputError
from robots.arm.shortcut import ShortcutOptions, SplicedTrajectory, shortcut_trajectory
from robots.arm.trajectory import time_parameterize
from tasks.rtsp.motion import MotionOptions, SegmentPlanner, verify_trajectory

sys.path.insert(0, str(Path(__file__).parent))
from test_rtsp_pipeline import BallChecker, FakeArm

V = np.array([1.0, 1.0, 2.0])
A = np.array([2.0, 2.0, 4.0])
J = 10.0 * A
LO, HI = np.full(3, -np.pi), np.full(3, np.pi)


def _corner_trajectory(corners: np.ndarray) -> SplicedTrajectory:
    """Rest-to-rest straight moves through ``corners`` (stops at every corner)."""
    pieces = [time_parameterize(corners[k : k + 2], V, A, scale=1.0) for k in range(len(corners) - 1)]
    return SplicedTrajectory.chain(pieces)


class _Free:
    def is_valid_batch(self, qs: np.ndarray) -> np.ndarray:
        return np.ones(np.atleast_2d(qs).shape[0], dtype=bool)


def test_splice_keeps_the_rest_of_the_trajectory_in_place() -> None:
    base = _corner_trajectory(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]]))
    whole = SplicedTrajectory.of(base)
    assert whole.duration == pytest.approx(base.duration)
    t = np.linspace(0.0, base.duration, 101)
    assert np.allclose(whole.sample(t)[0], base.sample(t)[0])
    t1, t2 = 0.3 * base.duration, 0.6 * base.duration
    q1, q2 = base.sample(np.array([t1, t2]))[0]
    # a stand-in piece that plays the straight line between the two states at rest
    piece = time_parameterize(np.vstack([q1, q2]), V, A, scale=1.0)
    spliced = whole.splice(t1, t2, piece)
    assert spliced.duration == pytest.approx(base.duration - (t2 - t1) + piece.duration)
    before = np.linspace(0.0, t1, 20)
    assert np.allclose(spliced.sample(before)[0], base.sample(before)[0])
    after = np.linspace(t2, base.duration, 20)
    shift = t1 + piece.duration - t2
    assert np.allclose(spliced.sample(after + shift)[0], base.sample(after)[0])
    inside = np.linspace(0.0, piece.duration, 20)
    assert np.allclose(spliced.sample(t1 + inside)[0], piece.sample(inside)[0])
    # splicing again works on the pieces (windows of windows)
    twice = spliced.splice(0.1, 0.2, time_parameterize(spliced.sample(np.array([0.1, 0.2]))[0], V, A, scale=1.0))
    assert len(twice.sources) >= len(spliced.sources)
    assert np.allclose(twice.sample(np.array([twice.duration]))[0], base.sample(np.array([base.duration]))[0])


def test_shortcuts_round_the_corners_within_the_limits() -> None:
    corners = np.array([[-1.0, -1.0, 0.0], [-1.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, -1.0, 0.5]])
    base = _corner_trajectory(corners)
    result = shortcut_trajectory(base, _Free(), LO, HI, V, A, J, ShortcutOptions(iterations=200, time_budget_s=5.0))
    assert result.accepted > 0 and result.duration_s < 0.8 * base.duration
    assert result.original_s == pytest.approx(base.duration)
    traj = result.trajectory
    ends = traj.sample(np.array([0.0, traj.duration]))
    assert np.allclose(ends[0], corners[[0, -1]], atol=1e-9) and np.allclose(ends[1], 0.0, atol=1e-9)
    ok, why = verify_trajectory(traj, _Free(), LO, HI, V, A, period=0.002, tolerance=0.01, resolution=0.02)
    assert ok, why
    # continuous positions and velocities across every splice (finite differences stay bounded)
    t = np.linspace(0.0, traj.duration, 20001)
    q, qd, _ = traj.sample(t)
    assert np.max(np.abs(np.diff(q, axis=0))) <= np.max(V) * (t[1] - t[0]) * 1.01 + 1e-9
    assert np.max(np.abs(np.diff(qd, axis=0))) <= np.max(A) * (t[1] - t[0]) * 1.5 + 1e-6


def test_shortcuts_stay_collision_free_and_never_lengthen() -> None:
    checker = BallChecker([0.0, 0.0, 0.0], 0.6)
    corners = np.array([[-1.0, 0.0, 0.0], [-0.7, 0.7, 0.0], [0.7, 0.7, 0.0], [1.0, 0.0, 0.0]])
    assert np.all(checker.is_valid_batch(np.linspace(corners[1], corners[2], 50)))
    base = _corner_trajectory(corners)
    for seed in range(4):
        result = shortcut_trajectory(
            base, checker, LO, HI, V, A, J, ShortcutOptions(iterations=120, time_budget_s=5.0, seed=seed)
        )
        assert result.duration_s <= base.duration + 1e-12
        q = result.trajectory.sample(np.linspace(0.0, result.duration_s, 4000))[0]
        assert np.all(checker.is_valid_batch(q))
    unchanged = shortcut_trajectory(base, checker, LO, HI, V, A, J, ShortcutOptions(iterations=0))
    assert unchanged.accepted == 0 and unchanged.duration_s == pytest.approx(base.duration)


def test_shortcut_option_and_limit_checks() -> None:
    with pytest.raises(InvalidInputError, match="iterations"):
        ShortcutOptions(iterations=-1)
    with pytest.raises(InvalidInputError, match="time_budget_s"):
        ShortcutOptions(time_budget_s=float("nan"))
    with pytest.raises(InvalidInputError, match="resolution"):
        ShortcutOptions(resolution=0.0)
    base = _corner_trajectory(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    with pytest.raises(InvalidInputError, match="jerk_limits must be 3 positive numbers"):
        shortcut_trajectory(base, _Free(), LO, HI, V, A, np.array([1.0, 0.0, 1.0]))
    with pytest.raises(InvalidInputError, match="shortcut"):
        MotionOptions(shortcut_iterations=-1)


def test_segment_planner_shortcuts_planned_segments() -> None:
    arm = FakeArm()
    checker = BallChecker([0.0, 0.0, 0.0], 0.5)
    qa, qb = np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    short = SegmentPlanner(arm, checker, MotionOptions(time_limit=2.0, improve_queries=0, shortcut_time=2.0))
    # a detour with square corners around the ball, timed by TOPP-RA: the shortcuts round them
    detour = np.array([qa, [-1.0, 0.8, 0.0], [1.0, 0.8, 0.0], qb])
    timed, ok, why, _path = short._time(detour)
    assert ok, why
    traj, waypoints = short._shortcut(timed)
    assert traj is not None and traj.duration < 0.95 * timed.duration
    assert np.allclose(waypoints[0], qa) and np.allclose(waypoints[-1], qb)
    q = traj.sample(np.linspace(0.0, traj.duration, 2000))[0]
    assert np.all(checker.is_valid_batch(q))
    # plan() applies it to every planned segment and reports the shortcut trajectory
    calls: list[float] = []
    original = short._shortcut

    def spy(trajectory: object) -> tuple[object, np.ndarray]:
        calls.append(float(trajectory.duration))  # type: ignore[attr-defined]
        return original(trajectory)

    short._shortcut = spy  # type: ignore[method-assign]
    planned = short.plan(qa, qb)
    assert planned.status == "planned" and planned.verified and len(calls) == 1
    assert planned.duration_s <= calls[0] and planned.duration_s == pytest.approx(planned.trajectory.duration)
    direct = short.plan(np.array([1.0, 1.0, 0.0]), np.array([1.0, 1.2, 0.3]))
    assert direct.status == "direct" and len(calls) == 1  # straight moves are already time-optimal
