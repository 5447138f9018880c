"""Online trajectory generation with Ruckig: jerk-limited motion from any state to a new target.

Thesis 3.5 (robot control): the controller must accept a new target while moving and switch
to it from the current position, velocity and acceleration without a jump (the RSI-based
approach of the ITRA toolbox, built on Kroeger's online trajectory generation).  Ruckig
(Berscheid and Kroeger, "Jerk-limited real-time trajectory generation with arbitrary target
states", RSS 2021) computes exactly that, time-optimally, within velocity, acceleration and
jerk limits.  Intermediate waypoints need Ruckig Pro, so motions are point-to-point: a path
is followed by switching targets (see :mod:`robots.arm.executor`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robots.arm.model import ArmModel
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

__all__ = ["MotionState", "OnlineTrajectoryGenerator", "point_to_point"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MotionState:
    """Joint position (rad), velocity (rad/s) and acceleration (rad/s^2), each (dof,)."""

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray


class OnlineTrajectoryGenerator:
    """A Ruckig generator stepping at a fixed control period; the target can change any time."""

    def __init__(self, model: ArmModel, control_period: float = 0.004, scale: float = 0.5) -> None:
        from ruckig import InputParameter, OutputParameter, Ruckig

        if not control_period > 0:
            raise InvalidInputError(f"control_period must be > 0 s, got {control_period}")
        if not (0 < scale <= 1):
            raise InvalidInputError(f"scale must be in (0, 1], got {scale}")
        self.model = model
        self.control_period = float(control_period)
        self.scale = float(scale)
        self._otg = Ruckig(model.dof, self.control_period)
        self._inp = InputParameter(model.dof)
        self._out = OutputParameter(model.dof)
        self._inp.max_velocity = list(model.velocity_limits * scale)
        self._inp.max_acceleration = list(model.acceleration_limits * scale)
        self._inp.max_jerk = list(model.jerk_limits * scale)
        self.reset(model.home)
        self._finished = True
        self._replan = True  # no trajectory yet

    def reset(self, position: object, velocity: object | None = None, acceleration: object | None = None) -> None:
        """Set the current state (velocity and acceleration default to zero); target = position."""
        q = self.model.check_q(position)
        zeros = np.zeros(self.model.dof)
        v = zeros if velocity is None else self.model.check_q(velocity)
        a = zeros if acceleration is None else self.model.check_q(acceleration)
        self._inp.current_position, self._inp.current_velocity, self._inp.current_acceleration = (
            list(q),
            list(v),
            list(a),
        )
        self.set_target(q)

    def set_target(self, position: object, velocity: object | None = None) -> None:
        """A new target position (and velocity, default 0), taken from the current state on."""
        q = self.model.check_q(position)
        if np.any(q < self.model.lower - 1e-9) or np.any(q > self.model.upper + 1e-9):
            raise InvalidInputError(f"target {q} is outside the joint limits of {self.model.name}")
        v = np.zeros(self.model.dof) if velocity is None else self.model.check_q(velocity)
        self._inp.target_position = list(q)
        self._inp.target_velocity = list(v)
        self._inp.target_acceleration = [0.0] * self.model.dof
        self._finished = False
        self._replan = True  # Ruckig computes a new trajectory at the next update

    @property
    def state(self) -> MotionState:
        """The current state."""
        return MotionState(
            np.array(self._inp.current_position, dtype=np.float64),
            np.array(self._inp.current_velocity, dtype=np.float64),
            np.array(self._inp.current_acceleration, dtype=np.float64),
        )

    @property
    def finished(self) -> bool:
        """True once the current target is reached."""
        return self._finished

    @property
    def target(self) -> FloatArray:
        """The current target position (rad)."""
        return np.array(self._inp.target_position, dtype=np.float64)

    def _copy_from(self, state: MotionState, period: float) -> OnlineTrajectoryGenerator:
        gen = OnlineTrajectoryGenerator(self.model, period, self.scale)
        # round-off residues of a finished motion (1e-16 rad/s) make Ruckig fail its own check
        velocity = np.where(np.abs(state.velocity) < 1e-9, 0.0, state.velocity)
        acceleration = np.where(np.abs(state.acceleration) < 1e-7, 0.0, state.acceleration)
        gen.reset(state.position, velocity, acceleration)
        return gen

    def predict(self, steps: int) -> MotionState:
        """The state after ``steps`` control periods towards the current target (no target
        switch in between), as :meth:`step` would reach it; the generator itself is not advanced.
        A re-planner uses it for where the arm will be when a new path computed now starts."""
        if steps < 0:
            raise InvalidInputError(f"steps must be >= 0, got {steps}")
        now = self.state
        if steps == 0 or self._finished:
            return now
        if not self._replan:
            # the trajectory Ruckig follows (a new one from a mid-motion state is time-optimal
            # too, but may differ by millimetres: measured 3 mrad on a UR5, session 8b)
            trajectory = self._out.trajectory
            at = min(self._out.time + steps * self.control_period, trajectory.duration)
            position, velocity, acceleration = trajectory.at_time(at)
            return MotionState(
                np.array(position, dtype=np.float64),
                np.array(velocity, dtype=np.float64),
                np.array(acceleration, dtype=np.float64),
            )
        gen = self._copy_from(now, self.control_period)
        gen.set_target(self.target)
        state = now
        for _ in range(steps):
            state = gen.step()
        return state

    def rollout(
        self,
        waypoints: object,
        switch_distance: float,
        duration: float,
        period: float | None = None,
        start: MotionState | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Predict the motion from the current state (or from ``start``) through ``waypoints``
        (K, dof) for up to ``duration`` s, with the switching rule of the executors (next waypoint
        once the current one is within ``switch_distance`` rad, max-norm): (times (T,) s from
        that state, positions (T, dof)), that state first.  ``period`` (default: the control
        period) trades accuracy for speed; the generator itself is not advanced."""
        W = np.atleast_2d(np.asarray(waypoints, dtype=np.float64))
        if W.shape[0] == 0 or W.shape[1] != self.model.dof:
            raise InvalidInputError(f"waypoints must have shape (K, {self.model.dof}), got {W.shape}")
        now = self.state if start is None else start
        gen = self._copy_from(now, period or self.control_period)
        gen.set_target(W[0])
        times, positions = [0.0], [now.position]
        index, t = 0, 0.0
        while t < duration - 1e-12:
            q = gen.step().position
            t += gen.control_period
            times.append(t)
            positions.append(q)
            last = index == W.shape[0] - 1
            if last and gen.finished:
                break
            if not last and np.max(np.abs(q - W[index])) < switch_distance:
                index += 1
                gen.set_target(W[index])
        return np.asarray(times), np.asarray(positions)

    def _update(self) -> object:
        """One Ruckig update; when its time synchronisation of the joints fails numerically
        (Ruckig 0.19.4 raised "error in step 2 ... for t sync" for a tiny move started at full
        acceleration, session 7), the joints are moved unsynchronised for this period, each
        still within its limits and without a jump."""
        from ruckig import RuckigError, Synchronization

        try:
            result = self._otg.update(self._inp, self._out)
            self._replan = False
            return result
        except RuckigError:
            _log.debug(
                "Ruckig time synchronisation failed at %s; this period unsynchronised", self._inp.current_position
            )
            self._inp.synchronization = Synchronization.No
            self._replan = True  # the next update, synchronised again, computes anew
            try:
                return self._otg.update(self._inp, self._out)
            finally:
                self._inp.synchronization = Synchronization.Time

    def step(self) -> MotionState:
        """Advance one control period and return the new state."""
        from ruckig import Result

        if self._finished:
            return self.state
        result = self._update()
        if result not in (Result.Working, Result.Finished):
            raise InvalidInputError(f"Ruckig rejected the motion ({result}); check limits and target")
        self._out.pass_to_input(self._inp)
        self._finished = result == Result.Finished
        return self.state


def point_to_point(
    model: ArmModel, start: MotionState, target: object, scale: float = 0.5
) -> tuple[float, FloatArray, FloatArray, FloatArray]:
    """Time-optimal jerk-limited motion from ``start`` to rest at ``target``, sampled at 4 ms.

    Returns the duration (s) and positions, velocities, accelerations (T, dof).
    """
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    q = model.check_q(target)
    inp = InputParameter(model.dof)
    inp.current_position, inp.current_velocity, inp.current_acceleration = (
        list(start.position),
        list(start.velocity),
        list(start.acceleration),
    )
    inp.target_position = list(q)
    inp.max_velocity = list(model.velocity_limits * scale)
    inp.max_acceleration = list(model.acceleration_limits * scale)
    inp.max_jerk = list(model.jerk_limits * scale)
    traj = Trajectory(model.dof)
    result = Ruckig(model.dof).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise InvalidInputError(f"Ruckig rejected the motion ({result})")
    ts = np.arange(0.0, traj.duration + 1e-12, 0.004)
    samples = [traj.at_time(float(t)) for t in ts]
    pos, vel, acc = (np.array([s[k] for s in samples], dtype=np.float64) for k in range(3))
    return float(traj.duration), pos, vel, acc
