"""Options, result and robot-side protocol of the DRM planner (:mod:`planners.drm`)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

__all__ = ["BREAKDOWN_KEYS", "SPLINE_CHECK_SPACING", "DrmOptions", "DrmResult", "WorkspaceMapper"]

BREAKDOWN_KEYS = ("update", "insert", "search", "smooth", "parameterise")

SPLINE_CHECK_SPACING = 0.01
"""Average joint-space spacing (rad) of the samples of a timed trajectory checked against the
obstacles (the spacing ``scripts/bench_drm.py`` accepts trajectories at)."""


class WorkspaceMapper(Protocol):
    """What the DRM planner needs from the robot side: the graph and the voxel index."""

    @property
    def nodes(self) -> FloatArray:
        """(N, dof) joint configurations."""
        ...

    @property
    def edges(self) -> NDArray[np.int32]:
        """(E, 2) node indices."""
        ...

    @property
    def edge_lengths(self) -> FloatArray:
        """(E,) edge costs (joint-space length)."""
        ...

    def blocked(
        self, obstacles: Iterable[Any] = (), points: FloatArray | None = None, inflate: float = 0.0, t: float = 0.0
    ) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
        """Node ids and edge ids the obstacles (and point cloud) invalidate."""
        ...


@dataclass(frozen=True)
class DrmOptions:
    """Options of :class:`DRM`."""

    insert_neighbours: int = 8
    """Nearest valid nodes tried as connections of the start and of the goal."""
    shortcut_attempts: int = 12
    """Most shortcut edge checks per query (0: no shortcutting)."""
    fallback: bool = True
    """Answer with RRT-Connect from scratch when the roadmap has no valid path."""
    fallback_time: float = 1.0
    """RRT-Connect's budget (s), simplification included."""
    velocity_limits: tuple[float, ...] | None = None
    """Joint speed limits (rad/s) for TOPP-RA; None: no time parameterisation."""
    acceleration_limits: tuple[float, ...] | None = None
    """Joint acceleration limits (rad/s^2) for TOPP-RA."""
    speed_scale: float = 0.5
    """Fraction of the limits the trajectory may use (the thesis executes at 50 %)."""
    check_resolution: float | None = None
    """Joint-space spacing (rad) of the independent dense check; None: a quarter of the space's
    edge resolution (a path checked only at the planner's own spacing can graze an obstacle
    between its samples: seen on the fallback's paths).  Half the resolution, capped at
    :data:`SPLINE_CHECK_SPACING`, was tried in session 7 (the dense checks of shortcuts and
    roadmap edges were a third of a bridged query) and let through a path that an independent
    0.005 rad check finds in collision (``tests/test_drm.py``), so the quarter stays."""
    inflate: float = 0.0
    """Growth of every obstacle before its voxels are looked up (m)."""
    topp_gridpoints_per_segment: int = 10
    """TOPP-RA grid points per path segment (at least 40 in all): its run time grows with the grid."""
    max_repairs: int = 3
    """Re-searches after the dense check rejects a roadmap edge (mapping tolerance)."""
    bridge_attempts: int = 24
    """When the valid roadmap falls apart so that start and goal reach different components:
    straight connections tried between the two sides (nearest pairs first, each checked with the
    full checker, coarse-to-fine) before the fallback; 0: none.  Measured on a UR5 with 1-2
    boxes: the roadmap split into 53-169 components and a quarter of the queries fell back."""
    bridge_max_length: float | None = None
    """Longest bridge (rad); None: the longest roadmap edge."""
    max_bridges: int = 3
    """Bridges added per query at most (each followed by a new A* search)."""
    bridge_iterations: int = 400
    """When no straight bridge is free: iterations of an RRT-Connect between the two sides
    (forests rooted at every node each side reaches, so it only has to cross the gap;
    :func:`robots.arm.roadmap_connect.forest_rrt_connect`) before the fallback; 0: none."""
    bridge_step: float = 0.3
    """Extension step (rad) of that RRT-Connect."""

    def __post_init__(self) -> None:
        if self.insert_neighbours < 1:
            raise InvalidInputError(f"insert_neighbours must be >= 1, got {self.insert_neighbours}")
        if self.shortcut_attempts < 0 or self.max_repairs < 0:
            raise InvalidInputError("shortcut_attempts and max_repairs must be >= 0")
        if self.bridge_attempts < 0 or self.max_bridges < 0 or self.bridge_iterations < 0:
            raise InvalidInputError("bridge_attempts and max_bridges must be >= 0")
        if self.bridge_max_length is not None and not self.bridge_max_length > 0:
            raise InvalidInputError(f"bridge_max_length must be > 0 rad, got {self.bridge_max_length}")
        if not (math.isfinite(self.fallback_time) and self.fallback_time > 0):
            raise InvalidInputError(f"fallback_time must be > 0 s, got {self.fallback_time}")
        if (self.velocity_limits is None) != (self.acceleration_limits is None):
            raise InvalidInputError("give both velocity_limits and acceleration_limits, or neither")
        if not (0 < self.speed_scale <= 1):
            raise InvalidInputError(f"speed_scale must be in (0, 1], got {self.speed_scale}")
        if self.check_resolution is not None and not self.check_resolution > 0:
            raise InvalidInputError(f"check_resolution must be > 0 rad, got {self.check_resolution}")


@dataclass
class DrmResult:
    """One query's outcome."""

    status: str
    """``exact``, ``invalid_start``, ``invalid_goal``, ``no_path`` or ``failed_check``."""
    path: FloatArray
    """(K, dof) joint waypoints (empty without a path)."""
    fallback: bool = False
    """True when RRT-Connect answered because the roadmap had no valid path."""
    trajectory: Any = None
    """The timed trajectory (``sample(t)``, ``duration``) or None."""
    execution_time_s: float | None = None
    breakdown_s: dict[str, float] = field(default_factory=dict)
    message: str = ""
    roadmap_path: FloatArray | None = None
    """The A* path before shortcutting (roadmap nodes between start and goal)."""
    bridges: int = 0
    """Connections added between roadmap components for this query (checked online): straight
    ones and RRT-Connect motions between the two sides."""
    deadline: bool = False
    """True when the caller's deadline cut the query short (no further bridge or fallback)."""

    @property
    def ok(self) -> bool:
        return self.status == "exact"

    @property
    def query_time_s(self) -> float:
        return float(sum(self.breakdown_s.get(k, 0.0) for k in (*BREAKDOWN_KEYS, "check")))
