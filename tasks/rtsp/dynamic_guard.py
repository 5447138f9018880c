"""Motions and the safety guard of d-Cluster-RTSP's executor (thesis 7.3.2, the halt of Fig. 7.2).

The planner re-validates its plan against the obstacle's *sensed* pose (grown by a planning
margin); the guard here keeps the arm out of the obstacle's *reachable set*: with its speed
bounded by ``v`` (m/s), the obstacle sensed at time ``t_s`` is inside its shape grown by
``v (t - t_s)`` at any later ``t``.  A state the arm will occupy ``delta`` seconds after a sensing
is safe when its distance to the sensed shape exceeds ``v delta + safety_margin``.  At every
sensing the guard checks the arm's *commitment*: one more sensing period on the current motion,
then a stop along the same path.  Failing that, the arm stops now when the stop itself passes
the test, and otherwise escapes: a Ruckig move, from the current position and velocity, to a
configuration far from the obstacle (the same test on every sample of the move, static obstacles
checked too).  A stopped arm the obstacle comes close to escapes in the same way, so it never
waits for a hit.

Motions share one small protocol: ``duration`` (s) and ``sample(t) -> (q, qd)`` at a time
``t`` (s) in ``[0, duration]``: the TOPP-RA segments of the plan, :class:`RuckigMotion` (the
online generator's jerk-limited move, zero start acceleration: Ruckig 0.19.4 crashed on nonzero
splice accelerations) and :class:`BrakedMotion` (a motion slowed to rest along its own path,
so the stop stays on geometry that was checked; velocity continuous).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from robots.arm.obstacle_distance import ObstacleDistance

__all__ = ["BrakedMotion", "EscapePlanner", "Motion", "RuckigMotion", "TimedMotion", "brake_time"]

FloatArray = NDArray[np.float64]


class Motion(Protocol):
    """A timed joint motion."""

    duration: float

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        """Position and velocity (dof,) at ``t`` (s)."""
        ...


class TimedMotion:
    """A planned trajectory (TOPP-RA, spliced or stationary) seen as a :class:`Motion`."""

    def __init__(self, trajectory: Any, origin: str = "planned") -> None:
        self.trajectory = trajectory
        self.duration = float(trajectory.duration)
        # "planned": a sub-task's plan (the motion options); "replanned": a re-plan (the
        # re-planner's short budgets), booked apart in the executed-time breakdown
        self.origin = origin

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        tt = min(max(float(t), 0.0), self.duration)
        out = self.trajectory.sample(np.array([tt]))
        if isinstance(out, tuple):
            q = np.asarray(out[0], dtype=np.float64).reshape(-1)
            qd = np.asarray(out[1], dtype=np.float64).reshape(-1) if out[1] is not None else np.zeros_like(q)
        else:
            q = np.asarray(out, dtype=np.float64).reshape(-1)
            qd = np.zeros_like(q)
        return q, qd

    def positions(self, times: FloatArray) -> FloatArray:
        """Positions (T, dof) at ``times`` (s)."""
        tt = np.clip(np.asarray(times, dtype=np.float64), 0.0, self.duration)
        out = self.trajectory.sample(tt)
        q = out[0] if isinstance(out, tuple) else out
        return np.asarray(q, dtype=np.float64).reshape(tt.size, -1)


class RuckigMotion:
    """Ruckig's time-optimal jerk-limited move from (q, qd, zero acceleration) to rest at ``target``."""

    def __init__(
        self,
        q: FloatArray,
        qd: FloatArray,
        target: FloatArray,
        max_velocity: FloatArray,
        max_acceleration: FloatArray,
        max_jerk: FloatArray,
    ) -> None:
        from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

        dof = int(np.size(q))
        inp = InputParameter(dof)
        inp.current_position = [float(x) for x in q]
        # velocities of rounding-noise size (1e-16 rad/s left by a stop) made Ruckig 0.19.4 raise
        # "error in step 2" for a target at the current position (session-9 benchmark, drone seed 0)
        speed = np.where(np.abs(np.asarray(qd, dtype=np.float64)) < 1e-9, 0.0, np.asarray(qd, dtype=np.float64))
        inp.current_velocity = [float(x) for x in speed]
        inp.current_acceleration = [0.0] * dof  # nonzero splice accelerations crashed Ruckig 0.19.4
        inp.target_position = [float(x) for x in target]
        inp.target_velocity = [0.0] * dof
        inp.target_acceleration = [0.0] * dof
        inp.max_velocity = [float(x) for x in max_velocity]
        inp.max_acceleration = [float(x) for x in max_acceleration]
        inp.max_jerk = [float(x) for x in max_jerk]
        self._traj = Trajectory(dof)
        try:
            result = Ruckig(dof).calculate(inp, self._traj)
        except RuckigError:  # no move to this target: ok False, the caller skips the candidate
            result = None
        self.ok = result in (Result.Working, Result.Finished)
        self.duration = float(self._traj.duration) if self.ok else math.inf
        self.target = np.asarray(target, dtype=np.float64).copy()

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        pos, vel, _acc = self._traj.at_time(min(max(float(t), 0.0), self.duration))
        return np.asarray(pos, dtype=np.float64), np.asarray(vel, dtype=np.float64)

    def positions(self, times: FloatArray) -> FloatArray:
        """Positions (T, dof) at ``times`` (s)."""
        return np.array([self.sample(float(t))[0] for t in np.asarray(times).reshape(-1)], dtype=np.float64)


