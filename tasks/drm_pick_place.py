"""Dynamic pick-and-place with the DRM planner, in simulated time (thesis 3.5-3.7).

The arm moves pick -> place -> pick through the Ruckig online generator at a fixed control
period (:class:`robots.arm.online.OnlineTrajectoryGenerator`, the thesis' RSI target switching:
a new target overrides the old one mid-motion without a velocity jump).  Every camera cycle
the box is sensed at its true position (grown by ``inflate``); when the remaining path is blocked
the DRM updates its roadmap and re-plans from the current configuration.  The computation
takes real (wall-clock) time; the arm keeps following the old path for the control periods
it lasts, then the generator switches to the new path.

Reaction time = from the sensing of the blocking obstacle to the first command of the new
path: the wall time of the blocking check, roadmap update and query, rounded up to the next
control period.  The camera cycle (the obstacle's motion until it is sensed, up to one cycle)
is excluded and reported separately.  Every executed state is checked against the box at its
true position (and the table): ``collisions`` counts the states in collision.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ompl_ext.arm import make_arm_space_information
from ompl_ext.switchable import SwitchableChecker
from planners.drm import DRM, DrmOptions
from robots.arm.collision import ArmCollisionChecker, CollisionOptions
from robots.arm.online import OnlineTrajectoryGenerator
from robots.arm.pick_place import PickPlaceScene
from robots.arm.roadmap_store import Roadmap
from robots.errors import InvalidInputError
from robots.world import Obstacle

FloatArray = NDArray[np.float64]

__all__ = ["PickPlaceOptions", "PickPlaceResult", "make_drm", "run_pick_place"]

_log = logging.getLogger(__name__)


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

    def __post_init__(self) -> None:
        for name in ("control_period", "camera_period", "switch_distance", "check_step", "max_time"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidInputError(f"{name} must be > 0, got {value}")
        if not (0 < self.speed_scale <= 1):
            raise InvalidInputError(f"speed_scale must be in (0, 1], got {self.speed_scale}")
        if not self.inflate >= 0:
            raise InvalidInputError(f"inflate must be >= 0 m, got {self.inflate}")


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
    """Per re-plan: wall time of blocking check, update and query."""
    collisions: int = 0
    """Executed states in collision with the box at its true position or the table."""
    collisions_while_stopped: int = 0
    """Of these, states while the arm stopped for want of a path (the box ran into it)."""
    fallbacks: int = 0
    retreats: int = 0
    """Times the arm retreated home because the goal was unreachable."""
    waits: int = 0
    """Camera cycles spent waiting because no path existed."""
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
            "retreats": self.retreats,
        }


def make_drm(scene: PickPlaceScene, roadmap: Roadmap, speed_scale: float = 0.5) -> tuple[DRM, SwitchableChecker, Any]:
    """A DRM planner on ``roadmap`` for ``scene``, its switchable full checker and the space information."""
    arm = scene.cell.arm
    roadmap.check_compatible(arm, scene.cell.obstacles, scene.cell.name)
    switch = SwitchableChecker(scene.cell.checker)
    si = make_arm_space_information(arm, switch)
    options = DrmOptions(
        velocity_limits=tuple(arm.velocity_limits),
        acceleration_limits=tuple(arm.acceleration_limits),
        speed_scale=speed_scale,
        fallback_time=0.5,
    )
    return DRM(si, roadmap, options), switch, si


def _polyline_blocked(checker: ArmCollisionChecker, q: FloatArray, waypoints: FloatArray, step: float) -> bool:
    """True when the polyline q -> waypoints collides (single-configuration checks: the box moves
    every cycle, which would rebuild a batch checker's broadphase pool)."""
    points = np.vstack([q, waypoints])
    for a, b in itertools.pairwise(points):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            if not checker.is_valid(a + s * (b - a)):
                return True
    return False


def run_pick_place(
    scene: PickPlaceScene, roadmap: Roadmap, options: PickPlaceOptions | None = None, keep_states: bool = False
) -> PickPlaceResult:
    """Simulate pick -> place -> pick with re-planning around the moving box (see the module docstring)."""
    opts = options or PickPlaceOptions()
    arm = scene.cell.arm
    drm, switch, _si = make_drm(scene, roadmap, opts.speed_scale)
    box = scene.box
    # the planner sees the sensed box grown by ``inflate`` everywhere (voxels, checks)
    grown = Obstacle(box.name, _grown(box, opts.inflate), box.pose)
    sensed_full = ArmCollisionChecker(arm, (*scene.cell.obstacles, grown))
    sensed_dynamic = ArmCollisionChecker(arm, (grown,), CollisionOptions(self_collision=False))
    truth = ArmCollisionChecker(arm, (*scene.cell.obstacles, box))
    switch.switch(sensed_full)

    def sense(t: float) -> Any:
        pose = box.pose_at(t)
        for checker in (sensed_full, sensed_dynamic):
            checker.set_obstacle_pose(box.name, pose)
        return pose

    def replan(q: FloatArray, goal: FloatArray, pose: Any) -> Any:
        placed = Obstacle(box.name, grown.shape, pose)
        drm.set_obstacles([placed], dynamic_checker=sensed_dynamic)
        return drm.query(q, goal)

    gen = OnlineTrajectoryGenerator(arm, opts.control_period, opts.speed_scale)
    gen.reset(scene.pick)
    goals = [scene.place, scene.pick]
    goal_index = 0
    t = 0.0
    out = PickPlaceResult("timeout", 0.0, 0)
    # start at rest at the pick, "waiting" for a first plan: planned at the first camera frame,
    # and again every frame while the box blocks the goal (thesis 3.4.2.2: idle, then retry)
    waypoints = np.asarray([scene.pick])
    index = 0
    waiting = True
    initial = True
    retreating = False
    next_camera = 0.0
    pending: tuple[int, FloatArray] | None = None  # (step at which the new path is commanded, path)
    step = 0
    steps = math.ceil(opts.max_time / opts.control_period)
    positions, times, centres = [gen.state.position], [0.0], [box.pose_at(0.0)[:3, 3]]
    while step < steps:
        if pending is not None and step >= pending[0]:
            waypoints, index, pending = pending[1], 0, None
            gen.set_target(waypoints[0])
            waiting = False
        if t >= next_camera - 1e-12:
            next_camera += opts.camera_period
            q = gen.state.position
            t0 = time.perf_counter()
            pose = sense(t)
            remaining = waypoints[index:]
            blocked = waiting or _polyline_blocked(sensed_dynamic, q, remaining, opts.check_step)
            if blocked and pending is None:
                new = replan(q, goals[goal_index], pose)
                wall = time.perf_counter() - t0
                if new.ok:
                    delay = max(1, math.ceil(wall / opts.control_period - 1e-9))
                    out.fallbacks += int(new.fallback)
                    if not initial:
                        out.replans += 1
                        out.compute_ms.append(1000.0 * wall)
                        out.reaction_ms.append(1000.0 * delay * opts.control_period)
                    initial = False
                    path = new.path[1:] if len(new.path) > 1 else new.path
                    pending = (step + delay, path)
                else:
                    # no path to the goal now: retreat to the home above the table (a box on the
                    # table would run into an arm that waits next to it), or stop where we are,
                    # and try again next cycle (thesis 3.4.2.2: the robot idles)
                    back = replan(q, scene.cell.home, pose)
                    if back.ok:
                        retreating = True
                        out.retreats += 1
                        waypoints, index, waiting = back.path[1:] if len(back.path) > 1 else back.path, 0, False
                        gen.set_target(waypoints[0])
                    else:
                        out.waits += 1
                        waiting = True
                        gen.set_target(q)
        state = gen.step()
        step += 1
        t = step * opts.control_period
        truth.set_obstacle_pose(box.name, box.pose_at(t))
        if not truth.is_valid(state.position):
            out.collisions += 1
            out.collisions_while_stopped += int(waiting)
        if keep_states:
            positions.append(state.position)
            times.append(t)
            centres.append(box.pose_at(t)[:3, 3])
        if waiting or pending is not None:
            continue
        last = index == len(waypoints) - 1
        if last and gen.finished and retreating:
            retreating, waiting = False, True  # at home: plan to the goal at the next frame
            continue
        if last and gen.finished:
            goal_index += 1
            if goal_index == len(goals):
                out.status = "done"
                break
            pose = sense(t)
            t0 = time.perf_counter()
            new = replan(state.position, goals[goal_index], pose)
            if not new.ok:
                waiting = True
                out.waits += 1
                waypoints, index = np.asarray([state.position]), 0
                continue
            out.fallbacks += int(new.fallback)
            waypoints, index = new.path[1:], 0
            gen.set_target(waypoints[0])
        elif not last and np.max(np.abs(state.position - waypoints[index])) < opts.switch_distance:
            index += 1
            gen.set_target(waypoints[index])
    out.completion_time_s = t
    if keep_states:
        out.positions, out.times, out.box_centres = np.asarray(positions), np.asarray(times), np.asarray(centres)
    return out


def _grown(box: Obstacle, inflate: float) -> Any:
    from robots.world import Box

    shape = box.shape
    if not isinstance(shape, Box):
        raise InvalidInputError("the pick-and-place obstacle must be a box")
    return Box(tuple(h + inflate for h in shape.half_extents))  # type: ignore[arg-type]
