"""Closed-form IK of ortho-parallel arms with a spherical wrist (KUKA KR6 R900, ABB, Fanuc...).

The solver is ``py-opw-kinematics`` (Rust core of rs-opw-kinematics), which implements
Brandstötter, Angerer and Hofbaur, "An analytical solution of the inverse kinematics problem
of industrial serial manipulators with an ortho-parallel basis and a spherical wrist" (2014).
Its ``reach`` call returns all eight branches of many poses in one call.

Its seven geometric parameters, joint offsets and axis flips are *derived from the URDF*
(:func:`derive_opw_parameters`), never typed in.  The OPW convention (paper, Fig. 2): at zero
angles the arm stands straight up; joint 1 turns about base z, joints 2 and 3 about the arm
plane's y axis ``y'``; the shoulder (axis 2) sits at ``(a1, c1)``, link 2 has length ``c2``,
the wrist centre is ``a2`` (along x) and ``c3`` (along z) from the elbow, the flange ``c4``
beyond the wrist centre, ``b`` is the lateral offset along ``y'``.  The library maps a joint
value ``q`` to the model angle ``theta = sign * q - offset`` (checked against its FK).

From the URDF at ``q = 0`` (root-link frame) we read each joint's axis line and measure:
``theta1_0`` from the direction of axis 2, ``c1`` and ``a1`` from a point of axis 2, ``c2`` and
``theta2_0`` from the common normal of axes 2 and 3, the wrist centre ``w`` as the
intersection of axes 4 and 5, ``a2``, ``c3`` and ``theta2_0 + theta3_0`` from the elbow-to-wrist
vector and the direction of axis 4, ``theta4_0`` and ``theta5_0`` from axes 5 and 6 in the
forearm frame, ``c4`` from the TCP projected on axis 6.  The remaining constant transform from
the model flange to the TCP is measured at ``q = 0`` and the whole model is verified against
pinocchio's FK at random configurations; a URDF that does not verify is not an OPW arm.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.model import ArmModel

FloatArray = NDArray[np.float64]

__all__ = ["OpwParameters", "OpwSolver", "derive_opw_parameters"]

_log = logging.getLogger(__name__)

_EPS = 1e-7
VERIFY_TOLERANCE = 1e-8
"""Largest FK disagreement (m, and rotation-matrix entries) accepted when deriving parameters."""


@dataclass(frozen=True)
class OpwParameters:
    """OPW geometry (m), offsets (rad) and axis flips of one arm, plus its frame corrections."""

    a1: float
    a2: float
    b: float
    c1: float
    c2: float
    c3: float
    c4: float
    offsets: tuple[float, float, float, float, float, float]
    flip_axes: tuple[bool, bool, bool, bool, bool, bool]
    base: FloatArray
    """(4, 4) OPW base frame in the world (the arm's root link pose)."""
    tcp_correction: FloatArray
    """(4, 4) TCP in the OPW flange frame."""


def _unit(v: FloatArray) -> FloatArray:
    return np.asarray(v / np.linalg.norm(v), dtype=np.float64)


def _closest_point_of_lines(p: FloatArray, u: FloatArray, q: FloatArray, v: FloatArray) -> tuple[FloatArray, float]:
    """Midpoint of the closest points of lines (p, u) and (q, v), and their distance."""
    w0 = p - q
    a, b, c = u @ u, u @ v, v @ v
    d, e = u @ w0, v @ w0
    den = a * c - b * b
    if abs(den) < 1e-12:
        return p, float(np.linalg.norm(np.cross(w0, u)))
    s = (b * e - c * d) / den
    t = (a * e - b * d) / den
    p1, p2 = p + s * u, q + t * v
    return (p1 + p2) / 2, float(np.linalg.norm(p1 - p2))


def _make_robot(params: dict[str, Any]) -> Any:
    from py_opw_kinematics._internal import KinematicModel, Robot

    km = KinematicModel(
        a1=params["a1"],
        a2=params["a2"],
        b=params["b"],
        c1=params["c1"],
        c2=params["c2"],
        c3=params["c3"],
        c4=params["c4"],
        offsets=params["offsets"],
        flip_axes=params["flip_axes"],
    )
    return Robot(km, degrees=False)


def _candidate(model: ArmModel, s2: int, s4: int, s5: int, s6: int) -> dict[str, Any] | None:
    """OPW parameters for one choice of the sign ambiguities, or None if the geometry is not OPW."""
    frames = model.joint_frames_batch(np.zeros((1, model.dof)))[0]
    inv_base = np.linalg.inv(model.base_pose)
    local = inv_base @ frames[: model.dof]
    tcp0 = inv_base @ frames[model.dof]
    u = np.einsum("kij,kj->ki", local[:, :3, :3], model.joint_axes)
    p = local[:, :3, 3]
    ez = np.array([0.0, 0.0, 1.0])
    if abs(abs(u[0] @ ez) - 1) > _EPS or np.linalg.norm(p[0][:2]) > _EPS:
        return None  # axis 1 must be the root link's z axis
    s1 = 1 if u[0] @ ez > 0 else -1
    if abs(u[1] @ ez) > _EPS:
        return None
    y_arm = _unit(s2 * u[1] - (s2 * u[1] @ ez) * ez)
    x_arm = np.cross(y_arm, ez)
    theta1 = math.atan2(x_arm[1], x_arm[0])
    c1 = float(p[1][2])
    a1 = float(p[1] @ x_arm)
    if abs(abs(u[2] @ y_arm) - 1) > _EPS:
        return None  # axis 3 parallel to axis 2
    s3 = 1 if u[2] @ y_arm > 0 else -1
    v23 = p[2] - p[1]
    v23 = v23 - (v23 @ y_arm) * y_arm
    c2 = float(np.linalg.norm(v23))
    theta2 = math.atan2(v23 @ x_arm, v23 @ ez)
    w, gap = _closest_point_of_lines(p[3], u[3], p[4], u[4])
    if gap > _EPS:
        return None  # axes 4 and 5 must intersect (spherical wrist)
    if np.linalg.norm(np.cross(w - p[5], u[5])) > _EPS:
        return None  # axis 6 through the wrist centre
    if abs(u[3] @ y_arm) > _EPS:
        return None
    z4 = s4 * u[3]
    phi = math.atan2(z4 @ x_arm, z4 @ ez)
    v3w = w - p[2]
    v3w = v3w - (v3w @ y_arm) * y_arm
    c3 = float(v3w @ z4)
    x4 = math.cos(phi) * x_arm - math.sin(phi) * ez
    a2 = float(v3w @ x4)
    b = float(w @ y_arm)
    theta3 = phi - theta2
    r0c = np.column_stack([np.cross(y_arm, z4), y_arm, z4])
    a5 = r0c.T @ (s5 * u[4])
    if abs(a5[2]) > _EPS:
        return None
    theta4 = math.atan2(-a5[0], a5[1])
    c4_, s4_ = math.cos(theta4), math.sin(theta4)
    rz4 = np.array([[c4_, -s4_, 0.0], [s4_, c4_, 0.0], [0.0, 0.0, 1.0]])
    v6 = rz4.T @ (r0c.T @ (s6 * u[5]))
    if abs(v6[1]) > _EPS:
        return None
    theta5 = math.atan2(v6[0], v6[2])
    c4 = float((tcp0[:3, 3] - w) @ (s6 * u[5]))
    signs = (s1, s2, s3, s4, s5, s6)
    zero = (theta1, theta2, theta3, theta4, theta5, 0.0)
    return {
        "a1": a1,
        "a2": a2,
        "b": b,
        "c1": c1,
        "c2": c2,
        "c3": c3,
        "c4": c4,
        "offsets": tuple(-t for t in zero),
        "flip_axes": tuple(s < 0 for s in signs),
    }


def derive_opw_parameters(model: ArmModel, seed: int = 0) -> OpwParameters | None:
    """OPW parameters of ``model`` derived from its URDF geometry, or None when it is not an OPW arm.

    Sign ambiguities (direction of each axis against the model's) are tried in canonical order
    (``a1 >= 0``, ``c3 > 0``, ``c4 >= 0`` first); the first candidate whose FK reproduces
    pinocchio's on 32 random configurations within :data:`VERIFY_TOLERANCE` wins.
    """
    if model.dof != 6:
        return None
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-math.pi, math.pi, (32, 6))
    target = model.fk_batch(Q)
    inv_base = np.linalg.inv(model.base_pose)
    tcp0 = inv_base @ model.fk_batch(np.zeros((1, 6)))[0]
    candidates: list[tuple[float, dict[str, Any]]] = []
    for s2, s4, s5, s6 in itertools.product((1, -1), repeat=4):
        cand = _candidate(model, s2, s4, s5, s6)
        if cand is None:
            continue
        penalty = (cand["a1"] < -_EPS) + (cand["c3"] < -_EPS) + (cand["c4"] < -_EPS)
        candidates.append((penalty + 0.01 * abs(cand["offsets"][3]), cand))
    candidates.sort(key=lambda item: item[0])
    for _, cand in candidates:
        robot = _make_robot(cand)
        flange0 = robot.batch_forward(np.zeros((1, 6))).reshape(4, 4)
        correction = np.linalg.inv(flange0) @ tcp0
        got = model.base_pose @ robot.batch_forward(Q).reshape(-1, 4, 4) @ correction
        err = float(np.abs(got - target).max())
        if err < VERIFY_TOLERANCE:
            _log.debug("%s: OPW parameters %s (FK error %.2e)", model.name, cand, err)
            return OpwParameters(base=model.base_pose.copy(), tcp_correction=correction, **cand)
    return None


