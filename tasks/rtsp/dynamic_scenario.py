"""The dynamic scenario of d-Cluster-RTSP: an obstacle unknown to the planner flying through the cell.

A YAML (or JSON) file::

    obstacle:
      model: random_walk          # or: scripted
      shape: {type: box, size: [0.4, 0.4, 0.12]}   # a world-file obstacle entry (robots.world)
      speed: 0.25                 # m/s; also the bound the monitor assumes
      region: {low: [0.2, -0.6, 0.1], high: [0.8, 0.6, 0.9]}   # random_walk: the box it flies in
      waypoints: [[0.9, -0.8, 0.5], [0.5, 0.0, 0.5]]           # scripted: the path it flies
      seed: 3                     # random_walk
    sensing_period_s: 0.05        # s between two sensed poses

Optional obstacle fields: ``name`` (default ``"intruder"``), ``loop`` (scripted: fly back to the
first waypoint and repeat), ``duration_s`` (random_walk: length of the drawn walk, s; it rests at
its last point after), ``turn_sigma`` (random_walk: heading noise, rad per step), ``step_s``
(random_walk: time step of the walk, s).  The obstacles come from
:mod:`robots.arm.moving_obstacle` (the thesis' quadrotor, 7.4.2: flown along random paths).
Every malformed input raises :class:`~robots.errors.DynamicScenarioError` naming the field.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.moving_obstacle import random_walk_obstacle, scripted_obstacle
from robots.errors import DynamicScenarioError, InvalidInputError, WorldFileError
from robots.world import Box, Cylinder, Obstacle, Polygon, Shape, Sphere
from robots.world_file import world_from_dict

__all__ = [
    "DynamicScenario",
    "inflated",
    "load_dynamic_scenario",
    "scenario_from_dict",
    "shape_half_extents",
]

FloatArray = NDArray[np.float64]

_TOP_KEYS = {"obstacle", "sensing_period_s"}
_OBSTACLE_KEYS = {
    "model",
    "shape",
    "speed",
    "region",
    "waypoints",
    "seed",
    "name",
    "loop",
    "duration_s",
    "turn_sigma",
    "step_s",
}
_MODELS = ("random_walk", "scripted")


@dataclass(frozen=True, eq=False)
class DynamicScenario:
    """A parsed scenario: ``obstacle`` (with its trajectory: its true pose at any time),
    ``speed`` (m/s, the bound the monitor assumes), ``sensing_period_s`` (s), ``model``,
    ``region`` ((2, 3) low/high, m, or None) and ``source`` (the file, for messages)."""

    obstacle: Obstacle
    speed: float
    sensing_period_s: float
    model: str
    region: FloatArray | None
    source: str = "<scenario>"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise InvalidInputError(f"speed must be > 0 m/s, got {self.speed}")
        if not (math.isfinite(self.sensing_period_s) and self.sensing_period_s > 0):
            raise InvalidInputError(f"sensing_period_s must be > 0 s, got {self.sensing_period_s}")

    def check_fits(self, low: FloatArray, high: FloatArray) -> None:
        """Raise :class:`DynamicScenarioError` when the obstacle is larger than the cell's box
        ``[low, high]`` (m) along some axis."""
        size = 2.0 * shape_half_extents(self.obstacle.shape, self.obstacle.pose)
        cell = np.asarray(high, dtype=np.float64) - np.asarray(low, dtype=np.float64)
        if np.any(size >= cell):
            raise DynamicScenarioError(
                self.source,
                "obstacle.shape",
                f"an obstacle smaller than the cell ({np.round(cell, 3).tolist()} m)",
                np.round(size, 3).tolist(),
            )


def shape_half_extents(shape: Shape, pose: FloatArray | None = None) -> FloatArray:
    """Half extents (3,) of the world-aligned bounding box of ``shape`` rotated by ``pose``."""
    rot = np.eye(3) if pose is None else np.asarray(pose, dtype=np.float64)[:3, :3]
    if isinstance(shape, Sphere):
        return np.full(3, shape.radius)
    if isinstance(shape, Box):
        local = np.asarray(shape.half_extents, dtype=np.float64)
    elif isinstance(shape, Cylinder):
        local = np.array([shape.radius, shape.radius, shape.half_length])
    elif isinstance(shape, Polygon):
        v = np.abs(np.asarray(shape.vertices, dtype=np.float64))
        local = np.array([v[:, 0].max(), v[:, 1].max(), shape.half_height])
    else:
        import trimesh

        mesh: Any = trimesh.load(shape.path, force="mesh")
        vertices = np.asarray(mesh.vertices, dtype=np.float64) * np.asarray(shape.scale)
        local = np.abs(vertices).max(0)
    out: FloatArray = np.abs(rot) @ local
    return out


def inflated(obstacle: Obstacle, margin: float, name: str | None = None) -> Obstacle:
    """``obstacle`` grown by ``margin`` (m) on every side (a superset of its Minkowski sum with a
    ball of that radius): boxes, spheres and cylinders keep their kind, other shapes become the
    sphere around their bounding box.  No trajectory: the copy is placed by its user."""
    if not (math.isfinite(margin) and margin >= 0):
        raise InvalidInputError(f"margin must be >= 0 m, got {margin}")
    shape = obstacle.shape
    grown: Shape
    if isinstance(shape, Box):
        grown = Box((shape.half_extents[0] + margin, shape.half_extents[1] + margin, shape.half_extents[2] + margin))
    elif isinstance(shape, Sphere):
        grown = Sphere(shape.radius + margin)
    elif isinstance(shape, Cylinder):
        grown = Cylinder(shape.radius + margin, shape.half_length + margin)
    else:
        grown = Sphere(float(np.linalg.norm(shape_half_extents(shape))) + margin)
    return Obstacle(name or obstacle.name, grown, np.array(obstacle.pose, dtype=np.float64))


def _fail(source: str, field: str, expected: str, found: object = None) -> DynamicScenarioError:
    return DynamicScenarioError(source, field, expected, found)


def _number(source: str, value: object, field: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(float(value)):
        raise _fail(source, field, "a finite number", value)
    if positive and not float(value) > 0:
        raise _fail(source, field, "a number > 0", value)
    return float(value)


def _point(source: str, value: object, field: str) -> FloatArray:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise _fail(source, field, "a list of 3 numbers [x, y, z] (m)", value)
    return np.array([_number(source, v, f"{field}[{i}]") for i, v in enumerate(value)])


def _shape(source: str, value: object, base_dir: Path | None) -> Obstacle:
    if not isinstance(value, Mapping):
        raise _fail(source, "obstacle.shape", "a world-file obstacle entry such as {type: box, size: [x, y, z]}", value)
    entry = dict(value)
    if "trajectory" in entry:
        raise _fail(source, "obstacle.shape.trajectory", "no trajectory (the obstacle model moves it)")
    try:
        world = world_from_dict(
            {"dimension": 3, "bounds": {"low": [-1e3] * 3, "high": [1e3] * 3}, "obstacles": [entry]},
            source,
            base_dir,
        )
    except WorldFileError as exc:
        raise _fail(source, exc.field.replace("obstacles[0]", "obstacle.shape"), exc.expected, exc.found) from exc
    return world.obstacles[0]


def scenario_from_dict(data: object, source: str = "<scenario>", base_dir: Path | None = None) -> DynamicScenario:
    """Build and validate a :class:`DynamicScenario` from parsed YAML/JSON ``data``."""
    if not isinstance(data, Mapping):
        raise _fail(source, "<root>", "a mapping with 'obstacle' and 'sensing_period_s'", data)
    for key in data:
        if key not in _TOP_KEYS:
            raise _fail(source, str(key), f"one of the known fields ({', '.join(sorted(_TOP_KEYS))})", key)
    for key in _TOP_KEYS:
        if key not in data:
            raise _fail(source, key, "a value (missing)")
    period = _number(source, data["sensing_period_s"], "sensing_period_s")
    if not period > 0:
        raise _fail(source, "sensing_period_s", "a sensing period > 0 s", period)
    spec = data["obstacle"]
    if not isinstance(spec, Mapping):
        raise _fail(source, "obstacle", "a mapping (model, shape, speed, ...)", spec)
    for key in spec:
        if key not in _OBSTACLE_KEYS:
            raise _fail(
                source, f"obstacle.{key}", f"one of the known fields ({', '.join(sorted(_OBSTACLE_KEYS))})", key
            )
    for key in ("model", "shape", "speed"):
        if key not in spec:
            raise _fail(source, f"obstacle.{key}", "a value (missing)")
    model = spec["model"]
    if model not in _MODELS:
        raise _fail(source, "obstacle.model", f"one of {', '.join(_MODELS)}", model)
    speed = _number(source, spec["speed"], "obstacle.speed", positive=True)
    template = _shape(source, spec["shape"], base_dir)
    name = spec.get("name", "intruder")
    if not isinstance(name, str) or not name:
        raise _fail(source, "obstacle.name", "a non-empty name", name)
    region: FloatArray | None = None
    if model == "random_walk":
        for key in ("waypoints", "loop"):
            if key in spec:
                raise _fail(source, f"obstacle.{key}", "no such field for a random_walk obstacle (scripted only)", key)
        if "region" not in spec:
            raise _fail(source, "obstacle.region", "a mapping {low: [x, y, z], high: [x, y, z]} (missing)")
        reg = spec["region"]
        if not isinstance(reg, Mapping) or set(reg) != {"low", "high"}:
            raise _fail(source, "obstacle.region", "a mapping with exactly 'low' and 'high'", reg)
        low, high = (
            _point(source, reg["low"], "obstacle.region.low"),
            _point(source, reg["high"], "obstacle.region.high"),
        )
        if np.any(high <= low):
            raise _fail(source, "obstacle.region.high", "every component greater than region.low", high.tolist())
        region = np.vstack([low, high])
        seed = spec.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise _fail(source, "obstacle.seed", "an integer >= 0", seed)
        duration = _number(source, spec.get("duration_s", 600.0), "obstacle.duration_s", positive=True)
        sigma = _number(source, spec.get("turn_sigma", 0.5), "obstacle.turn_sigma")
        step = _number(source, spec.get("step_s", 0.1), "obstacle.step_s", positive=True)
        if sigma < 0:
            raise _fail(source, "obstacle.turn_sigma", "a number >= 0 rad", sigma)
        flying = random_walk_obstacle(
            name, template.shape, low, high, speed, duration, np.random.default_rng(seed), dt=step, turn_sigma=sigma
        )
    else:
        for key in ("region", "seed", "duration_s", "turn_sigma", "step_s"):
            if key in spec:
                raise _fail(source, f"obstacle.{key}", "no such field for a scripted obstacle (random_walk only)", key)
        if "waypoints" not in spec:
            raise _fail(source, "obstacle.waypoints", "a list of [x, y, z] points (missing)")
        raw = spec["waypoints"]
        if not isinstance(raw, list | tuple) or len(raw) == 0:
            raise _fail(source, "obstacle.waypoints", "a non-empty list of [x, y, z] points", raw)
        points = np.vstack([_point(source, w, f"obstacle.waypoints[{i}]") for i, w in enumerate(raw)])
        loop = spec.get("loop", False)
        if not isinstance(loop, bool):
            raise _fail(source, "obstacle.loop", "true or false", loop)
        flying = scripted_obstacle(name, template.shape, points, speed, loop=loop)
    # keep the orientation the shape entry gave (the models only translate)
    pose = np.array(flying.pose, dtype=np.float64)
    pose[:3, :3] = np.asarray(template.pose)[:3, :3]
    obstacle = Obstacle(flying.name, flying.shape, pose, hidden=True, trajectory=flying.trajectory)
    scenario = DynamicScenario(obstacle, speed, period, str(model), region, source)
    if region is not None:
        scenario.check_fits(region[0], region[1])
    return scenario


def load_dynamic_scenario(path: str | Path) -> DynamicScenario:
    """Read a scenario file (``.yaml``/``.yml`` or ``.json``)."""
    import yaml

    p = Path(path)
    if not p.is_file():
        raise DynamicScenarioError(str(p), "<file>", "an existing scenario file")
    text = p.read_text()
    try:
        data = json.loads(text) if p.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise DynamicScenarioError(str(p), "<file>", "valid YAML or JSON", str(exc)) from exc
    return scenario_from_dict(data, str(p), p.parent)
