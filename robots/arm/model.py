"""Arm models: a pinocchio kinematic chain with coal collision geometry, limits, tool and base.

:func:`load_arm` builds an :class:`ArmModel` from a built-in name (``ur3``, ``ur5``, ``ur10``,
``panda`` from example-robot-data; ``kr6``, the KUKA KR6 R900 sixx shipped in this package,
:data:`KR6_URDF`) or from any URDF path.  The model exposes the *arm* joints only (a gripper's
finger joints are locked), with the base pose applied, so that :meth:`ArmModel.fk` gives the
tool-centre-point (TCP) pose in the world frame.

Forward kinematics comes in two forms that agree to machine precision: :meth:`ArmModel.fk`
calls pinocchio for one configuration, :meth:`ArmModel.fk_batch` evaluates the same chain
(joint placements and joint axes read from the pinocchio model) vectorised over ``N``
configurations with numpy (Rodrigues' formula per joint).
"""

from __future__ import annotations

import logging
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError, RobotModelError, UnknownNameError

FloatArray = NDArray[np.float64]

__all__ = [
    "BUILTIN_ARMS",
    "KR6_URDF",
    "ArmModel",
    "ArmOverrides",
    "ToolSpec",
    "build_arm",
    "load_arm",
    "rotation_about",
]

_log = logging.getLogger(__name__)

KR6_URDF = Path(__file__).resolve().parent / "data" / "kr6_r900.urdf"
"""The built-in KUKA KR6 R900 sixx: the manufacturer's kinematics, primitive collision geometry."""
KR6_SRDF = KR6_URDF.with_suffix(".srdf")
"""Its self-collision filter (adjacent links and pairs the real arm cannot bring together)."""

BUILTIN_ARMS: tuple[str, ...] = ("ur3", "ur5", "ur10", "panda", "kr6")
"""Names :func:`load_arm` accepts besides a URDF path."""


