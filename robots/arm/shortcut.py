"""Time-optimal trajectory shortcutting with Ruckig (after Hauser and Ng-Thow-Hing, ICRA 2010).

A planned detour, time-parameterised by TOPP-RA along the planner's shortened polyline, slows
down at every corner: on cell D a planned segment lasted 2-7x its straight move, with corners the
cubic spline may not cut.  Hauser and Ng-Thow-Hing ("Fast smoothing of manipulator trajectories
using optimal bounded-acceleration shortcuts") repeatedly pick two times ``t1 < t2`` of the
trajectory and replace the stretch between them by the time-optimal motion between the two
*states* (position and velocity) under the joint limits, whenever it is faster and collision-free.
Their steering function is a parabolic ramp; here it is Ruckig's (community version: one target
state, any start and target velocity and acceleration), which is also jerk-limited, so every
shortcut is smoother than the stretch it replaces.

Each candidate is sampled so that consecutive samples are at most ``resolution / 2`` apart in
joint space (as the motion planner's edge checks) and tested with the batch collision checker and
the joint position limits; Ruckig keeps speed, acceleration and jerk within their limits by
construction.  The result is a :class:`SplicedTrajectory`: pieces of the original trajectory and
of the accepted Ruckig motions, each a time window of its source.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

__all__ = ["ShortcutOptions", "ShortcutResult", "SplicedTrajectory", "shortcut_trajectory"]

_log = logging.getLogger(__name__)

_COARSE_SAMPLES = 12

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ShortcutOptions:
    """Options of :func:`shortcut_trajectory`.

    ``iterations``: random shortcut attempts (pairs of times); ``time_budget_s``: time cap
    (s; wall clock, or CPU time with ``cpu_clock``) on all attempts; ``min_window_s``: shortest
    stretch (s) worth replacing;
    ``min_gain_s``: least time saved (s) for a shortcut to be accepted; ``resolution``: largest
    joint-space step (rad) between collision-tested samples of a shortcut is half of it;
    ``keep_acceleration``: start and end each shortcut at the trajectory's own accelerations
    (True) or at rest in acceleration (False, the default; the acceleration may jump at a splice,
    as it does in TOPP-RA's constant-acceleration trajectories).  Measured on the ERICA cell's
    detours: with the accelerations 8 of 42 000 Ruckig calls raised an error, and two benchmark
    processes died of a segfault inside Ruckig's ``calculate``; with zero accelerations no call
    failed in 42 000, for 1.3 % less time saved; ``seed``: seeds the choice of times;
    ``cpu_clock``: measure ``time_budget_s`` in process CPU time instead of wall-clock time.
    """

    iterations: int = 40
    time_budget_s: float = 0.25
    min_window_s: float = 0.05
    min_gain_s: float = 1e-3
    resolution: float = 0.02
    keep_acceleration: bool = False
    seed: int = 0
    cpu_clock: bool = False

    def __post_init__(self) -> None:
        if self.iterations < 0:
            raise InvalidInputError(f"iterations must be >= 0, got {self.iterations}")
        for name in ("time_budget_s", "min_window_s", "min_gain_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name} must be a finite number >= 0 s, got {value}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise InvalidInputError(f"resolution must be > 0 rad, got {self.resolution}")


_RUCKIG_FIELDS = (
    "current_position",
    "current_velocity",
    "current_acceleration",
    "target_position",
    "target_velocity",
    "target_acceleration",
    "max_velocity",
    "max_acceleration",
    "max_jerk",
)


class _RuckigPiece:
    """A Ruckig ``Trajectory`` behind the ``duration`` / ``sample(t)`` interface.

    With the ``inputs`` it was calculated from (Ruckig's ``InputParameter`` fields, lists) it
    pickles - Ruckig's own objects do not - and is calculated again on unpickling (Ruckig is
    deterministic): trajectories planned in another process come back exact."""

    status = "ok"

    def __init__(self, trajectory: Any, inputs: dict[str, list[float]] | None = None) -> None:
        self._trajectory = trajectory
        self._inputs = inputs
        self.duration = float(trajectory.duration)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        if self._inputs is None:
            raise TypeError("a Ruckig piece without its inputs cannot be pickled")
        return (_rebuild_ruckig_piece, (self._inputs,))

    def sample(self, t: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        ts = np.clip(np.atleast_1d(np.asarray(t, dtype=np.float64)), 0.0, self.duration)
        states = [self._trajectory.at_time(float(x)) for x in ts]
        q, qd, qdd = (np.array([s[k] for s in states], dtype=np.float64) for k in range(3))
        return q, qd, qdd


def _rebuild_ruckig_piece(inputs: dict[str, list[float]]) -> _RuckigPiece:
    """Calculate the piece of ``inputs`` again (unpickling)."""
    from ruckig import InputParameter, Ruckig, Trajectory

    dof = len(inputs["current_position"])
    inp = InputParameter(dof)
    for name in _RUCKIG_FIELDS:
        setattr(inp, name, list(inputs[name]))
    trajectory = Trajectory(dof)
    Ruckig(dof).calculate(inp, trajectory)
    return _RuckigPiece(trajectory, inputs)


def _states(source: Any, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    out = source.sample(t)
    if not isinstance(out, tuple):
        q = np.asarray(out, dtype=np.float64).reshape(t.size, -1)
        return q, np.zeros_like(q), np.zeros_like(q)
    q = np.asarray(out[0], dtype=np.float64).reshape(t.size, -1)
    rest = [np.zeros_like(q) if o is None else np.asarray(o, dtype=np.float64).reshape(q.shape) for o in out[1:3]]
    return q, rest[0], rest[1]


class SplicedTrajectory:
    """Consecutive time windows of other trajectories: piece ``k`` plays ``sources[k]`` from its
    time ``offsets[k]`` for ``durations[k]`` seconds.  ``sample(t)`` gives positions, velocities
    and accelerations (T, d), like the trajectories it is made of."""

    status = "ok"

    def __init__(self, sources: list[Any], offsets: list[float], durations: list[float]) -> None:
        if not (len(sources) == len(offsets) == len(durations)) or not sources:
            raise InvalidInputError("a spliced trajectory needs one offset and one duration per source, at least one")
        self.sources = list(sources)
        self.offsets = [float(o) for o in offsets]
        self.durations = [float(d) for d in durations]
        self._ends = np.cumsum(self.durations)
        self.duration = float(self._ends[-1])

    @classmethod
    def chain(cls, trajectories: list[Any]) -> SplicedTrajectory:
        """The whole of each trajectory, one after the other (e.g. rest-to-rest straight pieces)."""
        return cls(list(trajectories), [0.0] * len(trajectories), [float(t.duration) for t in trajectories])

    @classmethod
    def of(cls, trajectory: Any) -> SplicedTrajectory:
        """The whole of ``trajectory`` as one piece (a spliced trajectory is copied piecewise)."""
        if isinstance(trajectory, SplicedTrajectory):
            return cls(trajectory.sources, trajectory.offsets, trajectory.durations)
        return cls([trajectory], [0.0], [float(trajectory.duration)])

    def sample(self, t: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        ts = np.clip(np.atleast_1d(np.asarray(t, dtype=np.float64)), 0.0, self.duration)
        which = np.minimum(np.searchsorted(self._ends, ts, side="left"), len(self.sources) - 1)
        starts = self._ends - np.asarray(self.durations)
        out: list[FloatArray] | None = None
        for k in np.unique(which):
            sel = which == k
            local = np.clip(ts[sel] - starts[k], 0.0, self.durations[k]) + self.offsets[k]
            parts = _states(self.sources[int(k)], local)
            if out is None:
                out = [np.zeros((ts.size, parts[0].shape[1])) for _ in range(3)]
            for arr, part in zip(out, parts, strict=True):
                arr[sel] = part
        assert out is not None
        return out[0], out[1], out[2]

    def splice(self, t1: float, t2: float, piece: Any) -> SplicedTrajectory:
        """A copy with the window ``[t1, t2]`` replaced by the whole of ``piece``."""
        sources: list[Any] = []
        offsets: list[float] = []
        durations: list[float] = []
        start = 0.0
        for src, off, dur in zip(self.sources, self.offsets, self.durations, strict=True):
            end = start + dur
            if start < t1:  # the part of this piece before t1
                keep = min(end, t1) - start
                if keep > 1e-12:
                    sources.append(src)
                    offsets.append(off)
                    durations.append(keep)
            if end > t2:  # the part after t2
                skip = max(t2, start) - start
                if dur - skip > 1e-12:
                    if not any(s is piece for s in sources):
                        sources.append(piece)
                        offsets.append(0.0)
                        durations.append(float(piece.duration))
                    sources.append(src)
                    offsets.append(off + skip)
                    durations.append(dur - skip)
            start = end
        if not any(s is piece for s in sources):
            sources.append(piece)
            offsets.append(0.0)
            durations.append(float(piece.duration))
        return SplicedTrajectory(sources, offsets, durations)


@dataclass(frozen=True)
class ShortcutResult:
    """``trajectory``: the shortcut trajectory (the input, as one piece, when nothing was
    accepted); ``duration_s``: its duration (s); ``original_s``: the input's; ``accepted`` /
    ``attempts``: shortcuts kept / tried; ``time_s``: wall time spent (s)."""

    trajectory: SplicedTrajectory
    duration_s: float
    original_s: float
    accepted: int
    attempts: int
    time_s: float


def _limited(name: str, values: object, dof: int) -> FloatArray:
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.shape != (dof,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidInputError(f"{name} must be {dof} positive numbers, got {values}")
    return arr


def shortcut_trajectory(
    trajectory: Any,
    checker: Any,
    lower: FloatArray,
    upper: FloatArray,
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray,
    jerk_limits: FloatArray,
    options: ShortcutOptions | None = None,
) -> ShortcutResult:
    """Shorten ``trajectory`` (``duration``, ``sample(t)`` -> positions, velocities,
    accelerations) by random time-optimal shortcuts that stay collision-free for ``checker``
    (``is_valid_batch``) and inside ``lower``/``upper``; the limits (rad/s, rad/s^2, rad/s^3,
    each (d,)) are the ones the trajectory must respect (already scaled).  Never longer than
    the input."""
    from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

    opts = options if options is not None else ShortcutOptions()
    clock = time.process_time if opts.cpu_clock else time.perf_counter
    t_start = clock()
    current = SplicedTrajectory.of(trajectory)
    original = current.duration
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    dof = lo.size
    vmax = _limited("velocity_limits", velocity_limits, dof)
    amax = _limited("acceleration_limits", acceleration_limits, dof)
    jmax = _limited("jerk_limits", jerk_limits, dof)
    rng = np.random.default_rng(opts.seed)
    otg = Ruckig(dof)
    inp = InputParameter(dof)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(vmax), list(amax), list(jmax)
    top_speed = float(np.linalg.norm(vmax))
    dt = 0.5 * opts.resolution / top_speed
    accepted = attempts = 0
    for _ in range(opts.iterations):
        if clock() - t_start > opts.time_budget_s or current.duration < 2 * opts.min_window_s:
            break
        t1, t2 = np.sort(rng.uniform(0.0, current.duration, 2))
        if t2 - t1 < opts.min_window_s:
            continue
        attempts += 1
        q, qd, qdd = current.sample(np.array([t1, t2]))
        # the stretch's own states; velocities / accelerations on the limit by rounding are clipped
        qd = np.clip(qd, -vmax, vmax)
        qdd = np.clip(qdd, -amax, amax) if opts.keep_acceleration else np.zeros_like(qdd)
        inp.current_position, inp.current_velocity, inp.current_acceleration = list(q[0]), list(qd[0]), list(qdd[0])
        inp.target_position, inp.target_velocity, inp.target_acceleration = list(q[1]), list(qd[1]), list(qdd[1])
        ruckig_traj = Trajectory(dof)
        try:
            status = otg.calculate(inp, ruckig_traj)
        except RuckigError as exc:  # RuckigError: a numerically degenerate pair of states
            _log.debug("ruckig rejected a shortcut: %s", str(exc).splitlines()[:2])
            continue
        if status not in (Result.Working, Result.Finished):
            continue
        if ruckig_traj.duration > (t2 - t1) - opts.min_gain_s:
            continue
        piece = _RuckigPiece(ruckig_traj, {name: list(getattr(inp, name)) for name in _RUCKIG_FIELDS})
        # most candidates collide: a coarse look first (profile: sampling Ruckig and checking
        # every sample took 90 % of the time, on candidates mostly rejected)
        coarse = piece.sample(np.linspace(0.0, piece.duration, _COARSE_SAMPLES))[0]
        if np.any(coarse < lo - 1e-9) or np.any(coarse > hi + 1e-9):
            continue
        if not bool(np.all(checker.is_valid_batch(coarse))):
            continue
        n = max(2, math.ceil(piece.duration / dt) + 1)
        samples = piece.sample(np.linspace(0.0, piece.duration, n))[0]
        if np.any(samples < lo - 1e-9) or np.any(samples > hi + 1e-9):
            continue
        # test the first sample past every multiple of resolution / 2 of arc length, and the end
        arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(samples, axis=0), axis=1))))
        bins = np.floor(arc / (0.5 * opts.resolution)).astype(np.int64)
        test = np.union1d(np.flatnonzero(np.concatenate(([True], bins[1:] != bins[:-1]))), [n - 1])
        if not bool(np.all(checker.is_valid_batch(samples[test]))):
            continue
        current = current.splice(float(t1), float(t2), piece)
        accepted += 1
    elapsed = clock() - t_start
    _log.debug(
        "shortcut: %.3f -> %.3f s, %d of %d accepted in %.3f s", original, current.duration, accepted, attempts, elapsed
    )
    return ShortcutResult(current, current.duration, original, accepted, attempts, elapsed)
