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
- a computation *deadline* (``deadline``, session 9): a search stops when the start its check
  assumed comes (the DRM query searches no further bridge and starts no fallback, the escape
  search takes the best move already checked); nothing found: the stop is commanded when the
  computation ends (charged: the arm follows the old motion until then);
- a *late start* (the computation outlasted the start its check assumed): the path is checked
  again from where the arm really is when it can start; when that fails it is not taken:
  ``late_start`` ``stop`` (the default) stops the arm (nothing more is computed on the old
  motion), ``search`` searches the query, else an escape, again from that later start and
  checks it from there (roadmap only), up to ``late_retries`` times.  A ranked escape (one that
  is hit, but later than staying put) passes again when it is still hit later than staying put
  from the real start.  Nothing to go to: the arm stops and waits (the ranking rules prefer
  staying put); the last re-search late too: it is taken and recorded (``late_taken``).  Every
  executed path (and charged stop) records the state its check started from (``path_starts``).

The collision checks live in :mod:`tasks.drm_timed_checks` (the timed rollout checks),
:mod:`tasks.drm_box_checks` (checkers against the box of varying size) and the escape search in
:mod:`tasks.drm_escape`.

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
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ompl_ext.arm import make_arm_space_information
from ompl_ext.switchable import SwitchableChecker
from planners.drm import DRM, DrmOptions
from robots.arm.collision import ArmCollisionChecker, CollisionOptions
from robots.arm.moving_obstacle import speed_envelope
from robots.arm.online import OnlineTrajectoryGenerator
from robots.arm.pick_place import PickPlaceScene
from robots.arm.roadmap_store import Roadmap
from robots.clocks import clock_function
from robots.errors import InvalidInputError
from robots.world import Box, Obstacle
from tasks.drm_box_checks import BoxCheckers, polyline_blocked
from tasks.drm_escape import EscapeSearch
from tasks.drm_pick_place_options import PickPlaceOptions, PickPlaceResult
from tasks.drm_timed_checks import TimedBoxChecks

FloatArray = NDArray[np.float64]

__all__ = ["PickPlaceOptions", "PickPlaceResult", "make_drm", "run_pick_place"]

_log = logging.getLogger(__name__)


