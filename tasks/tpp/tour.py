"""Dynamic re-planning while driving (thesis 5.3.3, Fig. 5.3b; Algorithms 2-3; Eq. 5.2), simulated.

The disc robot drives its task plan at ``speed`` in simulated time.  Every ``step`` of travel
the range sensor scans the TRUE world (:mod:`tasks.tpp.sensing`); the planner knows only the
world's known obstacles and what the robot has reported.  When a seen obstacle the planner does
not know meets the remaining current path (an *event*):

1. local path correction (Algorithm 2) to the current goal.  The robot does not stop for it: it
   drives on along the part of its route known to be free (up to a robot diameter short of the
   new obstacle), and the correction is planned from the point ``2 * wait_budget_s`` of driving
   ahead (nearer when the free part is shorter).  The WHOLE correction (its local repair, bypass
   edges, growth and shortcut: :func:`planners.local_correction.correct_path`) stops at
   ``wait_budget_s`` of CPU time; the robot waits at the correction's start only for what the
   correction took beyond the drive there (and when the free part is too short to drive at all:
   it stops safely and waits).  Every such wait is recorded with its cause and why;
2. if the corrected cost exceeds ``eta_d`` times the old one (Eq. 5.2) - or no correction was
   found within the budget - global re-planning (Algorithm 3), starting when the correction
   ends: the obstacle becomes permanent, all paths needed for
   the remaining landmarks are repaired or re-planned with the robot as a virtual landmark, and
   the remaining tasks get a new task plan.  The virtual landmark is placed ahead of the robot on
   its corrected path, as far as it drives in a conservative prediction of the re-plan's
   duration: the longest of the earlier global re-plans and the initial planning time, bounded by
   ``replan_deadline_s`` (a re-plan returns by its deadline whenever the robot has somewhere to
   go, so the deadline is the longest it takes; a mean of earlier re-plans, used before, was
   0.07 s before one of 7 s) and by 80 % of the corrected path, so the robot keeps driving while
   the planner works.  The re-plan has a deadline: the time the robot needs to reach the virtual
   landmark, or what is left of ``wait_budget_s`` when the robot stands still; the repair's
   re-growth of cut pairs is bounded by it too (:mod:`tasks.tpp.repairing`).  When no correction
   was found, the virtual landmark is placed the same way on the current route, which is still
   free up to near the obstacle (a robot diameter short of the first contact); the robot stands
   only when the obstacle is that close.  Past
   it the planner returns as soon as the robot has a path to some remaining landmark; the
   landmarks it could not connect yet stay tasks (``AnytimeTaskPlanner.pending``), the trees
   keep growing for them at ``pending_share`` planner seconds per simulated second while the
   robot drives, and the anytime task layer puts them back into the plan once connected (the
   thesis's robot stands still for the whole re-plan; this one only waits when it has nowhere
   to go, and at the end for landmarks still unconnected; every wait is recorded in ``waits``
   with its cause and, in ``detail``, the planner times behind it; the longest in ``max_wait_s``);
3. otherwise the robot follows the corrected path and the obstacle is forgotten (as in the
   thesis).

Between events the trees keep improving (anytime, Eq. 5.1): ``anytime_share`` seconds of
planner time per simulated second; when the robot reaches a landmark it takes the latest plan
for the rest.  Policy ``from-scratch`` (baseline (a)) answers every event with a global re-plan
at the robot's position, the robot stopped until it is done.

Planner time is CPU time of this process (:data:`CLOCK`), charged in simulated time as it is
spent: a job (a correction, a re-plan) that starts while an earlier one still runs in simulated
time starts when that one ends.  Consecutive waits with no driving between them are one
standstill (one record, its causes joined by ``+``).  Simulated time is exactly the driving
time plus the waits.

Every executed state and the segments between them are checked against the true world.
The options and the result live in :mod:`tasks.tpp.tour_options`, the route geometry in
:mod:`tasks.tpp.routes`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from robots.disc_robot import DiscRobotChecker
from robots.errors import InvalidInputError
from robots.world import Obstacle, World
from tasks.tpp.anytime import AnytimeOptions, AnytimeTaskPlanner
from tasks.tpp.base_planner import path_length, plan_length
from tasks.tpp.motion import MotionLayer, MotionOptions
from tasks.tpp.problem import FloatArray, TourPlan
from tasks.tpp.routes import advance_along, free_prefix, point_at, route_blocked, route_from
from tasks.tpp.sensing import RangeSensor
from tasks.tpp.tour_options import POLICIES, TourEvent, TourOptions, TourResult

logger = logging.getLogger(__name__)

__all__ = [
    "POLICIES",
    "TourEvent",
    "TourOptions",
    "TourResult",
    "collisions_in",
    "hindsight_length",
    "run_tour",
]

CLOCK = time.process_time
"""The planner's time is CPU time of this process: what the robot's waits are charged from (the
machine may be shared; wall-clock time would charge other processes' work to the planner)."""


class _Run:
    """The state of one simulated tour (see :func:`run_tour`)."""

    def __init__(self, world: World, motion: MotionLayer, options: TourOptions, frames: bool) -> None:
        self.world = world
        self.motion = motion
        self.options = options
        self.truth = list(world.obstacles)
        self.hidden = {k for k, o in enumerate(self.truth) if o.hidden}
        extent = float(np.max(world.extent))
        rng = options.sensor_range or world.sensing_range or 0.3 * extent
        self.sensor = RangeSensor(rng, math.radians(options.fov_deg), options.rays)
        self.radius = float(world.robot_radius)
        self.step = options.step or max(self.radius / 2.0, extent / 400.0)
        self.spacing = max(self.radius / 4.0, extent / 2000.0)
        self.permanent: set[int] = set()
        self.seen: set[int] = set()
        self.result = TourResult("RUNNING")
        self.sim_t = 0.0
        self.record_frames = frames
        self.busy_until = -math.inf
        """Simulated time the planner's current job (a correction, a re-plan) ends at."""
        self.busy_detail = ""
        self.hold_left = math.inf
        """Arc length along the current route to the point where the robot must wait until
        ``hold_release`` (the start of a local correction still running; inf: no hold)."""
        self.hold_release = -math.inf
        self.hold_cause = ""
        self.hold_detail = ""
        self.trees: list[Any] = []
        self.origin = 0
        """The landmark the current move started from (a virtual landmark after a re-plan)."""
        self.longest_query_s = 0.0
        """The longest task query after a global re-plan so far (s): reserved in its deadline."""
        self.open_replan: int | None = None
        """Index (in ``global_replan_total_s``) of the re-plan whose left-out tasks are pending."""

    # ------------------------------------------------------------------ helpers

    def _event(self, kind: str, duration: float, detail: str = "") -> None:
        self.result.events.append(TourEvent(self.sim_t, kind, duration, detail))

    def _wait(self, seconds: float, cause: str, detail: str = "") -> None:
        """The robot stands for ``seconds``; a wait right after another (no driving between) is
        one standstill: it extends the previous record (its causes joined by ``+``)."""
        if seconds <= 0:
            return
        waits = self.result.waits
        last = waits[-1] if waits else None
        if last is not None and abs(last["time_s"] + last["duration_s"] - self.sim_t) <= 1e-9:
            last["duration_s"] += seconds
            if last["cause"].split("+")[-1] != cause:
                last["cause"] += "+" + cause
            if detail:
                last["detail"] = (last["detail"] + "; " if last["detail"] else "") + detail
        else:
            last = {"time_s": self.sim_t, "duration_s": seconds, "cause": cause, "detail": detail}
            waits.append(last)
        self.sim_t += seconds
        self.result.max_wait_s = max(self.result.max_wait_s, last["duration_s"])

    def _frame(self, pos: FloatArray, route: FloatArray, plan: TourPlan, scan_ends: FloatArray | None) -> None:
        if not self.record_frames:
            return
        self.result.frames.append(
            {
                "t": self.sim_t,
                "pos": pos.copy(),
                "route": route.copy(),
                "seen": sorted(self.seen),
                "plan": [plan.paths[m] for m in plan.moves() if m in plan.paths],
                "scan": None if scan_ends is None else scan_ends.copy(),
                "trees": self.trees,
            }
        )

    def _snapshot_trees(self) -> None:
        if not self.record_frames:
            return
        planner = getattr(self.motion, "_planner", None)
        if planner is None:
            return
        self.trees = [t.edges() for t in planner.tree_arrays()]

    def _collisions(self, path: FloatArray) -> int:
        return collisions_in(self.world, path, self.spacing)

    def _final_connect(self, anytime: AnytimeTaskPlanner) -> None:
        """At the end of the plan with tasks still unconnected: expand (the robot waits) until
        they have paths or the motion layer's connect cap; the wait is recorded."""
        cap = float(getattr(getattr(self.motion, "options", None), "connect_time_s", 30.0))
        started = CLOCK()
        pending = anytime.pending
        while anytime.pending and CLOCK() - started < cap:
            anytime.improve(min(0.25, cap - (CLOCK() - started)))
        took = CLOCK() - started
        self._wait(took, "final_connect")
        self._add_pending_time(took, anytime)
        self._event("final_connect", took, f"landmarks {pending}: {'connected' if not anytime.pending else 'none'}")

    def _predicted_replan_s(self) -> float:
        """A conservative prediction of the next global re-plan's duration (see the module doc)."""
        durations = [e.duration_s for e in self.result.events if e.kind == "global_replan"]
        longest = max([self.result.initial_planning_time_s, *durations])
        return min(self.options.replan_deadline_s, longest)

    def _add_pending_time(self, seconds: float, anytime: AnytimeTaskPlanner) -> None:
        """Planner time spent for the tasks the last global re-plan left out (while any is)."""
        if self.open_replan is None:
            return
        self.result.global_replan_total_s[self.open_replan] += seconds
        if not anytime.pending:
            self.open_replan = None

    # ------------------------------------------------------------------ the run

    def run(self) -> TourResult:
        opts = self.options
        started = CLOCK()
        first = self.motion.plan()
        anytime = AnytimeTaskPlanner(
            self.motion, AnytimeOptions(opts.eta_a, opts.engine, opts.task_time_s, opts.seed), base=0
        )
        plan = anytime.query(first)
        self.result.initial_planning_time_s = CLOCK() - started
        self.longest_query_s = float(plan.time_s)
        self._snapshot_trees()
        res = self.result
        res.unreachable = list(plan.unreachable)
        if not plan.solved:
            res.status = "NO_PLAN"
            return res
        res.task_plan = list(plan.order)
        res.initial_length = plan_length(plan)
        pos = np.asarray(self.world.landmarks[0], dtype=np.float64)
        executed = [pos.copy()]
        res.executed_order = [0]
        goal = plan.order[1]
        self.origin = plan.order[0]
        route = plan.paths[(plan.order[0], goal)]
        anytime.visited(goal)
        virtual_goal = False
        max_steps = opts.max_steps or 20 * math.ceil(res.initial_length / self.step) + 1000
        while True:
            if len(res.events) > opts.max_events:
                res.status = "ABORTED"
                res.abort_reason = f"more than max_events = {opts.max_events} events"
                break
            if res.drive_steps >= max_steps:
                res.status = "ABORTED"
                res.abort_reason = (
                    f"drive loop bound: {res.drive_steps} steps (max_steps {max_steps}; "
                    f"{'set' if opts.max_steps else '20 x the initial tour length / step + 1000'})"
                )
                logger.warning("tour aborted: %s", res.abort_reason)
                break
            res.drive_steps += 1
            at_goal = len(route) < 2 or float(np.linalg.norm(route[-1] - pos)) <= 1e-9
            if at_goal:
                if self.sim_t < self.busy_until:
                    cause = "virtual_landmark" if virtual_goal else "replan"
                    self._wait(self.busy_until - self.sim_t, cause, self.busy_detail)
                self.hold_left = math.inf
                self.motion.finish_visit(goal)
                if not virtual_goal:
                    res.executed_order.append(goal)
                if anytime.pending and len(anytime.plan.order) <= 2:
                    # only the way home left (or none) and tasks still unconnected: get them now
                    self._final_connect(anytime)
                rest = anytime.plan
                if len(rest.order) < 2:
                    res.status = "COMPLETED" if goal == 0 else "INCOMPLETE"
                    break
                nxt = rest.order[1]
                route = rest.paths[(rest.order[0], nxt)]
                route = np.vstack([pos[None], route[1:]])
                self.origin = goal
                goal, virtual_goal = nxt, False
                anytime.visited(goal)
                continue
            ahead = route[np.linalg.norm(route - pos, axis=1) > 1e-9]
            heading_vec = ahead[0] - pos if len(ahead) else np.zeros(2)
            heading = math.atan2(heading_vec[1], heading_vec[0])
            scan = self.sensor.scan(pos, heading, self.truth)
            fresh = [k for k in scan.seen if k in self.hidden]
            self.seen.update(fresh)
            blocking = [
                k
                for k in fresh
                if k not in self.permanent and route_blocked(route, self.truth[k], self.radius, self.spacing)
            ]
            if blocking:
                outcome = self._handle(pos, goal, route, [self.truth[k] for k in blocking], blocking, anytime)
                if outcome is None:
                    res.status = "NO_PLAN"
                    break
                route, goal, virtual_goal = outcome
                continue
            self._frame(pos, route, anytime.plan, scan.ends)
            if self.hold_left <= 1e-9:
                # at the start of a local correction still running (in simulated time): wait for it
                if self.sim_t < self.hold_release:
                    self._wait(self.hold_release - self.sim_t, self.hold_cause, self.hold_detail)
                self.hold_left = math.inf
            before_pos = pos
            pos, route, passed = advance_along(route, min(self.step, self.hold_left))
            executed.extend(p.copy() for p in passed)
            if math.isfinite(self.hold_left):
                self.hold_left -= path_length(np.vstack([before_pos[None], passed]))
            # the time actually driven (less than a step when the goal is reached): a wait at the
            # goal is not hidden in a full step
            dt = path_length(np.vstack([before_pos[None], passed])) / opts.speed
            self.sim_t += dt
            pending = anytime.pending
            share = opts.pending_share if pending else (opts.anytime_share if opts.anytime else 0.0)
            if share > 0 and self.sim_t >= self.busy_until:
                before = anytime.replans
                anytime_start = CLOCK()
                anytime.improve(share * dt)
                took = CLOCK() - anytime_start
                if anytime.replans > before:
                    res.anytime_replans += 1
                    self._event("anytime_replan", took)
                if pending:
                    self._add_pending_time(took, anytime)
                back = sorted(set(pending) - set(anytime.pending))
                if back:
                    self._event("pending_connected", took, f"landmarks {back}")
        res.executed_path = np.asarray(executed)
        res.executed_length = path_length(res.executed_path)
        res.seen_obstacles = [self.truth[k].name for k in sorted(self.seen)]
        res.simulated_time_s = self.sim_t
        res.collisions = self._collisions(res.executed_path)
        local = [e.duration_s for e in res.events if e.kind == "local_correction"]
        glob = [e.duration_s for e in res.events if e.kind in ("global_replan", "replan_from_scratch")]
        res.local_corrections = len(local)
        res.global_replans = len(glob)
        res.mean_local_correction_s = float(np.mean(local)) if local else None
        res.mean_global_replan_s = float(np.mean(glob)) if glob else None
        # landmarks a deadline-limited re-plan left out and that were visited later are not unreachable
        left_out = set(res.unreachable) | set(anytime.plan.unreachable) | set(anytime.pending)
        res.unreachable = sorted(left_out - set(res.executed_order))
        res.replan_phases = [dict(p) for p in getattr(self.motion, "replan_phases", [])]
        self._snapshot_trees()
        self._frame(pos, route, anytime.plan, None)
        return res

    def _handle(
        self,
        pos: FloatArray,
        goal: int,
        route: FloatArray,
        obstacles: list[Obstacle],
        indices: list[int],
        anytime: AnytimeTaskPlanner,
    ) -> tuple[FloatArray, int, bool] | None:
        """One event: Eq. 5.2 between local correction and global re-planning; the new route.

        The planner's work is charged in simulated time from its CPU time, and the robot drives
        on meanwhile on the part of its route known to be free (up to a robot diameter short of
        the new obstacles): the correction is planned from a point ``2 * wait_budget_s`` of
        driving ahead (the robot waits there if the correction is not done by then) and stops at
        its deadline, ``wait_budget_s`` of CPU; a global re-plan after it starts when it ends,
        while the robot drives on to its virtual landmark.  When the free part is shorter, the
        robot stands still at its end: the wait is recorded with its cause."""
        opts = self.options
        names = ",".join(o.name for o in obstacles)
        remaining = sorted(set(anytime.tasks or []) | ({goal} if goal < len(self.world.landmarks) else set()))
        corrected: FloatArray | None = None
        delay = max(0.0, self.busy_until - self.sim_t)  # the planner still works on an earlier job
        free = max(0.0, free_prefix(route, obstacles, self.radius, self.spacing) - 2.0 * self.radius)
        lead = 0.0  # arc length the robot drives ahead while the correction runs
        spent = delay  # planner time (from now) until the global re-plan can start
        correction_detail = ""
        if opts.policy == "da-tpp":
            lead = min(free, opts.speed * (delay + 2.0 * opts.wait_budget_s))
            if lead <= 1e-9:
                lead = 0.0
            start_point, to_start = point_at(route, lead) if lead > 0 else (pos.copy(), pos[None].copy())
            rest = route_from(route, lead) if lead > 0 else route
            correction = self.motion.correct(
                start_point, self.origin, goal, rest, obstacles, deadline_s=opts.wait_budget_s
            )
            spent = delay + correction.time_s
            self._event(
                "local_correction",
                correction.time_s,
                f"{names}: {correction.status}"
                + (f" (deadline stopped its {correction.deadline_hit})" if correction.deadline_hit else ""),
            )
            correction_detail = (
                f"correction {correction.status} in {correction.time_s:.3f} s CPU "
                f"(budget {opts.wait_budget_s:.3f} s; planner busy {delay:.3f} s before it; "
                f"{lead / opts.speed if lead else 0.0:.3f} s of free route to drive)"
                + (f"; deadline stopped its {correction.deadline_hit}" if correction.deadline_hit else "")
            )
            # the robot reaches the correction's start at lead / speed and waits there until it ends
            self.hold_left = lead
            self.hold_release = self.sim_t + spent
            self.hold_cause = "local_correction"
            self.hold_detail = correction_detail
            self.busy_until = self.sim_t + spent
            self.busy_detail = correction_detail
            if correction.status == "CORRECTED":
                corrected = np.vstack([to_start, correction.path[1:]])
                if correction.new_cost <= opts.eta_d * correction.old_cost:
                    return corrected, goal, goal >= len(self.world.landmarks)  # the obstacle is forgotten
        # global re-planning (Algorithm 3) from a virtual landmark ahead of the robot: first the
        # repair (lines 1-5; the robot drives on meanwhile), then the landmark is placed as far
        # ahead as the robot gets in the repair's time plus the predicted rest of the re-plan
        self.permanent.update(indices)
        tasks = [t for t in remaining if t != 0]
        started = CLOCK()
        self.motion.prepare_replan(obstacles)
        repaired = CLOCK() - started
        # the robot leaves the correction's start (arc length ``lead``) when the correction ends
        leaves_start = max(lead / opts.speed, spent)
        target_t = spent + repaired + self._predicted_replan_s()
        reach = lead + opts.speed * max(0.0, target_t - leaves_start)
        if corrected is not None:
            ahead = min(reach, lead + 0.8 * (path_length(corrected) - lead))
            virtual, drive = point_at(corrected, ahead)
        elif opts.policy == "da-tpp":
            # no correction: the current route is still free up to near the obstacle, so the
            # robot drives on along it (a robot diameter short of the first contact) meanwhile
            ahead = min(reach, free)
            virtual, drive = point_at(route, ahead) if ahead > 1e-6 else (pos.copy(), pos[None].copy())
        else:  # baseline (a): the robot stops for the re-plan
            ahead = 0.0
            virtual, drive = pos.copy(), pos[None].copy()
        moving = len(drive) >= 2 and float(np.linalg.norm(virtual - pos)) > 1e-9
        # the robot reaches the virtual landmark (time from now), or stands still for wait_budget_s
        arrives = leaves_start + max(0.0, ahead - lead) / opts.speed
        deadline = arrives - spent if moving else max(0.0, opts.wait_budget_s - spent)
        # the motion layer's share of the deadline: the task query after it needs time too, and
        # a slice of growth overruns its budget by up to ~50 ms (a connectivity check at its end)
        reserve = min(0.25 * deadline, 0.05 + 2.0 * self.longest_query_s)
        v = self.motion.replan(
            virtual, [], [*tasks, 0], deadline_s=deadline - repaired - reserve if opts.policy == "da-tpp" else None
        )
        query_started = CLOCK()
        anytime.start, anytime.tasks = v, [t for t in tasks if t != v]
        plan = anytime.query(self.motion.result())
        self.longest_query_s = max(self.longest_query_s, CLOCK() - query_started)
        duration = CLOCK() - started
        kind = "global_replan" if opts.policy == "da-tpp" else "replan_from_scratch"
        self._event(kind, duration, names)
        self.result.global_replan_total_s.append(duration)
        self.open_replan = len(self.result.global_replan_total_s) - 1 if anytime.pending else None
        self._snapshot_trees()
        self.result.unreachable = sorted(set(self.result.unreachable) | set(plan.unreachable))
        if not plan.solved:
            return None
        phases = getattr(self.motion, "replan_phases", None)
        connected = bool(phases[-1].get("all_connected", True)) if phases else True
        self.busy_until = self.sim_t + spent + duration
        self.busy_detail = (
            f"global re-plan {duration:.3f} s CPU (deadline {max(0.0, deadline):.3f} s"
            f"{'' if connected else '; past it until the robot had a path to a remaining task'})"
            + (f" after {correction_detail}" if correction_detail else "")
        )
        if not moving:
            # one standstill: the correction (and any earlier job still running), then the re-plan
            self._wait(spent, "local_correction" if correction_detail else "replan", correction_detail)
            cause = "global_replan_standing" if opts.policy == "da-tpp" else "replan_from_scratch"
            self._wait(duration, cause, self.busy_detail)
            self.hold_left = math.inf
            self.motion.finish_visit(v)
            self.origin = v
            nxt = plan.order[1]
            anytime.visited(nxt)
            route = np.vstack([pos[None], plan.paths[(v, nxt)][1:]])
            return route, nxt, False
        return drive, v, True


def run_tour(world: World, motion: MotionLayer, options: TourOptions | None = None, frames: bool = False) -> TourResult:
    """Simulate the tour of ``world`` (landmark 0 is the base) with ``motion`` under ``options``."""
    if world.dimension != 2:
        raise InvalidInputError(f"tour: expected a 2-D world, '{world.name}' has dimension {world.dimension}")
    if len(world.landmarks) < 2:
        raise InvalidInputError(
            f"tour: world '{world.name}' needs a base (landmark 0) and at least one more landmark, "
            f"it has {len(world.landmarks)}"
        )
    return _Run(world, motion, options or TourOptions(), frames).run()


def collisions_in(world: World, states: Sequence[FloatArray] | FloatArray, resolution: float) -> int:
    """Executed states and segments (at ``resolution``) in collision with the TRUE world."""
    from ompl_ext.validity import check_edges

    arr = np.asarray(states, dtype=np.float64)
    checker = DiscRobotChecker(world, include_hidden=True)
    bad = int(np.count_nonzero(~checker.is_valid_batch(arr)))
    if len(arr) > 1:
        bad += int(np.count_nonzero(~check_edges(checker, arr[:-1], arr[1:], resolution)))
    return bad


def hindsight_length(world: World, seed: int, options: MotionOptions, engine: str = "auto") -> float | None:
    """Length of the plan made knowing every obstacle from the start (the same planners and budget)."""
    from dataclasses import replace

    from tasks.tpp.base_planner import plan_tour
    from tasks.tpp.motion import ScratchMotionLayer

    full = replace(world, obstacles=tuple(replace(o, hidden=False) for o in world.obstacles))
    result = ScratchMotionLayer(full, seed, options).plan()
    plan = plan_tour(result, engine=engine)
    return plan_length(plan) if plan.solved else None
