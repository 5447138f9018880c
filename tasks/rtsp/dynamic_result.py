"""Events and the result of a d-Cluster-RTSP run (:mod:`tasks.rtsp.dynamic`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["ACTIVITIES", "EVENT_KINDS", "DynamicEvent", "DynamicResult"]

FloatArray = NDArray[np.float64]

EVENT_KINDS: tuple[str, ...] = (
    "subtask_plan",
    "reassignment",
    "subtask_replan",
    "trajectory_replan",
    "halt",
    "escape",
    "escape_failed",
    "unreachable",
    "retry",
    "point_moved",
    "points_added",
    "points_removed",
    "recluster",
)
"""Kinds of :class:`DynamicEvent`: planning a sub-task's motions when it starts; Algorithm 6
(``reassignment``); Algorithm 7's re-sequencing of the current sub-task (``subtask_replan``); a
blocked segment planned again (``trajectory_replan``); a stop along the path (``halt``); a move
away from the obstacle (``escape``; ``escape_failed``: no candidate passed the test);
a point put on the unreachable list; a retry of that list; a point moved to another cluster
(Algorithm 7, line 14); points added or removed by the user; re-clustering of the remaining points."""


ACTIVITIES: tuple[str, ...] = (
    "motion_planned",
    "motion_replanned",
    "halted",
    "stop",
    "escape",
    "hold",
    "replan_wait",
    "idle",
)
"""What every simulated control period of a run was spent on: following a segment to its end
(planned with the sub-task, or re-planned with the re-planner's short budgets), the part of a
segment followed before it was halted, a stop along a path, an escape move, holding still
(waiting for a blocked point, a retry), holding still while a re-plan of the reaction to the
obstacle is computed (``replan_wait``: a trajectory re-plan, Algorithm 7's re-sequencing, a
re-clustering; the arm stands still before its new motion, so this is execution time the obstacle
cost) and idling while a sub-task's plan is computed (``idle``: the planning the from-scratch
comparison does before its execution).  ``idle_time_s`` counts both waits for a plan."""


@dataclass(frozen=True)
class DynamicEvent:
    """One event: ``kind`` (:data:`EVENT_KINDS`), simulated ``time_s`` (s), wall ``duration_s``
    of the computation (s), the task ``points`` it concerned and a short ``detail``."""

    kind: str
    time_s: float
    duration_s: float
    points: tuple[int, ...] = ()
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "kind": self.kind,
            "time_s": self.time_s,
            "duration_s": self.duration_s,
            "points": list(self.points),
            "detail": self.detail,
        }


@dataclass(frozen=True, eq=False)
class DynamicResult:
    """A finished (or stopped) d-Cluster-RTSP execution.

    ``visited``: task-point indices in visiting order, ``visit_times_s`` their simulated times,
    ``visit_configurations`` (n, d) where they were visited; ``unreachable_at_end``: points not
    visited (initially unreachable, or still blocked after the final retries); ``reachable_at_end``:
    points with a stored IK solution free of the obstacle at its final pose, plus the visited ones;
    ``collisions``: executed states that touched anything (the obstacle at its TRUE pose at that
    time, or the static world), ``collision_times_s`` the first ones; ``pre_execution_time_s``:
    time (``DynamicOptions.clock``) from the start of planning to the first motion command; ``execution_time_s``:
    simulated time from the first motion to the end (back home); ``idle_time_s``: simulated time
    the arm held still waiting for a plan (a sub-task's plan, ``idle``, or a re-plan,
    ``replan_wait``); ``completion_time_s``: pre-execution + execution;
    ``replanning_time_s``: time (the same clock) of every re-planning routine; ``trace_t`` / ``trace_q`` /
    ``trace_qd``: the executed states (every ``trace_period_s``); ``obstacle_t`` / ``obstacle_xyz`` its true
    positions then; ``labels``: final cluster of every task point (-1: none); ``visit_idle_s``:
    the ``idle_time_s`` (s) accumulated up to each visit (both waits; a window's execution-only
    time is its span minus its ``idle`` activity, the re-plan waits being execution);
    ``visit_activity_s`` (n, len(ACTIVITIES)): the simulated time per :data:`ACTIVITIES`
    accumulated up to each visit; ``activity_s``: those totals over the run."""

    status: str
    visited: NDArray[np.intp]
    visit_times_s: FloatArray
    visit_configurations: FloatArray
    unreachable_at_end: NDArray[np.intp]
    reachable_at_end: NDArray[np.intp]
    removed: NDArray[np.intp]
    collisions: int
    collision_times_s: tuple[float, ...]
    events: tuple[DynamicEvent, ...]
    pre_execution_time_s: float
    execution_time_s: float
    idle_time_s: float
    replanning_time_s: float
    trace_t: FloatArray = field(repr=False)
    trace_q: FloatArray = field(repr=False)
    trace_qd: FloatArray = field(repr=False)
    obstacle_xyz: FloatArray = field(repr=False)
    labels: NDArray[np.intp] = field(repr=False)
    home: FloatArray = field(repr=False)
    visit_idle_s: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False)
    visit_activity_s: FloatArray = field(default_factory=lambda: np.zeros((0, len(ACTIVITIES))), repr=False)
    activity_s: dict[str, float] = field(default_factory=dict)

    @property
    def completion_time_s(self) -> float:
        """Pre-execution planning plus execution (s)."""
        return self.pre_execution_time_s + self.execution_time_s

    def events_of(self, kind: str) -> list[DynamicEvent]:
        """The events of one kind."""
        return [e for e in self.events if e.kind == kind]

    def to_dict(self, include_trace: bool = False) -> dict[str, Any]:
        """The keys the ``rtsp --dynamic`` command adds to the plan contract."""
        out: dict[str, Any] = {
            "dynamic_status": self.status,
            "pre_execution_time_s": self.pre_execution_time_s,
            "idle_time_s": self.idle_time_s,
            "completion_time_s": self.completion_time_s,
            "dynamic_execution_time_s": self.execution_time_s,
            "replanning_time_s": self.replanning_time_s,
            "events": [e.to_dict() for e in self.events],
            "collisions": self.collisions,
            "collision_times_s": list(self.collision_times_s),
            "visited": self.visited.tolist(),
            "visit_times_s": self.visit_times_s.tolist(),
            "visit_idle_s": self.visit_idle_s.tolist(),
            "activity_s": dict(self.activity_s),
            "unreachable_at_end": self.unreachable_at_end.tolist(),
            "reachable_at_end": int(self.reachable_at_end.size),
            "removed": self.removed.tolist(),
        }
        if include_trace:
            out["executed"] = {
                "t": self.trace_t.tolist(),
                "q": self.trace_q.tolist(),
                "obstacle": self.obstacle_xyz.tolist(),
            }
        return out
