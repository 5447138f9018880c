"""All-solutions inverse kinematics: solver dispatch, extra turns, FK verification, collision filter.

:func:`solve_ik` returns every solution of one TCP pose; :func:`solve_task_points` every
collision-free solution of many (point, normal) task targets with a discretised free yaw
(the input of Cluster-RTSP, thesis 6.2.2), in one vectorised pass:

1. the solver of the arm (chosen once per model and cached): the UR closed form
   (:mod:`robots.arm.ik_ur`), the OPW closed form (:mod:`robots.arm.ik_opw`) or the numerical
   fallback (:mod:`robots.arm.ik_numeric`, reported as ``complete=False``);
2. every branch is mapped into the joint limits, with one copy per extra turn of the joints
   whose range exceeds 2 pi (``q + 2 pi k`` inside the limits);
3. every candidate is verified by the model's FK against its target (position and rotation
   errors below :class:`IKOptions` tolerances; the model's chain evaluated with its joint
   placements folded in, :class:`KinematicChain`) and near-duplicates are merged; a pose for which
   a closed form yields nothing verified (an exact wrist singularity, where the closed forms
   divide by ``sin(theta5) = 0``) is retried tilted by 1 mrad and pulled back by damped Newton
   steps (:func:`_singular_retry`); the array code of steps 2 and 3 is :mod:`robots.arm.ik_branches`;
4. :func:`solve_task_points` then keeps the collision-free ones (batch checker).

:func:`solve_ik` runs the same steps on one pose without the batch machinery
(:func:`_solve_one`): at one pose the cost is fixed per-call overhead, not arithmetic.

Unreachable targets give empty results (``reachable == False``), never exceptions; malformed
input (wrong shape, NaN, non-rotation) raises :class:`~ompl_tamp.errors.InvalidInputError`.
"""

from __future__ import annotations

import logging
import math
import weakref
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from robots.arm.ik_branches import (
    chain_fk,
    dedup_order,
    expand_turns,
    kinematic_chain,
    pose_errors,
    principal_values,
    turn_copies,
    wrap_into_limits,
    wrap_to_limits,
)
from robots.arm.ik_numeric import NumericIKOptions, NumericSolver
from robots.arm.model import ArmModel
from robots.arm.targets import poses_for_targets
from robots.errors import InvalidInputError, UnknownNameError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = [
    "IKMETHODS",
    "THESIS_IK",
    "IKOptions",
    "IKResult",
    "IKSolver",
    "get_solver",
    "solve_ik",
    "solve_ik_batch",
    "solve_task_points",
]

_log = logging.getLogger(__name__)

IKMETHODS = ("auto", "ur", "opw", "numeric")
_TWO_PI = 2.0 * math.pi


class IKSolver(Protocol):
    """A solver: raw branches (P, branches, dof), NaN rows where a branch does not exist.

    A solver may also offer ``solve_one(pose) -> (branches, dof)`` for one (4, 4) pose, which
    :func:`solve_ik` then uses (the closed forms do: scalar code beats numpy's per-call overhead
    at one pose); without it :func:`solve_ik` calls ``solve`` on a batch of one.
    """

    branches: int
    complete: bool
    method: str

    def solve(self, poses: FloatArray) -> FloatArray: ...


