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
exception.  The options (:class:`MotionOptions`, re-exported here) live in
:mod:`tasks.rtsp.motion_options`; every time budget is measured in their ``clock``.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob
from ompl import geometric as og

from ompl_ext.ompl_planners import make_ompl_planner
from robots.arm.shortcut import SplicedTrajectory
from tasks.rtsp.motion_options import PLANNERS, MotionOptions
from tasks.rtsp.result import SegmentResult
from tasks.rtsp.verification import verify_trajectory

__all__ = ["PLANNERS", "MotionOptions", "SegmentPlanner", "densify", "verify_trajectory"]

log = logging.getLogger(__name__)

_WAYPOINT_PERIOD_S = 0.05

FloatArray = NDArray[np.float64]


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
        self._clock = self.options.clock_function()

    def _deadline(self, budget_s: float) -> Callable[[], bool]:
        """A termination function: true once ``budget_s`` seconds of the options' clock passed."""
        clock = self._clock
        end = clock() + budget_s
        return lambda: clock() >= end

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
        budget = opts.time_limit if time_limit is None else time_limit
        if opts.clock == "cpu":
            # a CPU-time budget: the condition is polled by the planner's loop (no checker
            # thread: solve holds the GIL)
            planner.solve(ob.PlannerTerminationCondition(self._deadline(budget)))
        else:
            planner.solve(budget)
        out: FloatArray | None = None
        if pdef.hasExactSolution():
            path = pdef.getSolutionPath()
            if opts.simplify_time > 0:
                if opts.clock == "cpu":
                    self._simplifier.simplify(path, ob.PlannerTerminationCondition(self._deadline(opts.simplify_time)))
                else:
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
        t0 = self._clock()
        ok, why = self._verify(best.trajectory)
        t_check = self._clock() - t0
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
        t0 = self._clock()
        traj, waypoints = self._shortcut(best.trajectory)
        t_short = self._clock() - t0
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
                cpu_clock=opts.clock == "cpu",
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
            t0 = self._clock()
            path = self._plan_ompl(qa, qb, budget, opts.improve_planner)
            t_plan += self._clock() - t0
            if path is None:
                continue
            t1 = self._clock()
            traj, ok, _why, path = self._time(path)
            t_param += self._clock() - t1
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
            t0 = self._clock()
            status, path = self._path(qa, qb, attempt)
            t_plan += self._clock() - t0
            if path is None:
                continue
            t1 = self._clock()
            traj, ok, why, path = self._time(path)
            t_param += self._clock() - t1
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