def make_drm(
    scene: PickPlaceScene, roadmap: Roadmap, speed_scale: float = 0.5, parameterise: bool = True
) -> tuple[DRM, SwitchableChecker, Any]:
    """A DRM planner on ``roadmap`` for ``scene``, its switchable full checker and the space
    information; ``parameterise``: its paths are TOPP-RA'd at ``speed_scale`` of the limits."""
    arm = scene.cell.arm
    roadmap.check_compatible(arm, scene.cell.obstacles, scene.cell.name)
    switch = SwitchableChecker(scene.cell.checker)
    si = make_arm_space_information(arm, switch)
    options = DrmOptions(
        velocity_limits=tuple(arm.velocity_limits) if parameterise else None,
        acceleration_limits=tuple(arm.acceleration_limits) if parameterise else None,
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
    drm, switch, _si = make_drm(scene, roadmap, opts.speed_scale, opts.time_parameterise)
    roadmap_only = drm.options
    clock = clock_function(opts.clock)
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
    rng = np.random.default_rng(opts.seed)  # the escape search's local moves
    gen = OnlineTrajectoryGenerator(arm, opts.control_period, opts.speed_scale)
    gen.reset(scene.pick)
    checks = TimedBoxChecks(opts, gen, checkers, box, half)
    escape = EscapeSearch(checks, arm, roadmap, scene.cell.home, sensed_full, rng)
    first_hit, timed_clear, predicted_state = checks.first_hit, checks.timed_clear, checks.predicted_state
    pose_at_centre = checks.pose_at_centre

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

    def time_left(lead: int | None) -> Callable[[], float] | None:
        """The deadline of a search whose check assumes the path starts ``lead`` control periods
        after the sensing: the time (s, measured clock) left until then, less ``check_slack``;
        None without ``deadline`` or with the fixed charge (a search is charged whole)."""
        if not opts.deadline or lead is None or opts.compute_time is not None:
            return None
        end = lead * opts.control_period - opts.check_slack
        return lambda: end - (clock() - t0)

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
        new = drm.query(q_start, goals[goal_index], time_left(lead))
        out.deadline_cuts += int(new.deadline)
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
        found = escape(q_start, centre, velocity, bound, in_danger, lead, time_left(lead))
        out.deadline_cuts += int(escape.cut)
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
    escaping = stopping = False
    next_camera = 0.0
    previous: tuple[float, FloatArray] | None = None  # last sensing: time, box centre
    sensed_velocities: list[tuple[float, FloatArray]] = []  # (time, velocity) over speed_memory
    # (step of the first command, path, escape, stop): a new path, or a charged stop
    pending: tuple[int, FloatArray, bool, bool] | None = None
    late, on_late_path = False, False  # this cycle's path failed its check at the real start; the one executed
    step = 0
    steps = math.ceil(opts.max_time / opts.control_period)
    positions, times, centres = [gen.state.position], [0.0], [box.pose_at(0.0)[:3, 3]]
    while step < steps:
        if pending is not None and step >= pending[0]:
            waypoints, index, escaping, stopping, pending = pending[1], 0, pending[2], pending[3], None
            on_late_path = late and not stopping
            gen.set_target(waypoints[0])
            waiting = stopping  # a charged stop: at rest there, planned again every camera frame
        if t >= next_camera - 1e-12:
            next_camera += opts.camera_period
            q = gen.state.position
            t0 = clock()
            checks.new_cycle()
            late = False if pending is None else late
            centre = box.pose_at(t)[:3, 3].copy()  # the camera: the box at its true position
            velocity = np.zeros(3) if previous is None else (centre - previous[1]) / max(t - previous[0], 1e-9)
            previous = (t, centre)
            sensed_velocities.append((t, velocity))
            while sensed_velocities[0][0] < t - opts.speed_memory - 1e-9:
                sensed_velocities.pop(0)
            bound = speed_envelope([v for _t, v in sensed_velocities])
            checks.fastest = np.maximum(checks.fastest, bound)
            for checker in (sensed_full, sensed_dynamic):
                checker.set_obstacle_pose(box.name, pose_at_centre(centre))
            in_danger = not checks.swept_checker(centre, velocity, bound, 0.0, opts.horizon).is_valid(q)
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
                        if opts.late_start == "stop":
                            # the deadline: no new computation on the old motion; the stop
                            # (below), commanded now
                            out.late_stops += 1
                            path = None
                            break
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
                        "t=%.3f danger=%s waiting=%s drm=%s escape=%s verdict=%s computed %.0f ms, start after %s "
                        "(assumed %s) periods; box=%s v=%s",
                        t,
                        in_danger,
                        waiting,
                        new_status,
                        is_escape,
                        verdict if path is not None else "none",
                        1000.0 * wall,
                        delay,
                        lead,
                        np.round(centre, 3).tolist(),
                        np.round(velocity, 2).tolist(),
                    )
                if path is not None:
                    if not leg_start or is_escape:
                        out.replans += 1
                        out.compute_ms.append(1000.0 * wall)
                        out.reaction_ms.append(1000.0 * delay * opts.control_period)
                    leg_start = leg_start and is_escape
                    pending = (step + delay, path, is_escape, False)
                    start_state = None if lead is None else predicted_state(lead).position
                    out.path_starts.append(((step + delay) * opts.control_period, start_state, verdict))
                elif not waiting and opts.deadline:
                    # nothing clear to go to: stop when the computation ends (charged: the arm
                    # follows the old motion until then), where the old motion has taken it
                    out.waits += 1
                    out.stops += 1
                    delay = max(1, math.ceil(charged() / opts.control_period - 1e-9))
                    stop_at = predicted_state(delay).position
                    pending = (step + delay, stop_at[None], False, True)
                    out.path_starts.append(((step + delay) * opts.control_period, stop_at, "stop"))
                elif not waiting:
                    # nothing clear to go to and not threatened here: stop and try again next frame
                    out.waits += 1
                    out.stops += 1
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
