"""Closed-form IK of the Universal Robots family (UR3/UR5/UR10 geometry): up to 8 solutions.

Derivation followed: K. P. Hawkins, "Analytic inverse kinematics for the Universal Robots
UR-5/UR-10 arms", Georgia Tech technical report, 2013 (hdl.handle.net/1853/50782).  The arm is
described by standard Denavit-Hartenberg parameters with the UR twist pattern
``alpha = (pi/2, 0, 0, pi/2, -pi/2, 0)``, ``a = (0, a2, a3, 0, 0, 0)``,
``d = (d1, 0, 0, d4, d5, d6)`` (signed lengths), ``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.

With ``T06`` the flange pose in the DH base frame (Hawkins sec. 2):

1. ``theta1``: the wrist-2 origin ``p05 = T06 (0, 0, -d6)`` has coordinate ``d4`` along
   ``z1 = (sin th1, -cos th1, 0)``, so ``p05x sin th1 - p05y cos th1 = d4`` and
   ``th1 = atan2(p05y, p05x) + asin(d4 / r)`` or ``+ pi - asin(d4 / r)``, ``r = |p05_xy|``
   (Hawkins' ``atan2 + pi/2 +- acos(d4 / r)``).
2. ``theta5``: the flange origin has coordinate ``d4 + d6 cos th5`` along ``z1``:
   ``cos th5 = (p06x sin th1 - p06y cos th1 - d4) / d6``, two signs.
3. ``theta6``: ``z1`` seen in the flange frame is ``(s5 c6, -s5 s6, c5)``:
   ``th6 = atan2(-w_y / s5, w_x / s5)`` with ``w = R06^T z1``.  At the wrist singularity
   (``|s5| < 1e-7``) ``th6`` is free (a continuum of solutions): we return the representatives
   with ``th6 = 0``; where that representative is out of reach (wrist singular *and* elbow
   stretched, a measure-zero set) no solution is returned for that branch.
4. ``theta2, theta3, theta4``: ``T14 = A1^-1 T06 (A5 A6)^-1`` is a planar 2R chain with offset
   ``d4``: ``cos th3 = (|p14_xy|^2 - a2^2 - a3^2) / (2 a2 a3)`` (two signs),
   ``th2 = atan2(p14y, p14x) - atan2(a3 sin th3, a2 + a3 cos th3)``, and
   ``th2 + th3 + th4 = atan2(R14[1, 0], R14[0, 0])``.

The DH parameters, the joint offsets ``theta_i = sign_i q_i + offset_i``, the DH base frame and
the flange-to-TCP correction are measured from the URDF at ``q = 0`` by
:func:`derive_ur_parameters` (axis lines, their common normals and intersections), and the
result is verified against pinocchio's FK at random configurations.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robots.arm.model import ArmModel

FloatArray = NDArray[np.float64]

__all__ = ["UrParameters", "UrSolver", "derive_ur_parameters", "dh_forward"]

_log = logging.getLogger(__name__)

_EPS = 1e-7
VERIFY_TOLERANCE = 1e-8
_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
_SCALAR_BAND = 1e-6
"""Half-width of the band around +-1 of the asin/acos arguments in which :meth:`UrSolver.solve_one`
defers to the vectorised :meth:`UrSolver.solve` (outside it the two agree to ~1e-12 rad)."""


@dataclass(frozen=True)
class UrParameters:
    """Signed DH lengths (m), joint signs and offsets (rad), base and TCP corrections."""

    d1: float
    a2: float
    a3: float
    d4: float
    d5: float
    d6: float
    signs: tuple[float, float, float, float, float, float]
    offsets: tuple[float, float, float, float, float, float]
    base: FloatArray
    """(4, 4) DH base frame in the world."""
    tcp_correction: FloatArray
    """(4, 4) TCP in the DH flange frame."""


def dh_forward(p: UrParameters, theta: FloatArray) -> FloatArray:
    """DH flange poses (N, 4, 4) in the DH base frame for DH angles ``theta`` (N, 6)."""
    n = theta.shape[0]
    a = (0.0, p.a2, p.a3, 0.0, 0.0, 0.0)
    d = (p.d1, 0.0, 0.0, p.d4, p.d5, p.d6)
    out = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
    for i in range(6):
        ct, st = np.cos(theta[:, i]), np.sin(theta[:, i])
        ca, sa = math.cos(_ALPHA[i]), math.sin(_ALPHA[i])
        A = np.zeros((n, 4, 4))
        A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca, st * sa, a[i] * ct
        A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca, -ct * sa, a[i] * st
        A[:, 2, 1], A[:, 2, 2], A[:, 2, 3] = sa, ca, d[i]
        A[:, 3, 3] = 1.0
        out = out @ A
    return out


def _angle_about(v_from: FloatArray, v_to: FloatArray, axis: FloatArray) -> float:
    return math.atan2(float(np.cross(v_from, v_to) @ axis), float(v_from @ v_to))


def _unit(v: FloatArray) -> FloatArray:
    return np.asarray(v / np.linalg.norm(v), dtype=np.float64)


def _line_intersection(p: FloatArray, u: FloatArray, q: FloatArray, v: FloatArray) -> FloatArray | None:
    w0 = p - q
    a, b, c = u @ u, u @ v, v @ v
    d, e = u @ w0, v @ w0
    den = a * c - b * b
    if abs(den) < 1e-12:
        return None
    s = (b * e - c * d) / den
    t = (a * e - b * d) / den
    p1, p2 = p + s * u, q + t * v
    if np.linalg.norm(p1 - p2) > _EPS:
        return None
    return np.asarray((p1 + p2) / 2, dtype=np.float64)


def _measure(model: ArmModel) -> UrParameters | None:
    """DH frames of the UR pattern fitted to the URDF's axis lines at q = 0 (world frame)."""
    frames = model.joint_frames_batch(np.zeros((1, model.dof)))[0]
    u = np.einsum("kij,kj->ki", frames[:6, :3, :3], model.joint_axes)
    p = frames[:6, :3, 3]
    tcp0 = frames[6]
    signs = [1.0] * 6
    z0 = u[0]
    z1 = u[1]
    if abs(z0 @ z1) > _EPS:
        return None
    for k in (2, 3):  # axes 3 and 4 parallel to axis 2 (alpha2 = alpha3 = 0)
        if abs(abs(u[k] @ z1) - 1) > _EPS:
            return None
        signs[k] = 1.0 if u[k] @ z1 > 0 else -1.0
    z4, z5 = u[4], u[5]
    if abs(z4 @ z1) > _EPS or abs(z5 @ z4) > _EPS:
        return None
    o1 = _line_intersection(p[0], z0, p[1], z1)  # a1 = 0: axes 1 and 2 intersect
    if o1 is None:
        return None
    # DH base: z0 on axis 1, origin at the foot of the world origin... of the root link origin.
    root = model.base_pose[:3, 3]
    o0 = p[0] + ((root - p[0]) @ z0) * z0
    d1 = float((o1 - o0) @ z0)
    x1 = _unit(np.cross(z0, z1))
    x0 = x1  # theta1 offset 0 by choice of the base x axis
    # Plane through o1 normal to z1 holds the origins of frames 1-3 (d2 = d3 = 0).
    a3pt = p[2] + ((o1 - p[2]) @ z1) * z1
    a4pt = p[3] + ((o1 - p[3]) @ z1) * z1
    v2, v3 = a3pt - o1, a4pt - a3pt
    if np.linalg.norm(v2) < _EPS or np.linalg.norm(v3) < _EPS:
        return None
    a2, a3 = float(np.linalg.norm(v2)), float(np.linalg.norm(v3))
    x2, x3 = _unit(v2), _unit(v3)
    i45 = _line_intersection(p[3], z1, p[4], z4)  # a4 = 0
    i56 = _line_intersection(p[4], z4, p[5], z5)  # a5 = 0
    if i45 is None or i56 is None:
        return None
    d4 = float((i45 - o1) @ z1)
    x4 = _unit(np.cross(z1, z4))
    d5 = float((i56 - i45) @ z4)
    x5 = _unit(np.cross(z5, z4))
    d6 = float((tcp0[:3, 3] - i56) @ z5)
    offsets = (
        0.0,
        _angle_about(x1, x2, z1),
        _angle_about(x2, x3, z1),
        _angle_about(x3, x4, z1),
        _angle_about(x4, x5, z4),
        0.0,
    )
    base = np.eye(4)
    base[:3, 0], base[:3, 1], base[:3, 2], base[:3, 3] = x0, np.cross(z0, x0), z0, o0
    params = UrParameters(d1, a2, a3, d4, d5, d6, tuple(signs), offsets, base, np.eye(4))  # type: ignore[arg-type]
    flange0 = base @ dh_forward(params, np.asarray([offsets]))[0]
    return UrParameters(
        d1,
        a2,
        a3,
        d4,
        d5,
        d6,
        tuple(signs),  # type: ignore[arg-type]
        offsets,
        base,
        np.linalg.inv(flange0) @ tcp0,
    )


