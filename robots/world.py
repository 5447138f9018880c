"""World description: obstacles, landmarks, an optional height map, dynamic obstacles.

The data model and its coal geometry; :mod:`robots.world_file` reads (and validates) and writes
world files (JSON or YAML; schema in README.md, section "World files").

Conventions: units are metres (or the world's arbitrary units for the 2-D benchmark family),
angles are radians, poses are 4x4 homogeneous float64 matrices in the world frame.  In a 2-D
world (``dimension == 2``) every shape lies in the plane z = 0 and is treated as an infinite
prism along z; cylinders and spheres are discs there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "Box",
    "Cylinder",
    "HeightMap",
    "Mesh",
    "Obstacle",
    "Polygon",
    "Shape",
    "Sphere",
    "Trajectory",
    "World",
    "obstacle_to_coal",
    "pose_from_xyz_rpy",
    "rpy_from_rotation",
]


# --------------------------------------------------------------------------- shapes


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in its own frame; ``half_extents`` (3,) in metres."""

    half_extents: tuple[float, float, float]


@dataclass(frozen=True)
class Sphere:
    """A sphere (a disc in a 2-D world); ``radius`` in metres."""

    radius: float


@dataclass(frozen=True)
class Cylinder:
    """A cylinder along its frame's z axis; ``radius`` and ``half_length`` in metres."""

    radius: float
    half_length: float


