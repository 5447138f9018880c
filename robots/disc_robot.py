"""The 2-D disc robot (a point robot at radius 0) and its collision checker.

Exactness with speed: the single-state query is a coal broadphase query (the robot is a coal
cylinder against the world's coal objects).  The batch query first looks at a signed-distance
grid computed once from the world: the signed distance ``s`` to the obstacle union is
1-Lipschitz, so for a query ``q`` whose nearest grid node is ``n``,
``s(n) - |q - n| <= s(q) <= s(n) + |q - n|``.  When that interval lies entirely above or below
the robot radius the answer is certain; only the remaining states (within about half a cell of
an obstacle boundary) go to the exact coal query.  Batch and single answers therefore agree.

The grid values are computed analytically (numpy, per obstacle) for boxes, discs and convex
polygons; meshes are not allowed in a 2-D world.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError, WorldFileError
from robots.geometry2d import as_points as _as_points
from robots.geometry2d import obstacle_reach, obstacle_signed_distance, signed_distance_2d
from robots.world import Box, Cylinder, Obstacle, Polygon, Sphere, World, obstacle_to_coal

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

logger = logging.getLogger(__name__)

__all__ = [
    "DiscRobotChecker",
    "DistanceGrid",
    "check_landmarks_clear",
    "landmark_collisions",
    "signed_distance_2d",
]

_POINT_ROBOT_RADIUS = 1e-6
"""coal has no point geometry: a zero-radius robot is a thin cylinder of this radius (units)."""


def landmark_collisions(world: World) -> list[tuple[int, str, float]]:
    """``(landmark index, obstacle name, clearance)`` for every landmark of a 2-D world that the
    disc robot cannot stand on: clearance (signed distance minus the robot radius) <= 0 against
    an obstacle, hidden ones included (at their pose at t = 0).  The nearest such obstacle per
    landmark."""
    if world.dimension != 2 or not len(world.landmarks) or not world.obstacles:
        return []
    marks = np.asarray(world.landmarks, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):  # worlds near the float range: inf is fine here
        distances = np.stack([obstacle_signed_distance(o, marks) for o in world.obstacles], axis=1)
        clearance = distances - world.robot_radius
    nearest = np.argmin(clearance, axis=1)
    return [
        (int(i), world.obstacles[int(nearest[i])].name, float(clearance[i, nearest[i]]))
        for i in np.flatnonzero(clearance[np.arange(len(marks)), nearest] <= 0.0)
    ]


def check_landmarks_clear(world: World, source: str | None = None) -> None:
    """Raise :class:`WorldFileError` naming the first landmark that lies in (or within the robot
    radius of) an obstacle, and that obstacle."""
    for index, obstacle, clearance in landmark_collisions(world):
        name = world.landmark_names[index] if index < len(world.landmark_names) else f"l{index}"
        position = [round(float(v), 6) for v in world.landmarks[index]]
        hidden = any(o.hidden and o.name == obstacle for o in world.obstacles)
        where = (
            "inside" if clearance + world.robot_radius <= 0 else f"within the robot radius {world.robot_radius:g} of"
        )
        raise WorldFileError(
            source or world.name,
            f"landmarks[{index}]",
            f"a position clear of every obstacle by the robot radius {world.robot_radius:g}, but landmark "
            f"'{name}' at {position} is {where} {'hidden ' if hidden else ''}obstacle '{obstacle}'",
        )


@dataclass(frozen=True)
class DistanceGrid:
    """Signed distance to the obstacles sampled on a regular grid.

    ``values[iy, ix]`` is the signed distance at ``(low[0] + ix * spacing, low[1] + iy * spacing)``:
    exact within the checker's ``exact_band`` of an obstacle, from a distance transform beyond.
    """

    values: FloatArray
    low: FloatArray
    spacing: float

    def nearest_node(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Signed distance at each point's nearest node, and the point-to-node distance."""
        from robots.grid_kernels import grid_nearest_node

        pts = np.ascontiguousarray(points, dtype=np.float64)
        return grid_nearest_node(pts, self.values, self.low, float(self.spacing))  # type: ignore[no-any-return]

    def interpolate(self, points: FloatArray) -> FloatArray:
        """Bilinear interpolation of the signed distance (continuous, piecewise bilinear)."""
        from robots.grid_kernels import grid_interpolate

        pts = np.ascontiguousarray(points, dtype=np.float64)
        return grid_interpolate(pts, self.values, self.low, float(self.spacing))  # type: ignore[no-any-return]