@dataclass(frozen=True)
class IKOptions:
    """Options of :func:`solve_ik` and :func:`solve_task_points`."""

    method: str = "auto"
    """``auto`` (closed form when the arm has one, else numeric), ``ur``, ``opw`` or ``numeric``."""
    position_tolerance: float = 1e-6
    """Largest accepted TCP position error of a solution (m)."""
    orientation_tolerance: float = 1e-6
    """Largest accepted TCP rotation error of a solution (rad)."""
    extra_turns: bool = True
    """Add ``q + 2 pi k`` copies for joints whose range exceeds 2 pi (our extension: the KR6 gets
    up to 184 solutions per pose sample instead of the thesis's 8)."""
    principal_angles: bool = False
    """Give each branch its representative nearest to 0 within the limits (the closed form's
    principal value, as ikfast/OpenRAVE returned it to the thesis) instead of the lowest one;
    meant with ``extra_turns=False`` (:data:`THESIS_IK`)."""
    dedup_distance: float = 1e-6
    """Solutions of one pose closer than this (rad, max-norm) are merged."""
    numeric: NumericIKOptions = field(default_factory=NumericIKOptions)
    """Options of the numerical fallback."""

    def __post_init__(self) -> None:
        if self.method not in IKMETHODS:
            raise UnknownNameError("IK method", self.method, IKMETHODS)
        for name in ("position_tolerance", "orientation_tolerance", "dedup_distance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidInputError(f"IKOptions.{name} must be a positive number, got {value}")


@dataclass(frozen=True, eq=False)
class IKResult:
    """Every verified solution of one pose."""

    solutions: FloatArray
    """(S, dof) joint configurations (rad) within the joint limits."""
    complete: bool
    """True when the solver is analytic (all solutions are there); False for the numeric one."""
    method: str
    """The solver that produced the solutions."""
    position_errors: FloatArray
    """(S,) TCP position error of each solution (m)."""
    orientation_errors: FloatArray
    """(S,) TCP rotation error of each solution (rad)."""

    @property
    def reachable(self) -> bool:
        """True when at least one solution exists."""
        return bool(self.solutions.shape[0] > 0)

    @property
    def max_position_error(self) -> float:
        """Largest position error (m), 0 when there is no solution."""
        return float(self.position_errors.max()) if self.position_errors.size else 0.0

    @property
    def max_orientation_error(self) -> float:
        """Largest rotation error (rad), 0 when there is no solution."""
        return float(self.orientation_errors.max()) if self.orientation_errors.size else 0.0


_DEFAULT_OPTIONS = IKOptions()
"""Shared default (frozen): building an ``IKOptions`` costs as much as solving one pose."""

THESIS_IK = IKOptions(extra_turns=False, principal_angles=True)
"""The thesis's IK sampling (6.3.2): the closed form's 8 branches per yaw sample, each once, at its
principal joint values - "up to 96 IK solutions" per point for the KR6 at pi/6 (Table 6.2) - with
no extra turns of the joints spanning more than 2 pi (a6 of the KR6: +-350 deg)."""


_SOLVERS: weakref.WeakKeyDictionary[ArmModel, dict[str, Any]] = weakref.WeakKeyDictionary()


def get_solver(model: ArmModel, method: str = "auto", numeric: NumericIKOptions | None = None) -> IKSolver:
    """The IK solver of ``model`` (derived once and cached per model and method).

    ``auto`` tries the UR closed form, then the OPW one (both derive their parameters from the
    URDF and verify them), then falls back to the numerical solver.  Asking for ``ur`` or
    ``opw`` on an arm of another geometry raises :class:`InvalidInputError`.
    """
    if method not in IKMETHODS:
        raise UnknownNameError("IK method", method, IKMETHODS)
    cache = _SOLVERS.setdefault(model, {})
    key = method if method != "numeric" else f"numeric:{numeric!r}"
    if key in cache:
        return cache[key]  # type: ignore[no-any-return]
    solver: IKSolver | None = None
    if method in ("auto", "ur"):
        from robots.arm.ik_ur import UrSolver, derive_ur_parameters

        ur = derive_ur_parameters(model)
        solver = UrSolver(ur) if ur is not None else None
    if solver is None and method in ("auto", "opw"):
        from robots.arm.ik_opw import OpwSolver, derive_opw_parameters

        opw = derive_opw_parameters(model)
        solver = OpwSolver(opw) if opw is not None else None
    if solver is None:
        if method in ("ur", "opw"):
            raise InvalidInputError(f"{model.name}: the arm's geometry does not fit the {method} closed form")
        solver = NumericSolver(model, numeric)
    _log.info("%s: IK method %s", model.name, solver.method)
    cache[key] = solver
    return solver


def _check_poses(poses: object) -> FloatArray:
    T = np.asarray(poses, dtype=np.float64)
    if T.ndim == 2:
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InvalidInputError(f"pose targets must have shape (4, 4) or (P, 4, 4), got {T.shape}")
    if not np.all(np.isfinite(T)):
        raise InvalidInputError("pose target has non-finite values (NaN or inf)")
    R = T[:, :3, :3]
    ortho = np.abs(R @ R.transpose(0, 2, 1) - np.eye(3)).max(initial=0.0)
    if ortho > 1e-6 or np.any(np.linalg.det(R) < 0):
        raise InvalidInputError(f"pose target rotation is not a proper rotation (orthogonality error {ortho:.2e})")
    return T


def _candidates(
    model: ArmModel, poses: FloatArray, options: IKOptions
) -> tuple[FloatArray, IntArray, FloatArray, FloatArray, IKSolver]:
    """Verified, de-duplicated solutions of all ``poses``: rows, pose index, errors, solver."""
    solver = get_solver(model, options.method, options.numeric)
    raw = solver.solve(poses)
    P, B, dof = raw.shape
    flat = raw.reshape(P * B, dof)
    idx = np.repeat(np.arange(P, dtype=np.int64), B)
    keep = np.all(np.isfinite(flat), axis=1)
    rows, ids = wrap_into_limits(flat[keep], idx[keep], model.lower, model.upper)
    if options.principal_angles:
        rows = principal_values(rows, model.lower, model.upper)
    # Verify once per branch: FK is 2 pi periodic, so the extra turns inherit the errors.
    pos_err, rot_err = pose_errors(chain_fk(kinematic_chain(model), rows), poses[ids])
    good = (pos_err <= options.position_tolerance) & (rot_err <= options.orientation_tolerance)
    rows, ids, pos_err, rot_err = rows[good], ids[good], pos_err[good], rot_err[good]
    # No early exit when nothing is left: a singular pose whose finite branches all lie outside
    # the limits still gets its retry (an early exit here made it depend on the other poses).
    if solver.complete:
        finite_per_pose = keep.reshape(P, B).sum(axis=1)
        missing = _singular_poses(
            model, flat[keep], idx[keep], np.setdiff1d(np.arange(P, dtype=np.int64), ids), finite_per_pose, B
        )
        if missing.size:
            extra = _singular_retry(model, solver, poses, missing, options)
            rows, ids = np.concatenate([rows, extra[0]]), np.concatenate([ids, extra[1]])
            pos_err, rot_err = np.concatenate([pos_err, extra[2]]), np.concatenate([rot_err, extra[3]])
    if rows.shape[0] == 0:
        empty = np.zeros(0)
        return np.zeros((0, dof)), np.zeros(0, dtype=np.int64), empty, empty, solver
    if options.extra_turns:
        rows, ids, (pos_err, rot_err) = expand_turns(rows, ids, model.upper, model.lower, pos_err, rot_err)
    if rows.shape[0] > 1:
        # Merge near-duplicates of one pose (coincident branches at singular poses).
        key = np.round(rows / options.dedup_distance).astype(np.int64)
        order = np.lexsort((*key.T[::-1], ids))
        rows, ids, pos_err, rot_err, key = rows[order], ids[order], pos_err[order], rot_err[order], key[order]
        first = np.ones(rows.shape[0], dtype=bool)
        first[1:] = (ids[1:] != ids[:-1]) | np.any(key[1:] != key[:-1], axis=1)
        rows, ids, pos_err, rot_err = rows[first], ids[first], pos_err[first], rot_err[first]
    return rows, ids, pos_err, rot_err, solver


_RETRY_TILT = 1e-3
"""Tilt (rad) of a pose without closed-form solutions before the singular retry."""


def _pose_error(model: ArmModel, rows: FloatArray, targets: FloatArray) -> tuple[FloatArray, FloatArray]:
    """World-frame error (M, 6) (position, rotation vector) of ``rows`` and their Jacobians."""
    from scipy.spatial.transform import Rotation

    tcp, jac = model.jacobian_batch(rows)
    err = np.empty((rows.shape[0], 6))
    err[:, :3] = targets[:, :3, 3] - tcp[:, :3, 3]
    rel = targets[:, :3, :3] @ tcp[:, :3, :3].transpose(0, 2, 1)
    err[:, 3:] = Rotation.from_matrix(rel).as_rotvec()
    return err, jac


def _singular_poses(
    model: ArmModel, raw_rows: FloatArray, raw_ids: IntArray, missing: IntArray, finite: IntArray, branches: int
) -> IntArray:
    """The ``missing`` poses worth a singular retry.

    A pose with no finite branch is out of reach.  A singular pose loses *some* branches (NaN
    next to finite ones) or has a finite branch where the Jacobian is rank deficient.
    """
    if missing.size == 0:
        return missing
    partial = missing[(finite[missing] > 0) & (finite[missing] < branches)]
    pick = np.isin(raw_ids, missing)
    singular = np.zeros(0, dtype=np.int64)
    if np.any(pick):
        _tcp, jac = model.jacobian_batch(raw_rows[pick])
        sigma_min = np.linalg.svd(jac, compute_uv=False)[:, -1]
        singular = raw_ids[pick][sigma_min < 1e-6]
    return np.unique(np.concatenate([partial, singular]))


def _singular_retry(
    model: ArmModel, solver: IKSolver, poses: FloatArray, missing: IntArray, options: IKOptions
) -> tuple[FloatArray, IntArray, FloatArray, FloatArray]:
    """Solutions of poses the closed form could not resolve (exact singularities).

    At a wrist singularity the closed forms divide by ``sin(theta5) = 0`` and can lose the
    branches inside the limits.  The pose is tilted by :data:`_RETRY_TILT` about its tool x axis
    (which moves it off the singular set), solved in closed form, and each branch is pulled back
    onto the exact pose by damped Newton steps; the results go through the same verification.
    """
    c, s = np.cos(_RETRY_TILT), np.sin(_RETRY_TILT)
    tilt = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, c, -s, 0.0], [0.0, s, c, 0.0], [0.0, 0.0, 0.0, 1.0]])
    raw = solver.solve(poses[missing] @ tilt)
    M, B, dof = raw.shape
    flat = raw.reshape(M * B, dof)
    ids = np.repeat(missing, B)
    keep = np.all(np.isfinite(flat), axis=1)
    rows, ids = flat[keep], ids[keep]
    empty = np.zeros(0)
    if rows.shape[0] == 0:
        return np.zeros((0, dof)), np.zeros(0, dtype=np.int64), empty, empty
    targets = poses[ids]
    for _ in range(12):
        err, jac = _pose_error(model, rows, targets)
        jjt = jac @ jac.transpose(0, 2, 1) + 1e-10 * np.eye(6)
        rows = rows + np.einsum("nji,nj->ni", jac, np.linalg.solve(jjt, err[..., None])[..., 0])
    rows, ids = wrap_into_limits(rows, ids, model.lower, model.upper)
    if options.principal_angles:
        rows = principal_values(rows, model.lower, model.upper)
    if rows.shape[0] == 0:
        return np.zeros((0, dof)), np.zeros(0, dtype=np.int64), empty, empty
    pos_err, rot_err = pose_errors(chain_fk(kinematic_chain(model), rows), poses[ids])
    good = (pos_err <= options.position_tolerance) & (rot_err <= options.orientation_tolerance)
    return rows[good], ids[good], pos_err[good], rot_err[good]


