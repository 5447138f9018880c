"""Options and result of the dynamic pick-and-place run (:func:`tasks.drm_pick_place.run_pick_place`).

The knobs of each camera cycle (control and camera periods, prediction horizons and margins of
the timed checks, escape search, the clock that charges computation to simulated time) with
their units and checks, and the per-run record (status, reaction and computation times,
collisions by cause, escapes, waits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

__all__ = ["PickPlaceOptions", "PickPlaceResult"]


@dataclass(frozen=True)
class PickPlaceOptions:
    """Parameters of :func:`run_pick_place`."""

    control_period: float = 0.004
    """Interpolation cycle of the controller (s; the KR C4 RSI runs at 4 ms)."""
    camera_period: float = 0.045
    """Time between two observations of the box (s; 45 ms in the thesis)."""
    speed_scale: float = 0.5
    """Fraction of the joint velocity, acceleration and jerk limits the generator uses."""
    switch_distance: float = 0.05
    """Distance (rad, max-norm) to a waypoint at which the generator switches to the next one."""
    inflate: float = 0.05
    """Growth of the sensed box (m): its travel over a camera cycle and a re-plan, plus margin."""
    check_step: float = 0.05
    """Joint-space spacing (rad) of the blocking check of the remaining path."""
    max_time: float = 40.0
    """Simulated time limit (s)."""
    clock: str = "cpu"
    """What a re-plan's computation costs in simulated time: ``cpu``, the process's CPU time (a
    machine shared with other jobs stretches wall time, not CPU time), or ``wall``."""
    compute_time: float | None = None
    """When set (s), every camera cycle's computation is charged this long instead of its
    measured ``clock`` time: a reproducible run (the same seed gives the same states), for
    replaying a seed and for tests; the reaction times then report this charge."""
    assumed_compute_time: float | None = None
    """With ``compute_time`` set, the computation time (s) the first check of a camera cycle
    assumes (None: ``compute_time``); smaller than ``compute_time``, every re-plan outlasts the
    start its check assumed (a late start, reproducibly; a re-search assumes ``compute_time``)."""
    deadline: bool = True
    """A computation deadline (session 9; with ``delay_aware``): a search whose check assumes
    its path starts at some time stops computing when that time comes (less ``check_slack``;
    measured clock only: a fixed charge is charged whole): the DRM query searches no further
    bridge and starts no fallback (:meth:`planners.drm.DRM.query`'s ``time_left``), the escape
    search takes the best move already checked.  When nothing is found, the stop is commanded
    when the computation ends (charged: the arm follows the old motion until then), where the
    old motion has taken the arm.  False: session 8 (no deadline, the stop commanded at the
    sensing, uncharged)."""
    time_parameterise: bool = False
    """TOPP-RA every DRM path (and check the spline).  The executor follows the waypoints
    through Ruckig and never uses it (profiled on the KR6: ~58 ms of a ~230 ms query); True:
    session 8, whose computation times include it."""
    late_start: str = "stop"
    """What a re-plan does when its computation outlasted the start its check assumed and the
    check at the real start fails: ``stop`` (the deadline: nothing more is computed on the old
    motion; the arm stops, commanded as ``deadline`` says), ``search`` again from the later
    start (session 8b: the roadmap query, else an escape, each checked from where the arm will
    be then; up to ``late_retries`` times), or ``take`` the path anyway (session 8)."""
    late_retries: int = 2
    """Re-searches per camera cycle after late starts (``late_start="search"``); when the last
    one is late too and fails its check at its real start, it is taken and recorded
    (:attr:`PickPlaceResult.late_taken`)."""
    horizon: float = 0.8
    """Prediction horizon (s) of a resting arm: an arm inside the volume the sensed box sweeps
    at its measured velocity over this time moves away (it covers a camera cycle, a re-plan and
    the start of the escape)."""
    check_horizon: float = 0.5
    """How far ahead (s) a path is checked against the box's predicted motion (beyond, the
    prediction is worth little; the path is re-checked every camera cycle)."""
    time_margin: float = 0.02
    """Growth (m) of the box in the predicted-motion checks (sensing error, the generator's
    blending off the polyline)."""
    turn_allowance: float = 0.25
    """Growth of the predicted volume on every side, as a fraction of the box's travel up to the
    checked time: room for the box to turn."""
    danger_allowance: float = 1.0
    """Growth of the swept volume that puts a resting arm in danger, as a fraction of the box's
    travel over ``horizon``: 1 covers any turn (the walk reverses at its walls; measured, a
    quarter let a box that turned back catch 5 of 24 UR5 runs' resting arms)."""
    escape_candidates: int = 16
    """Escape moves tried per camera cycle (home, free roadmap nodes, local moves; nearest first)."""
    rollout_period: float = 0.024
    """Step (s) of the predicted motion in the checks against the box's motion (coarser than the
    control period: the check runs every camera cycle)."""
    escape_move_cost: float = 0.1
    """Ranking of escape moves: metres of room from the box's predicted position worth one
    radian of joint motion."""
    seed: int = 0
    """Seed of the local escape moves."""
    reaction_allowance: float = 0.1
    """Time (s) before an escape move starts (computation, switching), during which the box
    keeps moving: added to each escape check's time."""
    delay_aware: bool = True
    """Check a new path from where the arm will be when it starts: the arm is rolled out along
    its old commanded motion for the computation's time (:meth:`OnlineTrajectoryGenerator.predict`),
    the query starts there, and the new path is checked against the box predicted from that time
    on.  False: the session-7 checks (from the current state, the box shifted by
    ``reaction_allowance``), kept for replays side by side."""
    check_slack: float = 0.01
    """With a measured clock (``compute_time`` unset), the time (s) a check may still take after
    it has read the clock: a new path is checked as starting at the elapsed computation time plus
    this, rounded up to the control period, and is held until then when found sooner."""
    box_acceleration: float = 0.5
    """Bound (m/s^2) on how fast the box speeds up: the predicted volumes of the timed checks
    grow by half this times the square of the predicted time, on every side, up to the travel
    that takes the box from its speed bound (``speed_memory``) back to the fastest speed it has
    shown in the run (a box that dawdled next to the arm for longer than ``speed_memory`` and
    then sped at it, session 7b; a box at its usual speed adds nothing)."""
    speed_memory: float = 2.0
    """How long (s) a sensed speed bounds the box's next one: the growth of the predicted volumes
    (``turn_allowance``, ``danger_allowance``) uses the largest speed sensed over this time
    (:func:`robots.arm.moving_obstacle.speed_envelope`), not the last one; a box stalled
    against a wall of its walk moves on at full speed (measured: with the last speed only, arms
    waiting next to a stalled box were hit in 7 of 100 UR5 runs)."""
    escape_lift: tuple[float, ...] = (0.12, 0.25)
    """Heights (m) by which the tool is raised in the lift escape candidates (straight up, and
    up while moving 12 cm away from the box in the table plane; damped least-squares IK steps)."""

    def __post_init__(self) -> None:
        for name in ("control_period", "camera_period", "rollout_period", "switch_distance", "check_step", "max_time"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidInputError(f"{name} must be > 0, got {value}")
        if not (0 < self.speed_scale <= 1):
            raise InvalidInputError(f"speed_scale must be in (0, 1], got {self.speed_scale}")
        if not self.inflate >= 0:
            raise InvalidInputError(f"inflate must be >= 0 m, got {self.inflate}")
        for name in (
            "horizon",
            "check_horizon",
            "time_margin",
            "turn_allowance",
            "danger_allowance",
            "reaction_allowance",
            "speed_memory",
            "check_slack",
            "box_acceleration",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidInputError(f"{name} must be >= 0, got {value}")
        if self.compute_time is not None and not (math.isfinite(self.compute_time) and self.compute_time >= 0):
            raise InvalidInputError(f"compute_time must be >= 0 s or None, got {self.compute_time}")
        if self.assumed_compute_time is not None and not (
            math.isfinite(self.assumed_compute_time) and self.assumed_compute_time >= 0
        ):
            raise InvalidInputError(f"assumed_compute_time must be >= 0 s or None, got {self.assumed_compute_time}")
        if self.late_start not in ("stop", "search", "take"):
            raise InvalidInputError(f"late_start must be 'stop', 'search' or 'take', got {self.late_start!r}")
        if self.late_retries < 0:
            raise InvalidInputError(f"late_retries must be >= 0, got {self.late_retries}")
        if self.clock not in ("cpu", "wall"):
            raise InvalidInputError(f"clock must be 'cpu' or 'wall', got {self.clock!r}")
        if any(not (math.isfinite(h) and h >= 0) for h in self.escape_lift):
            raise InvalidInputError(f"escape_lift heights must be >= 0 m, got {self.escape_lift}")
        if self.escape_candidates < 0:
            raise InvalidInputError(f"escape_candidates must be >= 0, got {self.escape_candidates}")


@dataclass
class PickPlaceResult:
    """The outcome of one run."""

    status: str
    """``done`` (every goal reached), ``timeout`` or ``no_initial_path``."""
    completion_time_s: float
    replans: int
    reaction_ms: list[float] = field(default_factory=list)
    """Per re-plan: sensing to first command of the new path (tick-aligned)."""
    compute_ms: list[float] = field(default_factory=list)
    """Per re-plan: time (``PickPlaceOptions.clock``) of the blocking check, update, query and escape search."""
    collisions: int = 0
    """Executed states in collision with the box at its true position or the table."""
    collisions_while_stopped: int = 0
    """Of these, states while the arm rested (waiting for a path, or no escape found)."""
    fallbacks: int = 0
    escapes: int = 0
    """Times the arm moved out of the box's predicted volume instead of waiting (thesis 3.4.2.2
    lets the robot idle; an idle arm next to a moving box is hit)."""
    unescaped: int = 0
    """Camera cycles in which the box threatened the arm and no escape was found."""
    waits: int = 0
    """Camera cycles spent waiting (at rest, clear of the box's predicted volume) for a path."""
    collisions_while_pending: int = 0
    """Of these, states on the old motion while a new path's computation ran (no check can help)."""
    collisions_on_late_paths: int = 0
    """Of these, states on a path that failed its check at its real (late) start."""
    late_starts: int = 0
    """Re-plans whose computation outlasted the start time their check assumed, and whose check
    at the real start time was not clear either (with ``delay_aware``)."""
    late_searches: int = 0
    """Searches made again from the later start after a late start (``late_start="search"``)."""
    late_taken: int = 0
    """Paths executed although their check at their real start failed (``late_start="take"``,
    or the last re-search late too)."""
    late_stops: int = 0
    """Late starts answered by a stop (``late_start="stop"``)."""
    stops: int = 0
    """Stops commanded to a moving arm because nothing clear was found (with ``deadline``:
    commanded when the computation ends, charged)."""
    deadline_cuts: int = 0
    """Searches the computation deadline cut short (a query without its further bridges or
    fallback, an escape search before its last candidate)."""
    path_starts: list[tuple[float, FloatArray | None, str]] = field(default_factory=list)
    """Per executed path: its start time (s), the state its check started from (None without
    ``delay_aware``) and ``clear`` (its check passed from there), ``ranked`` (an escape hit
    later than staying put: the ranking rules' choice), ``late`` (its check at its real start
    failed: see ``late_taken``) or ``stop`` (a charged stop, with ``deadline``: the state the
    stop is commanded in)."""
    positions: FloatArray | None = None
    times: FloatArray | None = None
    box_centres: FloatArray | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "status": self.status,
            "completion_time_s": self.completion_time_s,
            "replans": self.replans,
            "reaction_ms": self.reaction_ms,
            "compute_ms": self.compute_ms,
            "collisions": self.collisions,
            "collisions_while_stopped": self.collisions_while_stopped,
            "fallbacks": self.fallbacks,
            "waits": self.waits,
            "escapes": self.escapes,
            "unescaped": self.unescaped,
            "late_starts": self.late_starts,
            "late_searches": self.late_searches,
            "late_taken": self.late_taken,
            "collisions_while_pending": self.collisions_while_pending,
            "collisions_on_late_paths": self.collisions_on_late_paths,
            "late_stops": self.late_stops,
            "stops": self.stops,
            "deadline_cuts": self.deadline_cuts,
        }
