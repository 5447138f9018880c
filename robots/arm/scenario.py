"""Scenario folders: a robot, its work cell and its task points, described by ``cell.json``.

The layout is the one of the ERICA pipe cell (``../shared/benchmarks/erica_pipe_cell``), taken
as a general format so that users can bring their own robot and cell::

    my_cell/
      cell.json            the description below
      robot.urdf           any serial arm; mesh paths relative to this folder (or package://)
      meshes/...           robot, tool and cell meshes
      points.csv           task points, one per row: x, y, z, nx, ny, nz (no header)

``cell.json`` (units: metres and radians; ``?`` marks an optional field)::

    {
      "name": str,
      "units"?: {"length": "m", "angle": "rad"},
      "robot": {
        "urdf": str,                          # relative to the folder
        "srdf"?: str,                         # disable_collisions pairs; default: adjacent links
        "base_translation"?: [x, y, z],       # mount of the root link in the world (default 0)
        "base_rpy"?: [r, p, y],               # rad, R = Rz Ry Rx
        "joint_limits_deg"? | "joint_limits"?: [[lo, hi], ...],   # default: the URDF's
        "velocity_limits"?: "urdf" | [..],    # rad/s
        "acceleration_limits"?: [..],         # rad/s^2 (default 2 x velocity)
        "jerk_limits"?: [..],                 # rad/s^3 (default 10 x acceleration)
        "home"?: [..],                        # rad
        "flange_frame"?: str,                 # default "tool0"
        "tool"?: {"mesh"?: str, "mesh_scale"?: s, "radius"?: r, "length"?: l,
                  "tcp_offset_along_flange_z"?: d}
      },
      "obstacles"?: [
        {"name": str, "type": "mesh", "mesh": str, "scale"?: s, "translation"?: [..], "rpy"?: [..]},
        {"name": str, "type": "box", "center": [..], "half_extents": [..], "rpy"?: [..]},
        {"name": str, "type": "cylinder", "center": [..], "radius": r, "half_length": h, "rpy"?: [..]},
        {"name": str, "type": "sphere", "center": [..], "radius": r}
      ],
      "task_points"?: {"file": str, "columns"?: ["x","y","z","nx","ny","nz"], "standoff"?: m,
                       "free_rotation_step_source"?: rad}
    }

The normals in the CSV are outward surface normals; the tool axis points along ``-normal``
(see :mod:`robots.arm.targets`).  Everything is read in place; nothing is copied.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.loading import ArmOverrides, build_arm, load_arm
from robots.arm.model import ArmModel, ToolSpec
from robots.errors import RobotModelError, ScenarioError
from robots.shared_data import find_dataset
from robots.world import Box, Cylinder, Mesh, Obstacle, Sphere, pose_from_xyz_rpy

FloatArray = NDArray[np.float64]

__all__ = [
    "ERICA_FOLDER_NAME",
    "Scenario",
    "find_erica_folder",
    "load_scenario",
    "load_scenario_robot",
]

_log = logging.getLogger(__name__)

ERICA_FOLDER_NAME = "erica_pipe_cell"
DEFAULT_YAW_STEP = math.pi / 6
"""Discretisation of the free tool rotation when a scenario gives none (the source's pi/6)."""


@dataclass(frozen=True, eq=False)
class Scenario:
    """A loaded scenario folder."""

    name: str
    folder: Path
    arm: ArmModel
    obstacles: tuple[Obstacle, ...]
    points: FloatArray
    """(N, 3) task points in the world frame (m)."""
    normals: FloatArray
    """(N, 3) unit outward surface normals."""
    standoff: float
    """Stand-off along the normal (m)."""
    yaw_step: float
    """Discretisation of the free rotation about the tool axis (rad)."""


def find_erica_folder() -> Path:
    """The ERICA pipe-cell folder (optional shared data, :mod:`robots.shared_data`).

    ``$OMPL_TAMP_SHARED`` when set (the shared root, its ``benchmarks`` folder or the cell folder
    itself), else ``../shared/benchmarks/erica_pipe_cell`` beside the repository or the working
    directory.  Raises :class:`ScenarioError` naming ``OMPL_TAMP_SHARED`` and every place tried.
    """
    return find_dataset(ERICA_FOLDER_NAME, "ERICA pipe cell")


class _Fields:
    """Typed access to cell.json fields; errors name the file and the dotted field."""

    def __init__(self, source: Path) -> None:
        self.source = source

    def fail(self, path: str, expected: str, found: object = None) -> ScenarioError:
        detail = f"{self.source}: field '{path}': expected {expected}"
        if found is not None:
            detail += f", found {found!r}"[:120]
        return ScenarioError(detail)

    def mapping(self, value: object, path: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(path, "an object", value)
        return value

    def vector(self, value: object, path: str, length: int | None = None) -> list[float]:
        if not isinstance(value, Sequence) or isinstance(value, str):
            raise self.fail(path, "a list of numbers", value)
        if length is not None and len(value) != length:
            raise self.fail(path, f"a list of {length} numbers", value)
        out = []
        for i, v in enumerate(value):
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise self.fail(f"{path}[{i}]", "a finite number", v)
            out.append(float(v))
        return out

    def number(self, value: object, path: str, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise self.fail(path, "a finite number", value)
        if positive and value <= 0:
            raise self.fail(path, "a number > 0", value)
        return float(value)

    def file(self, folder: Path, value: object, path: str) -> Path:
        if not isinstance(value, str) or not value:
            raise self.fail(path, "a file name", value)
        resolved = (folder / value).resolve()
        if not resolved.is_file():
            raise self.fail(path, "an existing file", str(resolved))
        return resolved


def _read_description(folder: Path) -> tuple[Mapping[str, Any], _Fields]:
    folder = Path(folder).expanduser()
    source = folder / "cell.json"
    if not source.is_file():
        raise ScenarioError(f"{folder}: not a scenario folder (no cell.json)")
    try:
        data = json.loads(source.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{source}: invalid JSON: {exc}") from None
    rd = _Fields(source)
    top = rd.mapping(data, "<root>")
    units = rd.mapping(top.get("units", {"length": "m", "angle": "rad"}), "units")
    if units.get("length", "m") != "m" or units.get("angle", "rad") != "rad":
        raise rd.fail("units", "{'length': 'm', 'angle': 'rad'}", dict(units))
    return top, rd


def load_scenario_robot(folder: str | Path, overrides: ArmOverrides | None = None) -> ArmModel:
    """The arm of a scenario folder, with its mount, limits, home and tool; ``overrides`` win."""
    folder = Path(folder).expanduser().resolve()
    top, rd = _read_description(folder)
    if "robot" not in top:
        raise rd.fail("robot", "a robot description (missing)")
    robot = rd.mapping(top["robot"], "robot")
    urdf = rd.file(folder, robot.get("urdf"), "robot.urdf")
    # The URDF's name, never a built-in's (``kr6`` is the package's own model, robots.arm.model).
    values: dict[str, Any] = {
        "name": urdf.stem,
        "package_dirs": [str(folder)],
    }
    if "srdf" in robot:
        values["srdf"] = str(rd.file(folder, robot["srdf"], "robot.srdf"))
    xyz = rd.vector(robot.get("base_translation", [0.0, 0.0, 0.0]), "robot.base_translation", 3)
    rpy = rd.vector(robot.get("base_rpy", [0.0, 0.0, 0.0]), "robot.base_rpy", 3)
    values["base_pose"] = pose_from_xyz_rpy(xyz, rpy)
    for key, scale in (("joint_limits_deg", math.pi / 180.0), ("joint_limits", 1.0)):
        if key in robot:
            rows = robot[key]
            if not isinstance(rows, Sequence) or isinstance(rows, str):
                raise rd.fail(f"robot.{key}", "a list of [lower, upper] pairs", rows)
            pairs = [rd.vector(r, f"robot.{key}[{i}]", 2) for i, r in enumerate(rows)]
            values["lower"] = [p[0] * scale for p in pairs]
            values["upper"] = [p[1] * scale for p in pairs]
    vel = robot.get("velocity_limits", "urdf")
    if vel != "urdf":
        values["velocity_limits"] = rd.vector(vel, "robot.velocity_limits")
    for key in ("acceleration_limits", "jerk_limits", "home"):
        if key in robot:
            values[key] = rd.vector(robot[key], f"robot.{key}")
    if "flange_frame" in robot:
        values["flange_frame"] = str(robot["flange_frame"])
    if "tool" in robot:
        tool = rd.mapping(robot["tool"], "robot.tool")
        mesh = str(rd.file(folder, tool["mesh"], "robot.tool.mesh")) if "mesh" in tool else None
        values["tool"] = ToolSpec(
            tcp_offset=rd.number(tool.get("tcp_offset_along_flange_z", 0.0), "robot.tool.tcp_offset_along_flange_z"),
            radius=rd.number(tool.get("radius", 0.0), "robot.tool.radius"),
            length=rd.number(tool.get("length", 0.0), "robot.tool.length"),
            mesh=mesh,
            mesh_scale=rd.number(tool.get("mesh_scale", 1.0), "robot.tool.mesh_scale", positive=True),
        )
    if overrides is not None:
        for key in ArmOverrides.__dataclass_fields__:
            value = getattr(overrides, key)
            if value is not None:
                values[key] = [*values.get("package_dirs", []), *value] if key == "package_dirs" else value
    try:
        return build_arm(urdf, ArmOverrides(**values))
    except RobotModelError as exc:
        raise RobotModelError(f"{folder}: {exc}") from exc


def _parse_obstacle(rd: _Fields, folder: Path, item: object, path: str, index: int) -> Obstacle:
    spec = rd.mapping(item, path)
    kind = spec.get("type")
    name = str(spec.get("name", f"obstacle{index}"))
    rpy = rd.vector(spec.get("rpy", [0.0, 0.0, 0.0]), f"{path}.rpy", 3)
    if kind == "mesh":
        mesh = rd.file(folder, spec.get("mesh"), f"{path}.mesh")
        scale = rd.number(spec.get("scale", 1.0), f"{path}.scale", positive=True)
        xyz = rd.vector(spec.get("translation", [0.0, 0.0, 0.0]), f"{path}.translation", 3)
        return Obstacle(name, Mesh(str(mesh), (scale, scale, scale)), pose_from_xyz_rpy(xyz, rpy))
    center = rd.vector(spec.get("center"), f"{path}.center", 3)
    pose = pose_from_xyz_rpy(center, rpy)
    if kind == "box":
        h = rd.vector(spec.get("half_extents"), f"{path}.half_extents", 3)
        if min(h) <= 0:
            raise rd.fail(f"{path}.half_extents", "positive numbers", h)
        return Obstacle(name, Box((h[0], h[1], h[2])), pose)
    if kind == "cylinder":
        return Obstacle(
            name,
            Cylinder(
                rd.number(spec.get("radius"), f"{path}.radius", positive=True),
                rd.number(spec.get("half_length"), f"{path}.half_length", positive=True),
            ),
            pose,
        )
    if kind == "sphere":
        return Obstacle(name, Sphere(rd.number(spec.get("radius"), f"{path}.radius", positive=True)), pose)
    raise rd.fail(f"{path}.type", "one of mesh, box, cylinder, sphere", kind)


def _read_points(rd: _Fields, folder: Path, spec: Mapping[str, Any]) -> tuple[FloatArray, FloatArray]:
    csv = rd.file(folder, spec.get("file"), "task_points.file")
    columns = list(spec.get("columns", ["x", "y", "z", "nx", "ny", "nz"]))
    wanted = ["x", "y", "z", "nx", "ny", "nz"]
    if any(c not in columns for c in wanted):
        raise rd.fail("task_points.columns", f"a list containing {wanted}", columns)
    try:
        table = np.loadtxt(csv, delimiter=",", dtype=np.float64, ndmin=2)
    except ValueError as exc:
        raise ScenarioError(f"{csv}: not a numeric CSV: {exc}") from None
    if table.shape[1] != len(columns):
        raise ScenarioError(f"{csv}: expected {len(columns)} columns ({columns}), found {table.shape[1]}")
    if not np.all(np.isfinite(table)):
        raise ScenarioError(f"{csv}: non-finite values")
    idx = [columns.index(c) for c in wanted]
    points = np.ascontiguousarray(table[:, idx[:3]])
    normals = table[:, idx[3:]]
    norms = np.linalg.norm(normals, axis=1)
    if np.any(norms < 1e-9):
        raise ScenarioError(f"{csv}: zero normal in row {int(np.argmin(norms))}")
    return points, np.ascontiguousarray(normals / norms[:, None])


def load_scenario(folder: str | Path, robot: str | None = None, **arm_overrides: Any) -> Scenario:
    """Load a scenario folder (robot, obstacles, task points); see the module doc for the schema.

    ``robot`` replaces the folder's robot by another one (a name or URDF for
    :func:`~robots.arm.loading.load_arm`), mounted at the folder's robot base pose;
    ``arm_overrides`` go to the robot loader.
    """
    folder = Path(folder).expanduser().resolve()
    top, rd = _read_description(folder)
    if robot is None:
        arm = load_scenario_robot(folder, ArmOverrides(**arm_overrides) if arm_overrides else None)
    else:
        # Another robot on the scenario's mount (unless a base pose is given).
        mount = rd.mapping(top.get("robot", {}), "robot")
        xyz = rd.vector(mount.get("base_translation", [0.0, 0.0, 0.0]), "robot.base_translation", 3)
        rpy = rd.vector(mount.get("base_rpy", [0.0, 0.0, 0.0]), "robot.base_rpy", 3)
        arm = load_arm(robot, **{"base_pose": pose_from_xyz_rpy(xyz, rpy), **arm_overrides})
    raw = top.get("obstacles", [])
    if not isinstance(raw, Sequence) or isinstance(raw, str):
        raise rd.fail("obstacles", "a list of obstacles", raw)
    obstacles = tuple(_parse_obstacle(rd, folder, item, f"obstacles[{i}]", i) for i, item in enumerate(raw))
    names = [o.name for o in obstacles]
    if len(set(names)) != len(names):
        raise rd.fail("obstacles", "unique names", names)
    standoff, yaw_step = 0.0, DEFAULT_YAW_STEP
    if "task_points" in top:
        tp = rd.mapping(top["task_points"], "task_points")
        points, normals = _read_points(rd, folder, tp)
        standoff = rd.number(tp.get("standoff", 0.0), "task_points.standoff")
        yaw_step = rd.number(
            tp.get("free_rotation_step_source", DEFAULT_YAW_STEP),
            "task_points.free_rotation_step_source",
            positive=True,
        )
    else:
        points, normals = np.zeros((0, 3)), np.zeros((0, 3))
    _log.info("scenario %s: %s, %d obstacles, %d task points", folder.name, arm.name, len(obstacles), len(points))
    return Scenario(str(top.get("name", folder.name)), folder, arm, obstacles, points, normals, standoff, yaw_step)