def _check_pose(pose: object) -> FloatArray:
    """One pose target as a (4, 4) array, with the checks (and messages) of :func:`_check_poses`.

    Written out for 3 x 3: ``np.linalg.det`` and the batched orthogonality test cost more than
    the whole closed form of one pose.
    """
    T = np.asarray(pose, dtype=np.float64)
    if T.shape == (1, 4, 4):
        T = T[0]
    elif T.shape != (4, 4):
        many = _check_poses(T)  # raises on a bad shape or values first, as before
        raise InvalidInputError(f"solve_ik takes one (4, 4) pose, got {many.shape[0]}; use solve_ik_batch")
    if not np.isfinite(T).all():
        raise InvalidInputError("pose target has non-finite values (NaN or inf)")
    (a, b, c, _), (d, e, f, _), (g, h, i, _), _ = T.tolist()
    ortho = max(
        abs(a * a + b * b + c * c - 1.0),
        abs(d * d + e * e + f * f - 1.0),
        abs(g * g + h * h + i * i - 1.0),
        abs(a * d + b * e + c * f),
        abs(a * g + b * h + c * i),
        abs(d * g + e * h + f * i),
    )
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if ortho > 1e-6 or det < 0:
        raise InvalidInputError(f"pose target rotation is not a proper rotation (orthogonality error {ortho:.2e})")
    return T


