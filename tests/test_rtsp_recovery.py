"""Posture recovery (tasks.rtsp.recovery) on the synthetic 3-DoF arm: a move whose target lies in
a pocket of free space (a closed shell around it) cannot be planned; the recovery reaches another
posture of the point, or leaves the point unreached and says so, in the serial and the partial
planner alike."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import pytest
from test_rtsp_pipeline import FakeArm

from tasks.rtsp.motion_options import MotionOptions
from tasks.rtsp.partial import PartialOptions, SubTaskPool, plan_partial
from tasks.rtsp.pipeline import ClusterRTSP, plan_task
from tasks.rtsp.recovery import posture_candidates

MOTION = MotionOptions(
    time_limit=0.2,
    first_time_limit=None,
    fallback_time_limit=0.1,
    attempts=1,
    shortcut_iterations=0,
    improve_queries=0,
    retreat_distance=0.0,
)

POCKETS = ((0.9, 0.9, 0.2), (1.5, -0.9, 0.3))
"""Configurations enclosed by a shell of obstacle: the first holds one posture of point 0, the
second every solution of point 1 (see ``_task`` and ``pocket_ik``)."""


class ShellChecker:
    """Collision-free except on spherical shells (radii 0.1-0.2) around given configurations:
    what is inside a shell is free but cannot be reached from outside."""

    dimension = 3

    def __init__(self, centres: Any) -> None:
        self.centres = np.asarray(centres, dtype=float).reshape(-1, 3)

    def is_valid_batch(self, qs: Any) -> np.ndarray:
        q = np.atleast_2d(np.asarray(qs, dtype=float))
        r = np.linalg.norm(q[:, None, :] - self.centres[None], axis=2)
        return ~np.any((r > 0.1) & (r < 0.2), axis=1)

    def is_valid(self, q: Any) -> bool:
        return bool(self.is_valid_batch(q)[0])

    def clearance_batch(self, qs: Any) -> np.ndarray:
        q = np.atleast_2d(np.asarray(qs, dtype=float))
        r = np.linalg.norm(q[:, None, :] - self.centres[None], axis=2)
        return np.min(np.minimum(np.abs(r - 0.1), np.abs(r - 0.2)), axis=1) * np.where(self.is_valid_batch(q), 1, -1)

    def clearance(self, q: Any) -> float:
        return float(self.clearance_batch(q)[0])


def shell_world(centres: tuple[tuple[float, float, float], ...]) -> tuple[Any, Any]:
    """The worker's arm and checker (module level: picklable for spawned workers)."""
    return FakeArm(), ShellChecker(centres)


def _task() -> tuple[np.ndarray, np.ndarray]:
    """Two groups of points; point 0 has a posture in a pocket, point 1 has only pocketed ones."""
    rng = np.random.default_rng(5)
    centres = np.array([[0.5, 0.5, 0.2], [-0.8, 1.0, -0.4]])
    pts = np.vstack([c + rng.normal(0, 0.08, (12, 3)) for c in centres])
    pts[0] = POCKETS[0]
    pts[1] = POCKETS[1]
    return pts, np.tile([0.0, 0.0, 1.0], (pts.shape[0], 1))


def pocket_ik(model: Any, checker: Any, points: np.ndarray, normals: np.ndarray, **_kw: Any) -> list:
    """Two postures per point (itself; shifted by 0.8 rad in joint 2, the 'flange' joint 3 also
    turned by 0.5 rad for a third solution of the same posture); point 1's shifted posture is in
    the second pocket too."""
    out = []
    shifts = np.array([[0.0, 0.0, 0.0], [0.0, 0.8, 0.0], [0.0, 0.8, 0.5]])
    for p in points:
        sols = p + shifts
        if np.allclose(p, POCKETS[1]):
            sols = p + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.05]])  # one posture, in the pocket
        out.append(sols[checker.is_valid_batch(sols)])
    return out