def brake_time(qd: FloatArray, max_acceleration: FloatArray) -> float:
    """Time (s) of a stop along the path from joint speed ``qd`` with the path speed falling
    linearly: 1.5 times the slowest joint's ``|qd_j| / a_j`` (the path's curvature adds to the
    tangential deceleration), at least 20 ms."""
    return float(1.5 * np.max(np.abs(qd) / np.asarray(max_acceleration)) + 0.02)


class BrakedMotion:
    """``base`` from its time ``start`` slowed to rest along its own path in ``stop_time`` s.

    The path parameter runs ``s(d) = start + d - d^2 / (2 T)`` (speed factor 1 -> 0): the same
    velocity at ``d = 0`` (no jump) and rest at ``s = start + T / 2``, or at the end of ``base``
    when that comes first (it ends at rest).
    """

    def __init__(self, base: Motion, start: float, stop_time: float) -> None:
        self.base = base
        self.start = float(start)
        self.stop_time = max(float(stop_time), 1e-3)
        end = self.start + self.stop_time / 2
        if end >= base.duration:
            # the base ends first: it is at rest there; reach it with the same profile
            remaining = max(base.duration - self.start, 0.0)
            self.stop_time = max(2.0 * remaining, 1e-3)
        self.duration = self.stop_time

    def _s(self, d: float) -> tuple[float, float]:
        d = min(max(d, 0.0), self.stop_time)
        return self.start + d - d * d / (2 * self.stop_time), 1.0 - d / self.stop_time

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        s, rate = self._s(float(t))
        q, qd = self.base.sample(min(s, self.base.duration))
        return q, qd * rate

    def path_times(self) -> FloatArray:
        """The base-motion times the stop passes, 10 ms apart (for checks)."""
        end = min(self.start + self.stop_time / 2, self.base.duration)
        return np.linspace(self.start, end, max(2, math.ceil((end - self.start) / 0.01) + 1))


@dataclass(frozen=True)
class EscapeResult:
    """An escape move (``safe``: it passed the test; else the best statically valid one, None
    when there is none), its ``slack`` (m; negative: by how much it missed), the wall time of the
    search, the candidates tried and ``clear_for_s`` (s from now until the predicted slack is
    first <= 0; inf for a safe move)."""

    motion: RuckigMotion | None
    slack: float
    time_s: float
    candidates: int
    safe: bool
    clear_for_s: float = math.inf


