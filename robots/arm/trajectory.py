"""Time-optimal parameterisation of a joint-space path under velocity and acceleration limits.

TOPP-RA (Pham and Pham, "A new approach to time-optimal path parameterization based on
reachability analysis", IEEE T-RO 2018) through the ``toppra`` library.  The geometric path is
a cubic spline through the waypoints, parameterised by cumulative joint-space chord length
(duplicate waypoints removed); TOPP-RA's *constant-acceleration* parametrizer is used because
the default (spline) one overshoots the acceleration limits between grid points.

The spline can cut corners of a piecewise-linear planner path, so :func:`recheck_collisions`
samples the timed trajectory and asks a batch checker again; :func:`time_parameterize` does it
when given a checker and reports ``status="collision"``.  Expected failures (TOPP-RA finds no
parameterisation, a collision after smoothing) are statuses, not exceptions.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

__all__ = ["Trajectory", "recheck_collisions", "time_parameterize"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A timed joint trajectory; ``status`` is ``ok``, ``failed`` or ``collision``."""

    status: str
    duration: float
    """Total time (s); 0 for a failed or single-point trajectory."""
    waypoints: FloatArray
    """(N, dof) geometric path it was computed from."""
    _spline: Any = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True when the trajectory can be executed."""
        return self.status == "ok"

    def sample(self, t: float | FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Positions, velocities, accelerations at times ``t`` (s), clamped to [0, duration].

        A scalar ``t`` gives arrays of shape (dof,), an array of shape (T,) gives (T, dof).
        """
        ts = np.asarray(t, dtype=np.float64)
        scalar = ts.ndim == 0
        ts = np.clip(np.atleast_1d(ts), 0.0, self.duration)
        dof = self.waypoints.shape[1]
        if self._spline is None:
            q = np.repeat(self.waypoints[:1], ts.shape[0], axis=0)
            zeros = np.zeros((ts.shape[0], dof))
            out: list[FloatArray] = [q, zeros, zeros.copy()]
        else:
            out = [np.asarray(self._spline(ts, k), dtype=np.float64).reshape(ts.shape[0], dof) for k in range(3)]
        if scalar:
            return out[0][0], out[1][0], out[2][0]
        return out[0], out[1], out[2]

    def positions(self, dt: float) -> FloatArray:
        """Positions (T, dof) sampled every ``dt`` seconds, end point included."""
        if not dt > 0:
            raise InvalidInputError(f"dt must be > 0 s, got {dt}")
        count = max(2, math.ceil(self.duration / dt) + 1)
        return self.sample(np.linspace(0.0, self.duration, count))[0]


