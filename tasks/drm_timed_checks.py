"""The timed collision checks of the dynamic pick-and-place (:mod:`tasks.drm_pick_place`).

A path is checked by rolling the executor's own generator out along it
(:meth:`robots.arm.online.OnlineTrajectoryGenerator.rollout`) and checking every predicted
state against the box where it will be at that time (constant velocity, grown by
``time_margin`` plus ``turn_allowance`` x its travel at its speed bound, and, delay-aware, the
``box_acceleration`` term); a new path starts from the state the old commanded motion reaches
when the computation ends (:meth:`robots.arm.online.OnlineTrajectoryGenerator.predict`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from robots.arm.collision import ArmCollisionChecker
from robots.arm.moving_obstacle import predicted_box
from robots.arm.online import MotionState, OnlineTrajectoryGenerator
from robots.world import Box, Obstacle
from tasks.drm_box_checks import BoxCheckers
from tasks.drm_pick_place_options import PickPlaceOptions

FloatArray = NDArray[np.float64]

__all__ = ["TimedBoxChecks"]


class TimedBoxChecks:
    """Timed checks of paths against the sensed box's predicted motion, for one run.

    ``fastest`` (per axis, m/s) is the largest speed bound sensed so far (the run raises it at
    every sensing); the predicted states of the old motion are cached per camera cycle
    (:meth:`new_cycle` forgets them)."""

    def __init__(
        self,
        options: PickPlaceOptions,
        gen: OnlineTrajectoryGenerator,
        checkers: BoxCheckers,
        box: Obstacle,
        half: FloatArray,
    ) -> None:
        self.options, self.gen, self.checkers, self.box = options, gen, checkers, box
        self.half = np.asarray(half, dtype=np.float64)
        self.fastest = np.zeros(3)
        self._prediction: dict[int, MotionState] = {}  # lead (control periods) -> state, this camera cycle

    def new_cycle(self) -> None:
        """A new camera cycle: the arm has moved on, forget the predicted states."""
        self._prediction.clear()

    def pose_at_centre(self, centre: FloatArray) -> FloatArray:
        """The box's pose with its centre moved to ``centre`` (3,)."""
        box = self.box
        pose = np.array(box.pose, dtype=np.float64)
        pose[:3, 3] = centre
        return pose

    def swept_checker(
        self, centre: FloatArray, velocity: FloatArray, bound: FloatArray, t0: float, t1: float
    ) -> ArmCollisionChecker:
        """A checker (cell, self-collision) against the volume the box sweeps from t0 to t1 (s from
        now) at its measured velocity, grown by ``time_margin`` and ``danger_allowance`` x the
        travel at its speed bound ``bound`` (3,)."""
        opts, box, half, checkers = self.options, self.box, self.half, self.checkers
        margin = opts.time_margin + opts.danger_allowance * bound * t1
        swept = predicted_box(box.name, half, centre + velocity * t0, velocity, t1 - t0, margin)
        assert isinstance(swept.shape, Box)
        return checkers.get(np.asarray(swept.shape.half_extents), swept.pose, full=True)[0]

    def first_hit(
        self,
        points: FloatArray,
        centre: FloatArray,
        velocity: FloatArray,
        bound: FloatArray,
        lead: int | None = None,
        hits: list[float] | None = None,
    ) -> float:
        """When (s after the path starts) following ``points`` (its first row: where it starts)
        first touches the box along its predicted motion; inf when it stays clear for
        ``check_horizon`` s.  The executor's own generator is rolled out
        (:meth:`OnlineTrajectoryGenerator.rollout`; a single point: the arm stays there) and each
        predicted state checked against the box where it will be then, grown by ``time_margin``,
        ``turn_allowance`` x its travel at the speed bound ``bound`` (3,) and the
        ``box_acceleration`` term.  ``lead`` (control periods): the path starts then, from the
        state the old motion reaches (:meth:`OnlineTrajectoryGenerator.predict`), and the box
        has moved on by then; None: the path starts now and the box is shifted by
        ``reaction_allowance`` (the path being executed, and the session-7 checks).  ``hits``,
        when given, collects every hit time (not only the first)."""
        opts, box, half, checkers, gen, fastest = (
            self.options,
            self.box,
            self.half,
            self.checkers,
            self.gen,
            self.fastest,
        )
        start = None if lead is None else self.predicted_state(lead)
        offset = opts.reaction_allowance if lead is None else lead * opts.control_period
        grow_offset = max(offset, opts.reaction_allowance) if opts.delay_aware else offset
        if len(points) > 1:
            ts, qs = gen.rollout(points[1:], opts.switch_distance, opts.check_horizon, opts.rollout_period, start)
            ts, qs = ts[1:], qs[1:]  # the starting state is what it is (the old motion's)
            if ts.size and ts[-1] < opts.check_horizon:  # at rest at the end for the rest of the horizon
                tail = np.arange(ts[-1] + opts.rollout_period, opts.check_horizon + 1e-9, opts.rollout_period)
                ts, qs = np.concatenate([ts, tail]), np.vstack([qs, np.repeat(qs[-1:], tail.size, axis=0)])
        else:
            steps = math.ceil(opts.check_horizon / opts.rollout_period)
            ts = np.arange(1, steps + 1, dtype=np.float64) * opts.rollout_period
            qs = np.repeat(points[:1], ts.size, axis=0)
        checker, held = checkers.get(half + opts.time_margin, box.pose, full=True)
        first = math.inf
        for tau, q in zip(ts, qs, strict=True):
            growth = opts.time_margin + opts.turn_allowance * bound * (tau + grow_offset)
            if opts.delay_aware:
                # a box slower now than it has been may speed up again, at most at
                # ``box_acceleration``, to the fastest speed it has shown
                ahead = tau + offset
                growth = growth + np.minimum(0.5 * opts.box_acceleration * ahead**2, (fastest - bound) * ahead)
            if np.any(half + growth > held + 1e-9):
                checker, held = checkers.get(half + growth, box.pose, full=True)
            checker.set_obstacle_pose(box.name, self.pose_at_centre(centre + velocity * (tau + offset)))
            if not checker.is_valid(q):
                first = min(first, float(tau))
                if hits is None:
                    return first
                hits.append(float(tau))
        return first

    def timed_clear(
        self, points: FloatArray, centre: FloatArray, velocity: FloatArray, bound: FloatArray, lead: int | None = None
    ) -> bool:
        """Whether :meth:`first_hit` finds ``points`` clear for the check horizon."""
        return math.isinf(self.first_hit(points, centre, velocity, bound, lead))

    def predicted_state(self, lead: int) -> MotionState:
        """The state the arm reaches in ``lead`` control periods on its old commanded motion (it
        keeps its current target until a pending path starts; cached per camera cycle)."""
        if lead not in self._prediction:
            self._prediction[lead] = self.gen.predict(lead)
        return self._prediction[lead]
