"""Arm models: a pinocchio kinematic chain with coal collision geometry, limits, tool and base.

An :class:`ArmModel` (built by :func:`robots.arm.loading.load_arm` from a built-in name or any
URDF) exposes the *arm* joints only (a gripper's finger joints are locked), with the base pose
applied, so that :meth:`ArmModel.fk` gives the tool-centre-point (TCP) pose in the world frame.

Forward kinematics comes in two forms that agree to machine precision: :meth:`ArmModel.fk`
calls pinocchio for one configuration, :meth:`ArmModel.fk_batch` evaluates the same chain
(joint placements and joint axes read from the pinocchio model) vectorised over ``N``
configurations with numpy (Rodrigues' formula per joint).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError, RobotModelError, UnknownNameError

FloatArray = NDArray[np.float64]

__all__ = ["ArmModel", "ToolSpec", "check_joint_limits", "joint_vector", "rotation_about", "se3_to_matrix"]

_log = logging.getLogger(__name__)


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


def se3_to_matrix(placement: Any) -> FloatArray:
    return np.asarray(placement.homogeneous, dtype=np.float64).copy()


@dataclass(frozen=True, eq=False)
class ArmModel:
    """A serial arm: kinematics, limits, tool, base pose and collision geometry.

    All arrays are float64; angles in rad.  Build one with :func:`robots.arm.loading.load_arm`.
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
        last = se3_to_matrix(data.oMi[self.dof])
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
            values[key] = value if key == "name" else joint_vector(value, self.dof, key)
        check_joint_limits(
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


def joint_vector(value: object, dof: int, what: str) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1).copy()
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{what}: expected {dof} numbers, got {value!r}") from exc
    if arr.shape != (dof,):
        raise InvalidInputError(f"{what}: expected {dof} numbers, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{what}: non-finite value in {arr}")
    return arr


def check_joint_limits(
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


_MOVED_TO_LOADING = frozenset(
    {"load_arm", "build_arm", "ArmOverrides", "KR6_URDF", "KR6_SRDF", "BUILTIN_ARMS", "INSPECTION_TOOL"}
)


def __getattr__(name: str) -> Any:
    """Loading moved to :mod:`robots.arm.loading` (session 8); the old import path keeps working,
    with a DeprecationWarning (imported lazily: loading imports this module)."""
    if name in _MOVED_TO_LOADING:
        import warnings

        from robots.arm import loading

        warnings.warn(f"robots.arm.model.{name} moved to robots.arm.loading.{name}", DeprecationWarning, stacklevel=2)
        return getattr(loading, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
