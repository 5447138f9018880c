"""Work cells: an arm, its obstacles, a collision checker and task points (Cluster-RTSP inputs).

``load_cell(name)`` gives

- ``A``-``D``: the project's generated cells modelled on the thesis environments A-D (6.3.2,
  figure 6.3), for the built-in KR6 R900 (default, as the thesis: ``load_arm("kr6")``, no external
  data) or any other arm (``robot="ur5"``).  The task points
  are the same in all four (thesis: "the same sets of task points were used in each
  environment"): jittered grids on four planar patches in front of the robot (a vertical
  panel, a table, two side panels), normals facing the robot.  A is clutter-free; B adds three
  thin plates between groups of points (they block motions more than they invalidate IK
  solutions); C one bar just above and in front of the shoulder, so that most upper points
  need elbow-down configurations; D heavy clutter (ceiling slab, pillars, back and side walls,
  a low block, an upper bar, a post in front of the panel).  Sizes scale with the arm's reach,
  so the layout suits both arms.  Reachable fractions of 150 points at pi/6 (KR6 / UR5):
  A 1.0 / 1.0, B 0.87 / 0.87, C 0.78 / 1.0, D 0.58 / 0.71 (thesis Table 6.4: 1.0, 0.96,
  0.79, 0.59 for its KR6; the KR6 with the ERICA example's collision meshes: 1.0, 0.87, 0.83,
  0.66 - the built-in model's primitives are slightly larger than the meshes).
- ``pipe``: our own pipe-inspection cell (floor, four walls, four vertical pipes, points on the
  pipe surfaces facing the robot), default robot UR5; for robots other than the KR6 of ERICA.
- a scenario folder path, or ``erica``: the ERICA pipe cell with its own KR6 URDF and meshes, read in
  place from the optional shared data (:func:`robots.arm.scenario.find_erica_folder`):
  :func:`robots.arm.scenario.load_scenario`.

``points`` selects the number of task points (the thesis uses 224 to 1844; a scenario folder
is sub-sampled without replacement), ``seed`` the jitter and sub-sampling.  UR arms in the
generated cells use joint limits of +-pi (instead of +-2 pi) so that each pose has at most
eight solutions per turn-free branch.  When the arm's home collides in a cell, the cell's
``home`` is the nearest collision-free configuration of a seeded perturbation search.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robots.arm.collision import ArmCollisionChecker
from robots.arm.model import ArmModel, load_arm
from robots.arm.scenario import DEFAULT_YAW_STEP, find_erica_folder, load_scenario
from robots.errors import InvalidInputError, UnknownNameError
from robots.world import Box, Cylinder, Obstacle, pose_from_xyz_rpy

FloatArray = NDArray[np.float64]

__all__ = ["CELL_NAMES", "Cell", "load_cell"]

_log = logging.getLogger(__name__)

CELL_NAMES: tuple[str, ...] = ("A", "B", "C", "D", "pipe", "erica")
DEFAULT_POINTS = 224
"""Task points of a generated cell when none is asked (the thesis' smallest set)."""


@dataclass(frozen=True, eq=False)
class Cell:
    """A work cell ready for task planning."""

    name: str
    arm: ArmModel
    checker: ArmCollisionChecker
    obstacles: tuple[Obstacle, ...]
    points: FloatArray
    """(N, 3) task points (m, world frame)."""
    normals: FloatArray
    """(N, 3) unit outward normals; the tool axis points along ``-normal``."""
    home: FloatArray
    """(dof,) start and end configuration (rad)."""
    yaw_step: float
    """Discretisation of the free tool rotation (rad)."""
    standoff: float
    """Stand-off along the normal (m)."""


def _box(name: str, center: tuple[float, float, float], half: tuple[float, float, float], yaw: float = 0.0) -> Obstacle:
    return Obstacle(name, Box(half), pose_from_xyz_rpy(center, (0.0, 0.0, yaw)))


def _reach(arm: ArmModel) -> tuple[float, FloatArray]:
    """Reach (m) of the TCP from the shoulder (axis-2 origin) and the shoulder position."""
    rng = np.random.default_rng(0)
    Q = rng.uniform(arm.lower, arm.upper, (2000, arm.dof))
    frames = arm.joint_frames_batch(Q)
    shoulder = frames[0, 1, :3, 3]
    dist = np.linalg.norm(frames[:, -1, :3, 3] - shoulder, axis=1)
    return float(np.quantile(dist, 0.98)), shoulder


def _patch(
    rng: np.random.Generator, count: int, origin: FloatArray, u: FloatArray, v: FloatArray, normal: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``count`` jittered grid points on the parallelogram origin + [0,1] u + [0,1] v."""
    if count <= 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    ratio = float(np.linalg.norm(u)) / max(float(np.linalg.norm(v)), 1e-9)
    nu = max(1, round(math.sqrt(count * ratio)))
    nv = max(1, math.ceil(count / nu))
    gu, gv = np.meshgrid((np.arange(nu) + 0.5) / nu, (np.arange(nv) + 0.5) / nv, indexing="ij")
    s = gu.ravel()[:count] + rng.uniform(-0.25, 0.25, count) / nu
    t = gv.ravel()[:count] + rng.uniform(-0.25, 0.25, count) / nv
    pts = origin + np.clip(s, 0, 1)[:, None] * u + np.clip(t, 0, 1)[:, None] * v
    return pts, np.repeat(normal[None, :], count, axis=0)


def _plane_points(count: int, r: float, shoulder: FloatArray, seed: int) -> tuple[FloatArray, FloatArray]:
    """The shared task points of cells A-D: four planar patches in front of the robot."""
    rng = np.random.default_rng(seed)
    h = shoulder[2]
    patches = [  # (origin, u, v, outward normal), sizes relative to the reach r
        (
            np.array([0.62 * r, -0.35 * r, h - 0.25 * r]),
            np.array([0, 0.7 * r, 0]),
            np.array([0, 0, 0.65 * r]),
            np.array([-1.0, 0, 0]),
        ),  # front panel, facing the robot
        (
            np.array([0.30 * r, -0.35 * r, h - 0.35 * r]),
            np.array([0.30 * r, 0, 0]),
            np.array([0, 0.7 * r, 0]),
            np.array([0, 0, 1.0]),
        ),  # table
        (
            np.array([0.20 * r, 0.50 * r, h - 0.20 * r]),
            np.array([0.35 * r, 0, 0]),
            np.array([0, 0, 0.55 * r]),
            np.array([0, -1.0, 0]),
        ),  # left panel
        (
            np.array([0.20 * r, -0.50 * r, h - 0.20 * r]),
            np.array([0.35 * r, 0, 0]),
            np.array([0, 0, 0.55 * r]),
            np.array([0, 1.0, 0]),
        ),  # right panel
    ]
    areas = np.array([np.linalg.norm(np.cross(u, v)) for _, u, v, _ in patches])
    counts = np.floor(count * areas / areas.sum()).astype(int)
    counts[0] += count - counts.sum()
    pts, nrm = zip(*(_patch(rng, int(c), *p) for c, p in zip(counts, patches, strict=True)), strict=True)
    return np.concatenate(pts), np.concatenate(nrm)


def _obstacles_abcd(name: str, r: float, shoulder: FloatArray) -> tuple[Obstacle, ...]:
    h = shoulder[2]
    t = 0.005  # half thickness of the thin plates (m)
    if name == "A":
        return ()
    if name == "B":
        # Shallow fins standing on the panel and the table: they split the points into groups.
        return (
            _box("plate_front_left", (0.585 * r, 0.12 * r, h + 0.08 * r), (0.035 * r, t, 0.30 * r)),
            _box("plate_front_right", (0.585 * r, -0.12 * r, h + 0.08 * r), (0.035 * r, t, 0.30 * r)),
            _box("plate_table", (0.45 * r, 0.0, h - 0.32 * r), (0.15 * r, t, 0.03 * r)),
        )
    if name == "C":
        # A bar along y just above and in front of the shoulder: elbow-up configurations of the
        # upper points would pass the upper arm through it.
        return (_box("bar", (shoulder[0] + 0.22 * r, 0.0, h + 0.42 * r), (0.03 * r, 0.8 * r, 0.03 * r)),)
    if name == "D":
        return (
            _box("ceiling", (0.35 * r, 0.0, h + 0.75 * r), (0.55 * r, 0.8 * r, 0.02 * r)),
            _box("back_wall", (-0.45 * r, 0.0, h), (0.02 * r, 0.8 * r, 0.8 * r)),
            _box("side_wall_left", (0.1 * r, 0.72 * r, h), (0.6 * r, 0.02 * r, 0.8 * r)),
            _box("side_wall_right", (0.1 * r, -0.72 * r, h), (0.6 * r, 0.02 * r, 0.8 * r)),
            Obstacle("pillar_left", Cylinder(0.04 * r, 0.6 * r), pose_from_xyz_rpy((0.35 * r, 0.42 * r, h))),
            Obstacle("pillar_right", Cylinder(0.04 * r, 0.6 * r), pose_from_xyz_rpy((0.35 * r, -0.42 * r, h))),
            Obstacle("pillar_back", Cylinder(0.04 * r, 0.6 * r), pose_from_xyz_rpy((-0.25 * r, 0.35 * r, h))),
            _box("low_block", (0.42 * r, 0.0, h - 0.45 * r), (0.08 * r, 0.25 * r, 0.06 * r)),
            _box("bar_upper", (0.50 * r, 0.0, h + 0.45 * r), (0.03 * r, 0.6 * r, 0.03 * r)),
            Obstacle("post_front", Cylinder(0.03 * r, 0.25 * r), pose_from_xyz_rpy((0.50 * r, 0.0, h))),
        )
    raise UnknownNameError("cell", name, CELL_NAMES)


def _pipe_cell(
    count: int, r: float, shoulder: FloatArray, seed: int
) -> tuple[tuple[Obstacle, ...], FloatArray, FloatArray]:
    rng = np.random.default_rng(seed)
    h = shoulder[2]
    floor_z = h - 0.6 * r
    walls = (
        _box("floor", (0.3 * r, 0.0, floor_z - 0.01), (0.9 * r, 0.9 * r, 0.01)),
        _box("wall_back", (-0.55 * r, 0.0, floor_z + 0.6 * r), (0.005, 0.9 * r, 0.6 * r)),
        _box("wall_front", (1.15 * r, 0.0, floor_z + 0.6 * r), (0.005, 0.9 * r, 0.6 * r)),
        _box("wall_left", (0.3 * r, 0.9 * r, floor_z + 0.6 * r), (0.85 * r, 0.005, 0.6 * r)),
        _box("wall_right", (0.3 * r, -0.9 * r, floor_z + 0.6 * r), (0.85 * r, 0.005, 0.6 * r)),
    )
    # (x, y, radius, height) of the pipes, relative to the reach.
    pipes = ((0.55, -0.30, 0.05, 0.55), (0.60, 0.25, 0.06, 0.45), (0.78, -0.02, 0.07, 0.70), (0.42, 0.02, 0.04, 0.35))
    obstacles = list(walls)
    areas = np.array([p[2] * p[3] for p in pipes])
    counts = np.floor(count * areas / areas.sum()).astype(int)
    counts[0] += count - counts.sum()
    pts_list, nrm_list = [], []
    for k, ((px, py, pr, ph), n) in enumerate(zip(pipes, counts, strict=True)):
        cx, cy, rad, height = px * r, py * r, pr * r, ph * r
        obstacles.append(
            Obstacle(f"pipe_{k}", Cylinder(rad, height / 2), pose_from_xyz_rpy((cx, cy, floor_z + height / 2)))
        )
        facing = math.atan2(-cy, -cx)  # towards the robot
        ang = facing + rng.uniform(-0.6 * math.pi, 0.6 * math.pi, int(n))
        z = floor_z + rng.uniform(0.1 * height, 0.95 * height, int(n))
        nrm = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
        pts_list.append(np.stack([cx + rad * nrm[:, 0], cy + rad * nrm[:, 1], z], axis=1))
        nrm_list.append(nrm)
    return tuple(obstacles), np.concatenate(pts_list), np.concatenate(nrm_list)


def _ur_limits(robot: str) -> dict[str, object]:
    if robot.lower().startswith("ur"):
        return {"lower": [-math.pi] * 6, "upper": [math.pi] * 6}
    return {}


def load_cell(name_or_folder: str, robot: str | None = None, points: int | None = None, seed: int = 0) -> Cell:
    """Load a work cell by name (``A``, ``B``, ``C``, ``D``, ``pipe``, ``erica``) or scenario folder path.

    ``robot`` is a name or URDF for :func:`~robots.arm.model.load_arm` (default ``kr6`` for A-D,
    ``ur5`` for ``pipe``, the folder's own robot for a scenario), ``points`` the number of task
    points (default 224 for generated cells, all for a scenario folder), ``seed`` the seed.
    """
    if points is not None and points < 0:
        raise InvalidInputError(f"points must be >= 0, got {points}")
    key = str(name_or_folder)
    if key.upper() in ("A", "B", "C", "D") or key.lower() == "pipe":
        robot_name = robot or ("ur5" if key.lower() == "pipe" else "kr6")
        arm = load_arm(robot_name, base_pose=np.eye(4), **_ur_limits(robot_name))
        r, shoulder = _reach(arm)
        count = DEFAULT_POINTS if points is None else points
        if key.lower() == "pipe":
            obstacles, pts, nrm = _pipe_cell(count, r, shoulder, seed)
            cell_name = "pipe"
        else:
            cell_name = key.upper()
            pts, nrm = _plane_points(count, r, shoulder, seed)
            obstacles = _obstacles_abcd(cell_name, r, shoulder)
        checker = ArmCollisionChecker(arm, obstacles)
        cell = Cell(
            f"{cell_name}:{arm.name}", arm, checker, obstacles, pts, nrm, arm.home.copy(), DEFAULT_YAW_STEP, 0.0
        )
    else:
        folder = find_erica_folder() if key.lower() == "erica" else Path(key).expanduser()
        if not folder.is_dir():
            raise UnknownNameError("cell", key, [*CELL_NAMES, "<scenario folder>"])
        scenario = load_scenario(folder, robot)
        pts, nrm = scenario.points, scenario.normals
        if points is not None and points < pts.shape[0]:
            pick = np.sort(np.random.default_rng(seed).choice(pts.shape[0], points, replace=False))
            pts, nrm = pts[pick], nrm[pick]
        checker = ArmCollisionChecker(scenario.arm, scenario.obstacles)
        cell = Cell(
            scenario.name,
            scenario.arm,
            checker,
            scenario.obstacles,
            pts,
            nrm,
            scenario.arm.home.copy(),
            scenario.yaw_step,
            scenario.standoff,
        )
    if not cell.checker.is_valid(cell.home):
        home = _nearest_free(cell.checker, cell.home, seed)
        _log.info("cell %s: the arm's home collides here; using the nearest free sample %s", cell.name, home)
        cell = Cell(
            cell.name,
            cell.arm,
            cell.checker,
            cell.obstacles,
            cell.points,
            cell.normals,
            home,
            cell.yaw_step,
            cell.standoff,
        )
    return cell


def _nearest_free(checker: ArmCollisionChecker, q: FloatArray, seed: int) -> FloatArray:
    """The collision-free configuration nearest to ``q`` among perturbations of growing size."""
    arm = checker.model
    rng = np.random.default_rng(seed)
    span = arm.upper - arm.lower
    for scale in (0.05, 0.1, 0.2, 0.4, 1.0):
        Q = np.clip(q + rng.uniform(-scale, scale, (400, arm.dof)) * span, arm.lower, arm.upper)
        ok = checker.is_valid_batch(Q)
        if np.any(ok):
            free = Q[ok]
            return np.asarray(free[np.argmin(np.linalg.norm(free - q, axis=1))], dtype=np.float64)
    raise InvalidInputError(f"no collision-free configuration found near the home of {arm.name}")