def test_posture_candidates_one_per_posture_nearest_first() -> None:
    sols = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [1.0, 0.0, 2.0], [3.0, 0.0, 0.0]])
    rows, count = posture_candidates(sols, np.zeros(3), np.ones(3), exclude=0, limit=5)
    assert count == 3  # (0, 0, *), (1, 0, *), (3, 0, *)
    assert rows == [2, 4]  # the failed posture left out, one row per other posture, nearest first
    assert posture_candidates(sols, np.zeros(3), np.ones(3), exclude=0, limit=1)[0] == [2]


@pytest.mark.parametrize("method", ["cluster-rtsp", "robotsp"])
def test_failed_moves_recovered_or_reported(method: str) -> None:
    pts, nrm = _task()
    arm, checker = shell_world(POCKETS)
    opts = ClusterRTSP(method=method, seed=2, motion=MOTION, recovery_time_limit=0.1)  # type: ignore[arg-type]
    res = plan_task(arm, checker, pts, nrm, opts, ik=pocket_ik)
    rec = res.extra["posture_recovery"]
    assert res.status == "success", res.message
    # point 1: no posture reachable -> reported unreached, never silently dropped
    assert 1 in rec["unreached"] and 1 in res.unreachable.tolist() and 1 not in res.sequence.tolist()
    assert "left unreached" in res.message
    # every other point visited once, at one of its IK solutions, by verified moves
    sets = pocket_ik(arm, checker, pts, nrm)
    assert sorted(res.sequence.tolist()) == sorted(set(range(pts.shape[0])) - {1})
    for i, q in zip(res.sequence, res.configurations, strict=True):
        assert np.any(np.all(np.isclose(sets[i], q), axis=1))
        assert np.linalg.norm(q - POCKETS[0]) > 0.1 or i != 0  # point 0 reached outside its pocket
    assert all(s.status != "failed" and s.verified for s in res.segments)
    assert len(res.segments) == res.sequence.size + 1
    recovered = [r for r in rec["records"] if r["row"] >= 0]
    if any(r["point"] == 0 for r in rec["records"]):  # the plan chose point 0's pocketed posture
        assert recovered and recovered[0]["point"] == 0 and 0 in rec["rechosen_points"]
    for r in rec["records"]:  # a deferred point's second round may try every posture again
        first = r["tried"] if not r["deferred"] else r["tried"][: -(opts.recovery_postures + 1)]
        assert r["failed_row"] not in first and len(r["tried"]) <= 2 * opts.recovery_postures + 1


def test_without_recovery_the_failed_move_is_kept() -> None:
    pts, nrm = _task()
    arm, checker = shell_world(POCKETS)
    opts = ClusterRTSP(seed=2, motion=MOTION, recovery_postures=0)
    res = plan_task(arm, checker, pts, nrm, opts, ik=pocket_ik)
    assert res.status == "partial" and res.extra["posture_recovery"]["failed_moves"] == 0
    assert 1 in res.sequence.tolist()  # visited on paper, its move failed


def test_partial_planner_recovers_as_the_serial_one() -> None:
    pts, nrm = _task()
    arm, checker = shell_world(POCKETS)
    opts = ClusterRTSP(seed=2, motion=MOTION, recovery_time_limit=0.1)
    serial = plan_task(arm, checker, pts, nrm, opts, ik=pocket_ik)
    with SubTaskPool(functools.partial(shell_world, POCKETS), opts, workers=2) as pool:
        pool.warm()
        run = plan_partial(arm, checker, pts, nrm, opts, pool=pool, ik=pocket_ik, partial=PartialOptions())
    res = run.result
    assert res.status == serial.status == "success"
    assert res.sequence.tolist() == serial.sequence.tolist()
    assert np.array_equal(res.configurations, serial.configurations)
    assert res.unreachable.tolist() == serial.unreachable.tolist()
    a, b = res.extra["posture_recovery"], serial.extra["posture_recovery"]
    assert [(r["point"], r["row"], r["tried"], r["rechosen"]) for r in a["records"]] == [
        (r["point"], r["row"], r["tried"], r["rechosen"]) for r in b["records"]
    ]
    assert run.collisions == 0
