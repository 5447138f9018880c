"""Options, events and the result of a simulated DA-TPP tour (:func:`tasks.tpp.tour.run_tour`).

:class:`TourOptions` holds the tour's knobs with their units and checks (policy, engine, speed,
sensor, Eq. 5.1's ``eta_a`` and Eq. 5.2's ``eta_d``, the wait budget and re-plan deadline, the
loop bounds); :class:`TourEvent` one event of a run; :class:`TourResult` the key performance
indicators of Table 5.2 and the contract of ``ompl-tamp tour --json``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from robots.errors import InvalidInputError
from tasks.tpp.engines import ENGINES
from tasks.tpp.problem import FloatArray

__all__ = ["POLICIES", "TourEvent", "TourOptions", "TourResult"]

POLICIES = ("da-tpp", "from-scratch")


@dataclass(frozen=True)
class TourOptions:
    """Parameters of a simulated tour (units: the world's; times: s)."""

    engine: str = "auto"
    task_time_s: float = 1.0
    eta_a: float = 0.95
    """Anytime bound (Eq. 5.1; thesis run 0.95)."""
    eta_d: float = 1.05
    """Dynamic bound (Eq. 5.2; thesis 1.05)."""
    speed: float = 0.15
    """Driving speed (world units per simulated second; thesis P3DX 0.15 m/s)."""
    sensor_range: float = 0.0
    """0: the world's ``sensing_range``, or 30 % of its largest extent when that is 0."""
    fov_deg: float = 240.0
    rays: int = 121
    step: float = 0.0
    """Travel between scans; 0: half the robot radius (at least 1/400 of the extent)."""
    anytime: bool = True
    anytime_share: float = 0.05
    """Planner seconds of tree expansion per simulated second of driving."""
    wait_budget_s: float = 0.5
    """The local-correction budget (CPU s): the whole correction stops at it, and the robot (which
    drives on meanwhile) should never wait longer; also the deadline of a global re-plan when the
    robot stands still (past it the re-plan returns once the robot can go somewhere)."""
    replan_deadline_s: float = 0.5
    """Longest deadline (s) of a global re-plan while the robot drives on its corrected path: the
    virtual landmark is placed at most this far ahead in driving time (see the module doc)."""
    pending_share: float = 1.0
    """Planner seconds of tree expansion per simulated second while some remaining landmark has no
    path yet (after a deadline-limited re-plan): the planner works while the robot drives."""
    policy: str = "da-tpp"
    max_events: int = 60
    """A run with more events stops: status ``ABORTED``, the reason in ``abort_reason``."""
    max_steps: int = 0
    """Bound on the drive loop's iterations (a scan and a step each): past it the run stops with
    status ``ABORTED`` and the reason in ``abort_reason`` (a tour always ends, never silently);
    0: 20 times the initial tour's length in steps, plus 1000."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            from robots.errors import UnknownNameError

            raise UnknownNameError("tour policy", self.policy, POLICIES)
        if self.engine not in ENGINES:
            from robots.errors import UnknownNameError

            raise UnknownNameError("task-planning engine", self.engine, list(ENGINES))
        if not 0 < self.eta_a <= 1:
            raise InvalidInputError(f"eta_a: expected a number in (0, 1], got {self.eta_a}")
        if not self.eta_d >= 1:
            raise InvalidInputError(f"eta_d: expected a number >= 1, got {self.eta_d}")
        if not (self.speed > 0 and math.isfinite(self.speed)):
            raise InvalidInputError(f"speed: expected a finite speed > 0, got {self.speed}")
        if self.max_steps < 0:
            raise InvalidInputError(f"max_steps: expected an integer >= 0 (0: automatic), got {self.max_steps}")
        if self.sensor_range < 0 or self.step < 0 or self.anytime_share < 0:
            raise InvalidInputError("sensor_range, step and anytime_share: expected numbers >= 0")
        if not (self.wait_budget_s >= 0 and math.isfinite(self.wait_budget_s)):
            raise InvalidInputError(f"wait_budget_s: expected a finite time >= 0 s, got {self.wait_budget_s}")
        if not (self.replan_deadline_s > 0 and math.isfinite(self.replan_deadline_s)):
            raise InvalidInputError(f"replan_deadline_s: expected a finite time > 0 s, got {self.replan_deadline_s}")
        if not (self.pending_share > 0 and math.isfinite(self.pending_share)):
            raise InvalidInputError(f"pending_share: expected a finite number > 0, got {self.pending_share}")


@dataclass(frozen=True)
class TourEvent:
    time_s: float
    """Simulated time of the event."""
    kind: str
    """``local_correction``, ``global_replan``, ``anytime_replan``, ``replan_from_scratch``,
    ``pending_connected`` (landmarks left out by a deadline-limited re-plan back in the plan) or
    ``final_connect`` (the robot at the end of its plan, waiting for landmarks still unconnected)."""
    duration_s: float
    """Planner CPU time (s, :data:`CLOCK`)."""
    detail: str = ""


@dataclass
class TourResult:
    """The key performance indicators of thesis Table 5.2 and the run's trace."""

    status: str
    task_plan: list[int] = field(default_factory=list)
    executed_order: list[int] = field(default_factory=list)
    initial_length: float = math.nan
    executed_length: float = 0.0
    hindsight_length: float | None = None
    collisions: int = 0
    local_corrections: int = 0
    global_replans: int = 0
    anytime_replans: int = 0
    initial_planning_time_s: float = 0.0
    mean_local_correction_s: float | None = None
    mean_global_replan_s: float | None = None
    max_wait_s: float = 0.0
    """Longest time the robot stood still waiting for the planner."""
    waits: list[dict[str, Any]] = field(default_factory=list)
    """Every wait for the planner: ``time_s`` (simulated, when it began), ``duration_s``, ``cause``
    (``local_correction``: it reached the correction's start before the correction ended;
    ``global_replan_standing``: no correction and no free route ahead, the robot stood during the
    re-plan; ``replan_from_scratch``; ``virtual_landmark``: it reached the virtual landmark before
    the re-plan had finished; ``final_connect``; several joined by ``+`` for one standstill) and
    ``detail`` (the planner times behind it: CPU, budget, deadline, why past it)."""
    replan_phases: list[dict[str, Any]] = field(default_factory=list)
    """Where the time of every global re-plan went, when the motion layer records it
    (:attr:`tasks.tpp.repairing.RepairingMotionLayer.replan_phases`)."""
    global_replan_total_s: list[float] = field(default_factory=list)
    """Per global re-plan: its duration plus the planner time spent afterwards, while the robot
    drove, until every task it left out was connected again (equal to the duration when it left
    none out)."""
    simulated_time_s: float = 0.0
    abort_reason: str = ""
    """Why a run stopped with status ``ABORTED`` (the bound it hit); empty otherwise."""
    drive_steps: int = 0
    """Iterations of the drive loop (a sensor scan and a step of at most ``TourOptions.step``)."""
    unreachable: list[int] = field(default_factory=list)
    events: list[TourEvent] = field(default_factory=list)
    executed_path: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    seen_obstacles: list[str] = field(default_factory=list)
    frames: list[dict[str, Any]] = field(default_factory=list)
    """Snapshots for the animation (not in the JSON)."""

    def to_json(self) -> dict[str, Any]:
        out = {k: v for k, v in self.__dict__.items() if k not in ("frames", "events", "executed_path")}
        out["events"] = [e.__dict__ for e in self.events]
        out["executed_path"] = self.executed_path.tolist()
        for key in ("initial_length",):
            if not math.isfinite(out[key]):
                out[key] = None
        return out