def _solve_one(model: ArmModel, T: FloatArray, options: IKOptions) -> IKResult:
    """:func:`solve_ik_batch` for one checked pose (4, 4): the same steps and the same solutions.

    The batch pipeline costs ~70 numpy calls whatever the batch size (0.3-1 ms for one pose);
    here each step runs on the few rows of one pose with per-model constants (:class:`KinematicChain`),
    and the errors are gathered once at the end.  A pose with finite branches none of which is
    kept (outside the limits or failing verification: near an exact singularity) goes through
    the batch pipeline, which owns the singular retry; a pose without finite branches is
    unreachable, as in the batch pipeline.
    """
    solver = get_solver(model, options.method, options.numeric)
    one = getattr(solver, "solve_one", None)
    raw = one(T) if one is not None else solver.solve(T[None])[0]
    # All branches at once: NaN rows (missing branches) fail every test below, which is cheaper
    # than dropping them first (boolean row selections cost more than the FK of a few rows).
    chain = kinematic_chain(model)
    rows, ok = wrap_to_limits(raw, model.lower, model.upper, chain.span)
    if options.principal_angles:
        rows = principal_values(rows, model.lower, model.upper)
    pos_err, rot_err = pose_errors(chain_fk(chain, rows), T)
    good = np.flatnonzero(ok & (pos_err <= options.position_tolerance) & (rot_err <= options.orientation_tolerance))
    if good.size == 0:
        if solver.complete and np.isfinite(raw).all(axis=1).any():
            return solve_ik_batch(model, T[None], options)[0]
        empty = np.zeros(0)
        return IKResult(np.zeros((0, raw.shape[1])), solver.complete, solver.method, empty, empty.copy())
    rows = rows[good]
    src: IntArray | list[int] = good
    copies = turn_copies(rows, chain, model.upper) if options.extra_turns and chain.wide.size else None
    if copies is not None:
        rows, turn_src = copies
        src = good[turn_src]
    if rows.shape[0] > 1:
        keep = dedup_order(rows, options.dedup_distance)
        rows, src = rows[keep], np.asarray(src)[keep]
    return IKResult(rows, solver.complete, solver.method, pos_err[src], rot_err[src])


