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
  retried at the end of its sub-task and, until ``final_retry_s``, at the end of the task (up to
  ``final_retry_max_s`` while the obstacle only hovers near such a point).

Safety (:mod:`tasks.rtsp.dynamic_guard`): every sensing also tests the arm's commitment against
the obstacle's reachable set (its speed bound); failing that the arm stops or escapes, also when
it is standing still.  Every executed state is checked against the obstacle's TRUE pose at that
time and the static world (``collisions`` of the result).  Modules: options
(:mod:`~tasks.rtsp.dynamic_options`), guarded execution (:mod:`~tasks.rtsp.dynamic_execute`),
sub-task bookkeeping and planning (:mod:`~tasks.rtsp.dynamic_subtask`).  Re-planning holds the arm for the
measured wall time of the computation (``planning_delay="measured"``), watched by the guard.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Generator
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.collision import ArmCollisionChecker
from robots.arm.obstacle_distance import ObstacleDistance
from robots.errors import InvalidInputError
from tasks.rtsp.dynamic_execute import GuardedExecution
from tasks.rtsp.dynamic_guard import EscapePlanner, Motion
from tasks.rtsp.dynamic_options import DynamicOptions, check_same_limits, replanning_motion_options
from tasks.rtsp.dynamic_plan import TaskPlan, initial_plan
from tasks.rtsp.dynamic_result import ACTIVITIES, DynamicEvent, DynamicResult
from tasks.rtsp.dynamic_scenario import DynamicScenario, inflated, shape_half_extents
from tasks.rtsp.dynamic_subtask import PENDING, REMOVED, UNREACHABLE, VISITED, SubtaskRoutines
from tasks.rtsp.motion import MotionOptions, SegmentPlanner
from tasks.rtsp.tsp import solve_path

__all__ = ["DynamicOptions", "DynamicRTSP", "replanning_motion_options"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]


class DynamicRTSP(GuardedExecution, SubtaskRoutines):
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

        # the plans' verification checks the states of this executor's control period (unless
        # the motion options turn the control-period check off: control_period=None)
        def at_period(m: MotionOptions) -> MotionOptions:
            return m if m.control_period is None else replace(m, control_period=opts.control_period_s)

        motion = motion or MotionOptions()
        replan = opts.replan_motion if opts.replan_motion is not None else replanning_motion_options(motion)
        check_same_limits(motion, replan)
        self.planner = SegmentPlanner(self.model, self.plan_checker, at_period(motion))
        self.replanner = SegmentPlanner(self.model, self.plan_checker, at_period(replan))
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
        t0 = self._clock()
        self.plan = plan if plan is not None else initial_plan(cell, opts.cluster, seed=opts.seed)
        self._plan_wall = self._clock() - t0 if plan is None else plan.planning_time_s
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
        self._activity: dict[str, float] = dict.fromkeys(ACTIVITIES, 0.0)
        self._visit_activity: list[list[float]] = []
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
        t0 = self._clock()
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
        self._event("points_added", self._clock() - t0, new.tolist())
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
            visit_activity_s=np.array(self._visit_activity, dtype=np.float64).reshape(-1, len(ACTIVITIES)),
            activity_s=dict(self._activity),
        )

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
            yield from self._maybe_recluster(k)
            k += 1
        self._current_cluster = None
        self._final_phase = True
        deadline = self.t + self.options.final_retry_s
        cap = self.t + max(self.options.final_retry_s, self.options.final_retry_max_s)
        # past the deadline, retries go on (to the cap) while a listed point has had a stored
        # configuration clear of the obstacle as sensed (no planning margin) within the last
        # final_retry_s: the obstacle only hovers near it, uncovering it now and then - a point
        # it sits on is given up at the deadline
        last_clear = self.t
        while self.unreachable_now and self.t < cap:
            if self._clear_as_sensed():
                last_clear = self.t
            if self.t >= deadline and self.t - last_clear > self.options.final_retry_s:
                break
            yield from self._retry(list(self.unreachable_now))
            if self.unreachable_now:
                yield from self._hold(self.options.retry_period_s)
        while self.t < self.options.max_time_s:
            reached = yield from self._visit(-1)
            if reached:
                break

    def _maybe_recluster(self, k: int) -> Generator[None, None, None]:
        """Periodic re-clustering (beyond the thesis, 8.3), between sub-tasks: when the
        reassignments since the last clustering reach ``recluster_share`` of the points still
        pending in the later sub-tasks, those points are clustered again (k-means on their
        assigned configurations, as many clusters as sub-tasks remain), the new clusters ordered
        as an open path from the last target through their centroids and each one's points as an
        open path from the previous cluster's last point (joint-space distance, 2-opt); the
        look-ahead plan is dropped.  The arm holds for the wall time (``planning_delay``)."""
        share = self.options.recluster_share
        later = self.tour[k + 1 :]
        if share is None or not later:
            return
        points = [p for c in later for p in self.pending.get(c, []) if self.status[p] == PENDING]
        if len(points) < 2 or self._changed_since_cluster < share * len(points):
            return
        from tasks.rtsp.xmeans import kmeans

        t0 = self._clock()
        q = self.assigned[points]
        found = kmeans(q, len(later), seed=self.options.seed + k)
        labels = np.asarray(found.labels, dtype=np.intp)
        used = [int(c) for c in np.unique(labels)]
        centers = np.vstack([q[labels == c].mean(0) for c in used])
        nodes = np.vstack([self.q[None, :], centers])
        order = solve_path(np.linalg.norm(nodes[:, None] - nodes[None, :], axis=2), start=0, end=None, check=False)
        first_id = int(max(self.labels.max(initial=-1), max(self.tour, default=-1))) + 1
        for c in later:
            self.pending.pop(c, None)
        new_tour: list[int] = []
        here = self.q
        for rank, node in enumerate(order[1:]):
            members = [points[i] for i in np.flatnonzero(labels == used[node - 1])]
            cid = first_id + rank
            if len(members) > 1:
                pts = np.vstack([here[None, :], self.assigned[members]])
                path = solve_path(np.linalg.norm(pts[:, None] - pts[None, :], axis=2), start=0, end=None, check=False)
                members = [members[i - 1] for i in path[1:]]
            self.pending[cid] = members
            self.labels[members] = cid
            new_tour.append(cid)
            here = self.assigned[members[-1]]
        self.tour = [*self.tour[: k + 1], *new_tour]
        for p in points:
            self.segments.pop(p, None)
        self._lookahead = None
        self._changed_since_cluster = 0
        wall = self._clock() - t0
        self._event("recluster", wall, points, f"{len(points)} points into {len(new_tour)} clusters")
        yield from self._wait_for(wall, replan=True)

    def _clear_as_sensed(self) -> bool:
        """True when a point of the unreachable list has a stored configuration clear of the
        obstacle at its sensed pose (no planning margin)."""
        return bool(self._free_now(list(self.unreachable_now), self.truth_checker, self._sensed))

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
