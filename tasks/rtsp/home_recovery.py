"""Recovery of the move home: the posture recovery's rules (:mod:`tasks.rtsp.recovery`) for the last move.

Home is a single configuration, so the recovery's first rule (another posture of the target)
has nothing to choose from; its last rule does: a move that cannot be found from one arm
configuration may be found from another (step 3 of :mod:`tasks.rtsp.recovery`, session 8 on
cell D).  The arm's other configurations are the ones it has passed: when the move home fails,
the arm steps back along its own verified moves, each played in reverse (the same states in the
opposite order; the joint limits are symmetric, so a reversed verified trajectory meets them),
and the move home is tried again from the start of each, most recent first, at most
``postures + 1`` of them (as a deferred point: the first with the full planner, the others with
the recovery planner).  The arm reached every one of those configurations from home, so a way
home always exists; the planner's budget decides whether it is found.

The first success is the move home: the reversed moves and the new one chained into one segment,
checked again as a whole.  The record (:class:`HomeRecovery`) is kept in the plan and its JSON;
without a success the failed move is kept and the plan stays ``partial``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tasks.rtsp.result import SegmentResult

__all__ = ["HomeRecovery", "ReversedTrajectory", "recover_return"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class HomeRecovery:
    """The failed move home and its recovery: ``tried`` the requested-point indices the move home
    was planned from, in order (the first is the last point visited, the failed move; -1: the
    tour's start); ``backtracked`` how many visited moves the arm played in reverse before the
    move home that was found (-1: none found, the move home stays failed);
    ``planning_time_s`` the planning time (the options' clock) of the failed moves (the found
    move's own time is in the segment)."""

    tried: tuple[int, ...]
    backtracked: int
    planning_time_s: float = 0.0

    @property
    def recovered(self) -> bool:
        """A move home was found."""
        return self.backtracked >= 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {"tried": list(self.tried), "backtracked": self.backtracked, "planning_time_s": self.planning_time_s}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HomeRecovery:
        """The record of :meth:`to_dict`."""
        return cls(
            tuple(int(p) for p in data["tried"]), int(data["backtracked"]), float(data.get("planning_time_s", 0.0))
        )


class ReversedTrajectory:
    """A trajectory played backwards: position q(T - t), velocity -q'(T - t), acceleration q''(T - t)."""

    status = "ok"

    def __init__(self, trajectory: Any) -> None:
        self.source = trajectory
        self.duration = float(trajectory.duration)

    def sample(self, t: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        from robots.arm.shortcut import _states

        ts = self.duration - np.clip(np.atleast_1d(np.asarray(t, dtype=np.float64)), 0.0, self.duration)
        q, qd, qdd = _states(self.source, ts)
        return q, -qd, qdd


def _ok(segment: SegmentResult) -> bool:
    return segment.status != "failed" and segment.verified


def recover_return(
    planner: Any,
    recovery: Any,
    moves: tuple[SegmentResult, ...],
    points: Any,
    home: FloatArray,
    failed: SegmentResult,
    postures: int,
) -> tuple[SegmentResult, HomeRecovery]:
    """The move home after ``failed`` (the move from the end of ``moves`` home, not found or not
    verified): ``moves`` the plan's moves in execution order, every one verified and each
    starting where the previous ends, ``points`` the requested-point index each ends at;
    ``planner`` the full segment planner, ``recovery`` the candidates' one (None: ``planner``);
    at most ``postures + 1`` earlier configurations are tried (the module's rule).  Returns the
    move home (``failed`` itself when none was found) and the record."""
    from robots.arm.shortcut import SplicedTrajectory

    home = np.asarray(home, dtype=np.float64)
    cand = planner if recovery is None else recovery
    pts = [int(p) for p in points]
    spent = failed.planning_time_s + failed.parameterisation_time_s
    tried = [pts[-1] if pts else -1]
    back: list[SegmentResult] = []
    for move in reversed(moves):
        if len(tried) > postures + 1:
            break
        if move.status == "failed" or not move.verified or move.trajectory is None:
            break  # the arm cannot step back along a move that was not verified
        back.append(move)
        if move.duration_s <= 0.0:
            continue  # a zero-length move: the same configuration again
        start = np.asarray(move.waypoints[0], dtype=np.float64)
        k = len(moves) - len(back)  # the move before ``move`` ends at points[k - 1]
        tried.append(pts[k - 1] if k >= 1 else -1)
        attempt = (planner if len(tried) == 2 else cand).plan(start, home)
        if not _ok(attempt):
            spent += attempt.planning_time_s + attempt.parameterisation_time_s
            continue
        pieces = [ReversedTrajectory(m.trajectory) for m in back if m.duration_s > 0.0] + [attempt.trajectory]
        chained = SplicedTrajectory.chain(pieces)
        ok, why = planner._verify(chained)
        if not ok:  # cannot happen for verified pieces unless a splice breaks a limit: not taken
            log.warning("move home through %d reversed moves failed the independent check: %s", len(back), why)
            spent += attempt.planning_time_s + attempt.parameterisation_time_s
            continue
        waypoints = np.vstack([np.asarray(m.waypoints, dtype=np.float64)[::-1] for m in back] + [attempt.waypoints])
        segment = SegmentResult(
            "planned",
            waypoints,
            float(chained.duration),
            attempt.planning_time_s,
            attempt.parameterisation_time_s,
            True,
            chained,
        )
        log.info("move home recovered from point %d, %d moves played back", tried[-1], len(back))
        return segment, HomeRecovery(tuple(tried), len(back), spent)
    log.warning("move home: not found from %d arm configurations (points %s)", len(tried), tried)
    return failed, HomeRecovery(tuple(tried), -1, spent)