@dataclass(frozen=True)
class Polygon:
    """A convex polygon in its frame's xy plane, extruded by ``half_height`` along z.

    ``vertices`` is a tuple of (x, y) pairs in counter-clockwise or clockwise order.  A
    non-convex region is written as several polygons.
    """

    vertices: tuple[tuple[float, float], ...]
    half_height: float = 1.0


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh from any file trimesh reads, scaled by ``scale`` (per axis)."""

    path: str
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)


Shape = Box | Sphere | Cylinder | Polygon | Mesh


@dataclass(frozen=True)
class Trajectory:
    """A scripted motion: the obstacle's translation offset at given times (s).

    Between waypoints the offset is interpolated linearly; with ``loop`` the motion repeats
    with period ``times[-1]``, otherwise the obstacle rests at its last waypoint.
    """

    times: tuple[float, ...]
    offsets: tuple[tuple[float, ...], ...]
    loop: bool = False

    def offset_at(self, t: float) -> FloatArray:
        """Translation offset (3,) at time ``t`` (s)."""
        times = np.asarray(self.times, dtype=np.float64)
        offsets = np.zeros((len(self.offsets), 3))
        raw = np.asarray(self.offsets, dtype=np.float64)
        offsets[:, : raw.shape[1]] = raw
        if self.loop and times[-1] > 0:
            t = math.fmod(t, times[-1])
        return np.array([np.interp(t, times, offsets[:, k]) for k in range(3)])


@dataclass(frozen=True)
class Obstacle:
    """One obstacle: a shape at a pose, possibly hidden until sensed or moving."""

    name: str
    shape: Shape
    pose: FloatArray = field(default_factory=lambda: np.eye(4))
    hidden: bool = False
    """True for an obstacle unknown to the planner until the robot senses it."""
    trajectory: Trajectory | None = None

    def pose_at(self, t: float) -> FloatArray:
        """Pose (4, 4) at time ``t`` (s); the static pose when there is no trajectory."""
        pose = np.array(self.pose, dtype=np.float64)
        if self.trajectory is not None:
            pose[:3, 3] += self.trajectory.offset_at(t)
        return pose


@dataclass(frozen=True)
class HeightMap:
    """An elevation grid over the rectangle [low, high]; ``values[iy, ix]`` at node (ix, iy)."""

    values: FloatArray
    low: tuple[float, float]
    high: tuple[float, float]


@dataclass(frozen=True)
class World:
    """A complete world: bounds, obstacles, landmarks, robot, optional height map."""

    name: str
    dimension: int
    low: FloatArray
    high: FloatArray
    obstacles: tuple[Obstacle, ...] = ()
    landmarks: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    landmark_names: tuple[str, ...] = ()
    robot_radius: float = 0.0
    sensing_range: float = 0.0
    height_map: HeightMap | None = None
    metadata: Mapping[str, Any] = field(default_factory=dict)

    @property
    def known_obstacles(self) -> tuple[Obstacle, ...]:
        """Obstacles the planner knows from the start (not hidden)."""
        return tuple(o for o in self.obstacles if not o.hidden)

    @property
    def hidden_obstacles(self) -> tuple[Obstacle, ...]:
        """Obstacles that appear only when sensed."""
        return tuple(o for o in self.obstacles if o.hidden)

    @property
    def extent(self) -> FloatArray:
        """Size of the bounding box per axis."""
        return np.asarray(self.high - self.low, dtype=np.float64)


# --------------------------------------------------------------------------- poses


def pose_from_xyz_rpy(xyz: Sequence[float], rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> FloatArray:
    """Homogeneous pose from a translation and roll-pitch-yaw angles (rad, R = Rz Ry Rx)."""
    roll, pitch, yaw = (float(a) for a in rpy)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rot = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    pose = np.eye(4)
    pose[:3, :3] = rot
    xyz3 = list(xyz) + [0.0] * (3 - len(xyz))
    pose[:3, 3] = xyz3[:3]
    return pose


def rpy_from_rotation(rot: FloatArray) -> tuple[float, float, float]:
    pitch = -math.asin(max(-1.0, min(1.0, float(rot[2, 0]))))
    roll = math.atan2(float(rot[2, 1]), float(rot[2, 2]))
    yaw = math.atan2(float(rot[1, 0]), float(rot[0, 0]))
    return roll, pitch, yaw


# --------------------------------------------------------------------------- coal


def obstacle_to_coal(obstacle: Obstacle, t: float = 0.0) -> tuple[Any, Any]:
    """The coal geometry of an obstacle and its transform at time ``t``.

    Returns ``(coal.CollisionGeometry, coal.Transform3s)``.  Polygons become convex prisms;
    meshes are loaded with trimesh and become coal BVH models.
    """
    import coal

    shape = obstacle.shape
    geom: Any
    if isinstance(shape, Box):
        hx, hy, hz = shape.half_extents
        geom = coal.Box(2 * hx, 2 * hy, 2 * hz)
    elif isinstance(shape, Sphere):
        geom = coal.Sphere(shape.radius)
    elif isinstance(shape, Cylinder):
        geom = coal.Cylinder(shape.radius, 2 * shape.half_length)
    elif isinstance(shape, Polygon):
        points = coal.StdVec_Vec3s()
        for x, y in shape.vertices:
            points.append(np.array([x, y, -shape.half_height]))
            points.append(np.array([x, y, shape.half_height]))
        geom = coal.Convex.convexHull(points, False, None)
    elif isinstance(shape, Mesh):
        geom = _mesh_to_coal(shape)
    else:  # pragma: no cover - exhaustive over Shape
        raise TypeError(f"unsupported shape {type(shape).__name__}")
    pose = obstacle.pose_at(t)
    return geom, coal.Transform3s(pose[:3, :3].copy(), pose[:3, 3].copy())


def _mesh_to_coal(shape: Mesh) -> Any:
    import coal
    import trimesh

    loaded: Any = trimesh.load(shape.path, force="mesh")
    vertices = np.asarray(loaded.vertices, dtype=np.float64) * np.asarray(shape.scale)
    faces = np.asarray(loaded.faces, dtype=np.int64)
    model = coal.BVHModelOBBRSS()
    model.beginModel(len(faces), len(vertices))
    model.addVertices(vertices)
    model.addTriangles(faces)
    model.endModel()
    return model


_MOVED_TO_WORLD_FILE = frozenset({"load_world", "save_world", "world_from_dict", "world_to_dict"})


def __getattr__(name: str) -> Any:
    """The world-file functions moved to :mod:`robots.world_file` (session 8); the old import
    path keeps working, with a DeprecationWarning (imported lazily: world_file imports this module)."""
    if name in _MOVED_TO_WORLD_FILE:
        import warnings

        from robots import world_file

        warnings.warn(f"robots.world.{name} moved to robots.world_file.{name}", DeprecationWarning, stacklevel=2)
        return getattr(world_file, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
