"""OMPL joint space of an arm: a real-vector space over the joint limits with checker-backed validity.

:func:`make_arm_space_information` returns a set-up ``ob.SpaceInformation`` whose state
validity checker and motion validator call an :class:`robots.arm.collision.ArmCollisionChecker`
(or any ``BatchCollisionChecker``) through :func:`ompl_ext.validity.install_validity`, so that
any OMPL planner (or ours) plans in joint space.  The edge resolution is in radians (joint-space
Euclidean distance between checked states).
"""

from __future__ import annotations

import math

from ompl import base as ob

from ompl_ext.spaces import make_real_vector_space
from ompl_ext.validity import install_validity
from robots.arm.model import ArmModel
from robots.errors import InvalidInputError
from robots.protocols import BatchCollisionChecker

__all__ = ["DEFAULT_ARM_RESOLUTION", "make_arm_space_information"]

DEFAULT_ARM_RESOLUTION = 0.02
"""Default edge resolution in joint space (rad)."""


def make_arm_space_information(
    model: ArmModel, checker: BatchCollisionChecker, resolution: float = DEFAULT_ARM_RESOLUTION
) -> ob.SpaceInformation:
    """A set-up space information for ``model``'s joint space with ``checker``'s validity.

    ``resolution`` (rad) is the spacing of the states checked along an edge.
    """
    if checker.dimension != model.dof:
        raise InvalidInputError(f"checker is for {checker.dimension} joints, the arm {model.name} has {model.dof}")
    if not (math.isfinite(resolution) and resolution > 0):
        raise InvalidInputError(f"resolution must be > 0 rad, got {resolution}")
    space = make_real_vector_space(model.lower, model.upper)
    si = ob.SpaceInformation(space)
    install_validity(si, checker, resolution)
    return si
