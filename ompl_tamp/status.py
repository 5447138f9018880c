"""One status vocabulary for every command: the names of OMPL's ``PlannerStatus``.

Every JSON a command writes carries ``planner_status``, one of :data:`PLANNER_STATUS_NAMES`;
a command's own older ``status`` field keeps its meaning (the contract keys stay).
"""

from __future__ import annotations

__all__ = ["PLANNER_STATUS_NAMES", "drm_planner_status", "rtsp_planner_status", "status_name"]

PLANNER_STATUS_NAMES = (
    "UNKNOWN",
    "INVALID_START",
    "INVALID_GOAL",
    "UNRECOGNIZED_GOAL_TYPE",
    "TIMEOUT",
    "APPROXIMATE_SOLUTION",
    "EXACT_SOLUTION",
    "CRASH",
    "ABORT",
    "INFEASIBLE",
)
"""``ompl.base.PlannerStatus.StatusType`` names, in OMPL's order."""


def status_name(status: object) -> str:
    """The :data:`PLANNER_STATUS_NAMES` entry of an ``ob.PlannerStatus``, a ``StatusType`` or a name."""
    if isinstance(status, str):
        name = status
    else:
        kind = status.getStatus() if hasattr(status, "getStatus") else status
        name = str(getattr(kind, "name", kind))
    return name if name in PLANNER_STATUS_NAMES else "UNKNOWN"


def rtsp_planner_status(result_status: str) -> str:
    """``planner_status`` of an RTSP plan: every segment planned and verified (``success``) or the
    sequence alone asked for (``sequenced``) is an exact solution; a plan with failed segments
    (``partial``) an approximate one."""
    return {"success": "EXACT_SOLUTION", "sequenced": "EXACT_SOLUTION", "partial": "APPROXIMATE_SOLUTION"}.get(
        result_status, "UNKNOWN"
    )


def drm_planner_status(result_status: str) -> str:
    """``planner_status`` of a dynamic-roadmap query: a verified path is exact, a start or goal in
    collision is OMPL's invalid start or goal, and no path within the budget is a time-out."""
    return {
        "exact": "EXACT_SOLUTION",
        "invalid_start": "INVALID_START",
        "invalid_goal": "INVALID_GOAL",
        "no_path": "TIMEOUT",
    }.get(result_status, "UNKNOWN")
