"""Options of the pose-to-pose motion of an RTSP plan (:class:`tasks.rtsp.motion.SegmentPlanner`).

Split out of :mod:`tasks.rtsp.motion` (session 9): the options and the clock their time budgets are
measured in; the planner itself stays there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from ompl_ext.ompl_planners import OMPL_GEOMETRIC_PLANNERS
from robots.clocks import CLOCKS as ALL_CLOCKS
from robots.clocks import clock_function
from robots.errors import InvalidInputError, UnknownNameError

__all__ = ["CLOCKS", "PLANNERS", "MotionOptions"]

CLOCKS: tuple[str, ...] = tuple(ALL_CLOCKS)
"""Clocks a time budget can be measured in: ``wall`` (``time.perf_counter``) or ``cpu`` (the
process CPU time of every thread, ``time.process_time``)."""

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
    their time cap per segment (s, in ``clock``; 0 iterations: off) - on cell D's and the ERICA cell's
    planned segments 150 tries in <= 0.25 s shortened them by 16-17 % (1000 tries: 21 %, the rest
    is the path's own length); ``clock``: the clock every time budget above is measured in
    (``"wall"``: ``time.perf_counter``; ``"cpu"``: the process CPU time, ``time.process_time``) -
    the OMPL queries, the simplifier, the shortcuts, ``improve_skip_after`` and the re-plan
    budget - and in which the segments' planning and parameterisation times are reported.  On a
    shared machine a wall-clock budget shrinks with the load, so how many moves fail depends on
    it; in CPU time two methods planned in one run meet the same budget whatever the load.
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
    clock: str = "wall"

    def __post_init__(self) -> None:
        if self.clock not in CLOCKS:
            raise UnknownNameError("clock", self.clock, CLOCKS)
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

    def clock_function(self) -> Callable[[], float]:
        """The function of :attr:`clock`: seconds of that clock (only differences are meaningful)."""
        return clock_function(self.clock)
