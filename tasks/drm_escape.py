"""The escape search of the dynamic pick-and-place (:mod:`tasks.drm_pick_place`).

When the goal is out of reach and the box is coming, the arm escapes: a straight move (home,
tool lifts, the nearest roadmap nodes outside the volume the box sweeps, seeded local moves;
ranked by room from the box's predicted position) whose rollout stays clear of the predicted
box, and at rest there, for ``check_horizon``; failing that, the move hit last, when later than
staying put (when every move is hit at once: the one that leaves the predicted volume soonest).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.collision import ArmCollisionChecker
from robots.arm.moving_obstacle import predicted_box
from tasks.drm_timed_checks import TimedBoxChecks

FloatArray = NDArray[np.float64]

__all__ = ["EscapeSearch", "tool_lifts"]

_log = logging.getLogger(__name__)


def tool_lifts(arm: Any, q: FloatArray, centre: FloatArray, heights: tuple[float, ...]) -> FloatArray:
    """Configurations with the tool raised by each of ``heights`` (m; straight up, and up while moving
    away from the box in the table plane): three damped least-squares steps on the TCP position."""
    if not heights:
        return np.zeros((0, q.size))
    tcp = arm.fk(q)[:3, 3]
    away = tcp[:2] - centre[:2]
    away = away / max(float(np.linalg.norm(away)), 1e-9)
    targets = [tcp + np.array([0.0, 0.0, h]) for h in heights]
    targets += [tcp + np.array([0.12 * away[0], 0.12 * away[1], h]) for h in (0.0, *heights)]
    goal = np.asarray(targets)
    Q = np.repeat(q[None], len(goal), axis=0)
    for _ in range(3):
        poses, jac = arm.jacobian_batch(Q)
        err = goal - poses[:, :3, 3]
        Jv = jac[:, :3, :]
        JJ = Jv @ Jv.transpose(0, 2, 1) + 1e-3 * np.eye(3)
        Q = np.clip(Q + (Jv.transpose(0, 2, 1) @ np.linalg.solve(JJ, err[:, :, None]))[:, :, 0], arm.lower, arm.upper)
    return np.asarray(Q, dtype=np.float64)


class EscapeSearch:
    """The escape search of one run: candidates from ``roadmap`` (its nodes and voxel index),
    ``home`` and seeded local moves (``rng``, owned by the run), checked by ``checks`` and, where
    the box is now, by ``sensed_full`` (the cell and the grown box)."""

    def __init__(
        self,
        checks: TimedBoxChecks,
        arm: Any,
        roadmap: Any,
        home: FloatArray,
        sensed_full: ArmCollisionChecker,
        rng: np.random.Generator,
    ) -> None:
        self.checks, self.options, self.arm, self.roadmap = checks, checks.options, arm, roadmap
        self.nodes = np.asarray(roadmap.nodes, dtype=np.float64)
        self.home = np.asarray(home, dtype=np.float64)
        self.sensed_full, self.rng = sensed_full, rng
        self.cut = False
        """Whether the last search stopped at its deadline before its last candidate."""

    def __call__(
        self,
        q: FloatArray,
        centre: FloatArray,
        velocity: FloatArray,
        bound: FloatArray,
        in_danger: bool,
        lead: int | None = None,
        time_left: Callable[[], float] | None = None,
    ) -> tuple[FloatArray, bool] | None:
        """A configuration reached by a straight move that stays clear of the box along its
        predicted motion, and stays clear at rest there, for ``check_horizon`` s; candidates:
        home, tool lifts (:func:`tool_lifts`), the nearest roadmap nodes outside the volume the box
        sweeps over ``horizon`` s and seeded local moves; with whether it is clear (False: the
        ranking rules' choice, hit later than staying put).  None when no move is hit later than
        staying put.  ``q``: where the move starts, ``lead`` control periods from now
        (:meth:`TimedBoxChecks.first_hit`)."""
        opts, arm, box, half, checks = self.options, self.arm, self.checks.box, self.checks.half, self.checks
        nodes, rng, first_hit = self.nodes, self.rng, checks.first_hit
        margin = opts.time_margin + opts.turn_allowance * bound * opts.horizon
        swept = predicted_box(box.name, half, centre, velocity, opts.horizon, margin)
        off = np.zeros(len(nodes), dtype=bool)
        off[self.roadmap.blocked([swept])[0]] = True  # nodes the swept volume's voxels touch
        ids = np.flatnonzero(~off)
        near = ids[np.argsort(np.linalg.norm(nodes[ids] - q, axis=1))][: 4 * opts.escape_candidates]
        # candidates: home, the nearest free roadmap nodes and seeded local moves (a lift off
        # the table is seldom a roadmap node); kept where the tool gets farther from the box,
        # nearest first
        local = np.clip(q + rng.uniform(-1.0, 1.0, (4 * opts.escape_candidates, q.size)), arm.lower, arm.upper)
        pool = np.vstack([self.home[None], tool_lifts(arm, q, centre, opts.escape_lift), nodes[near], local])
        pool = pool[self.sensed_full.is_valid_batch(pool)]  # clear of the box (grown) where it is now
        # most promising first: the joint chain far from where the box will be, a short move
        ahead = centre + velocity * opts.check_horizon
        chain = arm.joint_frames_batch(pool)[:, :, :3, 3]  # (C, joints + tool, 3)
        room = np.min(np.linalg.norm(chain - ahead, axis=2), axis=1)
        score = room - opts.escape_move_cost * np.max(np.abs(pool - q), axis=1)
        pool = pool[np.argsort(-score)][: opts.escape_candidates]
        # in danger (inside the volume the box may sweep, any turn included), staying put is no
        # option even when the constant-velocity check finds it clear (measured: a UR5 that stayed
        # was hit when the box turned), and a clear move should end outside that volume
        outside = (
            checks.swept_checker(centre, velocity, bound, 0.0, opts.horizon).is_valid_batch(pool)
            if in_danger and len(pool)
            else np.ones(len(pool), dtype=bool)
        )
        # a move clear over the check horizon; else the one that is hit last, when that is later
        # than the box reaches the arm where it stands (the next camera cycle tries again)
        best, best_hit = None, 0.0 if in_danger else first_hit(q[None], centre, velocity, bound, lead)
        clear_inside: FloatArray | None = None
        # when every move is hit at the first predicted state, the first hit ranks nothing (the
        # first of the pool won: a KR6 whose tool was already inside the box's predicted volume
        # took such moves for 0.4 s and was hit, seeds 20 and 35, session 7b); then the move that
        # leaves the predicted volume soonest (its last hit earliest, then the fewest hit states)
        leave, leave_key = None, (math.inf, math.inf)
        self.cut = False
        for tried, (target, leaves) in enumerate(zip(pool, outside, strict=True)):
            if tried and time_left is not None and time_left() <= 0.0:
                # the deadline (the start these checks assumed): the best move checked so far
                self.cut = True
                break
            hit_at: list[float] = []
            hit = first_hit(np.vstack([q, target]), centre, velocity, bound, lead, hit_at if opts.delay_aware else None)
            if math.isinf(hit) and leaves:
                return np.asarray(target, dtype=np.float64), True
            if math.isinf(hit):
                clear_inside = target if clear_inside is None else clear_inside
                continue
            if hit > best_hit + 1e-9:
                best, best_hit = target, hit
            if hit_at and (hit_at[-1], len(hit_at)) < leave_key:
                leave, leave_key = target, (hit_at[-1], float(len(hit_at)))
        if clear_inside is not None:
            return np.asarray(clear_inside, dtype=np.float64), True
        immediate = opts.delay_aware and best is not None and best_hit <= opts.rollout_period + 1e-9
        _log.debug(
            "no clear escape at %s (%d moves tried); the latest hit %.3f s%s",
            q.tolist(),
            len(pool),
            best_hit,
            f", leaving after {leave_key[0]:.3f} s ({leave_key[1]:.0f} states hit)" if immediate else "",
        )
        if immediate and leave is not None:
            return np.asarray(leave, dtype=np.float64), False
        return None if best is None else (np.asarray(best, dtype=np.float64), False)
