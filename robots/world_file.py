"""World files: reading and validating JSON or YAML into a :class:`~robots.world.World`, and writing it back.

:func:`load_world` validates a file as a whole before anything is returned: a malformed file
raises one :class:`~ompl_tamp.errors.WorldFileError` naming the file, the dotted field path and
what was expected (schema in README.md, section "World files").  :func:`world_to_dict` and
:func:`save_world` write the same form back (numpy values as plain numbers, so YAML takes them).
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import WorldFileError
from robots.world import (
    Box,
    Cylinder,
    HeightMap,
    Mesh,
    Obstacle,
    Polygon,
    Shape,
    Sphere,
    Trajectory,
    World,
    pose_from_xyz_rpy,
    rpy_from_rotation,
)

FloatArray = NDArray[np.float64]

__all__ = ["load_world", "save_world", "world_from_dict", "world_to_dict"]


# --------------------------------------------------------------------------- parsing


class _Reader:
    """Typed field access that raises WorldFileError with the dotted field path."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, expected: str, found: object = None) -> WorldFileError:
        return WorldFileError(self.source, path, expected, found)

    def mapping(self, value: object, path: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(path, "a mapping (object)", value)
        return value

    def number(self, value: object, path: str, *, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, "a number", value)
        number = float(value)
        if not math.isfinite(number):
            raise self.fail(path, "a finite number", value)
        if positive and number <= 0:
            raise self.fail(path, "a number > 0", value)
        if nonneg and number < 0:
            raise self.fail(path, "a number >= 0", value)
        return number

    def vector(self, value: object, path: str, length: int | Sequence[int], **kw: bool) -> tuple[float, ...]:
        lengths = (length,) if isinstance(length, int) else tuple(length)
        if not isinstance(value, Sequence) or isinstance(value, str) or len(value) not in lengths:
            expected = " or ".join(str(n) for n in lengths)
            raise self.fail(path, f"a list of {expected} numbers", value)
        return tuple(self.number(v, f"{path}[{i}]", **kw) for i, v in enumerate(value))

    def boolean(self, value: object, path: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(path, "true or false", value)
        return value

    def text(self, value: object, path: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(path, "a non-empty string", value)
        return value


_SHAPE_KEYS = {
    "box": {"size"},
    "sphere": {"radius"},
    "circle": {"radius"},
    "cylinder": {"radius", "height"},
    "polygon": {"vertices"},
    "mesh": {"file"},
}
_COMMON_KEYS = {"type", "name", "center", "rpy", "yaw", "hidden", "trajectory"}
_OPTIONAL_SHAPE_KEYS = {"box": set(), "polygon": {"height"}, "mesh": {"scale"}, "cylinder": set()}


def world_from_dict(data: object, source: str = "<world>", base_dir: Path | None = None) -> World:
    """Build and validate a :class:`World` from parsed JSON/YAML ``data``."""
    rd = _Reader(source)
    top = rd.mapping(data, "<root>")
    known = {"name", "dimension", "bounds", "obstacles", "landmarks", "robot", "height_map", "metadata"}
    for key in top:
        if key not in known:
            raise rd.fail(str(key), f"one of the known fields ({', '.join(sorted(known))})", key)
    name = rd.text(top.get("name", Path(source).stem or "world"), "name")
    dimension_raw = top.get("dimension", 2)
    if dimension_raw not in (2, 3) or isinstance(dimension_raw, bool):
        raise rd.fail("dimension", "2 or 3", dimension_raw)
    dim = int(dimension_raw)
    if "bounds" not in top:
        raise rd.fail("bounds", "a mapping with 'low' and 'high' (missing)")
    bounds = rd.mapping(top["bounds"], "bounds")
    for key in ("low", "high"):
        if key not in bounds:
            raise rd.fail(f"bounds.{key}", f"a list of {dim} numbers (missing)")
    low = np.array(rd.vector(bounds["low"], "bounds.low", dim))
    high = np.array(rd.vector(bounds["high"], "bounds.high", dim))
    if np.any(high <= low):
        raise rd.fail("bounds.high", "every component greater than bounds.low", list(high))

    obstacles_raw = top.get("obstacles", [])
    if not isinstance(obstacles_raw, Sequence) or isinstance(obstacles_raw, str):
        raise rd.fail("obstacles", "a list of obstacles", obstacles_raw)
    obstacles = tuple(
        _parse_obstacle(rd, item, f"obstacles[{i}]", dim, i, base_dir) for i, item in enumerate(obstacles_raw)
    )
    names = [o.name for o in obstacles]
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise rd.fail("obstacles", "unique obstacle names", dup)

    landmarks_raw = top.get("landmarks", [])
    if not isinstance(landmarks_raw, Sequence) or isinstance(landmarks_raw, str):
        raise rd.fail("landmarks", "a list of positions or {name, position} mappings", landmarks_raw)
    positions: list[tuple[float, ...]] = []
    lm_names: list[str] = []
    for i, item in enumerate(landmarks_raw):
        path = f"landmarks[{i}]"
        if isinstance(item, Mapping):
            lm_names.append(rd.text(item.get("name", f"l{i}"), f"{path}.name"))
            if "position" not in item:
                raise rd.fail(f"{path}.position", f"a list of {dim} numbers (missing)")
            pos = rd.vector(item["position"], f"{path}.position", dim)
        else:
            lm_names.append(f"l{i}")
            pos = rd.vector(item, path, dim)
        if np.any(np.array(pos) < low) or np.any(np.array(pos) > high):
            raise rd.fail(path, "a position inside bounds", list(pos))
        positions.append(pos)
    landmarks = np.array(positions, dtype=np.float64).reshape(len(positions), dim)

    robot = rd.mapping(top.get("robot", {}), "robot")
    for key in robot:
        if key not in ("radius", "sensing_range"):
            raise rd.fail(f"robot.{key}", "one of: radius, sensing_range", key)
    radius = rd.number(robot.get("radius", 0.0), "robot.radius", nonneg=True)
    sensing = rd.number(robot.get("sensing_range", 0.0), "robot.sensing_range", nonneg=True)

    height_map = None
    if top.get("height_map") is not None:
        height_map = _parse_height_map(rd, top["height_map"], low, high)
    metadata = rd.mapping(top.get("metadata", {}), "metadata")
    return World(
        name=name,
        dimension=dim,
        low=low,
        high=high,
        obstacles=obstacles,
        landmarks=landmarks,
        landmark_names=tuple(lm_names),
        robot_radius=radius,
        sensing_range=sensing,
        height_map=height_map,
        metadata=dict(metadata),
    )


def _parse_obstacle(rd: _Reader, item: object, path: str, dim: int, index: int, base_dir: Path | None) -> Obstacle:
    spec = rd.mapping(item, path)
    kind = spec.get("type")
    if not isinstance(kind, str) or kind not in _SHAPE_KEYS:
        raise rd.fail(f"{path}.type", f"one of {', '.join(sorted(_SHAPE_KEYS))}", kind)
    allowed = _COMMON_KEYS | _SHAPE_KEYS[kind] | _OPTIONAL_SHAPE_KEYS.get(kind, set())
    for key in spec:
        if key not in allowed:
            raise rd.fail(f"{path}.{key}", f"one of the fields of a {kind} ({', '.join(sorted(allowed))})", key)
    for key in _SHAPE_KEYS[kind]:
        if key not in spec:
            raise rd.fail(f"{path}.{key}", f"a value for this {kind} (missing)")
    name = rd.text(spec.get("name", f"{kind}{index}"), f"{path}.name")
    center = rd.vector(spec.get("center", [0.0] * dim), f"{path}.center", dim)
    if "yaw" in spec and "rpy" in spec:
        raise rd.fail(f"{path}.yaw", "either yaw or rpy, not both")
    if "rpy" in spec:
        rpy = rd.vector(spec["rpy"], f"{path}.rpy", 3)
    else:
        rpy = (0.0, 0.0, rd.number(spec.get("yaw", 0.0), f"{path}.yaw"))
    if dim == 2 and (rpy[0] != 0.0 or rpy[1] != 0.0):
        raise rd.fail(f"{path}.rpy", "zero roll and pitch in a 2-D world", list(rpy))
    pose = pose_from_xyz_rpy(center, rpy)

    shape: Shape
    if kind == "box":
        size = rd.vector(spec["size"], f"{path}.size", dim, positive=True)
        half = [s / 2 for s in size] + ([1.0] if dim == 2 else [])
        shape = Box((half[0], half[1], half[2]))
    elif kind in ("sphere", "circle"):
        shape = Sphere(rd.number(spec["radius"], f"{path}.radius", positive=True))
    elif kind == "cylinder":
        shape = Cylinder(
            rd.number(spec["radius"], f"{path}.radius", positive=True),
            rd.number(spec["height"], f"{path}.height", positive=True) / 2,
        )
    elif kind == "polygon":
        verts_raw = spec["vertices"]
        if not isinstance(verts_raw, Sequence) or isinstance(verts_raw, str) or len(verts_raw) < 3:
            raise rd.fail(f"{path}.vertices", "a list of at least 3 [x, y] points", verts_raw)
        verts = tuple(rd.vector(v, f"{path}.vertices[{i}]", 2) for i, v in enumerate(verts_raw))
        if not _is_convex(np.array(verts)):
            raise rd.fail(f"{path}.vertices", "a convex polygon (split a non-convex one into several)")
        half_height = rd.number(spec.get("height", 2.0), f"{path}.height", positive=True) / 2
        shape = Polygon(tuple((v[0], v[1]) for v in verts), half_height)
    else:  # mesh
        file_name = rd.text(spec["file"], f"{path}.file")
        mesh_path = Path(file_name)
        if not mesh_path.is_absolute() and base_dir is not None:
            mesh_path = base_dir / mesh_path
        if not mesh_path.is_file():
            raise rd.fail(f"{path}.file", "an existing mesh file", str(mesh_path))
        scale_raw = spec.get("scale", 1.0)
        if isinstance(scale_raw, int | float) and not isinstance(scale_raw, bool):
            s = rd.number(scale_raw, f"{path}.scale", positive=True)
            scale = (s, s, s)
        else:
            v3 = rd.vector(scale_raw, f"{path}.scale", 3, positive=True)
            scale = (v3[0], v3[1], v3[2])
        shape = Mesh(str(mesh_path), scale)

    hidden = rd.boolean(spec.get("hidden", False), f"{path}.hidden")
    trajectory = None
    if spec.get("trajectory") is not None:
        trajectory = _parse_trajectory(rd, spec["trajectory"], f"{path}.trajectory", dim)
    return Obstacle(name=name, shape=shape, pose=pose, hidden=hidden, trajectory=trajectory)


def _parse_trajectory(rd: _Reader, value: object, path: str, dim: int) -> Trajectory:
    spec = rd.mapping(value, path)
    for key in spec:
        if key not in ("times", "offsets", "loop"):
            raise rd.fail(f"{path}.{key}", "one of: times, offsets, loop", key)
    times_raw = spec.get("times")
    offsets_raw = spec.get("offsets")
    if not isinstance(times_raw, Sequence) or len(times_raw) < 1:
        raise rd.fail(f"{path}.times", "a non-empty list of times (s)", times_raw)
    times = tuple(rd.number(t, f"{path}.times[{i}]", nonneg=True) for i, t in enumerate(times_raw))
    if any(b <= a for a, b in itertools.pairwise(times)):
        raise rd.fail(f"{path}.times", "strictly increasing times", list(times))
    if not isinstance(offsets_raw, Sequence) or len(offsets_raw) != len(times):
        raise rd.fail(f"{path}.offsets", f"a list of {len(times)} offsets (one per time)", offsets_raw)
    offsets = tuple(rd.vector(o, f"{path}.offsets[{i}]", dim) for i, o in enumerate(offsets_raw))
    loop = rd.boolean(spec.get("loop", False), f"{path}.loop")
    return Trajectory(times, offsets, loop)


def _parse_height_map(rd: _Reader, value: object, low: FloatArray, high: FloatArray) -> HeightMap:
    spec = rd.mapping(value, "height_map")
    values_raw = spec.get("values")
    try:
        values = np.asarray(values_raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise rd.fail("height_map.values", "a rectangular list of lists of numbers") from None
    if values.ndim != 2 or min(values.shape) < 2:
        raise rd.fail("height_map.values", "a rectangular grid of at least 2 x 2 numbers", values.shape)
    if not np.all(np.isfinite(values)):
        raise rd.fail("height_map.values", "finite numbers only")
    hm_low = rd.vector(spec.get("low", list(low[:2])), "height_map.low", 2)
    hm_high = rd.vector(spec.get("high", list(high[:2])), "height_map.high", 2)
    if hm_high[0] <= hm_low[0] or hm_high[1] <= hm_low[1]:
        raise rd.fail("height_map.high", "greater than height_map.low", list(hm_high))
    return HeightMap(values, (hm_low[0], hm_low[1]), (hm_high[0], hm_high[1]))


def _is_convex(vertices: FloatArray) -> bool:
    edges = np.roll(vertices, -1, axis=0) - vertices
    cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    nonzero = cross[np.abs(cross) > 1e-12]
    return bool(nonzero.size > 0 and (np.all(nonzero > 0) or np.all(nonzero < 0)))


def load_world(path: str | Path) -> World:
    """Load and validate a world file (``.json``, ``.yaml`` or ``.yml``)."""
    file_path = Path(path)
    source = str(file_path)
    if not file_path.is_file():
        raise WorldFileError(source, "<file>", "an existing world file")
    try:
        text = file_path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise WorldFileError(source, "<file>", f"a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise WorldFileError(source, "<file>", f"a readable world file ({exc.strerror})") from None
    try:
        if file_path.suffix.lower() in (".yaml", ".yml"):
            import yaml

            data = yaml.safe_load(text)
        else:
            data = json.loads(text)
    except Exception as exc:  # the parser's own message says where
        raise WorldFileError(source, "<syntax>", f"valid {file_path.suffix.lstrip('.') or 'JSON'}: {exc}") from None
    return world_from_dict(data, source, file_path.parent)


# --------------------------------------------------------------------------- writing


def world_to_dict(world: World) -> dict[str, Any]:
    """The file form of a world (inverse of :func:`world_from_dict`)."""
    dim = world.dimension
    obstacles: list[dict[str, Any]] = []
    for ob in world.obstacles:
        center = [float(v) for v in ob.pose[:dim, 3]]
        roll, pitch, yaw = rpy_from_rotation(ob.pose[:3, :3])
        entry: dict[str, Any] = {"name": ob.name}
        shape = ob.shape
        if isinstance(shape, Box):
            entry.update(type="box", size=[2 * h for h in shape.half_extents[:dim]])
        elif isinstance(shape, Sphere):
            entry.update(type="circle" if dim == 2 else "sphere", radius=shape.radius)
        elif isinstance(shape, Cylinder):
            entry.update(type="cylinder", radius=shape.radius, height=2 * shape.half_length)
        elif isinstance(shape, Polygon):
            entry.update(type="polygon", vertices=[list(v) for v in shape.vertices], height=2 * shape.half_height)
        else:
            entry.update(type="mesh", file=shape.path, scale=list(shape.scale))
        entry["center"] = center
        if dim == 2:
            if yaw != 0.0:
                entry["yaw"] = yaw
        elif (roll, pitch, yaw) != (0.0, 0.0, 0.0):
            entry["rpy"] = [roll, pitch, yaw]
        if ob.hidden:
            entry["hidden"] = True
        if ob.trajectory is not None:
            entry["trajectory"] = {
                "times": list(ob.trajectory.times),
                "offsets": [list(o) for o in ob.trajectory.offsets],
                "loop": ob.trajectory.loop,
            }
        obstacles.append(entry)
    data: dict[str, Any] = {
        "name": world.name,
        "dimension": dim,
        "bounds": {"low": [float(v) for v in world.low], "high": [float(v) for v in world.high]},
        "robot": {"radius": world.robot_radius, "sensing_range": world.sensing_range},
        "landmarks": [
            {"name": n, "position": [float(v) for v in p]}
            for n, p in zip(world.landmark_names, world.landmarks, strict=True)
        ],
        "obstacles": obstacles,
    }
    if world.height_map is not None:
        data["height_map"] = {
            "low": list(world.height_map.low),
            "high": list(world.height_map.high),
            "values": np.round(world.height_map.values, 6).tolist(),
        }
    if world.metadata:
        data["metadata"] = dict(world.metadata)
    return _plain(data)


def _plain(value: Any) -> Any:
    """Numpy scalars and arrays as Python numbers and lists, so that every dumper (YAML too)
    takes the file form."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value


def save_world(world: World, path: str | Path) -> None:
    """Write a world file; YAML for ``.yaml``/``.yml``, JSON otherwise."""
    file_path = Path(path)
    data = world_to_dict(world)
    if file_path.suffix.lower() in (".yaml", ".yml"):
        import yaml

        file_path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    else:
        file_path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