class EscapePlanner:
    """Chooses escape moves and checks the reachable-set test for a stopped or moving arm."""

    def __init__(
        self,
        model: Any,
        static_checker: Any,
        distance: ObstacleDistance,
        speed: float,
        period: float,
        safety_margin: float,
        velocity_scale: float,
        acceleration_scale: float,
        candidates: int,
        hold_s: float,
        seed: int,
        uncertainty: float = 0.6,
    ) -> None:
        self.model = model
        self.static = static_checker
        self.distance = distance
        self.speed = float(speed)
        self.period = float(period)
        self.safety = float(safety_margin)
        self.vmax = np.asarray(model.velocity_limits, dtype=np.float64) * velocity_scale
        self.amax = np.asarray(model.acceleration_limits, dtype=np.float64) * acceleration_scale
        jerk = getattr(model, "jerk_limits", None)
        self.jmax = self.amax * 10.0 if jerk is None else np.asarray(jerk, dtype=np.float64) * acceleration_scale
        self.count = int(candidates)
        self.hold_s = float(hold_s)
        self.rng = np.random.default_rng(seed)
        self.uncertainty = float(uncertainty)
        self.examined = max(16, self.count // 2)
        self.near_s = 0.6
        self._pose = np.eye(4)
        self._velocity = np.zeros(3)

    def set_sensed(self, pose: FloatArray, velocity: FloatArray) -> None:
        """The obstacle's sensed pose (4, 4) and estimated velocity (3,) (m/s) for predictions."""
        self._pose = np.asarray(pose, dtype=np.float64).copy()
        self._velocity = np.asarray(velocity, dtype=np.float64).copy()
        self.distance.set_pose(self._pose)

    def predicted_slack(self, qs: FloatArray, offsets: FloatArray) -> FloatArray:
        """Distance to the obstacle moved on at its estimated velocity for ``offsets`` (N,) s,
        minus ``uncertainty * speed * offset`` (how far it may stray from the straight line) and
        the safety margin (m), for configurations ``qs`` (N, dof)."""
        Q = np.atleast_2d(qs)
        off = np.asarray(offsets, dtype=np.float64).reshape(-1)
        out = np.empty(Q.shape[0])
        pose = self._pose.copy()
        for i in range(Q.shape[0]):
            pose[:3, 3] = self._pose[:3, 3] + self._velocity * off[i]
            self.distance.set_pose(pose)
            out[i] = self.distance.distance(Q[i])
        self.distance.set_pose(self._pose)
        res: FloatArray = out - self.uncertainty * self.speed * off - self.safety
        return res

    def slack(self, qs: FloatArray, offsets: FloatArray) -> FloatArray:
        """Distance to the sensed obstacle minus its reach ``v * offset`` and the safety margin (m),
        for configurations ``qs`` (N, dof) occupied ``offsets`` (N,) s after the sensing."""
        d = self.distance.distances(np.atleast_2d(qs))
        out: FloatArray = d - self.speed * np.asarray(offsets, dtype=np.float64) - self.safety
        return out

    def motion_slack(self, motion: Any, times: FloatArray, offsets: FloatArray, predicted: bool = False) -> float:
        """The smallest :meth:`slack` (or :meth:`predicted_slack`) over ``motion`` at ``times``."""
        q = motion.positions(times) if hasattr(motion, "positions") else np.array([motion.sample(t)[0] for t in times])
        return float((self.predicted_slack(q, offsets) if predicted else self.slack(q, offsets)).min())

    def _candidates(
        self, q: FloatArray, home: FloatArray, history: list[FloatArray], stored: FloatArray | None = None
    ) -> FloatArray:
        lo, hi = self.model.lower, self.model.upper
        rows = [home[None, :]]
        rows.extend(h[None, :] for h in history)  # retreat along the executed path
        if stored is not None and stored.shape[0]:
            # stored IK solutions of the task points nearest in joint space: known-good poses
            near = np.argsort(np.linalg.norm(stored - q, axis=1))[: self.count // 2]
            rows.append(stored[near])
        span = np.minimum(hi - lo, 2 * math.pi)
        for sigma in (0.15, 0.35, 0.7):
            rows.append(q + self.rng.normal(0.0, sigma, size=(max(1, self.count // 3), q.size)) * span / (2 * math.pi))
        if hasattr(self.model, "jacobian_batch"):
            # straight-out moves of the tool (position rows of the Jacobian): away from the
            # obstacle, up, and away in the horizontal plane, 8-35 cm, a few linearised steps
            tcp = np.asarray(self.model.fk(q))[:3, 3]
            away = tcp - self._pose[:3, 3]
            flat = away * np.array([1.0, 1.0, 0.0])
            dirs = [v / np.linalg.norm(v) for v in (away, flat, np.array([0.0, 0.0, 1.0])) if np.linalg.norm(v) > 1e-9]
            dirs.append(dirs[0] + np.array([0.0, 0.0, 1.0]))
            dirs[-1] /= np.linalg.norm(dirs[-1])
            for direction in dirs:
                for length in (0.08, 0.18, 0.35):
                    cur = q.copy()
                    for _ in range(3):
                        _tcp, jac = self.model.jacobian_batch(cur[None, :])
                        cur = cur + np.linalg.pinv(jac[0][:3]) @ (direction * length / 3)
                    rows.append(cur[None, :])
        turns = np.array([-1.6, -0.8, -0.4, 0.4, 0.8, 1.6])
        base = np.zeros((turns.size, q.size))
        base[:, 0] = turns  # turn the whole arm about its base axis
        rows.append(q + base)
        rows.append(home + base)
        if q.size >= 3:  # lift the arm (shoulder back, elbow folded), also turned
            lifted = np.tile(home, (turns.size + 1, 1))
            lifted[:, 1] = home[1] - 0.5
            lifted[:, 2] = home[2] + 0.4
            lifted[1:, 0] += turns
            rows.append(lifted)
        cand = np.clip(np.vstack(rows), lo, hi)
        return cand

    def score(self, motion: RuckigMotion, start: float = 0.0) -> tuple[float, float]:
        """The escape score of ``motion`` from its time ``start`` (s) on, the obstacle sensed now:
        (the time (s from now) of the first sample whose :meth:`predicted_slack` is <= 0, inf when
        none is, and the smallest slack (m)), over its samples 50 ms apart (offset by one sensing
        period) and at its end until ``hold_s`` s from now.  :meth:`plan` maximises it
        lexicographically: a safe move by its clearance, an unsafe one by how long it stays clear
        first (the nearer future is the better-predicted one), then by its clearance."""
        rest = max(motion.duration - start, 0.0)
        coarse = np.linspace(start, motion.duration, max(2, math.ceil(rest / 0.05) + 1))
        end = rest + self.period
        hold = np.linspace(end, max(end, self.hold_s), 4)
        offsets = np.concatenate([coarse - start + self.period, hold])
        qs = np.vstack([motion.positions(coarse), np.tile(motion.target, (hold.size, 1))])
        slack = self.predicted_slack(qs, offsets)
        bad = np.flatnonzero(slack <= 0)
        if bad.size == 0:
            return math.inf, float(slack.min())
        # unsafe: the clearance to the obstacle on its predicted line (no spread) over the near
        # future, where the prediction is good; a spread growing with time would rank moves by
        # the far end of the horizon instead of by the coming contact
        near = offsets <= self.near_s
        spread = self.uncertainty * self.speed * offsets
        return float(offsets[bad].min()), float((slack + spread)[near].min())

    def plan(
        self,
        q: FloatArray,
        qd: FloatArray,
        home: FloatArray,
        history: list[FloatArray],
        stored: FloatArray | None = None,
    ) -> EscapeResult:
        """An escape from the state (q, qd): the candidate farthest from the obstacle whose
        Ruckig move keeps a positive :meth:`predicted_slack` on its samples (50 ms apart, offset
        by one sensing period) and at its end until ``hold_s`` s from now (every candidate over
        the same horizon), and passes the static check (10 ms apart).  When none passes, the
        statically valid move of largest slack (``safe`` False), or None when holding still
        scores better.  ``stored``: (M, dof) stored IK configurations (of the task points) added
        to the candidates (home, the executed path, random samples, Cartesian retreats, turns)."""
        import time

        t0 = time.perf_counter()
        q = np.asarray(q, dtype=np.float64)
        cand = self._candidates(q, np.asarray(home, dtype=np.float64), history, stored)
        cand = cand[np.asarray(self.static.is_valid_batch(cand), dtype=bool)]
        best: RuckigMotion | None = None
        best_slack = -math.inf
        best_key = (-math.inf, -math.inf)
        if cand.shape[0] == 0:
            return EscapeResult(None, best_slack, time.perf_counter() - t0, 0, False, 0.0)
        # rank by the slack at the end (0.3 s ahead), then test the best moves sample by sample
        end_slack = self.predicted_slack(cand, np.full(cand.shape[0], 0.3))
        order = np.argsort(-end_slack)
        tried = 0
        for k in order[: self.examined]:
            if best is not None and best_key[0] == math.inf and end_slack[k] <= best_slack:
                break  # no later candidate can beat the safe move found
            motion = RuckigMotion(q, qd, cand[k], self.vmax, self.amax, self.jmax)
            if not motion.ok:
                continue
            tried += 1
            # every candidate judged over the same horizon: its move, then holding at its end
            key = self.score(motion)
            if best is not None and key <= best_key:
                continue
            fine = np.linspace(0.0, motion.duration, max(2, math.ceil(motion.duration / 0.01) + 1))
            if not bool(np.all(self.static.is_valid_batch(motion.positions(fine)))):
                continue
            best, best_key = motion, key
            best_slack = key[1]
        offsets = np.linspace(0.0, self.hold_s, 7)
        stay_slack = self.predicted_slack(np.tile(q, (offsets.size, 1)), offsets)
        stay_bad = np.flatnonzero(stay_slack <= 0)
        stay = (math.inf if stay_bad.size == 0 else float(offsets[stay_bad].min()), float(stay_slack.min()))
        if best is not None and best_key[0] == math.inf:
            return EscapeResult(best, best_slack, time.perf_counter() - t0, tried, True, math.inf)
        if best is not None and stay >= best_key and not np.any(np.abs(qd) > 1e-9):
            best, best_key = None, stay  # holding still is the best there is
        return EscapeResult(best, best_key[1], time.perf_counter() - t0, tried, False, best_key[0])
