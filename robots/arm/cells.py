"""Work cells: an arm, its obstacles, a collision checker and task points (Cluster-RTSP inputs).

``load_cell(name)`` gives

- ``A``-``D``: the thesis environments A-D (6.3.2, Fig. 6.3) rebuilt for the built-in KR6 R900
  (default, as the thesis: ``load_arm("kr6")``, no external data); other arms (``robot="ur5"``)
  get the same layout scaled by their reach.  The task points are the same in all four (thesis:
  "the same sets of task points were used in each environment"): jittered grids on four planar
  patches in front of the robot (a vertical panel, a table, two side panels), normals facing the
  robot.  A is clutter-free; B has three thin fins between groups of points (they take few IK
  solutions but block the moves between the groups); C one bar close to joint 2 that rules out
  elbow-up configurations for most of the upper half of the points; D clutter around the robot
  (C's bar, a ceiling slab, back and side walls, three pillars, a low block, a bar above the
  panel).  With the thesis's IK sampling (:data:`robots.arm.ik.THESIS_IK`) the KR6 reaches, of
  224 / 561 / 1844 points, the fractions of Table 6.4 within 3 percentage points (A 100 %, B
  95.5 %, C 80-81 %, D 59 %; scripts/measure_cells.py, docs/rtsp.md), and D keeps 0.64-0.67 of A's
  collision-free IK solutions per reached point (Table 6.2: 0.77).  The homes are collision-free
  (UR arms use :data:`_UR_CELL_HOME` here: their own home passes through C's bar).
- ``pipe``: our own pipe-inspection cell (floor, four walls, four vertical pipes, points on the
  pipe surfaces facing the robot), default robot UR5; for robots other than the KR6 of ERICA.
- a scenario folder path, or ``erica``: the ERICA pipe cell with its own KR6 URDF and meshes, read in
  place from the optional shared data (:func:`robots.arm.scenario.find_erica_folder`):
  :func:`robots.arm.scenario.load_scenario`.

``points`` selects the number of task points (the thesis uses 224 to 1844; a scenario folder
is sub-sampled without replacement), ``seed`` the jitter and sub-sampling.  UR arms in the
generated cells use joint limits of +-pi (instead of +-2 pi) so that each pose has at most
eight solutions per turn-free branch.  A home in collision is an error naming the contacts
(:class:`~robots.errors.HomeInCollisionError`); ``home_fallback=True`` substitutes the nearest
collision-free configuration of a seeded search and records it (``Cell.home_substituted``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robots.arm.collision import ArmCollisionChecker
from robots.arm.loading import load_arm
from robots.arm.model import ArmModel
from robots.arm.scenario import DEFAULT_YAW_STEP, find_erica_folder, load_scenario
from robots.errors import HomeInCollisionError, InvalidInputError, UnknownNameError
from robots.world import Box, Cylinder, Obstacle, pose_from_xyz_rpy

FloatArray = NDArray[np.float64]

__all__ = ["CELL_NAMES", "Cell", "HomeInCollisionError", "elbow_up", "home_problem", "load_cell"]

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
    home_substituted: bool = False
    """True when the arm's own home collided here and ``home_fallback=True`` put the nearest
    collision-free sample of a seeded search in its place (``requested_home`` is the original)."""
    requested_home: FloatArray | None = None
    """The home asked for (the arm's or the caller's), when ``home`` is a substitute; else None."""


def elbow_up(arm: ArmModel, configurations: FloatArray) -> NDArray[np.bool_]:
    """Which rows of ``configurations`` (N, dof) are elbow-up: the elbow (axis 3) lies above the
    line from the shoulder (axis 2) to the wrist centre (axis 5), in world z."""
    Q = np.asarray(configurations, dtype=np.float64).reshape(-1, arm.dof)
    frames = arm.joint_frames_batch(Q)
    shoulder, elbow, wrist = frames[:, 1, :3, 3], frames[:, 2, :3, 3], frames[:, 4, :3, 3]
    a, b = elbow - shoulder, wrist - shoulder
    along = np.einsum("ij,ij->i", a, b) / np.maximum(np.einsum("ij,ij->i", b, b), 1e-12)
    return np.asarray((a - along[:, None] * b)[:, 2] > 0.0)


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


def _shoulder_bar(name: str, r: float, shoulder: FloatArray) -> Obstacle:
    """The bar of cell C (and D): along y, 0.35 m above and 8 cm in front of axis 2 for the KR6.

    There it meets the upper arm of the elbow-up configurations of the upper points (elbow
    elevations of 60-95 deg) but not the home's (60 deg); the elbow-down ones pass below it.
    """
    return _box(name, (shoulder[0] + 0.08 * r, 0.0, shoulder[2] + 0.342 * r), (0.0245 * r, 0.8 * r, 0.0245 * r))


def _obstacles_abcd(name: str, r: float, shoulder: FloatArray) -> tuple[Obstacle, ...]:
    """Obstacles of cells A-D (thesis Fig. 6.3), sized by the reach ``r`` and placed about the shoulder.

    Tuned for the built-in KR6 R900 with the thesis's IK sampling (8 branches x pi/6 yaw,
    :data:`robots.arm.ik.THESIS_IK`) against Table 6.4's reached fractions (A 100 %, B ~95 %,
    C ~79-80 %, D ~57-61 %) and Table 6.2's thinning of the IK sets (scripts/measure_cells.py
    measures every size; docs/rtsp.md has the table).
    """
    h = shoulder[2]
    t = 0.005  # half thickness of the thin plates (m)
    if name == "A":
        return ()
    if name == "B":
        # Three fins, 5 cm deep: two standing on the upper part of the front panel, one on the
        # table.  They take few IK solutions (only points within a tool radius of a fin lose
        # theirs) but block the straight moves between the groups of points they separate.
        return (
            _box("plate_front_left", (0.595 * r, 0.12 * r, h + 0.22 * r), (0.025 * r, t, 0.16 * r)),
            _box("plate_front_right", (0.595 * r, -0.12 * r, h + 0.22 * r), (0.025 * r, t, 0.16 * r)),
            _box("plate_table", (0.45 * r, 0.0, h - 0.32 * r), (0.10 * r, t, 0.03 * r)),
        )
    if name == "C":
        # One bar close to joint 2: elbow-up is ruled out for most upper points (tested).
        return (_shoulder_bar("bar", r, shoulder),)
    if name == "D":
        # Clutter all around: C's bar over the shoulder, a ceiling slab, back and side walls,
        # three pillars, a low block under the table points and a bar above the front panel.
        return (
            _shoulder_bar("bar_shoulder", r, shoulder),
            _box("ceiling", (0.35 * r, 0.0, h + 0.75 * r), (0.55 * r, 0.8 * r, 0.02 * r)),
            _box("back_wall", (-0.45 * r, 0.0, h), (0.02 * r, 0.8 * r, 0.8 * r)),
            _box("side_wall_left", (0.1 * r, 0.72 * r, h), (0.6 * r, 0.02 * r, 0.8 * r)),
            _box("side_wall_right", (0.1 * r, -0.72 * r, h), (0.6 * r, 0.02 * r, 0.8 * r)),
            Obstacle("pillar_left", Cylinder(0.04 * r, 0.6 * r), pose_from_xyz_rpy((0.35 * r, 0.42 * r, h))),
            Obstacle("pillar_right", Cylinder(0.037 * r, 0.6 * r), pose_from_xyz_rpy((0.35 * r, -0.42 * r, h))),
            Obstacle("pillar_back", Cylinder(0.04 * r, 0.6 * r), pose_from_xyz_rpy((-0.25 * r, 0.35 * r, h))),
            _box("low_block", (0.42 * r, 0.0, h - 0.45 * r), (0.08 * r, 0.25 * r, 0.06 * r)),
            _box("bar_upper", (0.50 * r, 0.0, h + 0.41 * r), (0.03 * r, 0.6 * r, 0.03 * r)),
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


_UR_CELL_HOME = (0.0, -math.pi / 3, 2 * math.pi / 3, -5 * math.pi / 6, -math.pi / 2, 0.0)
"""Home of UR arms in cells A-D: the upper arm 60 deg above horizontal and the elbow at 120 deg,
like the KR6's home, tool pointing down.  The UR's own home (upper arm vertical) passes through
the bar of cells C and D."""


def _ur_limits(robot: str) -> dict[str, object]:
    if robot.lower().startswith("ur"):
        return {"lower": [-math.pi] * 6, "upper": [math.pi] * 6}
    return {}


def load_cell(
    name_or_folder: str,
    robot: str | None = None,
    points: int | None = None,
    seed: int = 0,
    *,
    home: object = None,
    home_fallback: bool = False,
) -> Cell:
    """Load a work cell by name (``A``, ``B``, ``C``, ``D``, ``pipe``, ``erica``) or scenario folder path.

    ``robot`` is a name or URDF for :func:`~robots.arm.loading.load_arm` (default ``kr6`` for A-D,
    ``ur5`` for ``pipe``, the folder's own robot for a scenario), ``points`` the number of task
    points (default 224 for generated cells, all for a scenario folder), ``seed`` the seed,
    ``home`` a start and end configuration (rad; default the arm's).

    A home outside the joint limits or in collision raises :class:`HomeInCollisionError` naming
    the geometry pairs in contact.  ``home_fallback=True`` asks instead for the nearest
    collision-free configuration of a seeded perturbation search; the cell then says so
    (``home_substituted``, ``requested_home``) and a warning is logged.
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
        own_home = np.array(_UR_CELL_HOME) if cell_name != "pipe" and arm.name.lower().startswith("ur") else arm.home
        cell = Cell(
            f"{cell_name}:{arm.name}", arm, checker, obstacles, pts, nrm, own_home.copy(), DEFAULT_YAW_STEP, 0.0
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
    q0 = cell.home if home is None else cell.arm.check_q(np.asarray(home, dtype=np.float64))
    problem = home_problem(cell.checker, q0)
    if problem is None:
        return replace(cell, home=np.array(q0, dtype=np.float64))
    if not home_fallback:
        raise HomeInCollisionError(
            f"cell {cell.name}: the home {np.round(q0, 4).tolist()} {problem}; "
            "give another home or ask for home_fallback=True"
        )
    substitute = _nearest_free(cell.checker, q0, seed)
    _log.warning(
        "cell %s: the home %s %s; using the nearest free sample %s (home_substituted)",
        cell.name,
        np.round(q0, 4).tolist(),
        problem,
        np.round(substitute, 4).tolist(),
    )
    return replace(cell, home=substitute, home_substituted=True, requested_home=np.array(q0, dtype=np.float64))


def home_problem(checker: ArmCollisionChecker, q: FloatArray) -> str | None:
    """Why ``q`` cannot be a home (outside the limits, or the colliding pairs by name), or None."""
    arm = checker.model
    if not bool(arm.within_limits(np.asarray(q, dtype=np.float64)[None])[0]):
        return f"is outside the joint limits {np.round(arm.lower, 4).tolist()} .. {np.round(arm.upper, 4).tolist()}"
    if checker.is_valid(q):
        return None
    pairs = checker.colliding_pairs(q)
    named = ", ".join(f"{a.removeprefix('obstacle:')} - {b.removeprefix('obstacle:')}" for a, b in pairs[:8])
    more = f" and {len(pairs) - 8} more" if len(pairs) > 8 else ""
    return f"is in collision ({len(pairs)} pairs in contact: {named}{more})"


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
