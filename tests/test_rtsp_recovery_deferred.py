"""Posture recovery (tasks.rtsp.recovery): a point is reported unreached only when no posture of
it is reached from the arm's configurations - a failure in its neighbourhood takes no candidate
away, and a point that fails from one configuration is tried again after the tour (session 8: on
cell D, 26 points were dropped after one failed move because their postures were skipped).

The moves are answered by a scripted planner (which moves exist is the test's input), so what is
checked is the recovery's rule itself, with the method's real re-planning stages."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from tasks.rtsp.options import ClusterRTSP
from tasks.rtsp.recovery import PostureRecovery, TourContext, plan_tour_motions
from tasks.rtsp.result import SegmentResult


class FreeChecker:
    """Nothing in collision: every straight move is free, so every configuration is 'joined' to
    every remembered unreached target - the case that used to skip all candidates."""

    dimension = 3

    def is_valid_batch(self, qs: Any) -> np.ndarray:
        return np.ones(np.atleast_2d(qs).shape[0], dtype=bool)


@dataclass(frozen=True)
class _Opts:
    resolution: float = 0.05


class ScriptedPlanner:
    """Answers a move ``a -> b`` as ``reachable(a, b)`` says, and records every request."""

    def __init__(self, reachable: Any) -> None:
        self.reachable = reachable
        self.checker = FreeChecker()
        self.options = _Opts()
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []

    def plan(self, a: np.ndarray, b: np.ndarray) -> SegmentResult:
        self.calls.append((np.array(a), np.array(b)))
        ok = bool(self.reachable(np.asarray(a), np.asarray(b)))
        return SegmentResult(
            "planned" if ok else "failed",
            np.vstack([a, b]) if ok else np.zeros((0, 3)),
            1.0 if ok else 0.0,
            0.01,
            0.0,
            ok,
        )


# local point k sits at x = k + 1; posture p of a point has joint 2 = p (joint 3 is the flange)
SETS = tuple(np.array([[k + 1.0, float(p), 0.0] for p in range(2)]) for k in range(4))


def reachable(a: np.ndarray, b: np.ndarray) -> bool:
    """Point 1 (x = 2) is reached only from beyond it (x > 2.5, i.e. from point 2); point 0's
    posture 0 and point 2's posture 0 never (a 'pocket'), their posture 1 from anywhere; point 3
    (x = 4) by no move at all."""
    x, p = b[0], round(float(b[1]))
    if np.isclose(x, 4.0):
        return False
    if np.isclose(x, 2.0):
        return bool(a[0] > 2.5)
    if np.isclose(x, 1.0) or np.isclose(x, 3.0):
        return p == 1
    return True  # home


def _context(method: str) -> TourContext:
    ones = np.ones(3)
    return TourContext(
        np.array([10, 11, 12, 13], dtype=np.intp),
        SETS,
        method,
        -1,
        ones,
        ones,
        ones,
        np.zeros(3),
        ClusterRTSP(method=method, seed=3),  # type: ignore[arg-type]
    )


@pytest.mark.parametrize("method", ["cluster-rtsp", "robotsp"])
def test_point_unreached_only_when_no_posture_is_reached_from_the_arm(method: str) -> None:
    full = ScriptedPlanner(reachable)
    short = ScriptedPlanner(reachable)
    moves = plan_tour_motions(
        full,
        np.zeros(3),
        _context(method),
        np.arange(4, dtype=np.intp),
        np.zeros(4, dtype=np.intp),  # posture 0 everywhere: points 0 and 2 are in their pockets
        postures=4,
        recovery=short,
        home=np.zeros(3),
    )
    # only point 3, that no move reaches, is left out; point 1 is reached from point 2's side
    assert moves.unreached.tolist() == [3]
    assert sorted(moves.order.tolist()) == [0, 1, 2]
    visited = moves.order.tolist()
    assert visited.index(1) > visited.index(2)
    # every accepted move is one the script allows, from where the arm really was
    chain = [np.zeros(3), *moves.configurations, np.zeros(3)]
    assert len(moves.segments) == len(chain) - 1
    for a, b, seg in zip(chain[:-1], chain[1:], moves.segments, strict=True):
        assert seg.verified and reachable(a, b)
        assert np.allclose(seg.waypoints[0], a) and np.allclose(seg.waypoints[-1], b)
    for k, row in zip(moves.order, moves.rows, strict=True):
        assert np.array_equal(moves.configurations[visited.index(int(k))], SETS[int(k)][row])
    recs = {r.point: r for r in moves.recoveries}
    # the pocketed postures of points 0 and 2 were recovered at their other posture although
    # every candidate is 'joined' to a remembered failed target (the free checker)
    assert recs[10].recovered and recs[10].row == 1 and not recs[10].deferred
    assert 12 not in recs or recs[12].recovered  # (the re-plan after point 0 may re-choose it)
    assert moves.rows[visited.index(2)] == 1
    # point 1: tried again after the tour, reached; point 3: tried twice, every posture, reported
    assert recs[11].deferred and recs[11].recovered
    assert recs[13].deferred and not recs[13].recovered and set(recs[13].tried) == {0, 1}
    assert all(PostureRecovery.from_dict(r.to_dict()) == r for r in moves.recoveries)
    # the second round asked from the arm's configuration after the tour, not from where it failed
    last_from = [a for a, b in full.calls + short.calls if np.isclose(b[0], 4.0)]
    assert any(a[0] > 2.5 for a in last_from) and any(a[0] < 2.5 for a in last_from)


def test_without_recovery_nothing_is_deferred() -> None:
    full = ScriptedPlanner(reachable)
    moves = plan_tour_motions(
        full, np.zeros(3), _context("cluster-rtsp"), np.arange(4), np.zeros(4, dtype=np.intp), postures=0
    )
    assert moves.order.tolist() == [0, 1, 2, 3] and not moves.recoveries and moves.unreached.size == 0
    assert [s.status for s in moves.segments] == ["failed", "failed", "failed", "failed"]
