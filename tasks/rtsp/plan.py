"""The staged RTSP plan: every stage of Algorithm 4 kept, per cluster, and its JSON form.

:class:`RTSPPlan` holds, in pipeline order: the IK sets (every collision-free solution of every
requested point) -> the assignment (one configuration per reached point, Algorithm 5) -> the
clusters (labels, centroids in joint space) -> the global cluster tour (cluster order, entry and
exit points) -> one :class:`ClusterTour` per cluster (point order, chosen IK row and configuration
per point) -> one :class:`ClusterMotion` per cluster (its entry move and its inner moves, each a
:class:`~tasks.rtsp.result.SegmentResult` with its own status, trajectory and timing) and the move
back home.  The stage functions that fill it (each callable on its own, the per-cluster ones for
one cluster) are in :mod:`tasks.rtsp.stages`; :meth:`RTSPPlan.to_result` gives the
:class:`~tasks.rtsp.result.RTSPResult` of the plan.

The JSON form (:meth:`RTSPPlan.save_json`, schema ``ompl_tamp/schemas/rtsp_plan.schema.json``)
keeps every stage; a trajectory is stored as its samples every :data:`PLAN_TRAJECTORY_PERIOD_S`
(and at its end) and reloaded as a :class:`SampledTrajectory` (linear between the samples).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.home_recovery import HomeRecovery
from tasks.rtsp.motion_options import MotionOptions
from tasks.rtsp.options import ClusterRTSP
from tasks.rtsp.recovery import PostureRecovery
from tasks.rtsp.result import STAGES, RTSPResult, SegmentResult

__all__ = [
    "PLAN_FORMAT",
    "PLAN_TRAJECTORY_PERIOD_S",
    "Assignment",
    "ClusterMotion",
    "ClusterTour",
    "Clusters",
    "GlobalTour",
    "RTSPPlan",
    "SampledTrajectory",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

PLAN_FORMAT = "ompl-tamp rtsp plan 1"
"""The ``format`` key of the JSON form."""

PLAN_TRAJECTORY_PERIOD_S = 0.01
"""Sampling period (s) of the trajectories in the JSON form."""


@dataclass(frozen=True)
class Assignment:
    """Stage 2: ``choice`` (n,) the IK row and ``configurations`` (n, d) of every reached point
    (aligned with :attr:`RTSPPlan.reached`)."""

    choice: IntArray
    configurations: FloatArray


@dataclass(frozen=True)
class Clusters:
    """Stage 3: ``labels`` (n,) the cluster of every reached point (aligned with
    :attr:`RTSPPlan.reached`); ``centroids`` (k, d) the mean assigned configuration of each (rad)."""

    labels: IntArray
    centroids: FloatArray

    @property
    def count(self) -> int:
        """Number of clusters (labels in use)."""
        return int(np.unique(self.labels).size)


@dataclass(frozen=True)
class GlobalTour:
    """Stage 4: ``cluster_order`` the clusters in visiting order; ``entry_points`` /
    ``exit_points`` the requested-point index where each visited cluster is entered and left."""

    cluster_order: IntArray
    entry_points: IntArray
    exit_points: IntArray


@dataclass(frozen=True)
class ClusterTour:
    """Stage 5, one cluster: ``points`` the requested-point indices in visiting order, ``choice``
    the IK row and ``configurations`` (m, d) the configuration at each; ``start_configuration``
    the configuration the tour was solved from when it was re-planned from a given state (None:
    from the cluster's entry point)."""

    cluster: int
    points: IntArray
    choice: IntArray
    configurations: FloatArray
    start_configuration: FloatArray | None = None


@dataclass(frozen=True)
class ClusterMotion:
    """Stage 6, one cluster: ``segments[0]`` the entry move from ``start_configuration`` to the
    first point, then one move per next point; ``planning_time_s`` the wall time of all of them;
    ``recoveries`` the failed moves and how each was recovered (:mod:`tasks.rtsp.recovery`: the
    cluster's tour then holds the re-chosen rows, without the points left unreached)."""

    cluster: int
    start_configuration: FloatArray
    segments: tuple[SegmentResult, ...]
    planning_time_s: float
    recoveries: tuple[PostureRecovery, ...] = ()

    @property
    def verified(self) -> bool:
        """Every segment planned and passed the independent check."""
        return all(s.status != "failed" and s.verified for s in self.segments)

    @property
    def duration_s(self) -> float:
        """Sum of the segment durations (NaN when one failed)."""
        return float(sum(s.duration_s for s in self.segments)) if self.segments else 0.0


class SampledTrajectory:
    """A trajectory given by samples (times (T,), positions (T, d)), linear in between: what a
    reloaded plan executes (the planned trajectories sampled every ``PLAN_TRAJECTORY_PERIOD_S``)."""

    status = "ok"

    def __init__(self, times: FloatArray, positions: FloatArray) -> None:
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        q = np.asarray(positions, dtype=np.float64)
        if q.ndim != 2 or q.shape[0] != t.size or t.size == 0 or np.any(np.diff(t) < 0):
            raise InvalidInputError(
                f"trajectory samples: expected (T,) times and (T, d) positions, got {t.shape}, {q.shape}"
            )
        self.times = t
        self.positions = q
        self.duration = float(t[-1])

    def sample(self, t: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Positions, velocities and accelerations (T, d) at the times ``t``."""
        tt = np.clip(np.atleast_1d(np.asarray(t, dtype=np.float64)), 0.0, self.duration)
        dof = self.positions.shape[1]
        q = np.column_stack([np.interp(tt, self.times, self.positions[:, j]) for j in range(dof)])
        v = np.zeros_like(q)
        if self.times.size > 1 and np.all(np.diff(self.times) > 0):
            knots: FloatArray = np.gradient(self.positions, self.times, axis=0)
            v = np.column_stack([np.interp(tt, self.times, knots[:, j]) for j in range(dof)])
        return q, v, np.zeros_like(q)


@dataclass
class RTSPPlan:
    """Every stage of one RTSP plan (filled by :mod:`tasks.rtsp.stages`; None: not run yet).

    ``points``/``normals`` (N, 3) the requested task points; ``home`` (d,); ``velocity_limits`` /
    ``acceleration_limits`` the scaled limits the trajectories use; ``joint_weights`` Eq. 6.1's
    w_j; ``home_point`` the TCP at home; ``ik_sets`` one (S_i, d) array per requested point;
    ``sequencing_cost`` the tour length in the sequencing metric; ``breakdown_s`` seconds per stage.
    """

    options: ClusterRTSP
    points: FloatArray
    normals: FloatArray
    home: FloatArray
    velocity_limits: FloatArray
    acceleration_limits: FloatArray
    joint_weights: FloatArray
    home_point: FloatArray
    ik_sets: list[FloatArray] | None = None
    assignment: Assignment | None = None
    clusters: Clusters | None = None
    global_tour: GlobalTour | None = None
    cluster_tours: dict[int, ClusterTour] = field(default_factory=dict)
    motions: dict[int, ClusterMotion] = field(default_factory=dict)
    return_segment: SegmentResult | None = None
    return_recovery: HomeRecovery | None = None
    """The move home's recovery when it failed (:mod:`tasks.rtsp.home_recovery`)."""
    sequencing_cost: float = math.nan
    breakdown_s: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    distances: FloatArray | None = field(default=None, repr=False)
    """Cache (not saved): the node matrix ``[home, reached...]`` of the tours, in the tour metric."""

    @property
    def dof(self) -> int:
        """Joints of the arm."""
        return int(self.home.size)

    @property
    def reached(self) -> IntArray:
        """Requested-point indices with at least one collision-free IK solution."""
        if self.ik_sets is None:
            raise InvalidInputError("the plan has no IK stage yet (run tasks.rtsp.stages.solve_ik)")
        return np.flatnonzero(np.array([np.shape(s)[0] > 0 for s in self.ik_sets], dtype=bool)).astype(np.intp)

    @property
    def unreachable(self) -> IntArray:
        """Requested-point indices without a collision-free IK solution."""
        if self.ik_sets is None:
            raise InvalidInputError("the plan has no IK stage yet (run tasks.rtsp.stages.solve_ik)")
        return np.flatnonzero(np.array([np.shape(s)[0] == 0 for s in self.ik_sets], dtype=bool)).astype(np.intp)

    def cluster_members(self, cluster: int) -> IntArray:
        """Requested-point indices of ``cluster``."""
        if self.clusters is None:
            raise InvalidInputError("the plan has no clustering stage yet")
        return self.reached[self.clusters.labels == cluster]

    def visit_order(self) -> list[int]:
        """The clusters in visiting order (the global tour's)."""
        if self.global_tour is None:
            raise InvalidInputError("the plan has no global tour yet")
        return [int(c) for c in self.global_tour.cluster_order]

    def sequence(self) -> IntArray:
        """Requested-point indices in visiting order (every cluster tour along the global tour)."""
        parts = [self.cluster_tours[c].points for c in self.visit_order() if c in self.cluster_tours]
        return np.concatenate(parts).astype(np.intp) if parts else np.zeros(0, np.intp)

    def configurations(self) -> FloatArray:
        """(n, d) configurations in visiting order."""
        parts = [self.cluster_tours[c].configurations for c in self.visit_order() if c in self.cluster_tours]
        return np.vstack(parts) if parts else np.zeros((0, self.dof))

    def labels(self) -> IntArray:
        """Cluster of each visited point, in visiting order."""
        parts = [
            np.full(self.cluster_tours[c].points.size, c, np.intp)
            for c in self.visit_order()
            if c in self.cluster_tours
        ]
        return np.concatenate(parts) if parts else np.zeros(0, np.intp)

    def segments(self) -> tuple[SegmentResult, ...]:
        """Every planned segment in execution order (the clusters', then the move home)."""
        out: list[SegmentResult] = []
        for c in self.visit_order():
            if c in self.motions:
                out.extend(self.motions[c].segments)
        if self.return_segment is not None:
            out.append(self.return_segment)
        return tuple(out)

    def recoveries(self) -> tuple[PostureRecovery, ...]:
        """Every posture recovery of the motion stage, in execution order."""
        return tuple(r for c in self.visit_order() if c in self.motions for r in self.motions[c].recoveries)

    def motion_unreached(self) -> IntArray:
        """Requested-point indices with IK solutions of which no move reached any posture tried."""
        return np.array(sorted(r.point for r in self.recoveries() if not r.recovered), dtype=np.intp)

    def recovery_summary(self) -> dict[str, Any]:
        """The recoveries in short: how many moves failed and were recovered, the points re-chosen
        (their IK row changed) and the points left unreached; every record."""
        recs = self.recoveries()
        home = self.return_recovery
        return {
            "failed_moves": len(recs) + (home is not None),
            "recovered": sum(r.recovered for r in recs) + (home is not None and home.recovered),
            "unreached": self.motion_unreached().tolist(),
            "rechosen_points": sorted({p for r in recs for p in (r.point, *r.rechosen) if r.recovered}),
            "planning_time_s": float(sum(r.planning_time_s for r in recs)),
            "records": [r.to_dict() for r in recs],
            "home": None if home is None else home.to_dict(),
        }

    def to_result(self, planning_time_s: float, extra: dict[str, Any] | None = None) -> RTSPResult:
        """The :class:`RTSPResult` of the plan (``planning_time_s``: its wall time)."""
        from tasks.rtsp.metrics import time_metric_cost

        opts = self.options
        configs = self.configurations()
        segments = self.segments()
        status, execution, message = "sequenced", math.nan, ""
        if opts.plan_motion:
            failed = [i for i, s in enumerate(segments) if s.status == "failed"]
            unverified = [i for i, s in enumerate(segments) if s.status != "failed" and not s.verified]
            execution = float(sum(s.duration_s for s in segments if s.status != "failed"))
            status = "success" if not failed and not unverified else "partial"
            if failed or unverified:
                message = f"{len(failed)} segments failed, {len(unverified)} failed the independent check"
        lost = self.motion_unreached() if opts.plan_motion else np.zeros(0, np.intp)
        if lost.size:
            note = (
                f"{lost.size} points with IK solutions left unreached: no move reached any posture "
                f"tried ({lost.tolist()})"
            )
            message = f"{message}; {note}" if message else note
        sizes = [np.shape(s)[0] for s in (self.ik_sets or [])]
        info: dict[str, Any] = {
            "ik_solutions": int(sum(sizes)),
            "sequencing_cost": self.sequencing_cost,
            "segments": {k: sum(s.status == k for s in segments) for k in ("direct", "planned", "failed")},
            "solver": opts.solver,
            "metric": opts.metric,
            "cluster_order": opts.cluster_order,
            "planner": opts.motion.planner,
            "joint_weights": self.joint_weights.tolist(),
            "home_point": self.home_point.tolist(),
            "ik_sampling": opts.ik_sampling,
            "posture_recovery": self.recovery_summary() if opts.plan_motion else None,
        }
        info.update(extra or {})
        return RTSPResult(
            status=status,
            method=opts.method,
            points_requested=int(self.points.shape[0]),
            # without an IK solution, or (motion_unreached) with none a move reached
            unreachable=np.union1d(self.unreachable, lost).astype(np.intp),
            sequence=self.sequence(),
            configurations=configs,
            labels=self.labels(),
            clusters=self.clusters.count if self.clusters is not None else 0,
            home=self.home,
            execution_time_s=execution,
            planning_time_s=planning_time_s,
            breakdown_s=dict(self.breakdown_s),
            segments=segments,
            estimated_cost=time_metric_cost(configs, self.home, self.velocity_limits, self.acceleration_limits),
            message=message,
            extra=info,
            points=self.points,
        )

    # ---- JSON ---------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form of every stage (NaN as None by :meth:`save_json`)."""
        out: dict[str, Any] = {
            "format": PLAN_FORMAT,
            "options": _options_to_dict(self.options),
            "points": self.points.tolist(),
            "normals": self.normals.tolist(),
            "home": self.home.tolist(),
            "velocity_limits": self.velocity_limits.tolist(),
            "acceleration_limits": self.acceleration_limits.tolist(),
            "joint_weights": self.joint_weights.tolist(),
            "home_point": self.home_point.tolist(),
            "ik_sets": None if self.ik_sets is None else [np.asarray(s).tolist() for s in self.ik_sets],
            "assignment": None
            if self.assignment is None
            else {"choice": self.assignment.choice.tolist(), "configurations": self.assignment.configurations.tolist()},
            "clusters": None
            if self.clusters is None
            else {"labels": self.clusters.labels.tolist(), "centroids": self.clusters.centroids.tolist()},
            "global_tour": None
            if self.global_tour is None
            else {
                "cluster_order": self.global_tour.cluster_order.tolist(),
                "entry_points": self.global_tour.entry_points.tolist(),
                "exit_points": self.global_tour.exit_points.tolist(),
            },
            "cluster_tours": [
                {
                    "cluster": t.cluster,
                    "points": t.points.tolist(),
                    "choice": t.choice.tolist(),
                    "configurations": t.configurations.tolist(),
                    "start_configuration": None if t.start_configuration is None else t.start_configuration.tolist(),
                }
                for t in self.cluster_tours.values()
            ],
            "motions": [
                {
                    "cluster": m.cluster,
                    "start_configuration": m.start_configuration.tolist(),
                    "planning_time_s": m.planning_time_s,
                    "segments": [_segment_to_dict(s) for s in m.segments],
                    "recoveries": [r.to_dict() for r in m.recoveries],
                }
                for m in self.motions.values()
            ],
            "return_segment": None if self.return_segment is None else _segment_to_dict(self.return_segment),
            "return_recovery": None if self.return_recovery is None else self.return_recovery.to_dict(),
            "sequencing_cost": self.sequencing_cost,
            "breakdown_s": dict(self.breakdown_s),
        }
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RTSPPlan:
        """The plan of :meth:`to_dict` (trajectories as :class:`SampledTrajectory`)."""
        if data.get("format") != PLAN_FORMAT:
            raise InvalidInputError(f"RTSP plan: expected format '{PLAN_FORMAT}', got {data.get('format')!r}")

        def arr(value: Any, dtype: Any = np.float64) -> Any:
            return np.asarray(value, dtype=dtype)

        d = len(data["home"])
        plan = cls(
            options=_options_from_dict(data["options"]),
            points=arr(data["points"]).reshape(-1, 3),
            normals=arr(data["normals"]).reshape(-1, 3),
            home=arr(data["home"]),
            velocity_limits=arr(data["velocity_limits"]),
            acceleration_limits=arr(data["acceleration_limits"]),
            joint_weights=arr(data["joint_weights"]),
            home_point=arr(data["home_point"]),
            ik_sets=None if data["ik_sets"] is None else [arr(s).reshape(-1, d) for s in data["ik_sets"]],
            sequencing_cost=_float(data.get("sequencing_cost")),
            breakdown_s={k: float(v) for k, v in data["breakdown_s"].items()},
        )
        if data["assignment"] is not None:
            a = data["assignment"]
            plan.assignment = Assignment(arr(a["choice"], np.intp), arr(a["configurations"]).reshape(-1, d))
        if data["clusters"] is not None:
            c = data["clusters"]
            plan.clusters = Clusters(arr(c["labels"], np.intp), arr(c["centroids"]).reshape(-1, d))
        if data["global_tour"] is not None:
            g = data["global_tour"]
            plan.global_tour = GlobalTour(
                arr(g["cluster_order"], np.intp), arr(g["entry_points"], np.intp), arr(g["exit_points"], np.intp)
            )
        for t in data["cluster_tours"]:
            start = t.get("start_configuration")
            plan.cluster_tours[int(t["cluster"])] = ClusterTour(
                int(t["cluster"]),
                arr(t["points"], np.intp),
                arr(t["choice"], np.intp),
                arr(t["configurations"]).reshape(-1, d),
                None if start is None else arr(start),
            )
        for m in data["motions"]:
            plan.motions[int(m["cluster"])] = ClusterMotion(
                int(m["cluster"]),
                arr(m["start_configuration"]),
                tuple(_segment_from_dict(s, d) for s in m["segments"]),
                float(m["planning_time_s"]),
                tuple(PostureRecovery.from_dict(r) for r in m.get("recoveries", ())),
            )
        if data["return_segment"] is not None:
            plan.return_segment = _segment_from_dict(data["return_segment"], d)
        if data.get("return_recovery") is not None:
            plan.return_recovery = HomeRecovery.from_dict(data["return_recovery"])
        return plan

    def save_json(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as JSON (NaN written as null)."""
        from tasks.rtsp.result import _nan_to_none

        Path(path).write_text(json.dumps(_nan_to_none(self.to_dict())))

    @classmethod
    def load_json(cls, path: str | Path) -> RTSPPlan:
        """Read a plan written by :meth:`save_json`."""
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InvalidInputError(f"{path}: expected an RTSP plan JSON file ({exc})") from None
        if not isinstance(data, dict):
            raise InvalidInputError(f"{path}: expected a JSON object, got {type(data).__name__}")
        return cls.from_dict(data)


def _float(value: Any) -> float:
    return math.nan if value is None else float(value)


def _options_to_dict(options: ClusterRTSP) -> dict[str, Any]:
    out = asdict(options)
    out["joint_weights"] = None if options.joint_weights is None else list(options.joint_weights)
    return out


def _options_from_dict(data: dict[str, Any]) -> ClusterRTSP:
    values = dict(data)
    values["motion"] = MotionOptions(**values["motion"])
    if values.get("joint_weights") is not None:
        values["joint_weights"] = tuple(float(w) for w in values["joint_weights"])
    return ClusterRTSP(**values)


def _segment_to_dict(segment: SegmentResult) -> dict[str, Any]:
    out = segment.to_dict()
    traj = segment.trajectory
    if traj is not None and segment.status != "failed" and math.isfinite(segment.duration_s):
        t = np.append(np.arange(0.0, segment.duration_s, PLAN_TRAJECTORY_PERIOD_S), segment.duration_s)
        sampled = traj.sample(t)
        q = np.asarray(sampled[0] if isinstance(sampled, tuple) else sampled, dtype=np.float64).reshape(t.size, -1)
        out["samples"] = {"t": t.tolist(), "q": q.tolist()}
    return out


def _segment_from_dict(data: dict[str, Any], dof: int) -> SegmentResult:
    samples = data.get("samples")
    traj = None
    if samples is not None:
        traj = SampledTrajectory(np.asarray(samples["t"]), np.asarray(samples["q"]).reshape(-1, dof))
    return SegmentResult(
        data["status"],
        np.asarray(data["waypoints"], dtype=np.float64).reshape(-1, dof),
        _float(data["duration_s"]),
        float(data["planning_time_s"]),
        float(data["parameterisation_time_s"]),
        bool(data["verified"]),
        traj,
    )
