"""Result objects of an RTSP plan and their JSON form.

The JSON keys of :meth:`RTSPResult.to_dict` are a stable contract (issue 5): ``status``,
``method``, ``points_requested``, ``points_reached``, ``unreachable``, ``sequence``,
``configurations``, ``execution_time_s``, ``planning_time_s``, ``breakdown_s``, ``clusters``.
Keys added later (never replacing one): ``trajectory`` (the executable motion sampled every
:data:`TRAJECTORY_PERIOD_S`: ``period_s``, ``t`` (T,) s, ``q`` (T, d) rad; what a viewer plays)
and the keyword fields of :meth:`RTSPResult.save_json` (the ``rtsp`` command adds ``cell``, the
cell and robot to reload).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

__all__ = ["STAGES", "TRAJECTORY_PERIOD_S", "RTSPResult", "SegmentResult", "SequenceResult"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

STAGES: tuple[str, ...] = ("ik", "assignment", "clustering", "tsp", "motion_planning", "parameterisation")
"""Stages of the timing breakdown, in pipeline order (seconds each)."""

TRAJECTORY_PERIOD_S = 0.05
"""Sampling period (s) of the ``trajectory`` key of the JSON form (every segment's end included)."""

SegmentStatus = Literal["direct", "planned", "failed"]


@dataclass(frozen=True)
class SequenceResult:
    """The sequencing part of a plan (no motion planning).

    ``order``: indices into the *reached* task points, in visiting order; ``configurations``
    (n,d): the configuration of each visited point, in order; ``labels`` (n,): cluster of each
    visited point, in order; ``clusters``: number of clusters; ``cost``: the sequencing metric
    summed home -> ... -> home; ``breakdown_s``: seconds per stage run.
    """

    order: IntArray
    configurations: FloatArray
    labels: IntArray
    clusters: int
    cost: float
    breakdown_s: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class SegmentResult:
    """One pose-to-pose motion: ``status`` is ``"direct"`` (the straight joint-space segment is
    free), ``"planned"`` (an OMPL planner found a path) or ``"failed"``; ``waypoints`` (m,d) the
    shortened path (after Ruckig shortcuts, the trajectory's positions at its piece boundaries and
    every 50 ms); ``duration_s`` its TOPP-RA duration; ``trajectory`` the time-parameterised
    object (``duration``, ``sample(t)``), None when failed; ``verified``: the independent re-check
    of collisions and limits passed."""

    status: SegmentStatus
    waypoints: FloatArray
    duration_s: float
    planning_time_s: float
    parameterisation_time_s: float
    verified: bool
    trajectory: Any = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (without the trajectory object)."""
        return {
            "status": self.status,
            "waypoints": self.waypoints.tolist(),
            "duration_s": self.duration_s,
            "planning_time_s": self.planning_time_s,
            "parameterisation_time_s": self.parameterisation_time_s,
            "verified": self.verified,
        }


@dataclass(frozen=True)
class RTSPResult:
    """A complete RTSP plan.

    ``status``: ``"success"`` (every segment planned and verified), ``"partial"`` (some segments
    failed), ``"sequenced"`` (motion planning not requested) or ``"failed"`` (nothing reachable);
    ``sequence``: task-point indices (into the requested points) in visiting order;
    ``configurations`` (n,d) in the same order; ``labels``: cluster of each visited point;
    ``execution_time_s``: sum of the segment durations; ``planning_time_s``: wall time of the
    whole plan; ``breakdown_s``: seconds per stage of :data:`STAGES`.
    """

    status: str
    method: str
    points_requested: int
    unreachable: IntArray
    sequence: IntArray
    configurations: FloatArray
    labels: IntArray
    clusters: int
    home: FloatArray
    execution_time_s: float
    planning_time_s: float
    breakdown_s: dict[str, float]
    segments: tuple[SegmentResult, ...] = ()
    estimated_cost: float = float("nan")
    message: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    points: FloatArray | None = field(default=None, repr=False)
    """The requested task points (N,3), when known (for plots)."""

    @property
    def points_reached(self) -> int:
        """Number of task points visited."""
        return int(self.sequence.size)

    def path_configurations(self) -> FloatArray:
        """home, the visited configurations, home: shape (n+2, d)."""
        return np.vstack([self.home[None, :], self.configurations, self.home[None, :]])

    def sample(self, period: float) -> tuple[FloatArray, FloatArray]:
        """Sample the concatenated trajectories every ``period`` seconds: times (T,), positions (T,d).

        Failed segments contribute nothing (the plan is then not executable as a whole).
        """
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period}")
        times: list[FloatArray] = []
        qs: list[FloatArray] = []
        offset = 0.0
        for seg in self.segments:
            traj = seg.trajectory
            if traj is None or seg.duration_s <= 0:
                continue
            t = np.arange(0.0, seg.duration_s, period)
            t = np.append(t, seg.duration_s)
            out = traj.sample(t)
            q = np.asarray(out[0] if isinstance(out, tuple) else out, dtype=np.float64).reshape(t.size, -1)
            if times:
                t, q = t[1:], q[1:]  # the first sample repeats the previous segment's last one
            times.append(t + offset)
            qs.append(q)
            offset += seg.duration_s
        if not times:
            return np.zeros(0), np.zeros((0, self.home.size))
        return np.concatenate(times), np.vstack(qs)

    def to_dict(self, include_segments: bool = True) -> dict[str, Any]:
        """JSON-friendly dict holding the contract keys (and the segments when asked)."""
        out: dict[str, Any] = {
            "status": self.status,
            "method": self.method,
            "points_requested": self.points_requested,
            "points_reached": self.points_reached,
            "unreachable": self.unreachable.tolist(),
            "sequence": self.sequence.tolist(),
            "configurations": self.configurations.tolist(),
            "labels": self.labels.tolist(),
            "execution_time_s": self.execution_time_s,
            "planning_time_s": self.planning_time_s,
            "breakdown_s": dict(self.breakdown_s),
            "clusters": self.clusters,
            "home": self.home.tolist(),
            "estimated_cost": self.estimated_cost,
            "message": self.message,
            "extra": self.extra,
        }
        if self.points is not None:
            out["points"] = self.points.tolist()
        if include_segments:
            out["segments"] = [s.to_dict() for s in self.segments]
            t, q = self.sample(TRAJECTORY_PERIOD_S)
            if t.size:
                out["trajectory"] = {"period_s": TRAJECTORY_PERIOD_S, "t": t.tolist(), "q": q.tolist()}
        return out

    def save_json(self, path: str | Path, include_segments: bool = True, **fields: Any) -> None:
        """Write :meth:`to_dict` as JSON (NaN written as null); ``fields`` are further top-level
        keys (e.g. ``cell``: what to reload the cell by), which cannot replace one of ours."""
        data = self.to_dict(include_segments)
        clash = sorted(set(fields) & set(data))
        if clash:
            raise ValueError(f"save_json: fields {clash} would replace keys of the result")
        data.update(fields)
        Path(path).write_text(json.dumps(_nan_to_none(data), indent=1))


def _nan_to_none(value: Any) -> Any:
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _nan_to_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_nan_to_none(v) for v in value]
    return value
