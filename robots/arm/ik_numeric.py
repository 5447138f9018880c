"""Numerical IK for any arm: damped least squares from many seeds, vectorised over seeds.

For arms without a closed form (the 7-DoF Panda, unusual 6-DoF geometries) the solver runs
damped-least-squares iterations (Wampler 1986; Buss, "Introduction to inverse kinematics with
Jacobian transpose, pseudoinverse and damped least squares methods", 2004, eq. 11)
``dq = J^T (J J^T + lambda^2 I)^-1 e`` on all seeds at once, with ``e`` the position error and
the rotation-vector orientation error in the world frame and steps clipped to the joint limits.
For a redundant arm (dof > 6) the redundant degree is *sampled*: one joint
(``redundant_joint``) is held at evenly spaced values of its range while the others solve the
6-D pose, so that solutions spread over the self-motion manifold.  Converged seeds are
de-duplicated.  The result is reported as incomplete: seeds may miss solutions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from robots.arm.model import ArmModel
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

__all__ = ["NumericIKOptions", "NumericSolver"]


@dataclass(frozen=True)
class NumericIKOptions:
    """Options of the damped-least-squares solver."""

    seeds: int = 48
    """Random seeds per pose (per sample of the redundant joint)."""
    redundant_samples: int = 6
    """Values of the redundant joint tried for an arm with dof > 6."""
    redundant_joint: int | None = None
    """Index of the sampled joint (default: 2, the Panda's 3rd joint)."""
    max_iterations: int = 150
    """DLS iterations."""
    damping: float = 0.05
    """Damping lambda (m or rad)."""
    max_step: float = 0.4
    """Largest joint step per iteration (rad)."""
    tolerance: float = 1e-14
    """Squared error norm counted as converged (m^2 + rad^2)."""
    dedup_distance: float = 1e-3
    """Solutions closer than this (rad, max-norm) are one."""
    seed: int = 0
    """Seed of the random generator."""

    def __post_init__(self) -> None:
        if self.seeds < 1 or self.redundant_samples < 1 or self.max_iterations < 1:
            raise InvalidInputError("seeds, redundant_samples and max_iterations must be >= 1")
        for name in ("damping", "max_step", "tolerance", "dedup_distance"):
            if not getattr(self, name) > 0:
                raise InvalidInputError(f"NumericIKOptions.{name} must be > 0")


class NumericSolver:
    """Vectorised multi-seed DLS; returns NaN-padded (P, B, dof) branches like the analytic solvers."""

    complete = False
    method = "numeric"

    def __init__(self, model: ArmModel, options: NumericIKOptions | None = None) -> None:
        self.model = model
        self.options = options or NumericIKOptions()
        o = self.options
        self._locked: int | None = None
        if model.dof > 6:
            self._locked = o.redundant_joint if o.redundant_joint is not None else min(2, model.dof - 1)
        samples = o.redundant_samples if self._locked is not None else 1
        self.branches = o.seeds * samples

    def _seeds(self, rng: np.random.Generator) -> FloatArray:
        m, o = self.model, self.options
        samples = o.redundant_samples if self._locked is not None else 1
        Q = rng.uniform(m.lower, m.upper, (samples * o.seeds, m.dof))
        if self._locked is not None:
            j = self._locked
            margin = 1e-3 * (m.upper[j] - m.lower[j])
            values = np.linspace(m.lower[j] + margin, m.upper[j] - margin, samples)
            Q[:, j] = np.repeat(values, o.seeds)
        return Q

    def solve(self, poses: FloatArray) -> FloatArray:
        """Converged, de-duplicated solutions per pose, NaN-padded to (P, branches, dof)."""
        m, o = self.model, self.options
        rng = np.random.default_rng(o.seed)
        P = poses.shape[0]
        out = np.full((P, self.branches, m.dof), np.nan)
        mask = np.ones(m.dof)
        if self._locked is not None:
            mask[self._locked] = 0.0
        for k in range(P):
            Q = self._seeds(rng)
            target = poses[k]
            rot_target = Rotation.from_matrix(target[:3, :3])
            err_sq = np.full(Q.shape[0], np.inf)
            for _ in range(o.max_iterations):
                tcp, J = m.jacobian_batch(Q)
                e = np.empty((Q.shape[0], 6))
                e[:, :3] = target[:3, 3] - tcp[:, :3, 3]
                e[:, 3:] = (rot_target * Rotation.from_matrix(tcp[:, :3, :3]).inv()).as_rotvec()
                err_sq = np.sum(e * e, axis=1)
                active = err_sq > o.tolerance
                if not np.any(active):
                    break
                Jm = J[active] * mask
                JJt = Jm @ Jm.transpose(0, 2, 1) + (o.damping**2) * np.eye(6)
                dq = np.einsum("nji,nj->ni", Jm, np.linalg.solve(JJt, e[active][..., None])[..., 0])
                scale = np.maximum(1.0, np.max(np.abs(dq), axis=1) / o.max_step)
                Q[active] = np.clip(Q[active] + dq / scale[:, None], m.lower, m.upper)
            good = Q[err_sq <= o.tolerance]
            kept: list[FloatArray] = []
            for q in good:
                if all(np.max(np.abs(q - r)) > o.dedup_distance for r in kept):
                    kept.append(q)
            if kept:
                out[k, : len(kept)] = np.asarray(kept)
        return out