def _clean(path: object) -> FloatArray:
    P = np.asarray(path, dtype=np.float64)
    if P.ndim != 2 or P.shape[0] < 1:
        raise InvalidInputError(f"path must have shape (N, dof) with N >= 1, got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise InvalidInputError("path has non-finite values")
    keep = np.ones(P.shape[0], dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9
    return np.ascontiguousarray(P[keep])


def _limits(values: object, dof: int, what: str, scale: float) -> FloatArray:
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.shape != (dof,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidInputError(f"{what} must be {dof} positive numbers, got {values}")
    return np.asarray(arr * scale, dtype=np.float64)


def time_parameterize(
    path: object,
    velocity_limits: object,
    acceleration_limits: object,
    scale: float = 0.5,
    checker: Any = None,
    check_dt: float = 0.01,
    gridpoints: int | None = None,
) -> Trajectory:
    """Time-optimal trajectory along ``path`` (N, dof) within ``scale`` x the limits.

    ``velocity_limits`` (rad/s) and ``acceleration_limits`` (rad/s^2) have shape (dof,);
    ``scale`` in (0, 1] (the thesis executes at 50 %).  With a ``checker`` (a
    ``BatchCollisionChecker``) the timed trajectory is re-checked every ``check_dt`` seconds.
    ``gridpoints`` overrides TOPP-RA's discretisation (default: its automatic choice).
    """
    if not (0 < scale <= 1):
        raise InvalidInputError(f"scale must be in (0, 1], got {scale}")
    P = _clean(path)
    dof = P.shape[1]
    vmax = _limits(velocity_limits, dof, "velocity_limits", scale)
    amax = _limits(acceleration_limits, dof, "acceleration_limits", scale)
    if P.shape[0] == 1:
        return Trajectory("ok", 0.0, P)
    if P.shape[0] == 2:
        # a straight move: the time-optimal rest-to-rest profile in closed form (what TOPP-RA
        # approximates on its grid), ~100x faster; most RTSP segments are straight
        line = _StraightProfile(P[0], P[1], vmax, amax)
        traj = Trajectory("ok", line.duration, P, line)
        if checker is not None and not recheck_collisions(traj, checker, check_dt):
            return Trajectory("collision", traj.duration, P, line)
        return traj
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    # quiet toppra's per-call info logs; never toppra.setup_logging(), which adds a handler per call
    logging.getLogger("toppra").setLevel(logging.WARNING)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    ss = chord / chord[-1]
    geometric = toppra.SplineInterpolator(ss, P, bc_type="clamped")
    constraints = [
        constraint.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1)),
        constraint.JointAccelerationConstraint(np.stack([-amax, amax], axis=1)),
    ]
    grid = None
    if gridpoints is not None:
        grid = np.linspace(0.0, 1.0, max(int(gridpoints), 2))
    elif P.shape[0] > 2:
        # Resolve every waypoint segment: at least 20 grid points per segment, 100 overall.
        grid = np.unique(np.concatenate([np.linspace(0, 1, max(100, 20 * P.shape[0])), ss]))
    try:
        instance = algo.TOPPRA(constraints, geometric, gridpoints=grid, parametrizer="ParametrizeConstAccel")
        spline = instance.compute_trajectory(0.0, 0.0)
    except Exception as exc:  # toppra raises various errors on infeasible problems
        _log.info("TOPP-RA failed: %s", exc)
        spline = None
    if spline is None:
        return Trajectory("failed", 0.0, P)
    traj = Trajectory("ok", float(spline.duration), P, spline)
    if checker is not None and not recheck_collisions(traj, checker, check_dt):
        return Trajectory("collision", traj.duration, P, spline)
    return traj


class _StraightProfile:
    """Time-optimal rest-to-rest motion along the segment ``qa -> qb`` under per-joint limits.

    Along ``q(s) = qa + s (qb - qa)`` the limits bound ``ds/dt <= V = min_j v_j / |dq_j|`` and
    ``d2s/dt2 <= A = min_j a_j / |dq_j|``: bang-bang (triangular) when the peak speed ``sqrt(A)``
    stays below ``V``, else accelerate, cruise at ``V``, decelerate.  Called as a spline:
    ``profile(t, k)`` is the k-th time derivative (k = 0, 1, 2) at times ``t``.
    """

    def __init__(self, qa: FloatArray, qb: FloatArray, vmax: FloatArray, amax: FloatArray) -> None:
        self.qa = np.asarray(qa, dtype=np.float64)
        self.dq = np.asarray(qb, dtype=np.float64) - self.qa
        span = np.abs(self.dq)
        moving = span > 0
        self.V = float(np.min(vmax[moving] / span[moving]))
        self.A = float(np.min(amax[moving] / span[moving]))
        if self.V * self.V >= self.A:  # triangular: never reaches V
            self.t_acc = math.sqrt(1.0 / self.A)
            self.t_flat = 0.0
        else:
            self.t_acc = self.V / self.A
            self.t_flat = (1.0 - self.V * self.V / self.A) / self.V
        self.duration = 2.0 * self.t_acc + self.t_flat

    def __call__(self, t: FloatArray, k: int = 0) -> FloatArray:
        ts = np.clip(np.atleast_1d(np.asarray(t, dtype=np.float64)), 0.0, self.duration)
        a, ta, tf, T = self.A, self.t_acc, self.t_flat, self.duration
        peak = a * ta
        rise, fall = ts <= ta, ts >= ta + tf
        if k == 0:
            sv = np.where(
                rise,
                0.5 * a * ts * ts,
                np.where(fall, 1.0 - 0.5 * a * (T - ts) ** 2, 0.5 * a * ta * ta + peak * (ts - ta)),
            )
            return self.qa + sv[:, None] * self.dq
        if k == 1:
            sv = np.where(rise, a * ts, np.where(fall, a * (T - ts), peak))
        else:
            sv = np.where(rise, a, np.where(fall, -a, 0.0))
        return sv[:, None] * self.dq


def recheck_collisions(trajectory: Trajectory, checker: Any, dt: float = 0.01) -> bool:
    """True when every sample (every ``dt`` s) of ``trajectory`` is valid for ``checker``."""
    Q = trajectory.positions(dt)
    return bool(np.all(checker.is_valid_batch(Q)))
