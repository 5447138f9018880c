"""Options of d-Cluster-RTSP's executor (:class:`tasks.rtsp.dynamic.DynamicRTSP`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from robots.errors import InvalidInputError
from tasks.rtsp.motion import MotionOptions
from tasks.rtsp.reassignment import ReassignmentOptions

__all__ = ["DynamicOptions", "check_same_limits", "replanning_motion_options"]


def replanning_motion_options(motion: MotionOptions | None = None) -> MotionOptions:
    """Motion options of the re-planning routines: one short RRT-Connect try, then LBKPIECE1 and
    one retreat attempt; no extra queries; a short shortcut budget (they run while the arm waits).

    ``motion``: the sub-tasks' motion options, whose joint limits (``velocity_scale``,
    ``acceleration_scale``), edge resolution and verification the re-plans keep (None: the
    defaults); the executed trajectories then obey one set of TOPP-RA limits, the ones the
    from-scratch comparison plans with."""
    base = motion if motion is not None else MotionOptions()
    return replace(
        base,
        time_limit=0.5,
        first_time_limit=0.2,
        attempts=1,
        fallback_time_limit=0.3,
        improve_queries=0,
        shortcut_iterations=60,
        shortcut_time=0.08,
        simplify_time=0.05,
    )


def check_same_limits(motion: MotionOptions, replan: MotionOptions) -> None:
    """Raise :class:`InvalidInputError` when the re-planner's TOPP-RA limits differ from the
    sub-tasks': a re-planned segment would then run at other joint speeds than the plan's."""
    for name in ("velocity_scale", "acceleration_scale"):
        a, b = getattr(motion, name), getattr(replan, name)
        if a != b:
            raise InvalidInputError(
                f"replan_motion.{name} must equal the motion options' ({a}), got {b}: every executed "
                "trajectory obeys the same joint limits"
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
    ``halt_lead_s``: a segment whose rest is blocked by the grown sensed obstacle is halted only
    when the blocked part comes within one sensing period plus the arm's stopping time plus this
    lead (s) (None: anywhere on the rest, the rule up to session 8; the guard's reachable-set
    test, which keeps the arm safe, is the same either way);
    ``final_retry_s``: how long (simulated s) the unreachable list is retried at the end of the
    task; ``final_retry_max_s``: the longest (simulated s from their start) they go on while a
    listed point has had, within the last ``final_retry_s``, a stored configuration clear of the
    sensed obstacle without the planning margin (it only hovers near the point: in the quick
    drone benchmark of session 6, 3 of 6 runs gave up on points the obstacle had left by the
    end); ``retry_period_s``: wait between two
    final retries (s);
    ``max_segment_attempts``: tries per point before it goes to the unreachable list;
    ``recluster_share``: periodic re-clustering (beyond the thesis, 8.3): between sub-tasks, when
    the reassignments since the last clustering reach this share of the points pending in the
    later sub-tasks, those points are clustered again (None: never);
    ``planning_delay``: ``"measured"`` (the arm holds for the wall time of each re-plan) or
    ``"none"``; ``clock``: what the computations are timed by (the holds of ``planning_delay``,
    the events' durations, the pre-execution time): ``"wall"`` (``time.perf_counter``) or
    ``"cpu"`` (``time.process_time``: this process's CPU time, which on a shared machine does not
    count the time other jobs held the cores; the OMPL planners' own budgets stay wall clock);
    ``max_time_s``: simulated time limit of the execution (s); ``trace_period_s``:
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
    halt_lead_s: float | None = None
    final_retry_s: float = 30.0
    final_retry_max_s: float = 180.0
    retry_period_s: float = 0.5
    max_segment_attempts: int = 4
    recluster_share: float | None = None
    planning_delay: str = "measured"
    clock: str = "wall"
    max_time_s: float = 1200.0
    trace_period_s: float = 0.04
    prediction_uncertainty: float = 0.6
    cluster: Any = None
    motion: MotionOptions | None = None
    replan_motion: MotionOptions | None = None
    reassignment: ReassignmentOptions = field(default_factory=ReassignmentOptions)
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("control_period_s", "retry_period_s", "max_time_s", "trace_period_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidInputError(f"{name} must be > 0 s, got {value}")
        for name in ("safety_margin_m", "escape_hold_s", "hold_lead_s", "final_retry_s", "final_retry_max_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name} must be >= 0, got {value}")
        if self.halt_lead_s is not None and not (math.isfinite(self.halt_lead_s) and self.halt_lead_s >= 0):
            raise InvalidInputError(f"halt_lead_s must be >= 0 s or None, got {self.halt_lead_s}")
        if self.planning_margin_m is not None and not self.planning_margin_m >= 0:
            raise InvalidInputError(f"planning_margin_m must be >= 0 m or None, got {self.planning_margin_m}")
        if not 0 < self.escape_limit_scale <= 1:
            raise InvalidInputError(f"escape_limit_scale must lie in (0, 1], got {self.escape_limit_scale}")
        if not (math.isfinite(self.escape_switch_m) and self.escape_switch_m >= 0):
            raise InvalidInputError(f"escape_switch_m must be >= 0 m, got {self.escape_switch_m}")
        if self.escape_candidates < 3 or self.max_segment_attempts < 1:
            raise InvalidInputError("escape_candidates must be >= 3 and max_segment_attempts >= 1")
        if self.recluster_share is not None and not (math.isfinite(self.recluster_share) and self.recluster_share > 0):
            raise InvalidInputError(f"recluster_share must be > 0 or None, got {self.recluster_share}")
        if not 0 <= self.prediction_uncertainty <= 1:
            raise InvalidInputError(f"prediction_uncertainty must lie in [0, 1], got {self.prediction_uncertainty}")
        if self.clock not in ("wall", "cpu"):
            raise InvalidInputError(f"clock must be 'wall' or 'cpu', got {self.clock!r}")
        if self.planning_delay not in ("measured", "none"):
            raise InvalidInputError(f"planning_delay must be 'measured' or 'none', got {self.planning_delay!r}")
