"""The dynamic pick-and-place cell (after the thesis' KR90 experiment, 3.6): a table, pick and
place poses on it, and a box moving over the table.

Sizes follow the arm's reach ``r`` (so a UR5 and the KR6 get comparable scenes): the table top
lies ``0.35 r`` below the shoulder and spans ``x`` in [0.25 r, 0.85 r], ``y`` in [-0.45 r, 0.45 r]; the
task workspace (where roadmap nodes put the tool) is the slab from 5 cm above the table to
``0.5 r`` above it; pick and place are on either side of the table (``y = -+0.3 r``), tool pointing
down, jittered by the seed.  The moving box is the thesis' obstacle (20 x 10 x 35 cm) on a
seeded random walk over the middle of the table (:func:`robots.arm.moving_obstacle.random_walk_obstacle`),
so that it crosses the arm's transfer motion; ``static=True`` parks it at the table's far edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robots.arm.cells import Cell
from robots.arm.collision import ArmCollisionChecker
from robots.arm.ik import solve_ik
from robots.arm.loading import load_arm
from robots.arm.model import ArmModel
from robots.arm.moving_obstacle import random_walk_obstacle
from robots.errors import InvalidInputError
from robots.world import Box, Obstacle, pose_from_xyz_rpy

FloatArray = NDArray[np.float64]

__all__ = ["BOX_SIZE", "PickPlaceScene", "load_pick_place_scene", "table_cell"]

BOX_SIZE = (0.20, 0.10, 0.35)
"""Full side lengths (m) of the thesis' moving obstacle, next to a KR90 of 3.1 m reach: scenes
scale it by ``reach / 1.5 m`` (for a UR5: 12 x 6 x 21 cm)."""


@dataclass(frozen=True, eq=False)
class PickPlaceScene:
    """A table cell, the pick and place configurations and the moving box."""

    cell: Cell
    workspace_low: tuple[float, float, float]
    workspace_high: tuple[float, float, float]
    pick: FloatArray
    """(dof,) configuration at the pick pose."""
    place: FloatArray
    """(dof,) configuration at the place pose."""
    box: Obstacle
    """The moving box (with a trajectory) or a static one."""
    robot: str


def _arm(robot: str) -> ArmModel:
    if robot.lower().startswith("ur"):
        return load_arm(robot, base_pose=np.eye(4), lower=[-math.pi] * 6, upper=[math.pi] * 6)
    return load_arm(robot)


def _reach(arm: ArmModel) -> tuple[float, FloatArray]:
    rng = np.random.default_rng(0)
    Q = rng.uniform(arm.lower, arm.upper, (2000, arm.dof))
    frames = arm.joint_frames_batch(Q)
    shoulder = frames[0, 1, :3, 3]
    return float(np.quantile(np.linalg.norm(frames[:, -1, :3, 3] - shoulder, axis=1), 0.98)), shoulder


def table_cell(robot: str = "ur5") -> tuple[Cell, tuple[float, float, float], tuple[float, float, float]]:
    """The table cell of ``robot`` and its task workspace (low, high corners, m)."""
    arm = _arm(robot)
    r, shoulder = _reach(arm)
    top = float(shoulder[2] - 0.35 * r)
    x0, x1, y = 0.25 * r, 0.85 * r, 0.45 * r
    table = Obstacle(
        "table",
        Box(((x1 - x0) / 2, y, 0.025)),
        pose_from_xyz_rpy(((x0 + x1) / 2 + shoulder[0], shoulder[1], top - 0.025)),
    )
    checker = ArmCollisionChecker(arm, (table,))
    low = (x0 + shoulder[0], shoulder[1] - y, top + 0.05)
    high = (x1 + shoulder[0], shoulder[1] + y, top + 0.5 * r)
    points = np.array([[(x0 + x1) / 2 + shoulder[0], shoulder[1] + s * 0.3 * r, top + 0.1] for s in (-1, 1)])
    normals = np.tile([0.0, 0.0, 1.0], (2, 1))
    home = arm.home.copy()
    if not checker.is_valid(home):
        raise InvalidInputError(f"{arm.name}: the home configuration collides with the table")
    cell = Cell(f"table:{arm.name}", arm, checker, (table,), points, normals, home, math.pi / 6, 0.0)
    return cell, low, high


def _down_configuration(cell: Cell, point: FloatArray) -> FloatArray:
    """The collision-free IK solution nearest to home with the tool pointing down at ``point``."""
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = point
    for yaw in np.linspace(0.0, 2 * math.pi, 12, endpoint=False):
        rot = pose_from_xyz_rpy((0.0, 0.0, 0.0), (0.0, 0.0, float(yaw)))[:3, :3]
        target = pose.copy()
        target[:3, :3] = pose[:3, :3] @ rot
        sols = solve_ik(cell.arm, target).solutions
        if sols.shape[0]:
            sols = sols[cell.checker.is_valid_batch(sols)]
        if sols.shape[0]:
            return np.asarray(sols[np.argmin(np.linalg.norm(sols - cell.home, axis=1))], dtype=np.float64)
    raise InvalidInputError(f"{cell.arm.name}: no collision-free configuration reaches {point.tolist()} pointing down")


def load_pick_place_scene(
    robot: str = "ur5", seed: int = 0, static: bool = False, box_speed: float = 0.3, duration: float = 60.0
) -> PickPlaceScene:
    """The scene of one seeded run: pick and place jittered by ``seed``; the box walks at
    ``box_speed`` (m/s) over the middle of the table for ``duration`` s, or stands still."""
    cell, low, high = table_cell(robot)
    rng = np.random.default_rng(seed)
    r = (high[1] - low[1]) / 0.9
    jitter = rng.uniform(-0.04, 0.04, (2, 2))
    picks = cell.points.copy()
    picks[:, :2] += jitter
    pick = _down_configuration(cell, picks[0])
    place = _down_configuration(cell, picks[1])
    k = min(1.0, r / 1.5)
    half = (BOX_SIZE[0] / 2 * k, BOX_SIZE[1] / 2 * k, BOX_SIZE[2] / 2 * k)
    top = low[2] - 0.05
    centre_x = 0.5 * (low[0] + high[0])
    if static:
        box = Obstacle("box", Box(half), pose_from_xyz_rpy((high[0] - 0.1, 0.5 * (low[1] + high[1]), top + half[2])))
    else:
        walk_low = (centre_x - 0.15 * r, -0.08 * r + 0.5 * (low[1] + high[1]), top + half[2])
        walk_high = (centre_x + 0.15 * r, 0.08 * r + 0.5 * (low[1] + high[1]), top + half[2] + 1e-3)
        box = random_walk_obstacle("box", Box(half), walk_low, walk_high, box_speed, duration, rng)
    return PickPlaceScene(cell, low, high, pick, place, box, robot)