class OpwSolver:
    """All eight OPW branches of many poses in one vectorised call."""

    branches = 8
    complete = True
    method = "opw"

    def __init__(self, params: OpwParameters) -> None:
        self.params = params
        self._robot = _make_robot(
            {k: getattr(params, k) for k in ("a1", "a2", "b", "c1", "c2", "c3", "c4", "offsets", "flip_axes")}
        )
        self._inv_base = np.linalg.inv(params.base)
        self._inv_tcp = np.linalg.inv(params.tcp_correction)

    def solve_one(self, pose: FloatArray) -> FloatArray:
        """Raw branches (8, 6) of one world TCP pose (4, 4): :meth:`solve` without the (P, 4, 4) broadcasts."""
        local = (self._inv_base @ pose @ self._inv_tcp).reshape(1, 16)
        joints = self._robot.reach(local, None, None, 1)[0]
        return np.asarray(joints, dtype=np.float64).reshape(8, 6)

    def solve(self, poses: FloatArray) -> FloatArray:
        """Raw branches (P, 8, 6) for world TCP poses (P, 4, 4); NaN rows where a branch does not exist."""
        local = self._inv_base @ poses @ self._inv_tcp
        flat = np.ascontiguousarray(local.reshape(-1, 16))
        joints, _margin, _ext, _sigma, _wrist = self._robot.reach(flat, None, None, 1)
        return np.asarray(joints, dtype=np.float64).reshape(-1, 8, 6)
