"""Execution simulator: advance an arm along a trajectory in simulated time at a fixed period.

Two modes, both reporting the executed configuration stream (:class:`ExecutionLog`):

- :meth:`ExecutionSimulator.run_trajectory` plays a timed (TOPP-RA) trajectory;
- :meth:`ExecutionSimulator.follow_waypoints` drives the Ruckig online generator through a
  list of waypoints, switching to the next target when the current one is within
  ``switch_distance`` (the thesis' RSI behaviour, 3.5: a new target overrides the old one
  mid-motion, velocity stays continuous).  ``targets_at`` lets the caller change the
  waypoint list while moving (a re-planner).

With a checker, every executed configuration is checked (moving obstacles are placed at the
simulated time first through ``checker.set_time`` when the checker has it) and execution
stops at the first collision.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.model import ArmModel
from robots.arm.online import OnlineTrajectoryGenerator
from robots.arm.trajectory import Trajectory
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

__all__ = ["ExecutionLog", "ExecutionSimulator", "control_times", "executed_duration"]

_log = logging.getLogger(__name__)


def control_times(duration: float, period: float) -> FloatArray:
    """The times (s from the motion's start) at which :meth:`ExecutionSimulator.run_trajectory`
    commands a trajectory lasting ``duration``: every ``period`` from 0, the last one clamped to
    the end.  A verification that checks the states at these times checks exactly what the
    simulator executes (:func:`tasks.rtsp.motion.verify_trajectory` does)."""
    if not period > 0:
        raise InvalidInputError(f"control period must be > 0 s, got {period}")
    count = max(1, math.ceil(duration / period - 1e-9)) + 1
    return np.asarray(np.minimum(np.arange(count) * period, duration), dtype=np.float64)


def executed_duration(duration: float, period: float) -> float:
    """The simulated time (s) a trajectory lasting ``duration`` takes when commanded every
    ``period``: whole control periods, the last one holding the final state until the next tick
    (what :meth:`ExecutionSimulator.run_trajectory` and d-Cluster-RTSP's executor spend; 0 for a
    motion of zero length)."""
    if not period > 0:
        raise InvalidInputError(f"control period must be > 0 s, got {period}")
    if not duration > 0:
        return 0.0
    return math.ceil(duration / period - 1e-9) * period


@dataclass(frozen=True, eq=False)
class ExecutionLog:
    """The executed stream: times (T,), positions and velocities (T, dof)."""

    times: FloatArray
    positions: FloatArray
    velocities: FloatArray
    reached: bool
    """True when the motion ended at its final target."""
    collision_time: float | None
    """Simulated time (s) of the first collision, None when none occurred."""


class ExecutionSimulator:
    """Fixed-period execution of trajectories or waypoint lists for one arm."""

    def __init__(self, model: ArmModel, control_period: float = 0.004, checker: Any = None, scale: float = 0.5) -> None:
        if not control_period > 0:
            raise InvalidInputError(f"control_period must be > 0 s, got {control_period}")
        self.model = model
        self.control_period = float(control_period)
        self.checker = checker
        self.scale = scale

    def _collides(self, q: FloatArray, t: float) -> bool:
        if self.checker is None:
            return False
        if hasattr(self.checker, "set_time"):
            self.checker.set_time(t)
        return not bool(self.checker.is_valid(q))

    def run_trajectory(self, trajectory: Trajectory | Any, t_start: float = 0.0) -> ExecutionLog:
        """Sample ``trajectory`` (a TOPP-RA ``Trajectory``, or any object with ``duration`` and
        ``sample(t) -> (q, qd, qdd)``) every control period from 0 to its duration."""
        if not getattr(trajectory, "ok", True):  # spliced Ruckig shortcuts have no status: always executable
            raise InvalidInputError(f"cannot execute a trajectory with status '{trajectory.status}'")
        ts = control_times(trajectory.duration, self.control_period)
        pos, vel, _acc = trajectory.sample(ts)
        for k, q in enumerate(pos):
            if self._collides(q, t_start + ts[k]):
                return ExecutionLog(ts[: k + 1] + t_start, pos[: k + 1], vel[: k + 1], False, float(t_start + ts[k]))
        return ExecutionLog(ts + t_start, pos, vel, True, None)

    def follow_waypoints(
        self,
        start: FloatArray,
        waypoints: Sequence[FloatArray] | FloatArray,
        switch_distance: float = 0.05,
        max_time: float = 60.0,
        targets_at: Callable[[float, FloatArray], FloatArray | None] | None = None,
        t_start: float = 0.0,
    ) -> ExecutionLog:
        """Drive the online generator from ``start`` through ``waypoints`` (K, dof).

        The target switches to the next waypoint when the current state is within
        ``switch_distance`` (rad, max-norm) of it; the last one is reached at rest.
        ``targets_at(t, q)`` may return a new waypoint list at any step (or None to keep it).
        """
        W = np.atleast_2d(np.asarray(waypoints, dtype=np.float64))
        if W.shape[0] == 0 or W.shape[1] != self.model.dof:
            raise InvalidInputError(f"waypoints must have shape (K, {self.model.dof}), got {W.shape}")
        gen = OnlineTrajectoryGenerator(self.model, self.control_period, self.scale)
        gen.reset(start)
        index = 0
        gen.set_target(W[0])
        times, positions, velocities = [t_start], [self.model.check_q(start)], [np.zeros(self.model.dof)]
        t = t_start
        steps = math.ceil(max_time / self.control_period)
        for _ in range(steps):
            if targets_at is not None:
                new = targets_at(t, gen.state.position)
                if new is not None:
                    W = np.atleast_2d(np.asarray(new, dtype=np.float64))
                    index = 0
                    gen.set_target(W[0])
            state = gen.step()
            t += self.control_period
            times.append(t)
            positions.append(state.position)
            velocities.append(state.velocity)
            if self._collides(state.position, t):
                return ExecutionLog(np.array(times), np.array(positions), np.array(velocities), False, t)
            last = index == W.shape[0] - 1
            if last and gen.finished:
                return ExecutionLog(np.array(times), np.array(positions), np.array(velocities), True, None)
            if not last and np.max(np.abs(state.position - W[index])) < switch_distance:
                index += 1
                gen.set_target(W[index])
        _log.info("follow_waypoints: max_time %.1f s reached", max_time)
        return ExecutionLog(np.array(times), np.array(positions), np.array(velocities), False, None)
