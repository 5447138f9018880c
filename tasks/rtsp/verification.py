"""The independent check of a time-parameterised trajectory (collisions, position, speed and
acceleration limits), as :class:`tasks.rtsp.motion.SegmentPlanner` runs it on every segment.

At the executor's control period it tests exactly the states
:meth:`robots.arm.executor.ExecutionSimulator.run_trajectory` commands (the same times, the same
``sample`` call); by arc length only it is the cheaper screen of the planner's candidates.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["verify_trajectory"]

FloatArray = NDArray[np.float64]


def _sample(traj: Any, t: FloatArray) -> tuple[FloatArray, FloatArray | None, FloatArray | None]:
    """Positions (and velocities, accelerations when the trajectory gives them) at times ``t``."""
    out = traj.sample(t)
    if isinstance(out, tuple):
        q, qd, qdd = (np.asarray(o, dtype=np.float64).reshape(t.size, -1) for o in out[:3])
        return q, qd, qdd
    return np.asarray(out, dtype=np.float64).reshape(t.size, -1), None, None


def verify_trajectory(
    traj: Any,
    checker: Any,
    lower: FloatArray,
    upper: FloatArray,
    vel: FloatArray,
    acc: FloatArray,
    *,
    period: float,
    tolerance: float,
    resolution: float | None = None,
    control_period: float | None = None,
) -> tuple[bool, str]:
    """Independent re-check of a time-parameterised trajectory: collisions, position, speed and
    acceleration limits (``vel``/``acc`` already scaled), on samples ``period`` apart.

    Speeds and accelerations are the trajectory's own derivatives when it gives them, else
    finite differences of the sampled positions.  With a ``resolution`` (rad) the collision test
    runs on samples spaced by arc length instead of time: at most ``resolution`` apart along the
    trajectory (as the planner's edge checks), so slow stretches are not checked 100 times over -
    on the ERICA cell this cut the check's collision queries ~5x.

    With a ``control_period`` (s) the collision test covers every state the execution simulator
    commands (:func:`robots.arm.executor.control_times`: the same times, the same ``sample``
    call, so the same configurations bit for bit), and arc-length samples are added only inside
    control steps longer than ``resolution / 2``.  The arc-length samples alone missed grazing
    contacts that the 4 ms replay of the same trajectories found (1-2 segments per 425-point
    pipe-cell run, session 6): a check of the states the arm is given cannot miss them.
    """
    status = getattr(traj, "status", "ok")
    if status != "ok":
        return False, f"time parameterisation {status}"
    duration = float(traj.duration)
    if not math.isfinite(duration) or duration < 0:
        return False, f"bad duration {duration}"
    if duration == 0.0:
        return True, ""
    step = period
    if resolution is not None:
        # dense enough that no joint-space step exceeds resolution / 2 at the (tolerated) limits
        top_speed = float(np.linalg.norm(vel)) * (1.0 + tolerance)
        step = min(period, 0.5 * resolution / top_speed) if top_speed > 0 else period
    n = max(3, math.ceil(duration / step) + 1)
    t = np.linspace(0.0, duration, n)
    q, qd, qdd = _sample(traj, t)
    if np.any(q < lower - 1e-6) or np.any(q > upper + 1e-6):
        return False, "position limits exceeded"
    test = np.arange(n)
    if resolution is not None:
        arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))))
        # the first sample past every multiple of resolution / 2, and the end: consecutive tested
        # samples are at most resolution / 2 + one dense step <= resolution apart
        bins = np.floor(arc / (0.5 * resolution)).astype(np.int64)
        test = np.flatnonzero(np.concatenate(([True], bins[1:] != bins[:-1])))
        test = np.union1d(test, [n - 1])
    t_test, q_test = t[test], q[test]
    if control_period is not None:
        from robots.arm.executor import control_times

        tc = control_times(duration, control_period)
        qc = _sample(traj, tc)[0]
        if np.any(qc < lower - 1e-6) or np.any(qc > upper + 1e-6):
            return False, "position limits exceeded"
        keep = np.zeros(t_test.size, dtype=bool)
        if resolution is not None and tc.size > 1:
            # the arc-length samples inside control steps longer than resolution / 2 only
            gap = np.linalg.norm(np.diff(qc, axis=0), axis=1) > 0.5 * resolution
            if np.any(gap):
                inside = np.clip(np.searchsorted(tc, t_test, side="right") - 1, 0, gap.size - 1)
                keep = gap[inside]
        t_test = np.concatenate((tc, t_test[keep]))
        q_test = np.vstack((qc, q_test[keep]))
    valid = np.asarray(checker.is_valid_batch(q_test), dtype=bool)
    if not np.all(valid):
        return False, f"collision at t = {float(t_test[np.argmin(valid)]):.3f} s"
    h = t[1] - t[0]
    v = np.diff(q, axis=0) / h if qd is None else qd
    if np.any(np.abs(v) > vel * (1.0 + tolerance) + 1e-6):
        return False, "speed limits exceeded"
    if qdd is not None:
        if np.any(np.abs(qdd) > acc * (1.0 + tolerance) + 1e-6):
            return False, "acceleration limits exceeded"
    else:
        a = np.diff(q, 2, axis=0) / (h * h)
        # finite differences of a piecewise-constant acceleration profile blur over one step
        if np.any(np.abs(a) > acc * (1.0 + tolerance) * 1.5 + 1e-3):
            return False, "acceleration limits exceeded"
    return True, ""
