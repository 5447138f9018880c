"""Dynamic pick-and-place with the DRM planner, in simulated time (thesis 3.5-3.7).

The arm moves pick -> place -> pick through the Ruckig online generator at a fixed control
period (:class:`robots.arm.online.OnlineTrajectoryGenerator`, the thesis' RSI target switching:
a new target overrides the old one mid-motion without a velocity jump).  Every camera cycle
the box is sensed at its true position; its velocity is the difference of two sensings.  The
computation takes real time (CPU time by default, :attr:`PickPlaceOptions.clock`); the arm keeps
following the old path for the control periods it lasts, then the generator switches.

Each camera cycle (the thesis plans around the box where it is; a box that keeps moving hits an
arm that waits next to it, so here the prediction is added):

- the remaining path is *blocked* when it meets the sensed box grown by ``inflate`` (the
  roadmap's static view), or when the executor's own generator, rolled out along it
  (:meth:`OnlineTrajectoryGenerator.rollout`), meets the box where it will be at that time
  (constant velocity, grown by ``time_margin`` plus ``turn_allowance`` x its travel) within
  ``check_horizon``;
- a resting arm is *in danger* when the volume the box sweeps over ``horizon``
  (:func:`robots.arm.moving_obstacle.predicted_box`) meets it;
- then the DRM plans to the goal around the grown box (roadmap only when in danger: no time for
  the RRT-Connect fallback); a path that passes the timed check is taken; otherwise the arm
  **escapes**: a straight move (home, the nearest roadmap nodes outside the swept volume, seeded
  local moves; ranked by room from the box's predicted position) whose rollout stays clear of
  the predicted box, and at rest there, for ``check_horizon``; failing that, the move hit last,
  when later than staying put (when every move is hit at once: the one that leaves the
  predicted volume soonest).  Only an arm out of the box's predicted way waits;
- delay-aware (``delay_aware``): a new path starts when its computation ends, not at the
  sensing; its query and its timed check start from the state the old commanded motion
  reaches by then (:meth:`OnlineTrajectoryGenerator.predict`), and the box is predicted from
  then on (with ``box_acceleration``: a box slower than it has been may speed up again);
- a *late start* (the computation outlasted the start its check assumed): the path is checked
  again from where the arm really is when it can start; when that fails (``late_start``
  ``search``), it is not taken: the query, else an escape, is searched again from that later
  start and checked from there (roadmap only), up to ``late_retries`` times.  A ranked escape
  (one that is hit, but later than staying put) passes again when it is still hit later than
  staying put from the real start.  Nothing to go to: the arm stops and waits (the ranking
  rules prefer staying put); the last re-search late too: it is taken and recorded
  (``late_taken``).  Every executed path records the state its check started from
  (``path_starts``).

Reaction time = from the sensing of the blocking obstacle to the first command of the new
path: the time of the blocking check, roadmap update, query (and escape search), rounded up to
the next control period.  The camera cycle (the obstacle's motion until it is sensed, up to one
cycle) is excluded and reported separately.  Every executed state is checked against the box at
its true position (and the table): ``collisions`` counts the states in collision.

The options (with their units) and the per-run record live in :mod:`tasks.drm_pick_place_options`.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ompl_ext.arm import make_arm_space_information
from ompl_ext.switchable import SwitchableChecker
from planners.drm import DRM, DrmOptions
from robots.arm.collision import ArmCollisionChecker, CollisionOptions
from robots.arm.moving_obstacle import predicted_box, speed_envelope
from robots.arm.online import MotionState, OnlineTrajectoryGenerator
from robots.arm.pick_place import PickPlaceScene
from robots.arm.roadmap_store import Roadmap
from robots.errors import InvalidInputError
from robots.world import Box, Obstacle
from tasks.drm_box_checks import BoxCheckers, polyline_blocked
from tasks.drm_pick_place_options import PickPlaceOptions, PickPlaceResult

FloatArray = NDArray[np.float64]

__all__ = ["PickPlaceOptions", "PickPlaceResult", "make_drm", "run_pick_place"]

_log = logging.getLogger(__name__)


def make_drm(scene: PickPlaceScene, roadmap: Roadmap, speed_scale: float = 0.5) -> tuple[DRM, SwitchableChecker, Any]:
    """A DRM planner on ``roadmap`` for ``scene``, its switchable full checker and the space information."""
    arm = scene.cell.arm
    roadmap.check_compatible(arm, scene.cell.obstacles, scene.cell.name)
    switch = SwitchableChecker(scene.cell.checker)
    si = make_arm_space_information(arm, switch)
    options = DrmOptions(
        velocity_limits=tuple(arm.velocity_limits),
        acceleration_limits=tuple(arm.acceleration_limits),
        speed_scale=speed_scale,
        fallback_time=0.5,
    )
    return DRM(si, roadmap, options), switch, si


def _median(values: list[float], default: float) -> float:
    return float(np.median(values)) if values else default


def run_pick_place(
    scene: PickPlaceScene, roadmap: Roadmap, options: PickPlaceOptions | None = None, keep_states: bool = False
) -> PickPlaceResult:
    """Simulate pick -> place -> pick with re-planning around the moving box (see the module docstring)."""
    opts = options or PickPlaceOptions()
    arm = scene.cell.arm
    drm, switch, _si = make_drm(scene, roadmap, opts.speed_scale)
    roadmap_only = drm.options
    clock = time.process_time if opts.clock == "cpu" else time.perf_counter
    box = scene.box
    if not isinstance(box.shape, Box):
        raise InvalidInputError("the pick-and-place obstacle must be a box")
    half = np.asarray(box.shape.half_extents, dtype=np.float64)
    # the roadmap sees the sensed box grown by ``inflate`` (voxels, checks): the static view
    grown = Obstacle(box.name, Box(tuple(float(h + opts.inflate) for h in half)), box.pose)  # type: ignore[arg-type]
    sensed_full = ArmCollisionChecker(arm, (*scene.cell.obstacles, grown))
    sensed_dynamic = ArmCollisionChecker(arm, (grown,), CollisionOptions(self_collision=False))
    switch.switch(sensed_full)
    checkers = BoxCheckers(arm, tuple(scene.cell.obstacles), box.name)
    truth = ArmCollisionChecker(arm, (*scene.cell.obstacles, box))
    nodes = np.asarray(roadmap.nodes, dtype=np.float64)
    rng = np.random.default_rng(opts.seed)

    gen = OnlineTrajectoryGenerator(arm, opts.control_period, opts.speed_scale)
    gen.reset(scene.pick)

    def pose_at_centre(centre: FloatArray) -> FloatArray:
        pose = np.array(box.pose, dtype=np.float64)
        pose[:3, 3] = centre
        return pose

    def swept_checker(
        centre: FloatArray, velocity: FloatArray, bound: FloatArray, t0: float, t1: float
    ) -> ArmCollisionChecker:
        """A checker (cell, self-collision) against the volume the box sweeps from t0 to t1 (s from
        now) at its measured velocity, grown by ``time_margin`` and ``danger_allowance`` x the
        travel at its speed bound ``bound`` (3,)."""
        margin = opts.time_margin + opts.danger_allowance * bound * t1
        swept = predicted_box(box.name, half, centre + velocity * t0, velocity, t1 - t0, margin)
        assert isinstance(swept.shape, Box)
        return checkers.get(np.asarray(swept.shape.half_extents), swept.pose, full=True)[0]

    def first_hit(
        points: FloatArray,
        centre: FloatArray,
        velocity: FloatArray,
        bound: FloatArray,
        lead: int | None = None,
        hits: list[float] | None = None,
    ) -> float:
        """When (s after the path starts) following ``points`` (its first row: where it starts)
        first touches the box along its predicted motion; inf when it stays clear for
        ``check_horizon`` s.  The executor's own generator is rolled out
        (:meth:`OnlineTrajectoryGenerator.rollout`; a single point: the arm stays there) and each
        predicted state checked against the box where it will be then, grown by ``time_margin``,
        ``turn_allowance`` x its travel at the speed bound ``bound`` (3,) and the
        ``box_acceleration`` term.  ``lead`` (control periods): the path starts then, from the
        state the old motion reaches (:meth:`OnlineTrajectoryGenerator.predict`), and the box
        has moved on by then; None: the path starts now and the box is shifted by
        ``reaction_allowance`` (the path being executed, and the session-7 checks).  ``hits``,
        when given, collects every hit time (not only the first)."""
        start = None if lead is None else predicted_state(lead)
        offset = opts.reaction_allowance if lead is None else lead * opts.control_period
        grow_offset = max(offset, opts.reaction_allowance) if opts.delay_aware else offset
        if len(points) > 1:
            ts, qs = gen.rollout(points[1:], opts.switch_distance, opts.check_horizon, opts.rollout_period, start)
            ts, qs = ts[1:], qs[1:]  # the starting state is what it is (the old motion's)
            if ts.size and ts[-1] < opts.check_horizon:  # at rest at the end for the rest of the horizon
                tail = np.arange(ts[-1] + opts.rollout_period, opts.check_horizon + 1e-9, opts.rollout_period)
                ts, qs = np.concatenate([ts, tail]), np.vstack([qs, np.repeat(qs[-1:], tail.size, axis=0)])
        else:
            steps = math.ceil(opts.check_horizon / opts.rollout_period)
            ts = np.arange(1, steps + 1, dtype=np.float64) * opts.rollout_period
            qs = np.repeat(points[:1], ts.size, axis=0)
        checker, held = checkers.get(half + opts.time_margin, box.pose, full=True)
        first = math.inf
        for tau, q in zip(ts, qs, strict=True):
            growth = opts.time_margin + opts.turn_allowance * bound * (tau + grow_offset)
            if opts.delay_aware:
                # a box slower now than it has been may speed up again, at most at
                # ``box_acceleration``, to the fastest speed it has shown
                ahead = tau + offset
                growth = growth + np.minimum(0.5 * opts.box_acceleration * ahead**2, (fastest - bound) * ahead)
            if np.any(half + growth > held + 1e-9):
                checker, held = checkers.get(half + growth, box.pose, full=True)
            checker.set_obstacle_pose(box.name, pose_at_centre(centre + velocity * (tau + offset)))
            if not checker.is_valid(q):
                first = min(first, float(tau))
                if hits is None:
                    return first
                hits.append(float(tau))
        return first

    def timed_clear(
        points: FloatArray, centre: FloatArray, velocity: FloatArray, bound: FloatArray, lead: int | None = None
    ) -> bool:
        return math.isinf(first_hit(points, centre, velocity, bound, lead))

    prediction: dict[int, MotionState] = {}  # lead (control periods) -> state, this camera cycle

    def predicted_state(lead: int) -> MotionState:
        """The state the arm reaches in ``lead`` control periods on its old commanded motion (it
        keeps its current target until a pending path starts; cached per camera cycle)."""
        if lead not in prediction:
            prediction[lead] = gen.predict(lead)
        return prediction[lead]

    def lifts(q: FloatArray, centre: FloatArray) -> FloatArray:
        """Configurations with the tool raised by ``escape_lift`` (straight up, and up while moving
        away from the box in the table plane): three damped least-squares steps on the TCP position."""
        if not opts.escape_lift:
            return np.zeros((0, q.size))
        tcp = arm.fk(q)[:3, 3]
        away = tcp[:2] - centre[:2]
        away = away / max(float(np.linalg.norm(away)), 1e-9)
        targets = [tcp + np.array([0.0, 0.0, h]) for h in opts.escape_lift]
        targets += [tcp + np.array([0.12 * away[0], 0.12 * away[1], h]) for h in (0.0, *opts.escape_lift)]
        goal = np.asarray(targets)
        Q = np.repeat(q[None], len(goal), axis=0)
        for _ in range(3):
            poses, jac = arm.jacobian_batch(Q)
            err = goal - poses[:, :3, 3]
            Jv = jac[:, :3, :]
            JJ = Jv @ Jv.transpose(0, 2, 1) + 1e-3 * np.eye(3)
            Q = np.clip(
                Q + (Jv.transpose(0, 2, 1) @ np.linalg.solve(JJ, err[:, :, None]))[:, :, 0], arm.lower, arm.upper
            )
        return np.asarray(Q, dtype=np.float64)

    def escape(
        q: FloatArray,
        centre: FloatArray,
        velocity: FloatArray,
        bound: FloatArray,
        in_danger: bool,
        lead: int | None = None,
    ) -> tuple[FloatArray, bool] | None:
        """A configuration reached by a straight move that stays clear of the box along its
        predicted motion, and stays clear at rest there, for ``check_horizon`` s; candidates:
        home, tool lifts (:func:`lifts`), the nearest roadmap nodes outside the volume the box
        sweeps over ``horizon`` s and seeded local moves; with whether it is clear (False: the
        ranking rules' choice, hit later than staying put).  None when no move is hit later than
        staying put.  ``q``: where the move starts, ``lead`` control periods from now
        (:func:`first_hit`)."""
        margin = opts.time_margin + opts.turn_allowance * bound * opts.horizon
        swept = predicted_box(box.name, half, centre, velocity, opts.horizon, margin)
        off = np.zeros(len(nodes), dtype=bool)
        off[roadmap.blocked([swept])[0]] = True  # nodes the swept volume's voxels touch
        ids = np.flatnonzero(~off)
        near = ids[np.argsort(np.linalg.norm(nodes[ids] - q, axis=1))][: 4 * opts.escape_candidates]
        # candidates: home, the nearest free roadmap nodes and seeded local moves (a lift off
        # the table is seldom a roadmap node); kept where the tool gets farther from the box,
        # nearest first
        local = np.clip(q + rng.uniform(-1.0, 1.0, (4 * opts.escape_candidates, q.size)), arm.lower, arm.upper)
        pool = np.vstack([scene.cell.home[None], lifts(q, centre), nodes[near], local])
        pool = pool[sensed_full.is_valid_batch(pool)]  # clear of the box (grown) where it is now
        # most promising first: the joint chain far from where the box will be, a short move
        ahead = centre + velocity * opts.check_horizon
        chain = arm.joint_frames_batch(pool)[:, :, :3, 3]  # (C, joints + tool, 3)
        room = np.min(np.linalg.norm(chain - ahead, axis=2), axis=1)
        score = room - opts.escape_move_cost * np.max(np.abs(pool - q), axis=1)
        pool = pool[np.argsort(-score)][: opts.escape_candidates]
        # in danger (inside the volume the box may sweep, any turn included), staying put is no
        # option even when the constant-velocity check finds it clear (measured: a UR5 that stayed
        # was hit when the box turned), and a clear move should end outside that volume
        outside = (
            swept_checker(centre, velocity, bound, 0.0, opts.horizon).is_valid_batch(pool)
            if in_danger and len(pool)
            else np.ones(len(pool), dtype=bool)
        )
        # a move clear over the check horizon; else the one that is hit last, when that is later
        # than the box reaches the arm where it stands (the next camera cycle tries again)
        best, best_hit = None, 0.0 if in_danger else first_hit(q[None], centre, velocity, bound, lead)
        clear_inside: FloatArray | None = None
        # when every move is hit at the first predicted state, the first hit ranks nothing (the
        # first of the pool won: a KR6 whose tool was already inside the box's predicted volume
        # took such moves for 0.4 s and was hit, seeds 20 and 35, session 7b); then the move that
        # leaves the predicted volume soonest (its last hit earliest, then the fewest hit states)
        leave, leave_key = None, (math.inf, math.inf)
        for target, leaves in zip(pool, outside, strict=True):
            hit_at: list[float] = []
            hit = first_hit(np.vstack([q, target]), centre, velocity, bound, lead, hit_at if opts.delay_aware else None)
            if math.isinf(hit) and leaves:
                return np.asarray(target, dtype=np.float64), True
            if math.isinf(hit):
                clear_inside = target if clear_inside is None else clear_inside
                continue
            if hit > best_hit + 1e-9:
                best, best_hit = target, hit
            if hit_at and (hit_at[-1], len(hit_at)) < leave_key:
                leave, leave_key = target, (hit_at[-1], float(len(hit_at)))
        if clear_inside is not None:
            return np.asarray(clear_inside, dtype=np.float64), True
        immediate = opts.delay_aware and best is not None and best_hit <= opts.rollout_period + 1e-9
        _log.debug(
            "no clear escape at %s (%d moves tried); the latest hit %.3f s%s",
            q.tolist(),
            len(pool),
            best_hit,
            f", leaving after {leave_key[0]:.3f} s ({leave_key[1]:.0f} states hit)" if immediate else "",
        )
        if immediate and leave is not None:
            return np.asarray(leave, dtype=np.float64), False
        return None if best is None else (np.asarray(best, dtype=np.float64), False)

    fastest = np.zeros(3)  # the largest speed bound sensed so far (per axis, m/s)
    query_costs: list[float] = []  # recent query and escape search times (clock), for the leads
    escape_costs: list[float] = []

    def remember(costs: list[float], cost: float) -> None:
        costs.append(cost)
        del costs[:-10]

    rounds = 0  # searches finished this camera cycle (the fixed charge: ``compute_time`` each)

    def lead_now(extra: float, done: bool = False) -> int | None:
        """The start of a path checked now (control periods from the sensing): the elapsed
        computation plus ``extra`` s (measured clock), or the charge of the finished searches
        plus the one under way (fixed charge; ``done``: none under way); None without
        ``delay_aware``."""
        if not opts.delay_aware:
            return None
        if opts.compute_time is not None:
            assumed = opts.compute_time
            if rounds == 0 and opts.assumed_compute_time is not None:
                assumed = opts.assumed_compute_time
            spent = rounds * opts.compute_time + (0.0 if done else assumed)
        else:
            spent = clock() - t0 + extra
        return max(1, math.ceil(spent / opts.control_period - 1e-9))

    def charged() -> float:
        """The computation time of this camera cycle so far (s; the fixed charge per search)."""
        return clock() - t0 if opts.compute_time is None else rounds * opts.compute_time

    def search(
        q: FloatArray,
        centre: FloatArray,
        velocity: FloatArray,
        bound: FloatArray,
        in_danger: bool,
        may_wait: bool,
        roadmap_alone: bool,
    ) -> tuple[FloatArray | None, FloatArray, str, bool, int | None, str]:
        """One search: the DRM query to the goal, checked (:func:`timed_clear`) from where the arm
        will be when it ends (delay-aware), else (unless ``may_wait``) an escape.  Returns the
        path to execute (None: nothing to go to), the checked polyline (its first row: where it
        starts), its check (``clear`` or ``ranked``), whether it is an escape, the start it
        assumed (control periods from the sensing) and the query status."""
        if roadmap_alone:  # no time for the fallback planner: the roadmap, else escape
            drm.options = replace(roadmap_only, fallback=False)
        # delay-aware: the new path starts where the old motion has taken the arm by the
        # time the computation ends (the query from there, its check from that state)
        lead = lead_now(opts.check_slack + _median(query_costs, 0.01))
        q_start = q if lead is None else predicted_state(lead).position
        started = clock()
        new = drm.query(q_start, goals[goal_index])
        remember(query_costs, clock() - started)
        drm.options = roadmap_only
        lead = lead_now(opts.check_slack)
        if new.ok and timed_clear(new.path, centre, velocity, bound, lead):
            out.fallbacks += int(new.fallback)
            return (new.path[1:] if len(new.path) > 1 else new.path), new.path, "clear", False, lead, new.status
        if may_wait:
            return None, q[None], "clear", False, lead, new.status
        # the goal is out of reach now and the box is coming (or the arm is moving and would
        # have to stop in its way): escape, do not wait
        started = clock()
        lead = lead_now(opts.check_slack + _median(escape_costs, 0.02))
        q_start = q if lead is None else predicted_state(lead).position
        found = escape(q_start, centre, velocity, bound, in_danger, lead)
        remember(escape_costs, clock() - started)
        if found is None:
            if in_danger:
                out.unescaped += 1
            return None, q[None], "clear", False, lead, new.status
        out.escapes += 1
        target, clear = found
        return target[None], np.vstack([q_start, target]), "clear" if clear else "ranked", True, lead, new.status

    goals = [scene.place, scene.pick]
    goal_index = 0
    t = 0.0
    out = PickPlaceResult("timeout", 0.0, 0)
    # start at rest at the pick, "waiting" for a first plan: planned at the first camera frame,
    # and again every frame while the box blocks the goal (thesis 3.4.2.2: idle, then retry)
    waypoints = np.asarray([scene.pick])
    index = 0
    waiting = True
    leg_start = True  # the first plan of a leg (pick -> place, place -> pick) is no re-plan
    escaping = False
    next_camera = 0.0
    previous: tuple[float, FloatArray] | None = None  # last sensing: time, box centre
    sensed_velocities: list[tuple[float, FloatArray]] = []  # (time, velocity) over speed_memory
    pending: tuple[int, FloatArray, bool] | None = None  # (step of the first command, path, escape)
    late, on_late_path = False, False  # this cycle's path failed its check at the real start; the one executed
    step = 0
    steps = math.ceil(opts.max_time / opts.control_period)
    positions, times, centres = [gen.state.position], [0.0], [box.pose_at(0.0)[:3, 3]]
    while step < steps:
        if pending is not None and step >= pending[0]:
            waypoints, index, escaping, pending = pending[1], 0, pending[2], None
            on_late_path = late
            gen.set_target(waypoints[0])
            waiting = False
        if t >= next_camera - 1e-12:
            next_camera += opts.camera_period
            q = gen.state.position
            t0 = clock()
            prediction.clear()
            late = False if pending is None else late
            centre = box.pose_at(t)[:3, 3].copy()  # the camera: the box at its true position
            velocity = np.zeros(3) if previous is None else (centre - previous[1]) / max(t - previous[0], 1e-9)
            previous = (t, centre)
            sensed_velocities.append((t, velocity))
            while sensed_velocities[0][0] < t - opts.speed_memory - 1e-9:
                sensed_velocities.pop(0)
            bound = speed_envelope([v for _t, v in sensed_velocities])
            fastest = np.maximum(fastest, bound)
            for checker in (sensed_full, sensed_dynamic):
                checker.set_obstacle_pose(box.name, pose_at_centre(centre))
            in_danger = not swept_checker(centre, velocity, bound, 0.0, opts.horizon).is_valid(q)
            remaining = np.vstack([q, waypoints[index:]])
            blocked = (
                waiting
                or in_danger
                or polyline_blocked(sensed_dynamic, q, waypoints[index:], opts.check_step)
                or not timed_clear(remaining, centre, velocity, bound)
            )
            if blocked and pending is None:
                sensed = Obstacle(box.name, grown.shape, pose_at_centre(centre))
                drm.set_obstacles([sensed], dynamic_checker=sensed_dynamic)
                rounds = 0
                path, checked, verdict, is_escape, lead, status = search(
                    q, centre, velocity, bound, in_danger, not in_danger and waiting, in_danger
                )
                rounds = 1
                delay = max(1, math.ceil(charged() / opts.control_period - 1e-9))
                if path is not None and lead is not None:
                    late = False
                    while delay > lead:
                        # the computation outlasted the start its check assumed: check again
                        # from where the arm will really be
                        real = lead_now(opts.check_slack, done=True)
                        assert real is not None
                        hit = first_hit(checked, centre, velocity, bound, real)
                        if math.isinf(hit):
                            lead, verdict = real, "clear"
                            break
                        if verdict == "ranked":
                            # an escape that was hit anyway: the ranking rule again from the real
                            # start (hit later than staying put there; in danger staying is no option)
                            stay = predicted_state(real).position[None]
                            if hit > (0.0 if in_danger else first_hit(stay, centre, velocity, bound, real)) + 1e-9:
                                lead = real
                                break
                        if not late:
                            out.late_starts += 1
                            late = True
                        if opts.late_start == "take" or rounds > opts.late_retries:
                            # recorded: no time is left to search again in this camera cycle
                            out.late_taken += 1
                            lead, verdict = real, "late"
                            break
                        # search again from the later start (roadmap only: no time for the
                        # fallback planner), checked from where the arm will be then
                        out.late_searches += 1
                        path, checked, verdict, is_escape, lead, status = search(
                            q, centre, velocity, bound, in_danger, False, True
                        )
                        rounds += 1
                        delay = max(1, math.ceil(charged() / opts.control_period - 1e-9))
                        if path is None or lead is None:
                            break  # nothing is hit later than staying put: stop (below)
                    late = verdict == "late"
                    if lead is not None:
                        delay = max(delay, lead, math.ceil(charged() / opts.control_period - 1e-9))
                wall = charged()
                new_status = status
                if _log.isEnabledFor(logging.DEBUG):
                    _log.debug(
                        "t=%.3f danger=%s waiting=%s drm=%s escape=%s box=%s v=%s",
                        t,
                        in_danger,
                        waiting,
                        new_status,
                        is_escape,
                        np.round(centre, 3).tolist(),
                        np.round(velocity, 2).tolist(),
                    )
                if path is not None:
                    if not leg_start or is_escape:
                        out.replans += 1
                        out.compute_ms.append(1000.0 * wall)
                        out.reaction_ms.append(1000.0 * delay * opts.control_period)
                    leg_start = leg_start and is_escape
                    pending = (step + delay, path, is_escape)
                    start_state = None if lead is None else predicted_state(lead).position
                    out.path_starts.append(((step + delay) * opts.control_period, start_state, verdict))
                elif not waiting:
                    # nothing clear to go to and not threatened here: stop and try again next frame
                    out.waits += 1
                    waiting, on_late_path = True, False
                    waypoints, index = np.asarray([q]), 0
                    gen.set_target(q)
                else:
                    out.waits += 1
        state = gen.step()
        step += 1
        t = step * opts.control_period
        truth.set_obstacle_pose(box.name, box.pose_at(t))
        if not truth.is_valid(state.position):
            _log.debug("collision at t=%.3f (waiting %s, escaping %s)", t, waiting, escaping)
            out.collisions += 1
            out.collisions_while_stopped += int(waiting)
            out.collisions_while_pending += int(pending is not None)
            out.collisions_on_late_paths += int(on_late_path and pending is None)
        if keep_states:
            positions.append(state.position)
            times.append(t)
            centres.append(box.pose_at(t)[:3, 3])
        if waiting or pending is not None:
            continue
        last = index == len(waypoints) - 1
        if last and gen.finished and escaping:
            escaping, waiting = False, True  # out of the way: plan to the goal at the next frame
            continue
        if last and gen.finished:
            goal_index += 1
            if goal_index == len(goals):
                out.status = "done"
                break
            waiting = leg_start = True  # plan the next leg at the next camera frame (a fresh sensing)
            waypoints, index = np.asarray([state.position]), 0
        elif not last and np.max(np.abs(state.position - waypoints[index])) < opts.switch_distance:
            index += 1
            gen.set_target(waypoints[index])
    out.completion_time_s = t
    if keep_states:
        out.positions, out.times, out.box_centres = np.asarray(positions), np.asarray(times), np.asarray(centres)
    return out