def _split(rows: FloatArray, ids: IntArray, count: int) -> list[FloatArray]:
    if rows.shape[0] == 0:
        return [np.zeros((0, rows.shape[1])) for _ in range(count)]
    bounds = np.searchsorted(ids, np.arange(count + 1))
    return [np.ascontiguousarray(rows[bounds[i] : bounds[i + 1]]) for i in range(count)]


def solve_ik_batch(model: ArmModel, poses: object, options: IKOptions | None = None) -> list[IKResult]:
    """Every verified solution of each TCP pose of ``poses`` (P, 4, 4), in one vectorised pass."""
    opts = options or _DEFAULT_OPTIONS
    T = _check_poses(poses)
    rows, ids, pos_err, rot_err, solver = _candidates(model, T, opts)
    order = np.argsort(ids, kind="stable")
    rows, ids, pos_err, rot_err = rows[order], ids[order], pos_err[order], rot_err[order]
    bounds = np.searchsorted(ids, np.arange(T.shape[0] + 1))
    return [
        IKResult(
            solutions=np.ascontiguousarray(rows[bounds[i] : bounds[i + 1]]),
            complete=solver.complete,
            method=solver.method,
            position_errors=pos_err[bounds[i] : bounds[i + 1]].copy(),
            orientation_errors=rot_err[bounds[i] : bounds[i + 1]].copy(),
        )
        for i in range(T.shape[0])
    ]


def solve_ik(model: ArmModel, pose: object, options: IKOptions | None = None) -> IKResult:
    """Every verified solution (within the joint limits) of one TCP pose (4, 4) in the world frame.

    The same solutions as ``solve_ik_batch(model, [pose], options)[0]``, through a single-pose
    path with a fraction of its fixed cost (:func:`_solve_one`).
    """
    return _solve_one(model, _check_pose(pose), options or _DEFAULT_OPTIONS)


def solve_task_points(
    model: ArmModel,
    checker: Any,
    points: object,
    normals: object,
    yaw_step: float,
    standoff: float = 0.0,
    options: IKOptions | None = None,
) -> list[FloatArray]:
    """Collision-free verified IK solutions of every task point, one (S_i, dof) array per point.

    Each point (N, 3) with outward normal (N, 3) gives ``K`` tool poses (free yaw at
    ``yaw_step``, stand-off along the normal; :func:`~robots.arm.targets.poses_for_targets`);
    all solutions of all poses are computed in one batch and filtered with
    ``checker.is_valid_batch`` (pass ``checker=None`` to skip collision filtering).  An
    unreachable point gets a ``(0, dof)`` array.  Rows of a point are ordered by yaw sample.
    """
    opts = options or _DEFAULT_OPTIONS
    poses = poses_for_targets(points, normals, yaw_step, standoff)
    n_points, k = poses.shape[:2]
    if n_points == 0:
        return []
    rows, ids, _pe, _re, _solver = _candidates(model, poses.reshape(-1, 4, 4), opts)
    if checker is not None and rows.shape[0] > 0:
        valid = np.asarray(checker.is_valid_batch(rows), dtype=bool)
        rows, ids = rows[valid], ids[valid]
    point_ids = ids // k
    order = np.argsort(ids, kind="stable")
    return _split(rows[order], point_ids[order], n_points)
