"""Sub-task bookkeeping of d-Cluster-RTSP (thesis 7.3.2, Algorithms 6 and 7).

Reassignment of blocked target configurations, a reassigned point joining the cluster of the
nearest centroid, the unreachable list, planning a sub-task's motions (and the next one's while
the current one executes), the motion to a point and its visit, the retries.  A mixin of
:class:`tasks.rtsp.dynamic.DynamicRTSP`, which owns the state.
"""

from __future__ import annotations

import math
from collections.abc import Generator
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from tasks.rtsp.dynamic_execute import HaltedError
from tasks.rtsp.dynamic_guard import Motion, TimedMotion
from tasks.rtsp.dynamic_result import ACTIVITIES
from tasks.rtsp.dynamic_state import ExecutorState
from tasks.rtsp.reassignment import population_centroids, reassign_configurations
from tasks.rtsp.tsp import solve_path

__all__ = ["PENDING", "REMOVED", "UNREACHABLE", "VISITED", "SubtaskRoutines"]

FloatArray = NDArray[np.float64]
Steps = Generator[None, None, Any]

PENDING, VISITED, UNREACHABLE, REMOVED = 0, 1, 2, 3


class SubtaskRoutines(ExecutorState):
    """Algorithm 6/7 bookkeeping and the planning routines of the executor."""

    if TYPE_CHECKING:  # methods of the other mixin (tasks.rtsp.dynamic.DynamicRTSP)

        def _far(self) -> bool: ...
        def _event(
            self, kind: str, duration: float, points: list[int] | tuple[int, ...] = (), detail: str = ""
        ) -> None: ...
        def _escape(self) -> Steps: ...
        def _hold(self, duration: float, activity: str = "hold") -> Steps: ...
        def _wait_for(self, seconds: float, replan: bool = False) -> Steps: ...
        def _clock(self) -> float: ...
        def _follow(self, motion: TimedMotion, target: FloatArray) -> Steps: ...
        def _checked_rest(self, motion: TimedMotion, tau: float, step: float = 0.05) -> FloatArray: ...

    def _reassign(self, points: list[int], checker: Any) -> Any:
        alive = np.flatnonzero((self.status == PENDING) & np.all(np.isfinite(self.assigned), axis=1))
        if alive.size:
            centers, counts = population_centroids(self.assigned[alive], np.maximum(self.labels[alive], 0))
        else:
            centers, counts = self.plan.home[None, :], np.ones(1)
        t0 = self._clock()
        res = reassign_configurations(
            [self.plan.ik_sets[p] for p in points],
            checker,
            centers,
            counts,
            self.plan.home,
            self.plan.weights,
            self.options.reassignment,
        )
        return replace(res, time_s=self._clock() - t0)  # timed by the executor's clock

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
        self._insert_cheapest(best, p)
        self.labels[p] = best
        if best == self._current_cluster:
            self._resequence = True
        return best

    def _insert_cheapest(self, cluster: int, p: int) -> None:
        """Put p into ``cluster``'s queue where it lengthens the joint-space path least (the
        cluster's entry is its first point; a point joining the current sub-task is re-sequenced
        anyway).  Appending it, as before, left later sub-tasks with a detour per moved point:
        their queues are not re-sequenced when they start."""
        queue = self.pending[cluster]
        members = [m for m in queue if np.all(np.isfinite(self.assigned[m]))]
        if cluster == self._current_cluster or len(members) < 1 or not np.all(np.isfinite(self.assigned[p])):
            queue.append(p)
            return
        nodes = self.assigned[members]
        q = self.assigned[p]
        to_p = np.linalg.norm(nodes - q, axis=1)
        # between members k and k+1, or after the last one
        between = to_p[:-1] + to_p[1:] - np.linalg.norm(np.diff(nodes, axis=0), axis=1)
        costs = np.append(between, to_p[-1])
        after = members[int(np.argmin(costs))]
        queue.insert(queue.index(after) + 1, p)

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
        t0 = self._clock()
        queue = [p for p in self.pending[cluster] if self.status[p] == PENDING]
        if resequence and len(queue) > 1:
            nodes = np.vstack([start[None, :], self.assigned[queue]])
            dist = np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=2)
            order = solve_path(dist, start=0, end=None, check=False)
            queue = [queue[i - 1] for i in order[1:]]
        self.pending[cluster] = queue
        # a re-plan keeps the arm waiting: the re-planner's short budgets; a sub-task's plan
        # (ahead of its execution, or the first one) the motion options'
        planner = self.replanner if resequence else self.planner
        if not queue:
            return queue, self._clock() - t0
        # Cluster-RTSP's own stage on the run's RTSPPlan (tasks.rtsp.stages.plan_cluster_motions):
        # the same segment planning and post-processing as the plan it is compared with
        motion = self.plan.plan_subtask(cluster, queue, self.assigned[queue], start, planner, self.tour)
        here = start.copy()
        origin = "replanned" if resequence else "planned"
        for p, seg in zip(queue, motion.segments, strict=True):
            # a failed move is planned again when the arm gets there (the obstacle moved on);
            # the next one starts at its target, so it stays usable
            if seg.status != "failed" and seg.verified:
                self.segments[p] = (here.copy(), TimedMotion(seg.trajectory, origin))
            here = self.assigned[p]
        return queue, self._clock() - t0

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
                yield from self._wait_for(wall, replan=kind == "subtask_replan")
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
                times = self._checked_rest(motion, 0.0, 0.02)
                if self.options.halt_lead_s is None:
                    times = np.append(times, motion.duration)
                if bool(np.all(self.plan_checker.is_valid_batch(motion.positions(times)))):
                    return motion
        if not self.plan_checker.is_valid(self.q):
            # the arm stands inside the grown obstacle: no planner starts there; move away first
            yield from self._escape()
            if not self.plan_checker.is_valid(self.q):
                yield from self._hold(self.options.retry_period_s)
                return None
        t0 = self._clock()
        seg = self.replanner.plan(self.q, target)
        wall = self._clock() - t0
        self._event("trajectory_replan", wall, [p] if p >= 0 else [], seg.status)
        yield from self._wait_for(wall, replan=True)
        if seg.status == "failed" or not seg.verified:
            return None
        if not np.allclose(self.q, seg.waypoints[0], atol=1e-6):
            return None  # the arm escaped while the plan was computed: plan again
        motion = TimedMotion(seg.trajectory, "replanned")
        self.segments[p] = (self.q.copy(), motion)
        return motion

    def _visit(self, p: int, allow_move: bool = True) -> Steps:
        """Bring the arm to point p (or home, p = -1); True when reached.  ``allow_move``: a
        reassigned point may join another cluster (Algorithm 7) instead of being visited now."""
        for _attempt in range(self.options.max_segment_attempts):
            target = self.plan.home if p < 0 else self.assigned[p]
            if not self._far() and not self.plan_checker.is_valid(target):
                if p < 0:
                    yield from self._hold(self.options.retry_period_s)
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
            except HaltedError:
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
        self._visit_activity.append([self._activity[a] for a in ACTIVITIES])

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