def derive_ur_parameters(model: ArmModel, seed: int = 0) -> UrParameters | None:
    """UR-pattern DH parameters of ``model`` from its URDF, or None when it is not a UR-type arm."""
    if model.dof != 6:
        return None
    params = _measure(model)
    if params is None:
        return None
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-math.pi, math.pi, (32, 6))
    theta = Q * np.asarray(params.signs) + np.asarray(params.offsets)
    got = params.base @ dh_forward(params, theta) @ params.tcp_correction
    err = float(np.abs(got - model.fk_batch(Q)).max())
    if err > VERIFY_TOLERANCE:
        _log.debug("%s: UR-pattern fit does not verify (FK error %.2e)", model.name, err)
        return None
    return params


class UrSolver:
    """Hawkins' closed form, vectorised over poses: (P, 4, 4) -> (P, 8, 6) joint values."""

    branches = 8
    complete = True
    method = "ur"

    def __init__(self, params: UrParameters) -> None:
        self.p = params
        self._inv_base = np.linalg.inv(params.base)
        self._inv_tcp = np.linalg.inv(params.tcp_correction)
        self._signs = np.asarray(params.signs)
        self._offsets = np.asarray(params.offsets)

    def solve_one(self, pose: FloatArray) -> FloatArray:
        """Raw branches (8, 6) of one world TCP pose (4, 4): :meth:`solve` for ``P = 1``.

        The same closed form and branch layout in scalar ``math``: at one pose numpy's per-call
        overhead (~1 us) would dominate the ~100 operations involved.  Step 4 is written out:
        ``T14 = A1^-1 T04`` where ``T04 = T06 A6^-1 A5^-1`` has origin
        ``p05 + d5 (s6 x06 + c6 y06)`` and x axis ``c5 (c6 x06 - s6 y06) - s5 z06`` (columns of
        ``R06``), and frame 1 has axes ``x1 = (c1, s1, 0)``, ``y1 = (0, 0, 1)`` and origin
        ``(0, 0, d1)``.  Agrees with :meth:`solve` to rounding (tested on random poses).

        Near a singularity (an ``asin``/``acos`` argument within :data:`_SCALAR_BAND` of +-1:
        wrist singular, elbow stretched, shoulder at the ``d4`` cylinder) the closed form
        turns rounding into ~1e-8 rad and the branch tests become knife-edge, so such a pose
        goes through :meth:`solve`: the single-pose results there are exactly the batch's.
        """
        p = self.p
        T = self._inv_base @ pose @ self._inv_tcp  # DH flange pose T06
        (r00, r01, r02, px), (r10, r11, r12, py), (r20, r21, r22, pz), _ = T.tolist()
        theta = np.full((8, 6), np.nan)
        # Step 1, theta1: p05 . z1 = d4.
        x5, y5, z5 = px - p.d6 * r02, py - p.d6 * r12, pz - p.d6 * r22
        r = math.hypot(x5, y5)
        ratio = p.d4 / r if r > 0.0 else math.inf
        if abs(abs(ratio) - 1.0) < _SCALAR_BAND:
            return self.solve(pose[None])[0]
        if not abs(ratio) <= 1.0 + 1e-8:
            return theta
        asin_r = math.asin(min(1.0, max(-1.0, ratio)))
        psi = math.atan2(y5, x5)
        a2, a3, d1, d4, d5, d6 = p.a2, p.a3, p.d1, p.d4, p.d5, p.d6
        for i1, th1 in enumerate((psi + asin_r, psi + math.pi - asin_r)):
            s1, c1 = math.sin(th1), math.cos(th1)
            # Step 2, theta5: p06 . z1 = d4 + d6 cos(theta5).
            cos5 = (px * s1 - py * c1 - d4) / d6
            if abs(abs(cos5) - 1.0) < _SCALAR_BAND:
                return self.solve(pose[None])[0]
            if not abs(cos5) <= 1.0 + 1e-8:
                continue
            acos5 = math.acos(min(1.0, max(-1.0, cos5)))
            # Step 3, theta6 from w = R06^T z1 = (s5 c6, -s5 s6, c5).
            wx, wy = r00 * s1 - r10 * c1, r01 * s1 - r11 * c1
            for i5, th5 in enumerate((acos5, -acos5)):
                s5, c5 = math.sin(th5), math.cos(th5)
                th6 = 0.0 if abs(s5) < 1e-7 else math.atan2(-wy / s5, wx / s5)
                s6, c6 = math.sin(th6), math.cos(th6)
                # Step 4: the planar 2R chain T14 (origin x, y and x axis angle phi).
                ox = x5 + d5 * (s6 * r00 + c6 * r01)
                oy = y5 + d5 * (s6 * r10 + c6 * r11)
                oz = z5 + d5 * (s6 * r20 + c6 * r21)
                ax = c5 * (c6 * r00 - s6 * r01) - s5 * r02
                ay = c5 * (c6 * r10 - s6 * r11) - s5 * r12
                az = c5 * (c6 * r20 - s6 * r21) - s5 * r22
                x, y = c1 * ox + s1 * oy, oz - d1
                cos3 = (x * x + y * y - a2 * a2 - a3 * a3) / (2 * a2 * a3)
                if abs(abs(cos3) - 1.0) < _SCALAR_BAND:
                    return self.solve(pose[None])[0]
                if not abs(cos3) <= 1.0 + 1e-8:
                    continue
                acos3 = math.acos(min(1.0, max(-1.0, cos3)))
                phi = math.atan2(az, c1 * ax + s1 * ay)
                psi2 = math.atan2(y, x)
                for i3, th3 in enumerate((acos3, -acos3)):
                    th2 = psi2 - math.atan2(a3 * math.sin(th3), a2 + a3 * math.cos(th3))
                    theta[4 * i1 + 2 * i5 + i3] = (th1, th2, th3, phi - th2 - th3, th5, th6)
        # Joint values as in solve: q = (theta - offset) * sign, wrapped to [-pi, pi).
        q = (theta - self._offsets) * self._signs
        return np.mod(q + math.pi, 2 * math.pi) - math.pi

    def solve(self, poses: FloatArray) -> FloatArray:
        """Raw branches (P, 8, 6) for world TCP poses; NaN rows where a branch does not exist.

        Branch index ``4 * i1 + 2 * i5 + i3`` with ``i1`` the shoulder, ``i5`` the wrist and
        ``i3`` the elbow choice.  All branches of all poses are computed in one broadcast pass.
        """
        p = self.p
        T = self._inv_base @ poses @ self._inv_tcp  # DH flange poses T06, (P, 4, 4)
        P = T.shape[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            # Step 1, theta1 (P, 2): p05 . z1 = d4.
            p05 = T[:, :3, 3] - p.d6 * T[:, :3, 2]
            r = np.hypot(p05[:, 0], p05[:, 1])
            ratio = p.d4 / r
            ok1 = np.abs(ratio) <= 1.0 + 1e-8
            asin_r = np.arcsin(np.clip(ratio, -1.0, 1.0))
            psi = np.arctan2(p05[:, 1], p05[:, 0])
            th1 = np.stack([psi + asin_r, psi + math.pi - asin_r], axis=1)
            s1, c1 = np.sin(th1), np.cos(th1)
            # Step 2, theta5 (P, 2, 2): p06 . z1 = d4 + d6 cos(theta5).
            cos5 = (T[:, 0, 3, None] * s1 - T[:, 1, 3, None] * c1 - p.d4) / p.d6
            ok5 = ok1[:, None] & (np.abs(cos5) <= 1.0 + 1e-8)
            acos5 = np.arccos(np.clip(cos5, -1.0, 1.0))
            th5 = np.stack([acos5, -acos5], axis=2)
            # Step 3, theta6 (P, 2, 2) from z1 in the flange frame: (s5 c6, -s5 s6, c5).
            z1 = np.stack([s1, -c1, np.zeros_like(s1)], axis=2)  # (P, 2, 3)
            w = np.einsum("pji,pkj->pki", T[:, :3, :3], z1)  # R06^T z1
            s5 = np.sin(th5)
            singular = np.abs(s5) < 1e-7
            safe = np.where(singular, 1.0, s5)
            th6 = np.where(singular, 0.0, np.arctan2(-w[:, :, None, 1] / safe, w[:, :, None, 0] / safe))
            ok5 = np.broadcast_to(ok5[:, :, None], (P, 2, 2))
            # Step 4 on M = 4P rows: T14 = A1^-1 T06 (A5 A6)^-1, a planar 2R chain.
            m1 = np.broadcast_to(th1[:, :, None], (P, 2, 2)).reshape(-1)
            m5, m6 = th5.reshape(-1), th6.reshape(-1)
            TM = np.repeat(T, 4, axis=0)
            A1 = _dh_single(m1, p.d1, 0.0, _ALPHA[0])
            A56 = _dh_single(m5, p.d5, 0.0, _ALPHA[4]) @ _dh_single(m6, p.d6, 0.0, _ALPHA[5])
            T14 = _rigid_inverse(A1) @ TM @ _rigid_inverse(A56)
            x, y = T14[:, 0, 3], T14[:, 1, 3]
            cos3 = (x * x + y * y - p.a2 * p.a2 - p.a3 * p.a3) / (2 * p.a2 * p.a3)
            ok3 = np.broadcast_to((ok5.reshape(-1) & (np.abs(cos3) <= 1.0 + 1e-8))[:, None], (P * 4, 2))
            acos3 = np.arccos(np.clip(cos3, -1.0, 1.0))
            th3 = np.stack([acos3, -acos3], axis=1)  # (M, 2)
            th2 = np.arctan2(y, x)[:, None] - np.arctan2(p.a3 * np.sin(th3), p.a2 + p.a3 * np.cos(th3))
            phi = np.arctan2(T14[:, 1, 0], T14[:, 0, 0])[:, None]
            th4 = phi - th2 - th3
            theta = np.empty((P * 4, 2, 6))
            theta[:, :, 0] = m1[:, None]
            theta[:, :, 1], theta[:, :, 2], theta[:, :, 3] = th2, th3, th4
            theta[:, :, 4] = m5[:, None]
            theta[:, :, 5] = m6[:, None]
            q = (theta - self._offsets) * self._signs
            q = np.mod(q + math.pi, 2 * math.pi) - math.pi  # wrap to [-pi, pi)
            q[~ok3] = np.nan
        return q.reshape(P, 8, 6)


def _rigid_inverse(T: FloatArray) -> FloatArray:
    """Inverse of rigid transforms (N, 4, 4): (R^T, -R^T p)."""
    out = np.zeros_like(T)
    Rt = T[:, :3, :3].transpose(0, 2, 1)
    out[:, :3, :3] = Rt
    out[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, T[:, :3, 3])
    out[:, 3, 3] = 1.0
    return out


def _dh_single(theta: FloatArray, d: float, a: float, alpha: float) -> FloatArray:
    n = theta.shape[0]
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    A = np.zeros((n, 4, 4))
    A[:, 0, 0], A[:, 0, 1], A[:, 0, 2], A[:, 0, 3] = ct, -st * ca, st * sa, a * ct
    A[:, 1, 0], A[:, 1, 1], A[:, 1, 2], A[:, 1, 3] = st, ct * ca, -ct * sa, a * st
    A[:, 2, 1], A[:, 2, 2], A[:, 2, 3] = sa, ca, d
    A[:, 3, 3] = 1.0
    return A
