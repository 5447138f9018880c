"""Is a d-Cluster-RTSP scenario feasible at all?  Two necessary conditions (thesis 7.4.2 setup).

A moving-obstacle scenario can be one that no guard survives: the obstacle starts inside the arm
(the session-8 drone seed 11: the random walk began 0.106 m deep in the arm at home), or its path
crosses a part of the arm that no joint moves out of the way (ERICA seeds 11 and 17: the ball
passes through the base link, where each of 300 sampled postures touches it).  A benchmark that
counts their collisions measures its scenario generator, not the executor; they are rejected
before the run and recorded with the reason.

:func:`check_scenario` tests, in this order:

1. ``start_clearance``: over the obstacle's first ``start_window_s`` seconds its distance to the
   arm standing at home (where every run starts) stays above ``start_clearance_m``.  The guard
   senses the obstacle only from t = 0; closer than that it has no time to react.
2. ``posture_clearance``: at every instant of the obstacle's path (``time_step_s`` apart, up to
   ``horizon_s``) at least one of ``postures`` sampled arm postures (home, then statically valid
   random ones, seeded) is clear of it.  When none is, the arm cannot be anywhere safe at that
   instant, whatever it does before: infeasible for any guard.  The test is necessary, not
   sufficient (a clear posture may be unreachable in time), and sampled: a posture clear of the
   obstacle that the sample misses makes a rejection too many (the detail names the instant and
   the obstacle's position, so it can be checked).

The obstacle is tested at its true pose with its true shape (no planning margin): the rejection is
about geometry, not about the executor's margins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.collision import ArmCollisionChecker
from robots.arm.obstacle_distance import ObstacleDistance
from robots.errors import InvalidInputError
from tasks.rtsp.dynamic_scenario import DynamicScenario

__all__ = ["Feasibility", "FeasibilityOptions", "check_scenario", "obstacle_poses", "sample_postures"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FeasibilityOptions:
    """Options of :func:`check_scenario`.

    ``start_window_s``: the obstacle's first seconds (s) tested against the arm at home;
    ``start_clearance_m``: the smallest distance (m) between them then; ``postures``: sampled arm
    postures (home included) for the posture test; ``time_step_s``: spacing (s) of the instants
    tested along the obstacle's path; ``horizon_s``: the last instant (s) tested (None: the end of
    a scripted path, or ``default_horizon_s`` for a looping or long one); ``default_horizon_s``
    (s); ``seed``: of the posture sample.
    """

    start_window_s: float = 0.1
    start_clearance_m: float = 0.0
    postures: int = 300
    time_step_s: float = 0.05
    horizon_s: float | None = None
    default_horizon_s: float = 300.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("start_window_s", "start_clearance_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name} must be >= 0, got {value}")
        for name in ("time_step_s", "default_horizon_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidInputError(f"{name} must be > 0 s, got {value}")
        if self.horizon_s is not None and not (math.isfinite(self.horizon_s) and self.horizon_s >= 0):
            raise InvalidInputError(f"horizon_s must be >= 0 s or None, got {self.horizon_s}")
        if self.postures < 1:
            raise InvalidInputError(f"postures must be >= 1, got {self.postures}")


@dataclass(frozen=True)
class Feasibility:
    """The verdict: ``feasible``; ``reason`` (``""``, ``"start_clearance"`` or
    ``"posture_clearance"``); ``detail`` (what was found); ``time_s``: the instant (s) of the
    failure (None when feasible); ``start_clearance_m``: the smallest distance (m) between the arm
    at home and the obstacle over the start window; ``postures``: the sampled postures used;
    ``instants``: instants tested along the path."""

    feasible: bool
    reason: str
    detail: str
    time_s: float | None
    start_clearance_m: float
    postures: int
    instants: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "feasible": self.feasible,
            "reason": self.reason,
            "detail": self.detail,
            "time_s": self.time_s,
            "start_clearance_m": self.start_clearance_m,
            "postures": self.postures,
            "instants": self.instants,
        }


def _horizon(scenario: DynamicScenario, options: FeasibilityOptions) -> float:
    if options.horizon_s is not None:
        return options.horizon_s
    traj = scenario.obstacle.trajectory
    if traj is None:
        return 0.0
    end = float(traj.times[-1])
    return options.default_horizon_s if traj.loop or end > options.default_horizon_s else end


def obstacle_poses(obstacle: Any, times: FloatArray) -> FloatArray:
    """The obstacle's poses (T, 4, 4) at ``times`` (s), interpolated in one pass
    (``Obstacle.pose_at`` rebuilds its arrays on every call: 4 ms for a 900 s random walk)."""
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    poses = np.repeat(np.asarray(obstacle.pose, dtype=np.float64)[None], t.size, axis=0)
    traj = obstacle.trajectory
    if traj is None or t.size == 0:
        return poses
    knots = np.asarray(traj.times, dtype=np.float64)
    raw = np.asarray(traj.offsets, dtype=np.float64)
    if traj.loop and knots[-1] > 0:
        t = np.fmod(t, knots[-1])
    for k in range(raw.shape[1]):
        poses[:, k, 3] += np.interp(t, knots, raw[:, k])
    return poses


def sample_postures(model: Any, static_checker: Any, home: FloatArray, count: int, seed: int) -> FloatArray:
    """``count`` postures (count, dof): ``home``, then uniformly random statically valid ones (the
    joint ranges clipped to one turn), drawn from a generator seeded with ``seed``."""
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(model.lower, -math.pi), np.minimum(model.upper, math.pi)
    rows = [np.asarray(home, dtype=np.float64)[None, :]]
    have, tries = 1, 0
    while have < count and tries < 20:
        q = rng.uniform(lo, hi, size=(max(64, 2 * (count - have)), model.dof))
        q = q[np.asarray(static_checker.is_valid_batch(q), dtype=bool)][: count - have]
        rows.append(q)
        have += q.shape[0]
        tries += 1
    return np.vstack(rows)


def check_scenario(
    model: Any,
    static_checker: Any,
    static_obstacles: tuple[Any, ...],
    home: FloatArray,
    scenario: DynamicScenario,
    options: FeasibilityOptions | None = None,
) -> Feasibility:
    """Test ``scenario`` on the arm ``model`` (static world ``static_obstacles``, checked by
    ``static_checker``; the run starts at ``home``): see the module doc."""
    opts = options if options is not None else FeasibilityOptions()
    ob = scenario.obstacle
    still = replace(ob, hidden=False, trajectory=None)
    home = np.asarray(home, dtype=np.float64)
    # 1. the start: the arm at home against the obstacle's first seconds
    distance = ObstacleDistance(model, still)
    times = np.arange(0.0, opts.start_window_s + 1e-9, min(opts.time_step_s, 0.01))
    start_min = math.inf
    for t, pose in zip(times, obstacle_poses(ob, times), strict=True):
        distance.set_pose(pose)
        d = distance.distance(home)
        start_min = min(start_min, d)
        if d <= opts.start_clearance_m:
            xyz = np.round(pose[:3, 3], 3).tolist()
            return Feasibility(
                False,
                "start_clearance",
                f"the obstacle at {xyz} is {d:.3f} m from the arm at home at t = {t:.2f} s "
                f"(needs > {opts.start_clearance_m} m over the first {opts.start_window_s} s)",
                float(t),
                start_min,
                0,
                0,
            )
    # 2. along the path: some sampled posture clear of the obstacle at every instant
    postures = sample_postures(model, static_checker, home, opts.postures, opts.seed)
    checker = ArmCollisionChecker(model, (*static_obstacles, still))
    instants = np.arange(0.0, _horizon(scenario, opts) + 1e-9, opts.time_step_s)
    # a few postures clear at an earlier instant are tried one by one before the whole sample
    # (the obstacle moves little between instants): the batch runs only when all of them touch
    recent: list[int] = [0]
    for t, pose in zip(instants, obstacle_poses(ob, instants), strict=True):
        checker.set_obstacle_pose(ob.name, pose)
        if any(checker.is_valid(postures[i]) for i in recent):
            continue
        ok = np.flatnonzero(np.asarray(checker.is_valid_batch(postures), dtype=bool))
        if ok.size:
            recent = ok[np.linspace(0, ok.size - 1, min(6, ok.size)).astype(int)].tolist()
            continue
        xyz = np.round(pose[:3, 3], 3).tolist()
        return Feasibility(
            False,
            "posture_clearance",
            f"at t = {t:.2f} s (obstacle at {xyz}) none of {postures.shape[0]} sampled postures is clear of it",
            float(t),
            start_min,
            int(postures.shape[0]),
            int(instants.size),
        )
    return Feasibility(True, "", "", None, start_min, int(postures.shape[0]), int(instants.size))