@dataclass(frozen=True)
class ToolSpec:
    """A tool on the flange: TCP offset and (optional) collision geometry.

    The tool geometry is either a cylinder along the flange z axis from the flange face to
    ``length`` or a mesh given in the flange frame.
    """

    tcp_offset: float = 0.0
    """TCP distance along the flange z axis (m)."""
    radius: float = 0.0
    """Radius of a cylindrical tool (m); 0 for none."""
    length: float = 0.0
    """Length of the cylindrical tool from the flange face (m)."""
    mesh: str | None = None
    """Mesh file of the tool in the flange frame (replaces the cylinder)."""
    mesh_scale: float = 1.0
    """Scale applied to the mesh vertices (0.001 for a mesh in millimetres)."""

    def __post_init__(self) -> None:
        for name in ("tcp_offset", "radius", "length", "mesh_scale"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise InvalidInputError(f"ToolSpec.{name} must be finite, got {value}")
        if self.radius < 0 or self.length < 0 or self.mesh_scale <= 0:
            raise InvalidInputError("ToolSpec radius and length must be >= 0 and mesh_scale > 0")
        if (self.radius > 0) != (self.length > 0):
            raise InvalidInputError("a cylindrical tool needs both radius > 0 and length > 0")


INSPECTION_TOOL = ToolSpec(tcp_offset=0.07, radius=0.02, length=0.07)
"""The ERICA scanning tool (cylinder r 0.02 m, 0.07 m long, TCP at its tip): default on UR arms."""


@dataclass(frozen=True)
class ArmOverrides:
    """Optional replacements for what a URDF or built-in default gives (``None`` keeps it)."""

    name: str | None = None
    """Model name."""
    lower: Sequence[float] | None = None
    """Lower joint limits (rad)."""
    upper: Sequence[float] | None = None
    """Upper joint limits (rad)."""
    velocity_limits: Sequence[float] | None = None
    """Joint speed limits (rad/s)."""
    acceleration_limits: Sequence[float] | None = None
    """Joint acceleration limits (rad/s^2)."""
    jerk_limits: Sequence[float] | None = None
    """Joint jerk limits (rad/s^3), used by the online (Ruckig) generator."""
    home: Sequence[float] | None = None
    """Home configuration (rad)."""
    base_pose: Any = None
    """(4, 4) pose of the robot's root link in the world frame."""
    tool: ToolSpec | None = None
    """Tool on the flange."""
    flange_frame: str | None = None
    """Name of the flange frame in the URDF (``tool0`` for UR and KUKA, ``panda_hand_tcp``)."""
    srdf: str | None = None
    """SRDF file whose ``disable_collisions`` entries filter the self-collision pairs."""
    package_dirs: Sequence[str] | None = None
    """Folders in which mesh paths of the URDF are resolved (default: the URDF's folder)."""


# Defaults for the example-robot-data arms.  UR and Panda publish velocity limits (in the URDF);
# the Panda's acceleration and jerk limits are Franka's datasheet values.  Arms without
# published acceleration limits get 2 x velocity /s and jerk 10 x acceleration /s (documented
# heuristics; override them with real values).
_HALF_PI = math.pi / 2
_UR_HOME = (0.0, -_HALF_PI, _HALF_PI, -_HALF_PI, -_HALF_PI, 0.0)
_BUILTIN_DEFAULTS: dict[str, dict[str, Any]] = {
    "ur3": {"flange_frame": "tool0", "home": _UR_HOME, "tool": INSPECTION_TOOL},
    "ur5": {"flange_frame": "tool0", "home": _UR_HOME, "tool": INSPECTION_TOOL},
    "ur10": {"flange_frame": "tool0", "home": _UR_HOME, "tool": INSPECTION_TOOL},
    "panda": {
        "flange_frame": "panda_hand_tcp",
        "home": (0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398),
        "acceleration_limits": (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
        "jerk_limits": (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),
        "tool": ToolSpec(),
    },
    # The KR6 as the thesis author's public example (the ERICA cell) runs it, so that cells A-D
    # and the ERICA cell drive the same robot: joint limits 5 deg inside the mechanical ones
    # (a1 +-165, a2 -185/+40, a3 -115/+151, a4 +-180, a5 +-115, a6 +-345 deg), the example's
    # acceleration limits (KUKA publishes none), its home and its scanning tool (a cylinder of
    # r 0.02 m, 0.07 m long, TCP at its tip).  Speeds are the datasheet's, from the URDF.
    "kr6": {
        "flange_frame": "tool0",
        "srdf": str(KR6_SRDF),
        "lower": tuple(math.radians(d) for d in (-165.0, -185.0, -115.0, -180.0, -115.0, -345.0)),
        "upper": tuple(math.radians(d) for d in (165.0, 40.0, 151.0, 180.0, 115.0, 345.0)),
        "acceleration_limits": (2.955, 3.03, 5.607, 6.0, 18.75, 3.0),
        "home": (0.0, -math.pi / 3, 2 * math.pi / 3, 0.0, -math.pi / 3, 0.0),
        "tool": INSPECTION_TOOL,
    },
}


def _skew_terms(axis: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The cross-product matrix K of a unit axis and K @ K (Rodrigues' terms)."""
    ax, ay, az = (float(v) for v in axis)
    k = np.array([[0.0, -az, ay], [az, 0.0, -ax], [-ay, ax, 0.0]])
    return k, k @ k


def rotation_about(axis: FloatArray, angles: FloatArray) -> FloatArray:
    """Rotation matrices (N, 3, 3) about the unit ``axis`` (3,) by ``angles`` (N,) (Rodrigues)."""
    k, k2 = _skew_terms(np.asarray(axis, dtype=np.float64))
    return _rodrigues(k, k2, np.asarray(angles, dtype=np.float64))


_EYE3 = np.eye(3)


def _rodrigues(k: FloatArray, k2: FloatArray, angles: FloatArray) -> FloatArray:
    s = np.sin(angles)[:, None, None]
    c = np.cos(angles)[:, None, None]
    return _EYE3 + s * k + (1.0 - c) * k2


def _se3_to_matrix(placement: Any) -> FloatArray:
    return np.asarray(placement.homogeneous, dtype=np.float64).copy()


@dataclass(frozen=True, eq=False)
class ArmModel:
    """A serial arm: kinematics, limits, tool, base pose and collision geometry.

    All arrays are float64; angles in rad.  Build one with :func:`load_arm`.
    """

    name: str
    dof: int
    joint_names: tuple[str, ...]
    lower: FloatArray
    """Lower joint limits (rad), shape (dof,)."""
    upper: FloatArray
    """Upper joint limits (rad), shape (dof,)."""
    velocity_limits: FloatArray
    """Joint speed limits (rad/s), shape (dof,)."""
    acceleration_limits: FloatArray
    """Joint acceleration limits (rad/s^2), shape (dof,)."""
    jerk_limits: FloatArray
    """Joint jerk limits (rad/s^3), shape (dof,)."""
    home: FloatArray
    """Home configuration (rad), shape (dof,)."""
    base_pose: FloatArray
    """(4, 4) pose of the root link in the world."""
    flange_frame: str
    tool: ToolSpec
    tcp_in_last_joint: FloatArray
    """(4, 4) TCP pose in the frame of the last arm joint."""
    joint_placements: FloatArray
    """(dof, 4, 4) placement of each joint in its parent joint's frame (the first one includes the base)."""
    joint_axes: FloatArray
    """(dof, 3) unit rotation axis of each joint in its own frame."""
    pin_model: Any = field(repr=False)
    """pinocchio ``Model`` of the arm joints only, base pose applied."""
    collision_model: Any = field(repr=False)
    """pinocchio ``GeometryModel`` of the robot (links and tool), world frame."""
    geometry_links: tuple[str, ...] = ()
    """Link name of each geometry object of :attr:`collision_model`."""
    self_collision_pairs: tuple[tuple[int, int], ...] = ()
    """Pairs of geometry indices checked for self-collision (SRDF or adjacency filtered)."""
    urdf_path: str = ""
    srdf_path: str | None = None
    _data: Any = field(default=None, repr=False)
    _skew: Any = field(default=None, repr=False)

    # ------------------------------------------------------------------ kinematics
    def check_q(self, q: object) -> FloatArray:
        """``q`` as a float64 (dof,) array; raises :class:`InvalidInputError` on bad shape or NaN."""
        arr = np.asarray(q, dtype=np.float64)
        if arr.shape != (self.dof,):
            raise InvalidInputError(f"{self.name}: expected a configuration of shape ({self.dof},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{self.name}: configuration has non-finite values: {arr}")
        return arr

    def check_batch(self, qs: object) -> FloatArray:
        """``qs`` as a float64 (N, dof) array; a single (dof,) row is promoted."""
        arr = np.asarray(qs, dtype=np.float64)
        if arr.ndim == 1 and arr.shape[0] == self.dof:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != self.dof:
            raise InvalidInputError(f"{self.name}: expected configurations of shape (N, {self.dof}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{self.name}: configurations have non-finite values")
        return arr

    def fk(self, q: object) -> FloatArray:
        """TCP pose (4, 4) in the world frame for configuration ``q`` (dof,) (pinocchio)."""
        import pinocchio as pin

        qq = self.check_q(q)
        data = self._data
        pin.forwardKinematics(self.pin_model, data, qq)
        last = _se3_to_matrix(data.oMi[self.dof])
        return np.asarray(last @ self.tcp_in_last_joint, dtype=np.float64)

    def joint_frames_batch(self, qs: object) -> FloatArray:
        """World poses (N, dof + 1, 4, 4) of every joint frame after its rotation, then the TCP."""
        Q = self.check_batch(qs)
        n = Q.shape[0]
        out = np.empty((n, self.dof + 1, 4, 4))
        acc = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        terms = self._skew
        if terms is None:
            terms = tuple(_skew_terms(axis) for axis in self.joint_axes)
            object.__setattr__(self, "_skew", terms)
        for i in range(self.dof):
            acc = acc @ self.joint_placements[i]
            rot = _rodrigues(terms[i][0], terms[i][1], Q[:, i])
            acc[:, :3, :3] = acc[:, :3, :3] @ rot
            out[:, i] = acc
        out[:, self.dof] = acc @ self.tcp_in_last_joint
        return out

    def fk_batch(self, qs: object) -> FloatArray:
        """TCP poses (N, 4, 4) for configurations ``qs`` (N, dof), vectorised."""
        return np.ascontiguousarray(self.joint_frames_batch(qs)[:, self.dof])

    def jacobian_batch(self, qs: object) -> tuple[FloatArray, FloatArray]:
        """TCP poses (N, 4, 4) and world-frame geometric Jacobians (N, 6, dof), rows (v, omega)."""
        frames = self.joint_frames_batch(qs)
        tcp = frames[:, self.dof]
        axes = np.einsum("nkij,kj->nki", frames[:, : self.dof, :3, :3], self.joint_axes)
        origins = frames[:, : self.dof, :3, 3]
        lever = tcp[:, None, :3, 3] - origins
        jac = np.empty((frames.shape[0], 6, self.dof))
        jac[:, :3, :] = np.cross(axes, lever).transpose(0, 2, 1)
        jac[:, 3:, :] = axes.transpose(0, 2, 1)
        return np.ascontiguousarray(tcp), jac

    def within_limits(self, qs: object, tol: float = 1e-9) -> NDArray[np.bool_]:
        """True for rows of ``qs`` (N, dof) inside [lower - tol, upper + tol]."""
        Q = np.atleast_2d(np.asarray(qs, dtype=np.float64))
        return np.asarray(np.all((self.lower - tol <= Q) & (self.upper + tol >= Q), axis=1))

    def with_limits(self, **overrides: Any) -> ArmModel:
        """A copy with some of lower/upper/velocity/acceleration/jerk limits or home replaced."""
        allowed = {"lower", "upper", "velocity_limits", "acceleration_limits", "jerk_limits", "home", "name"}
        unknown = set(overrides) - allowed
        if unknown:
            raise UnknownNameError("limit override", sorted(unknown)[0], sorted(allowed))
        values: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        for key, value in overrides.items():
            values[key] = value if key == "name" else _vector(value, self.dof, key)
        _check_limits(
            values["lower"],
            values["upper"],
            values["velocity_limits"],
            values["acceleration_limits"],
            values["jerk_limits"],
            values["home"],
            values["name"],
        )
        return ArmModel(**values)


# ---------------------------------------------------------------------- loading


def _vector(value: object, dof: int, what: str) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1).copy()
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{what}: expected {dof} numbers, got {value!r}") from exc
    if arr.shape != (dof,):
        raise InvalidInputError(f"{what}: expected {dof} numbers, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{what}: non-finite value in {arr}")
    return arr


def _check_limits(
    lower: FloatArray,
    upper: FloatArray,
    vel: FloatArray,
    acc: FloatArray,
    jerk: FloatArray,
    home: FloatArray,
    name: str,
) -> None:
    if np.any(upper <= lower):
        raise RobotModelError(f"{name}: joint limits need upper > lower, got lower={lower} upper={upper}")
    for what, arr in (("velocity", vel), ("acceleration", acc), ("jerk", jerk)):
        if np.any(arr <= 0):
            raise RobotModelError(f"{name}: {what} limits must be > 0, got {arr}")
    if np.any(home < lower - 1e-9) or np.any(home > upper + 1e-9):
        raise RobotModelError(f"{name}: home {home} is outside the joint limits [{lower}, {upper}]")


def load_arm(name_or_urdf: str, **overrides: Any) -> ArmModel:
    """Load an arm by built-in name (``ur3``, ``ur5``, ``ur10``, ``panda``, ``kr6``) or URDF path.

    ``overrides`` are the fields of :class:`ArmOverrides` (limits, home, base pose, tool, ...).
    ``kr6`` is the KUKA KR6 R900 sixx of this package (:data:`KR6_URDF`: the manufacturer's
    kinematics, boxes and a cylinder as collision geometry) with the limits, home and tool of the
    thesis's ERICA example, base at the origin; it needs no external data.  The ERICA cell's own
    URDF with its meshes is what ``load_cell("erica")`` or its URDF path loads.
    Raises :class:`UnknownNameError` for an unknown name, :class:`RobotModelError` for a URDF
    that cannot be loaded (missing file or mesh, unsupported joints, bad limits).
    """
    try:
        opts = ArmOverrides(**overrides)
    except TypeError as exc:
        known = [f.name for f in fields(ArmOverrides)]
        bad = next((k for k in overrides if k not in known), str(exc))
        raise UnknownNameError("arm override", bad, known) from None
    key = str(name_or_urdf).strip()
    if key.lower() == "kr6":
        return build_arm(KR6_URDF, _with_defaults(opts, "kr6"))
    if key.lower() in _BUILTIN_DEFAULTS:
        return _load_builtin(key.lower(), opts)
    path = Path(key).expanduser()
    if path.suffix.lower() == ".urdf" or path.is_file():
        return build_arm(path, opts)
    raise UnknownNameError("robot", key, [*BUILTIN_ARMS, "<path to a .urdf>"])


def _load_builtin(name: str, opts: ArmOverrides) -> ArmModel:
    try:
        from example_robot_data.robots_loader import ROBOTS, getModelPath
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise RobotModelError("example-robot-data is not installed") from exc
    # The loader's file layout, without letting it build (and mesh-load) the robot a second time.
    loader = ROBOTS[name]
    relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    model_path = loader.model_path or getModelPath(relative)
    urdf = os.path.join(model_path, relative)
    srdf = (
        os.path.join(model_path, loader.path, loader.srdf_subpath, loader.srdf_filename)
        if loader.srdf_filename
        else None
    )
    merged = _with_defaults(opts, name)
    if merged.srdf is None and srdf is not None:
        merged = replace(merged, srdf=srdf)
    # URDF meshes are "package://example-robot-data/robots/...": the package folder's parent.
    share_dir = Path(urdf).resolve().parents[4]
    merged = replace(merged, package_dirs=[*(merged.package_dirs or []), str(share_dir)])
    return build_arm(Path(urdf), merged)


def _with_defaults(opts: ArmOverrides, name: str) -> ArmOverrides:
    """``opts`` with the built-in defaults of arm ``name`` where it leaves a field unset."""
    merged = {f.name: getattr(opts, f.name) for f in fields(ArmOverrides)}
    for key, value in _BUILTIN_DEFAULTS[name].items():
        if merged[key] is None:
            merged[key] = value
    if merged["name"] is None:
        merged["name"] = name
    return ArmOverrides(**merged)


def _srdf_disabled(srdf: str | None) -> set[frozenset[str]]:
    if srdf is None:
        return set()
    path = Path(srdf)
    if not path.is_file():
        raise RobotModelError(f"SRDF file not found: {srdf}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotModelError(f"{srdf}: not valid XML: {exc}") from exc
    return {frozenset((el.get("link1", ""), el.get("link2", ""))) for el in root.iter("disable_collisions")}


def build_arm(urdf: str | Path, opts: ArmOverrides | None = None) -> ArmModel:
    """Build an :class:`ArmModel` from a URDF file with optional overrides."""
    import coal
    import pinocchio as pin

    opts = opts or ArmOverrides()
    urdf_path = Path(urdf).expanduser().resolve()
    if not urdf_path.is_file():
        raise RobotModelError(f"URDF file not found: {urdf_path}")
    package_dirs = [str(urdf_path.parent), *(opts.package_dirs or [])]
    try:
        full_model, full_geom, _visual = pin.buildModelsFromUrdf(str(urdf_path), package_dirs)
    except Exception as exc:  # pinocchio raises ValueError/RuntimeError with the cause
        raise RobotModelError(f"cannot load {urdf_path}: {exc}") from exc

    flange = opts.flange_frame or "tool0"
    if not full_model.existFrame(flange):
        available = [f.name for f in full_model.frames if f.type == pin.FrameType.BODY]
        raise UnknownNameError("flange frame", flange, available)
    flange_id = full_model.getFrameId(flange)
    last_joint = full_model.frames[flange_id].parentJoint
    chain: list[int] = []
    j = last_joint
    while j != 0:
        chain.append(j)
        j = full_model.parents[j]
    chain.reverse()
    lock = [j for j in range(1, full_model.njoints) if j not in chain]
    if lock:
        q_ref = pin.neutral(full_model)
        model, geom_model = pin.buildReducedModel(full_model, full_geom, lock, q_ref)
    else:
        model, geom_model = full_model, full_geom
    dof = model.nq
    if dof == 0:
        raise RobotModelError(f"{urdf_path}: no actuated joint between the root and '{flange}'")
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        if jm.nq != 1 or jm.nv != 1 or model.parents[jid] != jid - 1:
            raise RobotModelError(
                f"{urdf_path}: joint '{model.names[jid]}' is not a 1-DoF revolute joint of a serial chain "
                f"(continuous and prismatic arm joints are not supported)"
            )
    data0 = model.createData()
    axes = np.empty((dof, 3))
    for jid in range(1, model.njoints):
        s = np.asarray(data0.joints[jid].S, dtype=np.float64).reshape(6, -1)[:, 0]
        if np.linalg.norm(s[:3]) > 1e-12 or abs(np.linalg.norm(s[3:]) - 1.0) > 1e-9:
            raise RobotModelError(f"{urdf_path}: joint '{model.names[jid]}' is not revolute")
        axes[jid - 1] = s[3:]

    # Base pose: move the root joint, the frames and geometry attached to the universe.
    base = np.eye(4) if opts.base_pose is None else np.asarray(opts.base_pose, dtype=np.float64)
    if base.shape != (4, 4) or not np.all(np.isfinite(base)):
        raise InvalidInputError(f"base_pose must be a finite (4, 4) matrix, got shape {base.shape}")
    base_se3 = pin.SE3(base[:3, :3].copy(), base[:3, 3].copy())
    model.jointPlacements[1] = base_se3 * model.jointPlacements[1]
    for frame in model.frames:
        if frame.parentJoint == 0 and frame.name != "universe":
            frame.placement = base_se3 * frame.placement
    for geom in geom_model.geometryObjects:
        if geom.parentJoint == 0:
            geom.placement = base_se3 * geom.placement

    flange_id = model.getFrameId(flange)
    flange_frame = model.frames[flange_id]
    if flange_frame.parentJoint != dof:
        raise RobotModelError(f"{urdf_path}: flange '{flange}' is not on the last arm joint")
    flange_in_joint = _se3_to_matrix(flange_frame.placement)

    tool = opts.tool or ToolSpec()
    tcp = np.eye(4)
    tcp[2, 3] = tool.tcp_offset
    tcp_in_last = flange_in_joint @ tcp

    def link_of(geom: Any) -> str:
        return str(model.frames[geom.parentFrame].name)

    links = [link_of(g) for g in geom_model.geometryObjects]
    flange_link = (
        str(model.frames[flange_frame.parentFrame].name) if flange_frame.parentFrame < len(model.frames) else flange
    )
    # The link that owns the flange frame: the body frame on the last joint.
    body_links = [f.name for f in model.frames if f.parentJoint == dof and f.type == pin.FrameType.BODY]
    tool_link = flange_link if flange_link in links else (body_links[0] if body_links else flange)
    tool_geometry: Any = None
    tool_local = np.eye(4)
    if tool.mesh is not None:
        from robots.world import Mesh, Obstacle, obstacle_to_coal

        mesh_file = Path(tool.mesh)
        if not mesh_file.is_file():
            raise RobotModelError(f"tool mesh not found: {mesh_file}")
        tool_geometry, _ = obstacle_to_coal(Obstacle("tool", Mesh(str(mesh_file), (tool.mesh_scale,) * 3)))
    elif tool.radius > 0:
        tool_geometry = coal.Cylinder(tool.radius, tool.length)
        tool_local[2, 3] = tool.length / 2
    if tool_geometry is not None:
        placement = flange_in_joint @ tool_local
        obj = pin.GeometryObject(
            "tool",
            dof,
            flange_frame.parentFrame,
            pin.SE3(placement[:3, :3].copy(), placement[:3, 3].copy()),
            tool_geometry,
        )
        geom_model.addGeometryObject(obj)
        links.append(tool_link)

    # Self-collision pairs: all pairs on different joints, minus the SRDF's disabled pairs or,
    # without an SRDF, minus pairs on the same or adjacent joints (and the tool's link rules).
    disabled = _srdf_disabled(opts.srdf)
    geoms = list(geom_model.geometryObjects)
    pairs: list[tuple[int, int]] = []
    for a in range(len(geoms)):
        for b in range(a + 1, len(geoms)):
            ja, jb = geoms[a].parentJoint, geoms[b].parentJoint
            if ja == jb:
                continue
            la, lb = links[a], links[b]
            if disabled:
                if frozenset((la, lb)) in disabled:
                    continue
                if (geoms[a].name == "tool" or geoms[b].name == "tool") and abs(ja - jb) <= 1:
                    continue
            elif abs(ja - jb) <= 1:
                continue
            pairs.append((a, b))

    name = opts.name or urdf_path.stem
    joint_names = tuple(model.names[j] for j in range(1, model.njoints))
    lower = np.asarray(model.lowerPositionLimit, dtype=np.float64).copy()
    upper = np.asarray(model.upperPositionLimit, dtype=np.float64).copy()
    vel = np.asarray(model.velocityLimit, dtype=np.float64).copy()
    if opts.lower is not None:
        lower = _vector(opts.lower, dof, "lower")
    if opts.upper is not None:
        upper = _vector(opts.upper, dof, "upper")
    if opts.velocity_limits is not None:
        vel = _vector(opts.velocity_limits, dof, "velocity_limits")
    if np.any(vel <= 0):
        raise RobotModelError(f"{name}: the URDF gives no velocity limit for some joints; pass velocity_limits")
    acc = (
        _vector(opts.acceleration_limits, dof, "acceleration_limits")
        if opts.acceleration_limits is not None
        else 2.0 * vel
    )
    jerk = _vector(opts.jerk_limits, dof, "jerk_limits") if opts.jerk_limits is not None else 10.0 * acc
    home = _vector(opts.home, dof, "home") if opts.home is not None else np.clip(np.zeros(dof), lower, upper)
    _check_limits(lower, upper, vel, acc, jerk, home, name)
    model.lowerPositionLimit = lower
    model.upperPositionLimit = upper

    placements = np.stack([_se3_to_matrix(model.jointPlacements[j]) for j in range(1, model.njoints)])
    arm = ArmModel(
        name=name,
        dof=dof,
        joint_names=joint_names,
        lower=lower,
        upper=upper,
        velocity_limits=vel,
        acceleration_limits=acc,
        jerk_limits=jerk,
        home=home,
        base_pose=base.copy(),
        flange_frame=flange,
        tool=tool,
        tcp_in_last_joint=tcp_in_last,
        joint_placements=placements,
        joint_axes=axes,
        pin_model=model,
        collision_model=geom_model,
        geometry_links=tuple(links),
        self_collision_pairs=tuple(pairs),
        urdf_path=str(urdf_path),
        srdf_path=opts.srdf,
        _data=model.createData(),
    )
    _log.debug("loaded arm %s: dof %d, %d geometries, %d self pairs", name, dof, len(geoms), len(pairs))
    return arm
