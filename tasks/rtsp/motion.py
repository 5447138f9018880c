"""Pose-to-pose motion of an RTSP plan (Algorithm 4, lines 16-18) through OMPL.

Each consecutive pair of configurations becomes one OMPL ``ProblemDefinition`` solved by a C++
geometric planner (RRT-Connect by default, any ``ompl.geometric`` planner by name).  When the
straight joint-space segment is collision-free (checked by the OMPL motion validator) it is used
as is (status ``"direct"``) - every sampling planner would return it anyway, only slower.  The
path is shortened with OMPL's ``PathSimplifier``, time-parameterised with TOPP-RA at a fraction of
the rated limits (the thesis uses 50%), and re-checked independently: the trajectory is sampled
densely, every sample tested for collision with the batch checker and against the joint limits,
and finite-difference speeds and accelerations compared with the scaled limits.  When TOPP-RA's
spline cuts a corner into an obstacle the path is densified and parameterised again.

An expected failure (no path in the time limit) is a segment with status ``"failed"``, never an
exception.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob
from ompl import geometric as og

from ompl_ext.ompl_planners import OMPL_GEOMETRIC_PLANNERS, make_ompl_planner
from robots.arm.shortcut import SplicedTrajectory
from robots.errors import InvalidInputError, UnknownNameError
from tasks.rtsp.result import SegmentResult
from tasks.rtsp.verification import verify_trajectory

__all__ = ["PLANNERS", "MotionOptions", "SegmentPlanner", "densify", "verify_trajectory"]

log = logging.getLogger(__name__)

_WAYPOINT_PERIOD_S = 0.05

FloatArray = NDArray[np.float64]

PLANNERS: tuple[str, ...] = tuple(OMPL_GEOMETRIC_PLANNERS)
"""OMPL geometric planners accepted by name (the one lookup: :mod:`ompl_ext.ompl_planners`)."""


@dataclass(frozen=True)
class MotionOptions:
    """Options of :class:`SegmentPlanner`.

    ``planner``: OMPL geometric planner name; ``time_limit``: planning time per attempt (s);
    ``first_time_limit``: planning time of the first OMPL query, straight from the task
    configurations (s; None: ``time_limit``) - a query that needs longer is usually boxed in at the
    workpiece (on the ERICA cell 75 % of RRT-Connect's successes took < 0.3 s, the rest up to 7 s
    through the retreats); ``fallback_planner``: the OMPL planner tried next (None: ``planner``) - a
    second algorithm fails on other queries than the first: on the ERICA cell's segments RRT-Connect
    missed in 0.3 s, LBKPIECE1 from the same configurations solved most within 1 s, and the whole
    motion stage took half the time (scripts/bench_rtsp.py measures it); ``fallback_time_limit``:
    that query's time (s; 0 skips it); the first attempt ends with ``planner`` between tool retreats
    for ``time_limit`` (without it one D-cell segment of 1500 failed in a run where it had never
    failed before); ``attempts``: further tries after the first, the fallback planner between tool
    retreats for ``time_limit`` each; ``improve_queries`` / ``improve_ratio``: a
    planned segment whose trajectory lasts more than ``improve_ratio`` times the straight move is
    planned again up to ``improve_queries`` times and the fastest kept - one RRT-Connect query is a
    random draw: on cell D the same sequence took 106-125 s from run to run with 4 planned
    segments; ``improve_skip_after``: no re-plan when the first success took longer than this (s) -
    a hard segment's re-plans would mostly time out; ``improve_planner`` / ``improve_time_limit``:
    the OMPL planner and time (s) of each re-plan (None: ``planner``, twice the first success's
    time) - an optimizing planner (``"AORRTC"``) spends its whole budget shortening the path: on
    the ERICA cell 7 % shorter executions for 25 % more motion-planning time, on cell D no gain
    beyond the run-to-run noise, so it is not the default; ``try_direct``: use
    the straight segment when valid; ``simplify_time``: PathSimplifier budget per path (s, 0
    disables shortening); ``resolution``: collision-checking step along edges (rad);
    ``velocity_scale`` / ``acceleration_scale``: fraction of the rated limits used by TOPP-RA
    (thesis: 0.5); ``verify``: run the independent re-check; ``verify_period``: its sampling period
    (s); ``control_period``: the executor's control period (s): the collision check covers every
    state the execution simulator commands at this period (None: arc-length samples only, the
    session-6 check that missed grazing contacts the 4 ms replay found); ``limit_tolerance``:
    relative slack of the speed/acceleration check; ``range``: the
    planner's maximum extension step (rad; None keeps OMPL's default of 20% of the space extent).
    Task configurations touch the workpiece (the stand-off is ~0), so only short first steps stay
    free: 0.5 rad made RRT-Connect solve pipe-cell segments it failed with the default range;
    ``retreat_distance``: how far (m) the tool backs out along its axis in the retreat attempts;
    ``shortcut_iterations`` / ``shortcut_time``: random time-optimal shortcuts (Ruckig between
    two states of the trajectory, :mod:`robots.arm.shortcut`) tried on every planned segment, and
    their wall-clock cap per segment (s; 0 iterations: off) - on cell D's and the ERICA cell's
    planned segments 150 tries in <= 0.25 s shortened them by 16-17 % (1000 tries: 21 %, the rest
    is the path's own length).
    """

    planner: str = "RRTConnect"
    time_limit: float = 5.0
    first_time_limit: float | None = 0.3
    attempts: int = 2
    fallback_planner: str | None = "LBKPIECE1"
    fallback_time_limit: float = 1.0
    improve_queries: int = 2
    improve_ratio: float = 2.0
    improve_skip_after: float = 0.5
    improve_planner: str | None = None
    improve_time_limit: float | None = None
    try_direct: bool = True
    simplify_time: float = 0.2
    resolution: float = 0.02
    velocity_scale: float = 0.5
    acceleration_scale: float = 0.5
    verify: bool = True
    verify_period: float = 0.005
    control_period: float | None = 0.004
    limit_tolerance: float = 0.05
    range: float | None = 0.5
    retreat_distance: float = 0.03
    shortcut_iterations: int = 150
    shortcut_time: float = 0.25

    def __post_init__(self) -> None:
        if self.shortcut_iterations < 0 or not (math.isfinite(self.shortcut_time) and self.shortcut_time >= 0):
            raise InvalidInputError(
                f"shortcut_iterations must be >= 0 and shortcut_time a finite number >= 0 s, got "
                f"{self.shortcut_iterations} and {self.shortcut_time}"
            )
        if not (math.isfinite(self.retreat_distance) and self.retreat_distance >= 0):
            raise InvalidInputError(f"retreat_distance must be >= 0 m, got {self.retreat_distance}")
        if self.range is not None and not self.range > 0:
            raise InvalidInputError(f"range must be > 0 rad or None, got {self.range}")
        for name in (self.planner, self.fallback_planner, self.improve_planner):
            if name is not None and name not in PLANNERS:
                raise UnknownNameError("OMPL planner", name, PLANNERS)
        for name in ("time_limit", "resolution", "verify_period"):
            if not getattr(self, name) > 0:
                raise InvalidInputError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.control_period is not None and not (math.isfinite(self.control_period) and self.control_period > 0):
            raise InvalidInputError(f"control_period must be > 0 s or None, got {self.control_period}")
        if self.improve_time_limit is not None and not self.improve_time_limit > 0:
            raise InvalidInputError(f"improve_time_limit must be > 0 s or None, got {self.improve_time_limit}")
        if self.first_time_limit is not None and not self.first_time_limit > 0:
            raise InvalidInputError(f"first_time_limit must be > 0 s or None, got {self.first_time_limit}")
        if self.improve_queries < 0 or not self.improve_ratio >= 1.0:
            raise InvalidInputError(
                f"improve_queries must be >= 0 and improve_ratio >= 1, got {self.improve_queries}, {self.improve_ratio}"
            )
        for name in ("fallback_time_limit", "improve_skip_after"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise InvalidInputError(f"{name} must be a finite number >= 0 s, got {getattr(self, name)}")
        if self.attempts < 1:
            raise InvalidInputError(f"attempts must be >= 1, got {self.attempts}")
        if self.simplify_time < 0:
            raise InvalidInputError(f"simplify_time must be >= 0, got {self.simplify_time}")
        for name in ("velocity_scale", "acceleration_scale"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise InvalidInputError(f"{name} must lie in (0, 1], got {getattr(self, name)}")


def densify(path: FloatArray, step: float) -> FloatArray:
    """Insert linear interpolation points so consecutive rows are at most ``step`` apart (inf-norm)."""
    p = np.asarray(path, dtype=np.float64)
    rows = [p[:1]]
    for a, b in itertools.pairwise(p):
        m = max(1, math.ceil(float(np.max(np.abs(b - a))) / step))
        f = np.arange(1, m + 1)[:, None] / m
        rows.append(a + f * (b - a))
    return np.vstack(rows)


def _make_space_information(model: Any, checker: Any, resolution: float) -> ob.SpaceInformation:
    """The arm's SpaceInformation: the arm helper's builder when present, else one built here."""
    try:
        from ompl_ext.arm import make_arm_space_information

        return make_arm_space_information(model, checker, resolution)
    except ImportError:
        pass
    from ompl_ext.spaces import make_real_vector_space
    from ompl_ext.validity import install_validity

    space = make_real_vector_space(model.lower, model.upper)
    si = ob.SpaceInformation(space)
    install_validity(si, checker, resolution)
    _KEEP[id(si)] = (space, si)
    return si


_KEEP: dict[int, tuple[object, ...]] = {}


def _parameterize(path: FloatArray, vel: FloatArray, acc: FloatArray, scale_v: float, scale_a: float) -> Any:
    """TOPP-RA through the arm's ``time_parameterize``, with toppra's per-failure warnings muted
    (an infeasible retiming is an expected outcome, reported as a segment status)."""
    from robots.arm.trajectory import time_parameterize

    algo_log = logging.getLogger("toppra.algorithm")
    previous = algo_log.level
    algo_log.setLevel(logging.ERROR)
    try:
        if abs(scale_v - scale_a) < 1e-12:
            return time_parameterize(path, vel, acc, scale=scale_v)
        return time_parameterize(path, vel * scale_v, acc * scale_a, scale=1.0)
    finally:
        algo_log.setLevel(previous)


class SegmentPlanner:
    """Plans, shortens, time-parameterises and verifies pose-to-pose motions of one arm.

    ``model`` is an ``ArmModel`` (``lower``, ``upper``, ``velocity_limits``,
    ``acceleration_limits``), ``checker`` a ``BatchCollisionChecker`` for it.
    """

    def __init__(self, model: Any, checker: Any, options: MotionOptions | None = None) -> None:
        self.options = options if options is not None else MotionOptions()
        self.model = model
        self.checker = checker
        self.si = _make_space_information(model, checker, self.options.resolution)
        self.lower = np.asarray(model.lower, dtype=np.float64)
        self.upper = np.asarray(model.upper, dtype=np.float64)
        self.vel = np.asarray(model.velocity_limits, dtype=np.float64)
        self.acc = np.asarray(model.acceleration_limits, dtype=np.float64)
        self._simplifier = og.PathSimplifier(self.si)
        self._shortcuts = 0
        self._screening = False
        self._fine: SegmentPlanner | None = None

    def _straight_valid(self, qa: FloatArray, qb: FloatArray) -> bool:
        from ompl_ext.validity import check_edges

        return bool(check_edges(self.checker, qa[None], qb[None], self.options.resolution)[0])

    def _plan_ompl(
        self, qa: FloatArray, qb: FloatArray, time_limit: float | None = None, planner_name: str | None = None
    ) -> FloatArray | None:
        """One OMPL query qa -> qb through a ``ProblemDefinition``; the shortened path or None."""
        from ompl_ext.spaces import array_to_state, path_to_array

        opts = self.options
        sa = array_to_state(self.si, qa)
        sb = array_to_state(self.si, qb)
        pdef = ob.ProblemDefinition(self.si)
        pdef.setStartAndGoalStates(sa, sb)
        planner = make_ompl_planner(planner_name or opts.planner, self.si)  # referenced until the path is copied out
        if opts.range is not None and hasattr(planner, "setRange"):
            planner.setRange(opts.range)
        planner.setProblemDefinition(pdef)
        planner.setup()
        planner.solve(opts.time_limit if time_limit is None else time_limit)
        out: FloatArray | None = None
        if pdef.hasExactSolution():
            path = pdef.getSolutionPath()
            if opts.simplify_time > 0:
                self._simplifier.simplify(path, opts.simplify_time)
            out = path_to_array(path, self.si)
            out[0], out[-1] = qa, qb
        del planner, pdef, sa, sb
        return out

    def retreat(self, q: FloatArray) -> FloatArray | None:
        """The configuration with the tool backed off ``retreat_distance`` along its own axis: the
        last row of :meth:`retreat_path` (None when not even the first step is free)."""
        steps = self.retreat_path(q)
        return None if steps is None else steps[-1]

    def retreat_path(self, q: FloatArray) -> FloatArray | None:
        """The configurations (k, d) of the tool backing off ``retreat_distance`` along its own
        axis, step by step (``q`` itself excluded).

        Task configurations touch the workpiece, where most short joint moves collide; backing the
        tool straight out (resolved-rate steps through the pseudo-inverse of the TCP Jacobian,
        orientation held) opens the free space the planner needs; when blocked further out the
        free part of the retreat is kept.  Each step is a checked straight edge, so a path through
        all of them stays on checked edges; the chord from ``q`` to the last one does not (the
        steps curve in joint space: on cell D such a chord hit the workpiece and the segment failed
        the independent check).  None when the arm model gives no Jacobian or not even the first
        step is free.
        """
        opts = self.options
        if opts.retreat_distance <= 0 or not hasattr(self.model, "jacobian_batch"):
            return None
        cur = np.asarray(q, dtype=np.float64).copy()
        visited: list[FloatArray] = []
        steps = 4
        for _ in range(steps):
            tcp, jac = self.model.jacobian_batch(cur[None, :])
            twist = np.zeros(6)
            twist[:3] = -tcp[0, :3, 2] * (opts.retreat_distance / steps)  # tool z points into the surface
            free = np.ones(cur.size, dtype=bool)
            nxt = cur + np.linalg.pinv(jac[0]) @ twist
            for _ in range(2):  # a joint at its limit: solve with the others (least squares)
                out = (nxt < self.lower) | (nxt > self.upper)
                if not np.any(out):
                    break
                free &= ~out
                dq = np.zeros(cur.size)
                dq[free] = np.linalg.pinv(jac[0][:, free]) @ twist
                nxt = cur + dq
            if np.any(nxt < self.lower) or np.any(nxt > self.upper) or not self._straight_valid(cur, nxt):
                break  # blocked further out: keep the part of the retreat that is free
            cur = nxt
            visited.append(cur)
        return np.vstack(visited) if visited else None

    def _path(self, qa: FloatArray, qb: FloatArray, attempt: int) -> tuple[str, FloatArray | None]:
        """A geometric path: direct when free (first attempt), else OMPL, else OMPL between retreats."""
        opts = self.options
        if attempt == 0 and opts.try_direct and self._straight_valid(qa, qb):
            return "direct", np.vstack([qa, qb])
        if attempt == 0 or opts.retreat_distance <= 0:
            first = opts.first_time_limit if attempt == 0 and opts.first_time_limit is not None else opts.time_limit
            path = self._plan_ompl(qa, qb, first)
            if path is not None:
                return "planned", path
            if attempt == 0 and opts.fallback_planner is not None and opts.fallback_time_limit > 0:
                # a second algorithm straight from the task configurations, before any retreat:
                # on the ERICA cell's hardest segments LBKPIECE1 took 1-3 s where RRT-Connect
                # needed its retreat attempts for 5-7 s (scripts/bench_rtsp.py keeps the numbers)
                path = self._plan_ompl(qa, qb, opts.fallback_time_limit, opts.fallback_planner)
                if path is not None:
                    return "planned", path
        out_a, out_b = self.retreat_path(qa), self.retreat_path(qb)
        if out_a is None and out_b is None:
            return "planned", None
        start = qa if out_a is None else out_a[-1]
        goal = qb if out_b is None else out_b[-1]
        name = opts.fallback_planner if attempt > 0 else None
        middle = (
            np.vstack([start, goal]) if self._straight_valid(start, goal) else self._plan_ompl(start, goal, None, name)
        )
        if middle is None:
            return "planned", None
        # through every checked retreat step, out and back in
        parts = [] if out_a is None else [qa[None, :], out_a[:-1]]
        parts.append(middle)
        if out_b is not None:
            parts.extend([out_b[:-1][::-1], qb[None, :]])
        return "planned", np.vstack(parts)

    def _verify(self, trajectory: Any) -> tuple[bool, str]:
        """The independent check of a timed trajectory (``verify=False``: its status only); at the
        control period unless :meth:`plan` is screening candidates (arc-length samples only)."""
        opts = self.options
        if not opts.verify:
            return getattr(trajectory, "status", "ok") == "ok", ""
        return verify_trajectory(
            trajectory,
            self.checker,
            self.lower,
            self.upper,
            self.vel * opts.velocity_scale,
            self.acc * opts.acceleration_scale,
            period=opts.verify_period,
            tolerance=opts.limit_tolerance,
            resolution=opts.resolution,
            control_period=None if self._screening else opts.control_period,
        )

    def _time(self, path: FloatArray) -> tuple[Any, bool, str, FloatArray]:
        """TOPP-RA on ``path`` and the independent check; densify when the spline cuts a corner."""
        opts = self.options
        check = self._verify
        traj = _parameterize(path, self.vel, self.acc, opts.velocity_scale, opts.acceleration_scale)
        ok, why = check(traj)
        step = 0.1
        while not ok and step >= 0.02:  # the spline left the checked polyline: pin it down
            dense = densify(path, step)
            cand = _parameterize(dense, self.vel, self.acc, opts.velocity_scale, opts.acceleration_scale)
            ok, why = check(cand)
            if ok or getattr(traj, "status", "ok") == "failed":
                traj, path = cand, dense
            step /= 2.5
        if not ok and path.shape[0] > 2:
            # last resort: follow the checked polyline exactly, stopping at every waypoint
            pieces = [
                _parameterize(path[k : k + 2], self.vel, self.acc, opts.velocity_scale, opts.acceleration_scale)
                for k in range(path.shape[0] - 1)
            ]
            if all(getattr(p, "status", "ok") == "ok" for p in pieces):
                cand = SplicedTrajectory.chain(pieces)
                ok, why = check(cand)
                if ok:
                    traj = cand
        return traj, ok, why, path

    def plan(self, qa: FloatArray, qb: FloatArray) -> SegmentResult:
        """One segment from ``qa`` to ``qb`` (both assumed valid), verified at the control period.

        The candidates (attempts, re-plans, shortcuts: :meth:`_plan_candidates`) are screened with
        the arc-length check alone; the trajectory kept is then checked once at the control
        period (``MotionOptions.control_period``).  When that check fails the segment is planned
        again (edges checked 4x finer, every check at the control period), so a segment is returned
        verified only when
        every state the executor will command is collision-free.  Checking every candidate at the
        control period instead cost 3.8x the arc-length check's CPU time per pass on the pipe
        cell (4.6 s against 1.2 s for one plan's 143 segments) and up to four passes per planned
        segment.
        """
        opts = self.options
        qa = np.asarray(qa, dtype=np.float64)
        qb = np.asarray(qb, dtype=np.float64)
        if not opts.verify or opts.control_period is None:
            return self._plan_candidates(qa, qb)
        self._screening = True
        try:
            best = self._plan_candidates(qa, qb)
        finally:
            self._screening = False
        if best.status == "failed" or not best.verified:
            return best
        t0 = time.perf_counter()
        ok, why = self._verify(best.trajectory)
        t_check = time.perf_counter() - t0
        if ok:
            return replace(best, parameterisation_time_s=best.parameterisation_time_s + t_check)
        # the contact lies between the planner's edge checks: plan again with edges checked 4x
        # finer, and every check at the control period
        log.info("segment passed the arc-length check, not the control-period one (%s): planned again", why)
        if self._fine is None:
            self._fine = SegmentPlanner(self.model, self.checker, replace(opts, resolution=opts.resolution / 4))
        again = self._fine._plan_candidates(qa, qb)
        return replace(
            again,
            planning_time_s=again.planning_time_s + best.planning_time_s,
            parameterisation_time_s=again.parameterisation_time_s + best.parameterisation_time_s + t_check,
        )

    def _plan_candidates(self, qa: FloatArray, qb: FloatArray) -> SegmentResult:
        """The planning of :meth:`plan`, every check by :meth:`_verify`.

        Up to ``attempts`` geometric paths are tried (direct, then OMPL with ``planner`` and with
        ``fallback_planner``, then OMPL between tool retreats); the first that parameterises and
        passes the independent check is kept.  A planned (not straight) segment slower than
        ``improve_ratio`` times the straight move's duration gets up to ``improve_queries`` more
        OMPL queries, each with twice the time its first success took (none when that took more
        than ``improve_skip_after``), and the
        fastest verified trajectory is returned (its planning time includes every query); then
        up to ``shortcut_iterations`` Ruckig shortcuts, kept when the result passes the check
        (their time counts as parameterisation).
        """
        opts = self.options
        if np.allclose(qa, qb, atol=1e-12):
            return SegmentResult("direct", np.vstack([qa, qb]), 0.0, 0.0, 0.0, True, _Stationary(qa))
        best = self._improved(qa, qb, self._plan_once(qa, qb))
        if best.status != "planned" or not best.verified or opts.shortcut_iterations == 0:
            return best
        t0 = time.perf_counter()
        traj, waypoints = self._shortcut(best.trajectory)
        t_short = time.perf_counter() - t0
        if traj is None:
            traj, waypoints = best.trajectory, best.waypoints
        return SegmentResult(
            "planned",
            waypoints,
            float(traj.duration),
            best.planning_time_s,
            best.parameterisation_time_s + t_short,
            True,
            traj,
        )

    def _shortcut(self, trajectory: Any) -> tuple[Any, FloatArray]:
        """Ruckig shortcuts of a verified trajectory (:mod:`robots.arm.shortcut`); the result and
        its positions at every piece boundary, or (None, empty) when nothing shorter passed the
        independent check."""
        from robots.arm.shortcut import ShortcutOptions, shortcut_trajectory

        opts = self.options
        vs, as_ = self.vel * opts.velocity_scale, self.acc * opts.acceleration_scale
        jerk = getattr(self.model, "jerk_limits", None)
        # arms without published jerk limits: 10 x acceleration per second, as robots.arm.model
        js = as_ * 10.0 if jerk is None else np.asarray(jerk, dtype=np.float64) * opts.acceleration_scale
        self._shortcuts += 1  # a fresh, reproducible stream of shortcut times per segment
        result = shortcut_trajectory(
            trajectory,
            self.checker,
            self.lower,
            self.upper,
            vs,
            as_,
            js,
            ShortcutOptions(
                iterations=opts.shortcut_iterations,
                time_budget_s=opts.shortcut_time,
                resolution=opts.resolution,
                seed=self._shortcuts,
            ),
        )
        if result.accepted == 0:
            return None, np.zeros((0, self.lower.size))
        ok, why = self._verify(result.trajectory)
        if not ok:
            log.info("shortcut trajectory failed the independent check (%s): kept the original", why)
            return None, np.zeros((0, self.lower.size))
        # the waypoints of a curved trajectory: every piece boundary and a sample every 50 ms
        bounds = np.concatenate(([0.0], np.cumsum(result.trajectory.durations)))
        times = np.union1d(bounds, np.arange(0.0, result.duration_s, _WAYPOINT_PERIOD_S))
        return result.trajectory, result.trajectory.sample(times)[0]

    def _improved(self, qa: FloatArray, qb: FloatArray, best: SegmentResult) -> SegmentResult:
        """The re-plans of :meth:`plan` (``improve_queries``): the fastest verified trajectory."""
        opts = self.options
        if best.status != "planned" or not best.verified or opts.improve_queries == 0:
            return best
        from robots.arm.trajectory import time_parameterize

        straight = time_parameterize(
            np.vstack([qa, qb]), self.vel * opts.velocity_scale, self.acc * opts.acceleration_scale, scale=1.0
        ).duration
        t_plan, t_param = best.planning_time_s, best.parameterisation_time_s
        # a re-plan is one OMPL query given twice the time the first success took: easy segments
        # get their second and third draws for little, hard ones (retreats, fallback planner) are
        # not re-run for seconds each
        if best.planning_time_s > opts.improve_skip_after:
            # the first query was slow or needed the retreats: a re-plan would mostly time out
            return best
        budget = max(0.05, 2.0 * best.planning_time_s) if opts.improve_time_limit is None else opts.improve_time_limit
        for _ in range(opts.improve_queries):
            if best.duration_s <= opts.improve_ratio * straight:
                break
            t0 = time.perf_counter()
            path = self._plan_ompl(qa, qb, budget, opts.improve_planner)
            t_plan += time.perf_counter() - t0
            if path is None:
                continue
            t1 = time.perf_counter()
            traj, ok, _why, path = self._time(path)
            t_param += time.perf_counter() - t1
            if ok and float(traj.duration) < best.duration_s:
                best = SegmentResult("planned", path, float(traj.duration), 0.0, 0.0, True, traj)
        return SegmentResult(best.status, best.waypoints, best.duration_s, t_plan, t_param, True, best.trajectory)

    def _plan_once(self, qa: FloatArray, qb: FloatArray) -> SegmentResult:
        """The attempts of :meth:`plan` once: the first verified trajectory, else the last one."""
        opts = self.options
        t_plan = t_param = 0.0
        best: SegmentResult | None = None
        why = ""
        for attempt in range(opts.attempts + 1):
            t0 = time.perf_counter()
            status, path = self._path(qa, qb, attempt)
            t_plan += time.perf_counter() - t0
            if path is None:
                continue
            t1 = time.perf_counter()
            traj, ok, why, path = self._time(path)
            t_param += time.perf_counter() - t1
            if getattr(traj, "status", "ok") == "failed":
                continue
            best = SegmentResult(status, path, float(traj.duration), t_plan, t_param, ok, traj)  # type: ignore[arg-type]
            if ok:
                return best
            log.info("segment attempt %d failed the independent check: %s", attempt, why)
        if best is not None:
            log.warning("segment failed the independent check after %d attempts: %s", opts.attempts + 1, why)
            return SegmentResult(best.status, best.waypoints, best.duration_s, t_plan, t_param, False, best.trajectory)
        return SegmentResult("failed", np.vstack([qa, qb]), math.nan, t_plan, t_param, False)


class _Stationary:
    """The trajectory of a zero-length segment."""

    def __init__(self, q: FloatArray) -> None:
        self._q = q
        self.duration = 0.0

    status = "ok"

    def sample(self, t: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        q = np.tile(self._q, (np.size(t), 1))
        return q, np.zeros_like(q), np.zeros_like(q)
