"""d-Cluster-RTSP (thesis 7.3.2): execute a Cluster-RTSP plan while an unknown obstacle flies through the cell.

Python API::

    from robots.arm.cells import load_cell
    from tasks.rtsp.dynamic import DynamicOptions, DynamicRTSP
    from tasks.rtsp.dynamic_scenario import load_dynamic_scenario

    cell = load_cell("A", points=60, seed=1)
    run = DynamicRTSP(cell, load_dynamic_scenario("drone.yaml"), DynamicOptions(seed=1))
    run.step(5.0)                        # five simulated seconds
    run.set_obstacle_pose(pose)          # the obstacle jumps (a user moves it)
    result = run.run()                   # to the end
    print(result.collisions, [e.kind for e in result.events])

Before execution, Cluster-RTSP runs up to the global cluster tour (IK sets, assignment,
clusters, tour: :func:`tasks.rtsp.pipeline.plan_task` without motion planning) and plans the
first sub-task's motions.  Then, in simulated time at ``control_period_s``, each sub-task
(cluster) has its motions planned when it starts and is executed; every sensing period the
remaining plan of the sub-task is re-validated against the obstacle's sensed pose (grown by the
planning margin):

- a target configuration that collides is reassigned (Algorithm 6,
  :mod:`tasks.rtsp.reassignment`); the point then joins the cluster of the nearest centroid
  (Algorithm 7, line 13); in the current one the remaining points are re-sequenced and their
  motions re-planned from the arm's state (``subtask_replan``), in a later one it waits there;
- a blocked segment is halted along its own path and re-planned from where the arm stopped
  (``trajectory_replan``; velocity continuous through the stop);
- a point with no free stored configuration, or no motion, goes to the unreachable list and is
  retried at the end of its sub-task and, until ``final_retry_s``, at the end of the task.

Safety (:mod:`tasks.rtsp.dynamic_guard`): every sensing also tests the arm's commitment against
the obstacle's reachable set (its speed bound); failing that the arm stops or escapes, also when
it is standing still.  Every executed state is checked against the obstacle's TRUE pose at that
time and the static world (``collisions`` of the result).  Re-planning holds the arm for the
measured wall time of the computation (``planning_delay="measured"``), watched by the guard.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Generator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.collision import ArmCollisionChecker
from robots.arm.obstacle_distance import ObstacleDistance
from robots.errors import InvalidInputError
from tasks.rtsp.dynamic_guard import BrakedMotion, EscapePlanner, Motion, TimedMotion, brake_time
from tasks.rtsp.dynamic_plan import TaskPlan, initial_plan
from tasks.rtsp.dynamic_result import DynamicEvent, DynamicResult
from tasks.rtsp.dynamic_scenario import DynamicScenario, inflated, shape_half_extents
from tasks.rtsp.motion import MotionOptions, SegmentPlanner
from tasks.rtsp.reassignment import ReassignmentOptions, population_centroids, reassign_configurations
from tasks.rtsp.tsp import solve_path

__all__ = ["DynamicOptions", "DynamicRTSP", "replanning_motion_options"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
Steps = Generator[None, None, Any]

PENDING, VISITED, UNREACHABLE, REMOVED = 0, 1, 2, 3


def replanning_motion_options() -> MotionOptions:
    """Motion options of the re-planning routines: one short RRT-Connect try, then LBKPIECE1 and
    one retreat attempt; no extra queries; a short shortcut budget (they run while the arm waits)."""
    return MotionOptions(
        time_limit=0.5,
        first_time_limit=0.2,
        attempts=1,
        fallback_time_limit=0.3,
        improve_queries=0,
        shortcut_iterations=60,
        shortcut_time=0.08,
        simplify_time=0.05,
    )


@dataclass(frozen=True)
class DynamicOptions:
    """Options of :class:`DynamicRTSP`.

    ``control_period_s``: execution step (s); ``safety_margin_m``: clearance (m) kept beyond the
    obstacle's predicted position; ``planning_margin_m``: growth (m) of the sensed obstacle in
    the planner's checks (None: ``speed * (sensing period + 0.2 s) + safety_margin_m``);
    ``escape_candidates``: random configurations tried per escape search; ``escape_hold_s``:
    the horizon (s from now) over which escape moves and holding still are compared;
    ``escape_limit_scale``: the fraction of the robot's hard velocity and acceleration limits an
    escape move uses (the planned motions use the motion options' smaller scales);
    ``lookahead``: plan the next sub-task's motions while the current one executes (False: when
    it starts, the arm idling meanwhile); ``escape_switch_m``: by how much (m) a new escape must
    beat the running one's score when that one fails its re-test; ``hold_lead_s``: a still arm
    escapes when the obstacle could reach it within a sensing period plus this lead (s);
    ``final_retry_s``: how long (simulated s) the unreachable list is retried at the end of the
    task; ``retry_period_s``: wait between two final retries (s);
    ``max_segment_attempts``: tries per point before it goes to the unreachable list;
    ``recluster_share``: reserved for periodic re-clustering (must be None: not implemented);
    ``planning_delay``: ``"measured"`` (the arm holds for the wall time of each re-plan) or
    ``"none"``; ``max_time_s``: simulated time limit of the execution (s); ``trace_period_s``:
    spacing of the recorded states (s); ``prediction_uncertainty``: how far (a fraction of the
    obstacle's travel at its speed bound) it may stray from the straight line of its estimated
    velocity in the guard's predictions (1: its whole reachable set); ``cluster``: the
    Cluster-RTSP options of the initial plan (``plan_motion`` is ignored); ``motion``: options of
    the sub-task's motions (None: the cluster options'); ``replan_motion``: options of re-plans;
    ``reassignment``: Eq. 6.2 biases; ``seed``.
    """

    control_period_s: float = 0.008
    safety_margin_m: float = 0.03
    planning_margin_m: float | None = None
    escape_candidates: int = 36
    escape_hold_s: float = 1.5
    escape_limit_scale: float = 1.0
    escape_switch_m: float = 0.01
    lookahead: bool = True
    hold_lead_s: float = 0.3
    final_retry_s: float = 30.0
    retry_period_s: float = 0.5
    max_segment_attempts: int = 4
    recluster_share: float | None = None
    planning_delay: str = "measured"
    max_time_s: float = 1200.0
    trace_period_s: float = 0.04
    prediction_uncertainty: float = 0.6
    cluster: Any = None
    motion: MotionOptions | None = None
    replan_motion: MotionOptions = field(default_factory=replanning_motion_options)
    reassignment: ReassignmentOptions = field(default_factory=ReassignmentOptions)
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("control_period_s", "retry_period_s", "max_time_s", "trace_period_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidInputError(f"{name} must be > 0 s, got {value}")
        for name in ("safety_margin_m", "escape_hold_s", "hold_lead_s", "final_retry_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name} must be >= 0, got {value}")
        if self.planning_margin_m is not None and not self.planning_margin_m >= 0:
            raise InvalidInputError(f"planning_margin_m must be >= 0 m or None, got {self.planning_margin_m}")
        if not 0 < self.escape_limit_scale <= 1:
            raise InvalidInputError(f"escape_limit_scale must lie in (0, 1], got {self.escape_limit_scale}")
        if not (math.isfinite(self.escape_switch_m) and self.escape_switch_m >= 0):
            raise InvalidInputError(f"escape_switch_m must be >= 0 m, got {self.escape_switch_m}")
        if self.escape_candidates < 3 or self.max_segment_attempts < 1:
            raise InvalidInputError("escape_candidates must be >= 3 and max_segment_attempts >= 1")
        if self.recluster_share is not None:
            raise InvalidInputError("recluster_share: periodic re-clustering is not implemented; leave it None")
        if not 0 <= self.prediction_uncertainty <= 1:
            raise InvalidInputError(f"prediction_uncertainty must lie in [0, 1], got {self.prediction_uncertainty}")
        if self.planning_delay not in ("measured", "none"):
            raise InvalidInputError(f"planning_delay must be 'measured' or 'none', got {self.planning_delay!r}")


class _HaltedError(Exception):
    """Internal: the current motion stopped before its end (blocked or escaped)."""


class DynamicRTSP:
    """One d-Cluster-RTSP execution on ``cell`` (a :class:`robots.arm.cells.Cell`) with the
    moving obstacle of ``scenario``; ``plan`` replaces the initial Cluster-RTSP plan."""

    def __init__(
        self,
        cell: Any,
        scenario: DynamicScenario,
        options: DynamicOptions | None = None,
        *,
        plan: TaskPlan | None = None,
    ) -> None:
        self.options = opts = options if options is not None else DynamicOptions()
        self.cell = cell
        self.model = cell.arm
        self.scenario = scenario
        ob = scenario.obstacle
        speed, period = scenario.speed, scenario.sensing_period_s
        self.margin = (
            opts.planning_margin_m
            if opts.planning_margin_m is not None
            else speed * (period + 0.2) + opts.safety_margin_m
        )
        static = tuple(cell.obstacles)
        self.static_checker = cell.checker
        grown = inflated(ob, self.margin, name=f"{ob.name}:sensed")
        self.plan_checker = ArmCollisionChecker(self.model, (*static, grown))
        true_ob = replace(ob, hidden=False)
        self.truth_checker = ArmCollisionChecker(self.model, (*static, replace(true_ob, trajectory=None)))
        self.distance = ObstacleDistance(self.model, replace(true_ob, trajectory=None))
        self._obstacle_radius = float(np.linalg.norm(shape_half_extents(ob.shape, ob.pose)))
        self._arm_radius = self._reach_radius()
        motion = opts.motion if opts.motion is not None else (opts.cluster.motion if opts.cluster is not None else None)
        self.planner = SegmentPlanner(self.model, self.plan_checker, motion)
        self.replanner = SegmentPlanner(self.model, self.plan_checker, opts.replan_motion)
        self.vel_scale = self.planner.options.velocity_scale
        self.acc_scale = self.planner.options.acceleration_scale
        self.amax = np.asarray(self.model.acceleration_limits, dtype=np.float64) * self.acc_scale
        self.guard = EscapePlanner(
            self.model,
            self.static_checker,
            self.distance,
            speed,
            period,
            opts.safety_margin_m,
            opts.escape_limit_scale,
            opts.escape_limit_scale,
            opts.escape_candidates,
            opts.escape_hold_s,
            opts.seed,
            opts.prediction_uncertainty,
        )
        t0 = time.perf_counter()
        self.plan = plan if plan is not None else initial_plan(cell, opts.cluster, seed=opts.seed)
        self._plan_wall = time.perf_counter() - t0 if plan is None else plan.planning_time_s
        n = self.plan.points.shape[0]
        sets = [s for s in self.plan.ik_sets if s.shape[0]]
        self._stored = np.vstack(sets) if sets else np.zeros((0, self.model.dof))
        self.status = np.where(self.plan.has_ik, PENDING, UNREACHABLE).astype(np.intp)
        self._initially_unreachable = set(np.flatnonzero(~self.plan.has_ik).tolist())
        self.assigned = self.plan.configurations.copy()
        self.labels = self.plan.labels.copy()
        self.tour = list(self.plan.tour)
        self.pending: dict[int, list[int]] = {c: [int(p) for p in self.plan.order_of(c)] for c in self.tour}
        self.unreachable_now: list[int] = []
        self.segments: dict[int, tuple[FloatArray, Motion]] = {}
        self.events: list[DynamicEvent] = []
        self.visits: list[tuple[int, float, FloatArray]] = []
        self._visit_idle: list[float] = []
        # the next sub-task's motions, planned while the current one executes:
        # (cluster, simulated time the planning started, its wall time)
        self._lookahead: tuple[int, float, float] | None = None
        self.q = np.asarray(self.plan.home, dtype=np.float64).copy()
        self.qd = np.zeros_like(self.q)
        self.t = 0.0
        self._next_sense = 0.0
        self._override: FloatArray | None = None
        self._traj_arrays: tuple[FloatArray, FloatArray] | None = None
        self._sensed = self._true_pose(0.0)
        self._sensed_t = 0.0
        self._collisions: list[float] = []
        self._trace: list[tuple[float, FloatArray, FloatArray, FloatArray]] = []
        self._next_trace = 0.0
        self._idle = 0.0
        self._history: list[FloatArray] = []
        self._current_cluster: int | None = None
        self._resequence = False
        self._changed_since_cluster = 0
        self._pre_execution = self._plan_wall
        self._first_subtask_planned = False
        self._done = False
        self._final_phase = False
        self._gen: Generator[None, None, None] | None = None
        self._sense(0.0)
        assert n == self.status.size

    # ------------------------------------------------------------------ public API
    @property
    def time_s(self) -> float:
        """Simulated time (s) since the first motion command."""
        return self.t

    @property
    def finished(self) -> bool:
        """True once the task is over (back home, or the time limit)."""
        return self._done

    def step(self, duration: float) -> bool:
        """Advance the execution by ``duration`` simulated seconds; True when it finished."""
        if not (math.isfinite(duration) and duration >= 0):
            raise InvalidInputError(f"duration must be >= 0 s, got {duration}")
        if self._gen is None:
            self._gen = self._main()
        end = self.t + duration
        while not self._done and self.t < end - 1e-12:
            try:
                next(self._gen)
            except StopIteration:
                self._done = True
        return self._done

    def run(self) -> DynamicResult:
        """Execute to the end and return the result."""
        self.step(self.options.max_time_s - self.t + 1.0)
        return self.result()

    def set_obstacle_pose(self, pose: FloatArray | None) -> None:
        """Place the obstacle at ``pose`` (4, 4) from now on (None: back to its scripted motion)."""
        self._override = None if pose is None else np.asarray(pose, dtype=np.float64).copy()

    def replan_subtask(self) -> None:
        """Ask for Algorithm 7's re-sequencing of the current sub-task at its next point."""
        self._resequence = True

    def add_points(self, points: FloatArray, normals: FloatArray) -> NDArray[np.intp]:
        """Add task points during execution (IK solved now); each joins the cluster of the nearest
        centroid among the current and later ones.  Returns their indices."""
        t0 = time.perf_counter()
        new = self.plan.add_points(self.cell, points, normals)
        k = new.size
        self.status = np.concatenate([self.status, np.full(k, PENDING, dtype=np.intp)])
        self.assigned = np.vstack([self.assigned, np.full((k, self.q.size), np.nan)])
        self.labels = np.concatenate([self.labels, np.full(k, -1, dtype=np.intp)])
        res = self._reassign(new.tolist(), self.static_checker)
        for pos, p in enumerate(new.tolist()):
            if res.choice[pos] < 0:
                self.status[p] = UNREACHABLE
                self._initially_unreachable.add(p)
                continue
            self.assigned[p] = res.configurations[pos]
            if self._final_phase:
                self.unreachable_now.append(p)  # the clusters are done: the final retries take it
            else:
                self._join_nearest_cluster(p)
        self._event("points_added", time.perf_counter() - t0, new.tolist())
        return new

    def remove_points(self, indices: object) -> None:
        """Drop task points from the task (ones already visited stay visited)."""
        idx = [int(i) for i in np.atleast_1d(np.asarray(indices, dtype=np.intp))]
        for p in idx:
            if not 0 <= p < self.status.size:
                raise InvalidInputError(f"no task point {p} (0..{self.status.size - 1})")
            if self.status[p] != VISITED:
                self.status[p] = REMOVED
            for queue in self.pending.values():
                if p in queue:
                    queue.remove(p)
            if p in self.unreachable_now:
                self.unreachable_now.remove(p)
            self.segments.pop(p, None)
        self._event("points_removed", 0.0, idx)

    def result(self) -> DynamicResult:
        """The result so far."""
        visited = np.array([v[0] for v in self.visits], dtype=np.intp)
        alive = np.flatnonzero((self.status != REMOVED) & (self.status != VISITED))
        free_end = self._free_now(alive.tolist(), self.truth_checker, self._true_pose(self.t))
        reachable = np.union1d(visited, np.asarray(free_end, dtype=np.intp))
        trace_t = np.array([s[0] for s in self._trace]) if self._trace else np.zeros(0)
        trace_q = np.array([s[1] for s in self._trace]) if self._trace else np.zeros((0, self.q.size))
        obstacle = np.array([s[2] for s in self._trace]) if self._trace else np.zeros((0, 3))
        trace_qd = np.array([s[3] for s in self._trace]) if self._trace else np.zeros((0, self.q.size))
        replan = sum(e.duration_s for e in self.events if e.kind not in ("points_added", "points_removed"))
        status = "complete" if self._done and alive.size == 0 else ("incomplete" if self._done else "running")
        return DynamicResult(
            status=status,
            visited=visited,
            visit_times_s=np.array([v[1] for v in self.visits], dtype=np.float64),
            visit_configurations=(np.array([v[2] for v in self.visits]) if self.visits else np.zeros((0, self.q.size))),
            unreachable_at_end=alive.astype(np.intp),
            reachable_at_end=reachable.astype(np.intp),
            removed=np.flatnonzero(self.status == REMOVED).astype(np.intp),
            collisions=len(self._collisions),
            collision_times_s=tuple(self._collisions[:20]),
            events=tuple(self.events),
            pre_execution_time_s=self._pre_execution,
            execution_time_s=self.t,
            idle_time_s=self._idle,
            replanning_time_s=float(replan),
            trace_t=trace_t,
            trace_q=trace_q,
            trace_qd=trace_qd,
            obstacle_xyz=obstacle,
            labels=self.labels.copy(),
            home=np.asarray(self.plan.home, dtype=np.float64).copy(),
            visit_idle_s=np.array(self._visit_idle, dtype=np.float64),
        )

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

    def _advance(self, q: FloatArray, qd: FloatArray) -> None:
        """One control period to state (q, qd), checked against the TRUE obstacle pose."""
        self.t += self.options.control_period_s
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

    def _hold(self, duration: float, *, idle: bool = True) -> Steps:
        """Stand still for ``duration`` s (a plan being computed), escaping when threatened."""
        end = self.t + duration
        while self.t < end - 1e-12:
            self._advance(self.q, np.zeros_like(self.q))
            if idle:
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

    def _wait_for(self, seconds: float) -> Steps:
        """Hold for a computation's measured wall time (``planning_delay``)."""
        if self.options.planning_delay == "measured" and seconds > 0:
            yield from self._hold(seconds)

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
            self._advance(q, qd)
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
            self._advance(q, qd)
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

    def _follow(self, motion: TimedMotion, target: FloatArray) -> Steps:
        """Execute a planned segment, re-validating it every sensing; raises :class:`_HaltedError`
        (after stopping or escaping) when it stops before its end."""
        tau = 0.0
        while tau < motion.duration - 1e-12:
            tau = min(tau + self.options.control_period_s, motion.duration)
            q, qd = motion.sample(tau)
            self._advance(q, qd)
            yield
            if not self._due() or tau >= motion.duration:
                continue
            self._sense(self.t)
            self._validate_subtask()
            if self._far():
                continue
            go, stop = self._commit_ok(motion, tau)
            rest = np.arange(tau, motion.duration, 0.05)
            blocked = not self.plan_checker.is_valid(target) or not bool(
                np.all(self.plan_checker.is_valid_batch(motion.positions(rest)))
            )
            if go and not blocked:
                continue
            if stop:
                self._event("halt", 0.0, (), "target blocked" if blocked else "obstacle approaching")
                yield from self._play(BrakedMotion(motion, tau, brake_time(self.qd, self.amax)))
            else:
                yield from self._escape()
            raise _HaltedError
        self.qd = np.zeros_like(self.q)

    # ------------------------------------------------------------------ planning routines
    def _reassign(self, points: list[int], checker: Any) -> Any:
        alive = np.flatnonzero((self.status == PENDING) & np.all(np.isfinite(self.assigned), axis=1))
        if alive.size:
            centers, counts = population_centroids(self.assigned[alive], np.maximum(self.labels[alive], 0))
        else:
            centers, counts = self.plan.home[None, :], np.ones(1)
        return reassign_configurations(
            [self.plan.ik_sets[p] for p in points],
            checker,
            centers,
            counts,
            self.plan.home,
            self.plan.weights,
            self.options.reassignment,
        )

    def _remaining_clusters(self) -> list[int]:
        if self._current_cluster is None:
            return list(self.tour)
        k = self.tour.index(self._current_cluster)
        return self.tour[k:]

    def _join_nearest_cluster(self, p: int) -> int:
        """Algorithm 7, lines 10-15: the cluster whose centroid is nearest to p's configuration."""
        best, best_d = self._remaining_clusters()[-1], math.inf
        for c in self._remaining_clusters():
            members = [m for m in self.pending[c] if m != p and np.all(np.isfinite(self.assigned[m]))]
            if not members:
                continue
            d = float(np.linalg.norm(self.assigned[members].mean(0) - self.assigned[p]))
            if d < best_d:
                best, best_d = c, d
        for queue in self.pending.values():
            if p in queue:
                queue.remove(p)
        self.pending[best].append(p)
        self.labels[p] = best
        if best == self._current_cluster:
            self._resequence = True
        return best

    def _validate_subtask(self) -> None:
        """Every sensing: the remaining targets of the current sub-task against the sensed obstacle;
        colliding ones are reassigned at once (one batch, Algorithm 6)."""
        if self._current_cluster is None or self._far():
            return
        queue = [p for p in self.pending[self._current_cluster] if self.status[p] == PENDING]
        if not queue:
            return
        ok = np.asarray(self.plan_checker.is_valid_batch(self.assigned[queue]), dtype=bool)
        bad = [p for p, good in zip(queue, ok, strict=True) if not good]
        if not bad:
            return
        res = self._reassign(bad, self.plan_checker)
        for pos, p in enumerate(bad):
            self.segments.pop(p, None)
            if res.choice[pos] < 0:
                self._to_unreachable(p, "no free stored configuration")
                continue
            self.assigned[p] = res.configurations[pos]
            self._changed_since_cluster += 1
            before = self.labels[p]
            after = self._join_nearest_cluster(p)
            if after != before:
                self._event("point_moved", 0.0, [p], f"cluster {before} -> {after}")
        self._event("reassignment", res.time_s, bad, f"{int((res.choice >= 0).sum())} of {len(bad)} reassigned")

    def _to_unreachable(self, p: int, why: str) -> None:
        for queue in self.pending.values():
            if p in queue:
                queue.remove(p)
        if p not in self.unreachable_now:
            self.unreachable_now.append(p)
        self.segments.pop(p, None)
        self._event("unreachable", 0.0, [p], why)

    def _chain_motions(self, cluster: int, start: FloatArray, resequence: bool) -> tuple[list[int], float]:
        """Plan the motions of ``cluster``'s remaining points from ``start`` (re-sequenced first
        as an open path in joint space when ``resequence``); (its queue, the wall time)."""
        t0 = time.perf_counter()
        queue = [p for p in self.pending[cluster] if self.status[p] == PENDING]
        if resequence and len(queue) > 1:
            nodes = np.vstack([start[None, :], self.assigned[queue]])
            dist = np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=2)
            order = solve_path(dist, start=0, end=None, check=False)
            queue = [queue[i - 1] for i in order[1:]]
        self.pending[cluster] = queue
        here = start.copy()
        for p in queue:
            seg = self.planner.plan(here, self.assigned[p])
            if seg.status == "failed" or not seg.verified:
                break  # the rest is planned when reached
            self.segments[p] = (here.copy(), TimedMotion(seg.trajectory))
            here = self.assigned[p]
        return queue, time.perf_counter() - t0

    def _plan_chain(self, cluster: int, kind: str) -> Steps:
        """Sequence the remaining points of ``cluster`` from the arm's configuration (an open
        path, joint-space distance) and plan their motions against the sensed obstacle.

        ``subtask_plan``: the sub-task's motions were planned while the previous one executed
        (:meth:`_plan_ahead`); the arm idles only for the part of that planning's wall time the
        previous execution did not cover.  Then the next sub-task's motions are planned,
        starting from this one's last target (its entry move included)."""
        ahead = self._lookahead
        if kind == "subtask_plan" and ahead is not None and ahead[0] == cluster:
            self._lookahead = None
            overrun = max(0.0, ahead[2] - (self.t - ahead[1]))
            self._event(kind, ahead[2], self.pending[cluster], f"planned ahead; idle {overrun:.3f} s")
            yield from self._wait_for(overrun)
        else:
            queue, wall = self._chain_motions(cluster, self.q, kind == "subtask_replan")
            self._event(kind, wall, queue)
            if kind == "subtask_plan" and not self._first_subtask_planned:
                self._first_subtask_planned = True
                self._pre_execution += wall  # before the first motion command
            else:
                yield from self._wait_for(wall)
        if kind == "subtask_plan":
            self._plan_ahead(cluster)

    def _plan_ahead(self, cluster: int) -> None:
        """Plan the sub-task after ``cluster`` from the last target of ``cluster``'s queue; in
        simulated time it runs from now, in parallel with the execution of ``cluster``."""
        k = self.tour.index(cluster)
        if k + 1 >= len(self.tour) or not self.options.lookahead:
            return
        queue = [p for p in self.pending[cluster] if self.status[p] == PENDING]
        start = self.assigned[queue[-1]] if queue else self.q
        nxt = self.tour[k + 1]
        _queue, wall = self._chain_motions(nxt, np.asarray(start, dtype=np.float64), False)
        self._lookahead = (nxt, self.t, wall)

    def _segment_to(self, p: int, target: FloatArray) -> Steps:
        """The motion from the arm's configuration to ``target``: the planned one when it starts
        here and is still free, else a re-plan (``trajectory_replan``); None when none is found."""
        stored = self.segments.get(p)
        if stored is not None and np.allclose(stored[0], self.q, atol=1e-6):
            motion: Motion | None = stored[1]
            if motion is not None and not np.allclose(motion.sample(motion.duration)[0], target, atol=1e-4):
                motion = None  # planned to a configuration the point no longer has (reassigned)
            if motion is not None and isinstance(motion, TimedMotion):
                times = np.arange(0.0, motion.duration, 0.02)
                if bool(np.all(self.plan_checker.is_valid_batch(motion.positions(np.append(times, motion.duration))))):
                    return motion
        if not self.plan_checker.is_valid(self.q):
            # the arm stands inside the grown obstacle: no planner starts there; move away first
            yield from self._escape()
            if not self.plan_checker.is_valid(self.q):
                yield from self._hold(self.options.retry_period_s, idle=False)
                return None
        t0 = time.perf_counter()
        seg = self.replanner.plan(self.q, target)
        wall = time.perf_counter() - t0
        self._event("trajectory_replan", wall, [p] if p >= 0 else [], seg.status)
        yield from self._wait_for(wall)
        if seg.status == "failed" or not seg.verified:
            return None
        if not np.allclose(self.q, seg.waypoints[0], atol=1e-6):
            return None  # the arm escaped while the plan was computed: plan again
        motion = TimedMotion(seg.trajectory)
        self.segments[p] = (self.q.copy(), motion)
        return motion

    def _visit(self, p: int, allow_move: bool = True) -> Steps:
        """Bring the arm to point p (or home, p = -1); True when reached.  ``allow_move``: a
        reassigned point may join another cluster (Algorithm 7) instead of being visited now."""
        for _attempt in range(self.options.max_segment_attempts):
            target = self.plan.home if p < 0 else self.assigned[p]
            if not self._far() and not self.plan_checker.is_valid(target):
                if p < 0:
                    yield from self._hold(self.options.retry_period_s, idle=False)
                    continue
                res = self._reassign([p], self.plan_checker)
                self._event("reassignment", res.time_s, [p])
                if res.choice[0] < 0:
                    self._to_unreachable(p, "no free stored configuration")
                    return False
                self.assigned[p] = res.configurations[0]
                self._changed_since_cluster += 1
                if allow_move:
                    before = self.labels[p]
                    if self._join_nearest_cluster(p) != before:
                        self._event("point_moved", 0.0, [p], f"cluster {before} -> {self.labels[p]}")
                    return False  # Algorithm 7: later cluster, or the current one re-sequenced
                continue
            motion = yield from self._segment_to(p, target)
            if motion is None:
                continue
            try:
                yield from self._follow(motion, target)
            except _HaltedError:
                self.segments.pop(p, None)
                continue
            return True
        if p >= 0:
            self._to_unreachable(p, f"no motion in {self.options.max_segment_attempts} attempts")
        return False

    def _mark_visited(self, p: int) -> None:
        self.status[p] = VISITED
        for queue in self.pending.values():
            if p in queue:
                queue.remove(p)
        if p in self.unreachable_now:
            self.unreachable_now.remove(p)
        self.visits.append((p, self.t, self.q.copy()))
        self._visit_idle.append(self._idle)

    def _retry(self, points: list[int]) -> Steps:
        """One retry of unreachable points: those with a free stored configuration now are visited."""
        if not points:
            return
        res = self._reassign(points, self.plan_checker)
        self._event("retry", res.time_s, points, f"{int((res.choice >= 0).sum())} free")
        for pos, p in enumerate(points):
            if res.choice[pos] < 0 or p not in self.unreachable_now:
                continue
            self.assigned[p] = res.configurations[pos]
            self.unreachable_now.remove(p)
            reached = yield from self._visit(p, allow_move=False)
            if reached:
                self._mark_visited(p)

    def _main(self) -> Generator[None, None, None]:
        k = 0
        while k < len(self.tour):
            cluster = self.tour[k]
            self._current_cluster = cluster
            yield from self._plan_chain(cluster, "subtask_plan")
            while True:
                queue = [p for p in self.pending[cluster] if self.status[p] == PENDING]
                self.pending[cluster] = queue
                if not queue or self.t >= self.options.max_time_s:
                    break
                if self._resequence:
                    self._resequence = False
                    yield from self._plan_chain(cluster, "subtask_replan")
                    continue
                p = queue[0]
                reached = yield from self._visit(p)
                if reached:
                    self._mark_visited(p)
            # end of the sub-task: retry its unreachable points once
            yield from self._retry([p for p in self.unreachable_now if self.labels[p] == cluster])
            k += 1
        self._current_cluster = None
        self._final_phase = True
        deadline = self.t + self.options.final_retry_s
        while self.unreachable_now and self.t < deadline:
            yield from self._retry(list(self.unreachable_now))
            if self.unreachable_now:
                yield from self._hold(self.options.retry_period_s, idle=False)
        while self.t < self.options.max_time_s:
            reached = yield from self._visit(-1)
            if reached:
                break

    def _free_now(self, points: list[int], checker: Any, pose: FloatArray) -> list[int]:
        """The points with a stored IK solution free in ``checker`` with the obstacle at ``pose``."""
        points = [p for p in points if self.plan.ik_sets[p].shape[0] > 0]
        if not points:
            return []
        checker.set_obstacle_pose(self.scenario.obstacle.name, pose)
        sizes = np.array([self.plan.ik_sets[p].shape[0] for p in points])
        valid = np.asarray(checker.is_valid_batch(np.vstack([self.plan.ik_sets[p] for p in points])), dtype=bool)
        owner = np.repeat(np.arange(len(points)), sizes)
        free = np.bincount(owner[valid], minlength=len(points)) > 0
        return [p for p, f in zip(points, free, strict=True) if f]


class _Frozen:
    """A motion that stays at (q, qd) extrapolated linearly (for a stop when no path is at hand)."""

    def __init__(self, q: FloatArray, qd: FloatArray) -> None:
        self.q, self.qd = q.copy(), qd.copy()
        self.duration = 1e9

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        return self.q + self.qd * t, self.qd.copy()
