"""The state d-Cluster-RTSP's executor owns, declared once for its mixins.

:class:`tasks.rtsp.dynamic.DynamicRTSP` sets these attributes in ``__init__``; its mixins
(:class:`tasks.rtsp.dynamic_execute.GuardedExecution`, :class:`tasks.rtsp.dynamic_subtask.SubtaskRoutines`)
read and write them.  Annotations only (under ``TYPE_CHECKING``): no runtime effect.
"""

from __future__ import annotations

from collections.abc import Generator
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from robots.arm.collision import ArmCollisionChecker
    from tasks.rtsp.dynamic_guard import EscapePlanner, Motion
    from tasks.rtsp.dynamic_options import DynamicOptions
    from tasks.rtsp.dynamic_plan import TaskPlan
    from tasks.rtsp.dynamic_result import DynamicEvent
    from tasks.rtsp.dynamic_scenario import DynamicScenario
    from tasks.rtsp.motion import SegmentPlanner

__all__ = ["ExecutorState", "Steps"]

FloatArray = NDArray[np.float64]
Steps = Generator[None, None, Any]


class ExecutorState:
    """The executor's attributes (see the module doc)."""

    if TYPE_CHECKING:
        options: DynamicOptions
        scenario: DynamicScenario
        model: Any
        plan: TaskPlan
        guard: EscapePlanner
        plan_checker: ArmCollisionChecker
        truth_checker: ArmCollisionChecker
        static_checker: Any
        planner: SegmentPlanner
        replanner: SegmentPlanner
        margin: float
        amax: FloatArray
        q: FloatArray
        qd: FloatArray
        t: float
        events: list[DynamicEvent]
        status: NDArray[np.intp]
        assigned: FloatArray
        labels: NDArray[np.intp]
        tour: list[int]
        pending: dict[int, list[int]]
        unreachable_now: list[int]
        segments: dict[int, tuple[FloatArray, Motion]]
        visits: list[tuple[int, float, FloatArray]]
        _visit_idle: list[float]
        _activity: dict[str, float]
        _visit_activity: list[list[float]]
        _lookahead: tuple[int, float, float] | None
        _stored: FloatArray
        _history: list[FloatArray]
        _override: FloatArray | None
        _traj_arrays: tuple[FloatArray, FloatArray] | None
        _sensed: FloatArray
        _sensed_t: float
        _next_sense: float
        _next_trace: float
        _collisions: list[float]
        _trace: list[tuple[float, FloatArray, FloatArray, FloatArray]]
        _idle: float
        _obstacle_radius: float
        _arm_radius: float
        _current_cluster: int | None
        _resequence: bool
        _changed_since_cluster: int
        _pre_execution: float
        _first_subtask_planned: bool
        _final_phase: bool
