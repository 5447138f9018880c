"""OMPL validity checking backed by any :class:`robots.protocols.BatchCollisionChecker`.

``install_validity(si, checker, resolution)`` gives OMPL's own planners a state validity
checker and a motion validator that call the (coal-backed) checker; our Python planners use
:func:`check_edges` instead, which checks many edges in one batch call.

Edge resolution is an absolute distance in state units (world units for the 2-D robot, rad
for arms): an edge of length L is checked at ``ceil(L / resolution)`` evenly spaced interior
points plus its end point.  OMPL's own fractional resolution is set to the same spacing.

Soundness of the sampled edge check (issue 12): for the 2-D disc robot of radius ``r`` a
straight edge is free when every sample, spacing ``<= h`` and both end points included, has
centre-to-obstacle distance ``>= sqrt(r^2 + (h/2)^2)`` (any segment point is within ``h/2`` of
a sample along the segment; :meth:`robots.disc_robot.DiscRobotChecker.swept_margin`).  So a
checker that offers ``edge_samples_valid(points, spacing)`` is asked with that grown radius,
for the interior samples and for both end points; single states (``isValid``) keep radius
``r``.  Checkers without it (arms, in joint space) are asked with plain ``is_valid_batch``.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ompl import base as ob

from ompl_ext.sample_kernels import COMPILED_MAX_DIM, segment_samples
from ompl_ext.spaces import ensure_setup, state_to_array
from robots.errors import InvalidInputError
from robots.protocols import BatchCollisionChecker

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

logger = logging.getLogger(__name__)

__all__ = [
    "CheckerMotionValidator",
    "CheckerStateValidityChecker",
    "check_edges",
    "coarse_to_fine_order",
    "edge_sample_points",
    "install_validity",
]


def edge_sample_points(starts: FloatArray, ends: FloatArray, resolution: float) -> tuple[FloatArray, NDArray[np.intp]]:
    """Points along each edge ``starts[k] -> ends[k]`` at spacing <= ``resolution``.

    Returns ``(points, counts)``: the points of edge k (excluding its start, including its end)
    are ``points[offsets[k]:offsets[k] + counts[k]]`` with ``offsets = cumsum(counts) - counts``.
    """
    a = np.asarray(starts, dtype=np.float64)
    b = np.asarray(ends, dtype=np.float64)
    if a.ndim == 1:
        a, b = a[None], b[None]
    if a.shape != b.shape or a.ndim != 2:
        raise InvalidInputError(f"edges: expected starts and ends of one shape (E, d), got {a.shape} and {b.shape}")
    if not resolution > 0:
        raise InvalidInputError(f"resolution: expected a number > 0, got {resolution}")
    if a.shape[1] < COMPILED_MAX_DIM:
        # compiled: the same points as below, without a dozen numpy calls per (small) batch
        points, counts, _ = segment_samples(np.ascontiguousarray(a), np.ascontiguousarray(b), float(resolution), 1.0)
        return points, counts
    lengths = np.linalg.norm(b - a, axis=1)
    counts = np.maximum(1, np.ceil(lengths / resolution)).astype(np.intp)
    edge_of = np.repeat(np.arange(len(a)), counts)
    offsets = np.cumsum(counts) - counts
    step = np.arange(int(counts.sum())) - np.repeat(offsets, counts) + 1
    frac = step / np.repeat(counts, counts)
    points = a[edge_of] + frac[:, None] * (b[edge_of] - a[edge_of])
    return points, counts


def coarse_to_fine_order(m: int) -> NDArray[np.intp]:
    """An order of the samples ``0..m-1`` of an edge: its end first, then the midpoint, the
    quarter points and so on (van der Corput order), so a blocked edge is found early."""
    k = np.arange(1, m + 1)
    level = k & -k  # the largest power of two dividing k: large = coarse
    order = np.argsort(-level, kind="stable")
    if m > 0:
        order = np.concatenate(([m - 1], order[order != m - 1]))
    return np.asarray(order, dtype=np.intp)


def check_edges(checker: BatchCollisionChecker, starts: ArrayLike, ends: ArrayLike, resolution: float) -> BoolArray:
    """Validity of each straight edge, in one batch call.

    Returns a bool array of shape (E,).  When ``checker`` has ``edge_samples_valid`` (the disc
    robot), an edge is valid when its samples at spacing <= ``resolution`` *and its start* are
    clear by the swept-disc margin (module docstring): then the whole swept disc is free.  The
    start is checked again, at the grown radius, because the bound needs every sample including
    the end points at it; an edge leaving a state with clearance below the margin (at the
    default resolution 0.004 units in the 100-unit thesis worlds, 0.022 in the 300-unit ones) is
    therefore refused.  Otherwise (start state
    assumed checked) True when every sample point of the edge is valid.
    """
    a = np.asarray(starts, dtype=np.float64)
    b = np.asarray(ends, dtype=np.float64)
    if a.ndim == 1:
        a, b = a[None], b[None]
    if len(a) == 0:
        return np.zeros(0, dtype=bool)
    points, counts = edge_sample_points(a, b, resolution)
    swept_valid = getattr(checker, "edge_samples_valid", None)
    if swept_valid is not None:
        # one batch: the starts after the samples, every row at the grown radius
        valid = np.asarray(swept_valid(np.concatenate([points, a]), float(resolution)), dtype=bool)
        offsets = np.cumsum(counts) - counts
        edge_ok = np.logical_and.reduceat(valid[: points.shape[0]], offsets)
        return np.asarray(edge_ok & valid[points.shape[0] :], dtype=bool)
    all_valid = getattr(checker, "all_valid", None)
    if len(a) == 1 and all_valid is not None:
        # One edge (OMPL's motion validator): samples coarse-to-fine with a stop at the first
        # collision - blocked edges, most of RRT-Connect's, cost a few states instead of all.
        return np.array([bool(all_valid(points[coarse_to_fine_order(points.shape[0])]))])
    valid = checker.is_valid_batch(points)
    offsets = np.cumsum(counts) - counts
    return np.asarray(np.logical_and.reduceat(valid, offsets), dtype=bool)


class CheckerStateValidityChecker(ob.StateValidityChecker):
    """An OMPL state validity checker that asks a BatchCollisionChecker."""

    def __init__(self, si: ob.SpaceInformation, checker: BatchCollisionChecker) -> None:
        super().__init__(si)
        self._checker = checker
        self._dim = int(si.getStateDimension())
        if checker.dimension != self._dim:
            raise InvalidInputError(
                f"validity checker: expected a checker for {self._dim}-D states, got one for {checker.dimension}-D"
            )

    def isValid(self, state: object) -> bool:
        return bool(self._checker.is_valid(state_to_array(state, self._dim)))

    def clearance(self, state: object) -> float:
        return float(self._checker.clearance(state_to_array(state, self._dim)))


class CheckerMotionValidator(ob.MotionValidator):
    """An OMPL motion validator that checks a whole edge in one batch call."""

    def __init__(self, si: ob.SpaceInformation, checker: BatchCollisionChecker, resolution: float) -> None:
        super().__init__(si)
        self._checker = checker
        self._dim = int(si.getStateDimension())
        self.resolution = float(resolution)

    def checkMotion(self, s1: object, s2: object, last_valid: object = None) -> bool:
        a = state_to_array(s1, self._dim)
        b = state_to_array(s2, self._dim)
        return bool(check_edges(self._checker, a[None], b[None], self.resolution)[0])


def install_validity(si: ob.SpaceInformation, checker: BatchCollisionChecker, resolution: float) -> None:
    """Install a checker-backed state validity checker and motion validator on ``si``, then set it up.

    ``si`` owns both objects (OMPL holds them by ``shared_ptr``, which keeps their Python side
    alive): no module-level registry keeps them, so they are released with ``si`` and nothing
    is reported as leaked at interpreter exit.  :func:`checker_of` and :func:`resolution_of`
    read them back from ``si``.
    """
    if not (isinstance(resolution, int | float) and math.isfinite(resolution) and resolution > 0):
        raise InvalidInputError(f"resolution: expected a number > 0, got {resolution}")
    state_checker = CheckerStateValidityChecker(si, checker)
    motion_validator = CheckerMotionValidator(si, checker, resolution)
    si.setStateValidityChecker(state_checker)
    si.setMotionValidator(motion_validator)
    extent = float(si.getStateSpace().getMaximumExtent())
    if extent > 0 and math.isfinite(extent):
        si.setStateValidityCheckingResolution(min(1.0, resolution / extent))
    ensure_setup(si)


def checker_of(si: ob.SpaceInformation) -> BatchCollisionChecker | None:
    """The BatchCollisionChecker installed on ``si`` by :func:`install_validity`, if any."""
    validity = si.getStateValidityChecker()
    return validity._checker if isinstance(validity, CheckerStateValidityChecker) else None


def resolution_of(si: ob.SpaceInformation) -> float | None:
    """The absolute edge resolution installed on ``si`` by :func:`install_validity`, if any."""
    validator = si.getMotionValidator()
    return validator.resolution if isinstance(validator, CheckerMotionValidator) else None


def states_valid(si: ob.SpaceInformation, states: ArrayLike) -> BoolArray:
    """Validity of each row through the installed checker (batch) or OMPL's (one by one)."""
    arr = np.asarray(states, dtype=np.float64)
    checker = checker_of(si)
    if checker is not None:
        return np.asarray(checker.is_valid_batch(arr), dtype=bool)
    from ompl_ext.spaces import array_to_state

    return np.array([bool(si.isValid(array_to_state(si, row))) for row in arr], dtype=bool)


__all__ += ["checker_of", "resolution_of", "states_valid"]
logger.debug("ompl_ext.validity loaded")
