"""Guarded execution of d-Cluster-RTSP's motions in simulated time (thesis 7.3.2, Fig. 7.2).

The world and sensing (the obstacle's true pose, its sensed pose and velocity, the truth check
of every executed state) and the execution primitives: hold, follow a planned segment with a
re-validation at every sensing, stop along the path, escape (:mod:`tasks.rtsp.dynamic_guard`).
A mixin of :class:`tasks.rtsp.dynamic.DynamicRTSP`, which owns the state.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Generator
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from robots.clocks import clock_function
from tasks.rtsp.dynamic_guard import BrakedMotion, Motion, TimedMotion, brake_time
from tasks.rtsp.dynamic_result import DynamicEvent
from tasks.rtsp.dynamic_state import ExecutorState

__all__ = ["GuardedExecution", "HaltedError"]

log = logging.getLogger("tasks.rtsp.dynamic")

FloatArray = NDArray[np.float64]
Steps = Generator[None, None, Any]


class HaltedError(Exception):
    """Internal: the current motion stopped before its end (blocked or escaped)."""


class GuardedExecution(ExecutorState):
    """World, sensing and execution primitives of the executor."""

    if TYPE_CHECKING:  # methods of the other mixin (tasks.rtsp.dynamic.DynamicRTSP)

        def _validate_subtask(self) -> None: ...

    # ------------------------------------------------------------------ world and sensing
    def _reach_radius(self) -> float:
        """A bound (m) on how far from the base any part of the arm gets (joint origins over
        random configurations, plus 0.3 m for link and tool thickness)."""
        rng = np.random.default_rng(0)
        lo, hi = np.maximum(self.model.lower, -math.pi), np.minimum(self.model.upper, math.pi)
        q = rng.uniform(lo, hi, size=(300, self.model.dof))
        tips = np.asarray(self.model.fk_batch(q))[:, :3, 3]
        base = np.asarray(self.model.fk(self.model.home))[:3, 3] * 0.0
        return float(np.linalg.norm(tips - base, axis=1).max()) + 0.3

    def _true_pose(self, t: float) -> FloatArray:
        if self._override is not None:
            return self._override
        ob = self.scenario.obstacle
        if ob.trajectory is None:
            return np.array(ob.pose, dtype=np.float64)
        if self._traj_arrays is None:  # Trajectory.offset_at rebuilds its arrays on every call
            raw = np.asarray(ob.trajectory.offsets, dtype=np.float64)
            offsets = np.zeros((raw.shape[0], 3))
            offsets[:, : raw.shape[1]] = raw
            self._traj_arrays = (np.asarray(ob.trajectory.times, dtype=np.float64), offsets)
        times, offsets = self._traj_arrays
        if ob.trajectory.loop and times[-1] > 0:
            t = math.fmod(t, float(times[-1]))
        pose = np.array(ob.pose, dtype=np.float64)
        pose[:3, 3] += [np.interp(t, times, offsets[:, k]) for k in range(3)]
        return pose

    def _far(self) -> bool:
        """True when the sensed obstacle (grown by the planning margin) cannot touch the arm."""
        reach = float(np.linalg.norm(self._sensed[:3, 3]))
        return reach - self._obstacle_radius - self.margin > self._arm_radius

    def _sense(self, t: float) -> None:
        previous, previous_t = self._sensed, self._sensed_t
        self._sensed = self._true_pose(t)
        self._sensed_t = t
        velocity = np.zeros(3)
        if t > previous_t:  # finite difference of two sensed poses, clipped to the speed bound
            velocity = (self._sensed[:3, 3] - previous[:3, 3]) / (t - previous_t)
            norm = float(np.linalg.norm(velocity))
            if norm > self.scenario.speed:
                velocity *= self.scenario.speed / norm
        name = f"{self.scenario.obstacle.name}:sensed"
        self.plan_checker.set_obstacle_pose(name, self._sensed)
        self.guard.set_sensed(self._sensed, velocity)
        self._next_sense = t + self.scenario.sensing_period_s

    def _advance(self, q: FloatArray, qd: FloatArray, activity: str) -> None:
        """One control period to state (q, qd), checked against the TRUE obstacle pose; the period
        is booked to ``activity`` (:data:`~tasks.rtsp.dynamic_result.ACTIVITIES`)."""
        self.t += self.options.control_period_s
        self._activity[activity] += self.options.control_period_s
        self.q, self.qd = np.asarray(q, dtype=np.float64), np.asarray(qd, dtype=np.float64)
        pose = self._true_pose(self.t)
        self.truth_checker.set_obstacle_pose(self.scenario.obstacle.name, pose)
        if not self.truth_checker.is_valid(self.q):
            self._collisions.append(self.t)
            log.warning("collision at t = %.3f s", self.t)
        if self.t >= self._next_trace:
            self._trace.append((self.t, self.q.copy(), pose[:3, 3].copy(), self.qd.copy()))
            self._next_trace = self.t + self.options.trace_period_s
            if not self._history or len(self._trace) % 10 == 0:
                self._history = [*self._history[-5:], self.q.copy()]

    def _event(self, kind: str, duration: float, points: list[int] | tuple[int, ...] = (), detail: str = "") -> None:
        self.events.append(DynamicEvent(kind, self.t, float(duration), tuple(int(p) for p in points), detail))

    # ------------------------------------------------------------------ execution primitives
    def _due(self) -> bool:
        return self.t + 1e-12 >= self._next_sense

    def _hold(self, duration: float, activity: str = "hold") -> Steps:
        """Stand still for ``duration`` s, escaping when threatened; booked to ``activity``
        (``hold``: waiting for a blocked point; ``idle`` / ``replan_wait``: a plan / a re-plan
        being computed, both counted in ``idle_time_s``)."""
        end = self.t + duration
        waiting = activity in ("idle", "replan_wait")
        while self.t < end - 1e-12:
            self._advance(self.q, np.zeros_like(self.q), activity)
            if waiting:
                self._idle += self.options.control_period_s
            yield
            if self._due():
                self._sense(self.t)
                if not self._far() and self._still_threatened():
                    yield from self._escape()

    def _still_threatened(self) -> bool:
        lead = self.scenario.sensing_period_s + self.options.hold_lead_s
        offsets = np.linspace(0.0, lead, 4)
        return float(self.guard.predicted_slack(np.tile(self.q, (4, 1)), offsets).min()) <= 0

    def _wait_for(self, seconds: float, replan: bool = False) -> Steps:
        """Hold for a computation's measured time (``planning_delay``, ``clock``): a sub-task's
        plan (``idle``) or, with ``replan``, a re-plan before a new motion (``replan_wait``: the
        arm stands still because the obstacle changed its plan, execution time it costs)."""
        if self.options.planning_delay == "measured" and seconds > 0:
            yield from self._hold(seconds, "replan_wait" if replan else "idle")

    def _clock(self) -> float:
        """The clock computations are timed by (``DynamicOptions.clock``): wall or process CPU (s)."""
        return clock_function(self.options.clock)()

    def _escape(self) -> Steps:
        """Move away from the obstacle (:meth:`EscapePlanner.plan`).  At every sensing on the way
        the rest of the move is re-tested; when it fails, a new search from the state now replaces
        it only when it scores better (hysteresis: switching targets every period leaves the arm
        jittering in place), at most 20 times, then the arm stops along the move's path."""
        res = self.guard.plan(self.q, self.qd, self.plan.home, self._history, self._stored)
        if not res.safe:
            self._event("escape_failed", res.time_s, (), f"best slack {res.slack:.3f} m of {res.candidates}")
        if res.motion is None:
            if float(np.max(np.abs(self.qd))) > 1e-9:  # at least stop
                yield from self._play(BrakedMotion(_Frozen(self.q, self.qd), 0.0, brake_time(self.qd, self.amax)))
            return
        if res.safe:
            self._event("escape", res.time_s, (), f"slack {res.slack:.3f} m, {res.candidates} tried")
        motion = res.motion
        tau = 0.0
        searches = 0
        while tau < motion.duration - 1e-12:
            tau = min(tau + self.options.control_period_s, motion.duration)
            q, qd = motion.sample(tau)
            self._advance(q, qd, "escape")
            yield
            if not self._due():
                continue
            self._sense(self.t)
            current = self.guard.score(motion, tau)
            if current[0] == math.inf:
                continue
            if searches >= 20:  # never run on blindly: stop along the escape's path
                yield from self._play(BrakedMotion(motion, tau, brake_time(self.qd, self.amax)))
                return
            searches += 1  # the obstacle turned: search again from the state now
            res = self.guard.plan(self.q, self.qd, self.plan.home, self._history, self._stored)
            new = (res.clear_for_s, res.slack)
            keep = new[0] < current[0] + 0.02 or (new[0] <= current[0] + 0.02 and new[1] <= current[1])
            if res.motion is None or (not res.safe and keep and new[1] <= current[1] + self.options.escape_switch_m):
                self._event("escape_failed", res.time_s, (), f"kept the move: clear {current[0]:.2f} s")
                continue
            self._event("escape" if res.safe else "escape_failed", res.time_s, (), f"new move: slack {res.slack:.3f} m")
            motion, tau = res.motion, 0.0
        self.qd = np.zeros_like(self.q)

    def _play(self, motion: Motion) -> Steps:
        """Play a motion with no checks beyond the truth check (a stop along a checked path)."""
        tau = 0.0
        while tau < motion.duration - 1e-12:
            tau = min(tau + self.options.control_period_s, motion.duration)
            q, qd = motion.sample(tau)
            self._advance(q, qd, "stop")
            yield
        self.qd = np.zeros_like(self.q)

    def _commit_ok(self, motion: TimedMotion, tau: float) -> tuple[bool, bool]:
        """(continue one more period is safe, stopping now is safe) by the predicted-slack test."""
        period = self.scenario.sensing_period_s
        ahead = min(tau + period, motion.duration)
        _q_ahead, qd_ahead = motion.sample(ahead)
        t_stop = brake_time(qd_ahead, self.amax)
        end = min(ahead + t_stop / 2, motion.duration)
        times = np.linspace(tau, end, max(2, math.ceil((end - tau) / 0.02) + 1))
        go = self.guard.motion_slack(motion, times, times - tau + period + t_stop / 2, predicted=True) > 0
        if go:
            return True, True
        t_now = brake_time(self.qd, self.amax)
        end_now = min(tau + t_now / 2, motion.duration)
        times = np.linspace(tau, end_now, max(2, math.ceil((end_now - tau) / 0.02) + 1))
        stop = self.guard.motion_slack(motion, times, times - tau + t_now / 2, predicted=True) > 0
        return False, stop

    def _checked_rest(self, motion: TimedMotion, tau: float, step: float = 0.05) -> FloatArray:
        """The times of ``motion`` from ``tau`` on tested against the grown sensed obstacle: the
        whole rest, or with ``halt_lead_s`` only the part the arm reaches within one sensing
        period plus its stopping time plus that lead (the obstacle moves on meanwhile; a part
        blocked farther ahead is tested again at the next sensings)."""
        times = np.arange(tau, motion.duration, step)
        lead = self.options.halt_lead_s
        if lead is None:
            return times
        horizon = tau + self.scenario.sensing_period_s + brake_time(self.qd, self.amax) + lead
        return times[times <= horizon]

    def _follow(self, motion: TimedMotion, target: FloatArray) -> Steps:
        """Execute a planned segment, re-validating it every sensing; raises :class:`HaltedError`
        (after stopping or escaping) when it stops before its end.  The periods along it are
        booked to ``motion_<origin>`` (planned ahead or re-planned), moved to ``halted`` when it
        stops before its end."""
        tau = 0.0
        activity = f"motion_{motion.origin}"
        followed = 0.0
        while tau < motion.duration - 1e-12:
            tau = min(tau + self.options.control_period_s, motion.duration)
            q, qd = motion.sample(tau)
            self._advance(q, qd, activity)
            followed += self.options.control_period_s
            yield
            if not self._due() or tau >= motion.duration:
                continue
            self._sense(self.t)
            self._validate_subtask()
            if self._far():
                continue
            go, stop = self._commit_ok(motion, tau)
            rest = self._checked_rest(motion, tau)
            blocked = not self.plan_checker.is_valid(target) or not bool(
                np.all(self.plan_checker.is_valid_batch(motion.positions(rest)))
            )
            if go and not blocked:
                continue
            self._activity[activity] -= followed
            self._activity["halted"] += followed
            if stop:
                self._event("halt", 0.0, (), "target blocked" if blocked else "obstacle approaching")
                yield from self._play(BrakedMotion(motion, tau, brake_time(self.qd, self.amax)))
            else:
                yield from self._escape()
            raise HaltedError
        self.qd = np.zeros_like(self.q)


class _Frozen:
    """A motion that stays at (q, qd) extrapolated linearly (for a stop when no path is at hand)."""

    def __init__(self, q: FloatArray, qd: FloatArray) -> None:
        self.q, self.qd = q.copy(), qd.copy()
        self.duration = 1e9

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        return self.q + self.qd * t, self.qd.copy()