class DiscRobotChecker:
    """Collision checker for a disc robot of a given radius in a 2-D :class:`World`.

    Implements :class:`robots.protocols.BatchCollisionChecker`.  Only the known obstacles are
    used unless ``include_hidden``; :meth:`add_obstacles` inserts newly sensed ones (the grid is
    updated in place, O(grid nodes) per obstacle).  States outside the world bounds are invalid.
    """

    def __init__(
        self,
        world: World,
        radius: float | None = None,
        grid_spacing: float | None = None,
        include_hidden: bool = False,
        exact_band: float | None = None,
    ) -> None:
        if world.dimension != 2:
            raise InvalidInputError(
                f"DiscRobotChecker needs a 2-D world, '{world.name}' has dimension {world.dimension}"
            )
        import coal

        self._coal = coal
        self.world = world
        self.radius = float(world.robot_radius if radius is None else radius)
        if not math.isfinite(self.radius) or self.radius < 0:
            raise InvalidInputError(f"robot radius: expected a finite number >= 0, got {radius}")
        self.low = np.asarray(world.low, dtype=np.float64)
        self.high = np.asarray(world.high, dtype=np.float64)
        extent = float(np.max(self.high - self.low))
        if grid_spacing is None:
            # fine enough that few states fall in the undecided band next to a boundary, at
            # most ~1.5 M nodes (12 MB) for the 300 x 300 worlds
            grid_spacing = min(0.25, extent / 200.0) if extent >= 50 else extent / 200.0
        if exact_band is None:
            exact_band = max(3.0 * float(grid_spacing), self.radius + 2.0 * float(grid_spacing), extent / 60.0)
        if not grid_spacing > 0:
            raise InvalidInputError(f"grid_spacing: expected a number > 0, got {grid_spacing}")
        self.grid_spacing = float(grid_spacing)
        self.exact_band = float(exact_band)
        """Distance (world units) from each obstacle within which grid values are exact."""
        if not self.exact_band > self.radius:
            raise InvalidInputError(f"exact_band: expected a number > the robot radius {self.radius}, got {exact_band}")
        self.obstacles: list[Obstacle] = list(world.obstacles if include_hidden else world.known_obstacles)
        self.checks = 0
        """Number of states checked so far (single and batch), for checks-per-second reports."""
        self.exact_checks = 0
        """Number of those answered by an exact coal query."""
        robot_geom = coal.Cylinder(max(self.radius, _POINT_ROBOT_RADIUS), 4.0)
        self._robot = coal.CollisionObject(robot_geom, coal.Transform3s(np.eye(3), np.zeros(3)))
        self._inflated_robots: dict[float, Any] = {}
        self._manager = coal.DynamicAABBTreeCollisionManager()
        self._coal_objects: list[object] = []
        for obstacle in self.obstacles:
            self._register(obstacle)
        self._manager.setup()
        self.grid = self._build_grid()

    # ------------------------------------------------------------------ construction

    @property
    def dimension(self) -> int:
        return 2

    def _register(self, obstacle: Obstacle) -> None:
        if isinstance(obstacle.shape, Box):
            # a 2-D box is a prism: make it taller than the robot cylinder so that their z
            # ranges overlap by construction
            hx, hy, _ = obstacle.shape.half_extents
            obstacle = Obstacle(obstacle.name, Box((hx, hy, 4.0)), obstacle.pose, obstacle.hidden, obstacle.trajectory)
        elif isinstance(obstacle.shape, Cylinder):
            obstacle = Obstacle(
                obstacle.name, Cylinder(obstacle.shape.radius, 4.0), obstacle.pose, obstacle.hidden, obstacle.trajectory
            )
        elif isinstance(obstacle.shape, Polygon):
            obstacle = Obstacle(
                obstacle.name,
                Polygon(obstacle.shape.vertices, 4.0),
                obstacle.pose,
                obstacle.hidden,
                obstacle.trajectory,
            )
        elif not isinstance(obstacle.shape, Sphere):
            raise InvalidInputError(
                f"obstacle '{obstacle.name}': a 2-D world takes boxes, circles, cylinders and polygons, "
                f"not {type(obstacle.shape).__name__}"
            )
        geom, transform = obstacle_to_coal(obstacle)
        if isinstance(obstacle.shape, Sphere):
            # a disc in 2-D: a tall cylinder rather than a ball, so that its footprint is exact
            geom = self._coal.Cylinder(obstacle.shape.radius, 8.0)
        pose = np.array(transform.getRotation()), np.array(transform.getTranslation())
        translation = pose[1].copy()
        translation[2] = 0.0
        obj = self._coal.CollisionObject(geom, self._coal.Transform3s(pose[0], translation))
        obj.computeAABB()
        self._coal_objects.append(obj)
        self._manager.registerObject(obj)

    def _grid_nodes(self) -> tuple[FloatArray, FloatArray]:
        h = self.grid_spacing
        counts = np.floor((self.high - self.low) / h + 1e-9).astype(int) + 1
        return self.low[0] + np.arange(counts[0]) * h, self.low[1] + np.arange(counts[1]) * h

    def _paint_exact(self, values: FloatArray, xs: FloatArray, ys: FloatArray, obstacles: list[Obstacle]) -> None:
        """Lower ``values`` to the exact signed distance within ``exact_band`` of each obstacle."""
        band = self.exact_band
        for obstacle in obstacles:
            reach = obstacle_reach(obstacle) + band
            cx, cy = obstacle.pose[0, 3], obstacle.pose[1, 3]
            ix = np.flatnonzero((xs >= cx - reach) & (xs <= cx + reach))
            iy = np.flatnonzero((ys >= cy - reach) & (ys <= cy + reach))
            if ix.size == 0 or iy.size == 0:
                continue
            gx, gy = np.meshgrid(xs[ix], ys[iy])
            sd = obstacle_signed_distance(obstacle, np.stack([gx.ravel(), gy.ravel()], axis=1)).reshape(gx.shape)
            window = values[np.ix_(iy, ix)]
            values[np.ix_(iy, ix)] = np.minimum(window, sd)

    def _finish_far_field(self, exact: FloatArray) -> FloatArray:
        """Fill nodes farther than ``exact_band`` from every obstacle from a distance transform.

        The far field only feeds the smooth clearance (cost maps); validity decisions use
        ``min(value, exact_band)``, which is exact (a node outside every obstacle's window is
        at least ``exact_band`` from all of them).
        """
        from scipy import ndimage

        values = exact.copy()
        far = values > self.exact_band
        if not np.any(far):
            return values
        inside = values <= 0.0
        if np.any(inside):
            transform = np.asarray(ndimage.distance_transform_edt(~inside), dtype=np.float64) * self.grid_spacing
        else:
            transform = np.full(values.shape, float(np.max(self.high - self.low)))
        values[far] = np.maximum(transform[far], self.exact_band)
        return values

    def _build_grid(self) -> DistanceGrid:
        xs, ys = self._grid_nodes()
        exact = np.full((len(ys), len(xs)), np.inf)
        self._paint_exact(exact, xs, ys, self.obstacles)
        self._exact_values = exact
        logger.debug("distance grid %s x %s at spacing %.4g", len(xs), len(ys), self.grid_spacing)
        return DistanceGrid(values=self._finish_far_field(exact), low=self.low.copy(), spacing=self.grid_spacing)

    def add_obstacles(self, obstacles: list[Obstacle] | tuple[Obstacle, ...]) -> None:
        """Insert newly known obstacles (e.g. just sensed) into the coal world and the grid."""
        if not obstacles:
            return
        for obstacle in obstacles:
            self._register(obstacle)
            self.obstacles.append(obstacle)
        self._manager.update()
        xs, ys = self._grid_nodes()
        self._paint_exact(self._exact_values, xs, ys, list(obstacles))
        self.grid = DistanceGrid(
            values=self._finish_far_field(self._exact_values), low=self.low.copy(), spacing=self.grid_spacing
        )

    # ------------------------------------------------------------------ exact queries

    def _in_bounds(self, points: FloatArray) -> BoolArray:
        return np.all((points >= self.low) & (points <= self.high), axis=1) & np.all(np.isfinite(points), axis=1)

    def _place_robot(self, q: FloatArray) -> None:
        self._robot.setTranslation(np.array([q[0], q[1], 0.0]))
        self._robot.computeAABB()

    def _coal_collides(self, q: FloatArray, margin: float = 0.0) -> bool:
        """Exact collision of the disc of radius ``radius + margin`` at ``q`` (coal)."""
        robot = self._robot if margin == 0.0 else self._inflated_robot(margin)
        robot.setTranslation(np.array([q[0], q[1], 0.0]))
        robot.computeAABB()
        callback = self._coal.CollisionCallBackDefault()
        self._manager.collide(robot, callback)
        return bool(callback.data.result.isCollision())

    def _inflated_robot(self, margin: float) -> Any:
        """The coal robot grown by ``margin``, built once per margin (edge checks use one or two)."""
        cache = self._inflated_robots
        robot = cache.get(margin)
        if robot is None:
            geom = self._coal.Cylinder(max(self.radius + margin, _POINT_ROBOT_RADIUS), 4.0)
            robot = self._coal.CollisionObject(geom, self._coal.Transform3s(np.eye(3), np.zeros(3)))
            cache[margin] = robot
        return robot

    def is_valid(self, q: FloatArray) -> bool:
        """Exact validity of one state through coal (in bounds and not in collision)."""
        point = np.asarray(q, dtype=np.float64).reshape(-1)
        if point.shape != (2,):
            raise InvalidInputError(f"state: expected 2 coordinates, got shape {np.shape(q)}")
        self.checks += 1
        self.exact_checks += 1
        if not bool(self._in_bounds(point[None])[0]):
            return False
        if not self.obstacles:
            return True
        return not self._coal_collides(point)

    def clearance(self, q: FloatArray) -> float:
        """Exact distance from the robot's boundary to the nearest obstacle (<= 0 in collision)."""
        point = np.asarray(q, dtype=np.float64).reshape(-1)
        if point.shape != (2,):
            raise InvalidInputError(f"state: expected 2 coordinates, got shape {np.shape(q)}")
        if not self.obstacles:
            return math.inf
        self._place_robot(point)
        callback = self._coal.DistanceCallBackDefault()
        self._manager.distance(self._robot, callback)
        distance = float(callback.data.result.min_distance)
        if self.radius == 0.0:
            distance += _POINT_ROBOT_RADIUS
        return distance

    # ------------------------------------------------------------------ batch queries

    def is_valid_batch(self, qs: FloatArray, margin: float = 0.0) -> BoolArray:
        """Validity of each row of ``qs`` (N, 2): grid-decided where certain, coal elsewhere.

        With ``margin`` > 0 (world units) a row is valid only when the disc grown by ``margin``
        is free there, i.e. the centre's distance to every obstacle is at least
        ``radius + margin`` (the edge check of :meth:`swept_margin`).
        """
        points = _as_points(qs, "states")
        if not (math.isfinite(margin) and margin >= 0.0):
            raise InvalidInputError(f"margin: expected a finite number >= 0, got {margin}")
        self.checks += len(points)
        if not self.obstacles:
            return self._in_bounds(points)
        from robots.grid_kernels import grid_validity

        grid = self.grid
        # guard band: a few ulps of the world's scale against rounding in the grid values
        eps = 1e-9 * (1.0 + float(np.max(np.abs(self.high))))
        # one compiled pass: bounds, nearest grid node, certainly free / hit / undecided
        verdict = grid_validity(
            np.ascontiguousarray(points, dtype=np.float64),
            grid.values,
            grid.low,
            float(grid.spacing),
            self.low,
            self.high,
            float(self.exact_band),  # beyond the band only a lower bound is exact
            float(self.radius + margin),
            eps,
        )
        valid = verdict == 1
        undecided = np.flatnonzero(verdict == 2)
        if undecided.size:
            for k in undecided.tolist():
                valid[k] = not self._coal_collides(points[k], margin)
            self.exact_checks += int(undecided.size)
        return valid

    def swept_margin(self, spacing: float) -> float:
        """The margin ``sqrt(r^2 + (h/2)^2) - r`` that makes a sampled edge check sound.

        If the samples of a straight motion (spacing <= ``h`` = ``spacing``, both end points
        included) all have centre-to-obstacle distance >= ``r' = sqrt(r^2 + (h/2)^2)``, the
        whole swept disc is free, whatever the obstacle shape: an obstacle point ``q`` within
        ``r`` of the segment has its nearest segment point ``p`` with ``q - p`` normal to the
        segment (or ``p`` an end point, itself a sample), and ``p`` lies within ``h/2`` of a
        sample ``s`` along the segment, so ``|q - s|^2 = |q - p|^2 + |p - s|^2 < r^2 + h^2/4``.
        The margin is about ``h^2 / (8 r)`` (``h / 2`` for a point robot).
        """
        if not (math.isfinite(spacing) and spacing > 0):
            raise InvalidInputError(f"spacing: expected a finite number > 0, got {spacing}")
        r = self.radius
        return float(math.hypot(r, spacing / 2.0) - r)

    def edge_samples_valid(self, qs: FloatArray, spacing: float) -> BoolArray:
        """Validity of the samples of straight motions taken at spacing <= ``spacing``: each row
        must be clear by :meth:`swept_margin` beyond the radius (then every motion whose samples,
        end points included, all pass is free; see :func:`ompl_ext.validity.check_edges`)."""
        return self.is_valid_batch(qs, margin=self.swept_margin(spacing))

    def clearance_batch(self, qs: FloatArray) -> FloatArray:
        """Exact clearance of each row (analytic signed distance minus the radius)."""
        points = _as_points(qs, "states")
        return signed_distance_2d(self.obstacles, points) - self.radius

    def interpolated_clearance(self, qs: FloatArray) -> FloatArray:
        """Clearance from the bilinear interpolation of the grid: smooth and O(1) per state.

        This is the field that continuous cost maps use; it differs from the exact clearance
        by at most half a grid cell diagonal.
        """
        points = _as_points(qs, "states")
        return self.grid.interpolate(points.copy()) - self.radius
