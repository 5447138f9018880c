"""What the 3-D viewer shows: an arm, its cell, the task points and a timed motion.

An :class:`ArmScene` is built from a plan in memory (:func:`scene_from_rtsp`) or from the JSON
that ``ompl-tamp rtsp --json`` writes (:func:`scene_from_json`: the JSON names the cell and the
robot, which are reloaded; the task points, clusters and the trajectory are the JSON's own).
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

from ompl_tamp.errors import InvalidInputError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = ["POSE_HOLD_S", "ArmScene", "cell_spec", "load_cell_from_spec", "scene_from_json", "scene_from_rtsp"]

POSE_HOLD_S = 1.0
"""Seconds each task configuration is shown when a plan has no motion (``--no-motion``)."""


@dataclass(frozen=True, eq=False)
class ArmScene:
    """An arm in its cell with a timed joint trajectory.

    ``arm``: a :class:`robots.arm.model.ArmModel`; ``obstacles``: :class:`robots.world.Obstacle`
    (those with a ``trajectory`` move in sync with the arm); ``times`` (T,) s, non-decreasing,
    from 0; ``configurations`` (T, dof) rad; ``points`` (N, 3) m, the task points;
    ``point_clusters`` (N,) the cluster of each point, -1 for a point not visited;
    ``visit_order`` (n,) point indices in visiting order (the tool path's task points);
    ``title`` the page title; ``notes`` lines shown in the page's caption (e.g. what was not
    available and how it is drawn instead).
    """

    arm: Any
    obstacles: tuple[Any, ...]
    times: FloatArray
    configurations: FloatArray
    points: FloatArray
    point_clusters: IntArray
    visit_order: IntArray
    title: str = "ompl-tamp"
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=np.float64).reshape(-1)
        q = np.asarray(self.configurations, dtype=np.float64)
        if q.ndim != 2 or q.shape[0] != t.size or q.shape[0] < 1 or q.shape[1] != self.arm.dof:
            raise InvalidInputError(
                f"configurations must be (T, {self.arm.dof}) with T = {t.size} times >= 1, got shape {q.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise InvalidInputError("times and configurations must be finite")
        if np.any(np.diff(t) < 0) or abs(t[0]) > 1e-9:
            raise InvalidInputError("times must start at 0 s and never decrease")
        p = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
        c = np.asarray(self.point_clusters, dtype=np.intp).reshape(-1)
        if c.size != p.shape[0]:
            raise InvalidInputError(f"point_clusters must have one entry per point ({p.shape[0]}), got {c.size}")
        order = np.asarray(self.visit_order, dtype=np.intp).reshape(-1)
        if order.size and (order.min() < 0 or order.max() >= p.shape[0]):
            raise InvalidInputError(
                f"visit_order indices must lie in [0, {p.shape[0]}), got {order.min()}..{order.max()}"
            )
        for name, value in (("times", t), ("configurations", q), ("points", p)):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "point_clusters", c)
        object.__setattr__(self, "visit_order", order)

    @property
    def duration(self) -> float:
        """Length of the motion (s)."""
        return float(self.times[-1])

    def configuration_at(self, t: float) -> FloatArray:
        """Joint configuration at time ``t`` (s), linear between samples, held outside."""
        return np.array([np.interp(t, self.times, self.configurations[:, j]) for j in range(self.arm.dof)])


def _point_clusters(n_points: int, sequence: IntArray, labels: IntArray) -> IntArray:
    clusters = np.full(n_points, -1, dtype=np.intp)
    if sequence.size:
        clusters[sequence] = labels
    return clusters


def _poses_timed(home: FloatArray, configurations: FloatArray) -> tuple[FloatArray, FloatArray]:
    """home, each task configuration, home, :data:`POSE_HOLD_S` apart (a plan without motion)."""
    q = np.vstack([home[None, :], configurations, home[None, :]])
    return np.arange(q.shape[0], dtype=np.float64) * POSE_HOLD_S, q


def scene_from_rtsp(result: Any, cell: Any, period: float = 0.02, title: str | None = None) -> ArmScene:
    """The scene of an :class:`tasks.rtsp.result.RTSPResult` planned on ``cell`` (a loaded
    :class:`robots.arm.cells.Cell`): the trajectory sampled every ``period`` s."""
    notes: list[str] = []
    t, q = result.sample(period)
    if t.size == 0:
        t, q = _poses_timed(result.home, result.configurations)
        notes.append(f"no motion planned: the task configurations are shown {POSE_HOLD_S:g} s apart")
    elif result.status != "success":
        notes.append(f"plan status {result.status}: failed segments are left out of the motion")
    points = result.points if result.points is not None else cell.points
    return ArmScene(
        arm=cell.arm,
        obstacles=tuple(cell.obstacles),
        times=t,
        configurations=q,
        points=points,
        point_clusters=_point_clusters(points.shape[0], result.sequence, result.labels),
        visit_order=result.sequence,
        title=title or f"{result.method} on {cell.name}",
        notes=tuple(notes),
    )


def cell_spec(
    cell_argument: str, robot: str | None, points: int | None, seed: int, points_file: str | Path | None = None
) -> dict[str, Any]:
    """What :func:`load_cell_from_spec` needs to reload a cell, as JSON: the ``cell`` key
    (``points_file``: the task points came from that file, not from the cell)."""
    name = str(cell_argument)
    folder = Path(name).expanduser()
    if folder.is_dir():
        name = str(folder.resolve())
    return {
        "name": name,
        "robot": robot,
        "points": None if points_file is not None else points,
        "seed": seed,
        "points_file": None if points_file is None else str(points_file),
    }


def load_cell_from_spec(spec: Mapping[str, Any]) -> Any:
    """Reload the cell a ``cell`` key describes (:func:`cell_spec`)."""
    from robots.arm.cells import load_cell

    if not isinstance(spec, Mapping) or not isinstance(spec.get("name"), str):
        raise InvalidInputError(f"'cell_spec' must be an object with a 'name' string, found {spec!r}")
    return load_cell(spec["name"], robot=spec.get("robot"), points=spec.get("points"), seed=int(spec.get("seed") or 0))


def _array(data: Mapping[str, Any], key: str, source: str, dtype: Any = np.float64) -> NDArray[Any]:
    if key not in data:
        raise InvalidInputError(f"{source}: expected the key '{key}' of an 'ompl-tamp rtsp --json' result, not found")
    try:
        return np.asarray(data[key], dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{source}: '{key}' is not a numeric array: {exc}") from None


def scene_from_json(
    path: str | Path, cell: Any = None, period: float = 0.02, cell_override: Mapping[str, Any] | None = None
) -> ArmScene:
    """The scene of a saved arm result (``ompl-tamp rtsp --json``).

    The cell and the robot are reloaded from the JSON's ``cell`` key, or from ``cell_override``
    (same form) or a loaded ``cell``; a reloaded cell whose task points differ from the JSON's is
    an error (a different cell, seed or point count).  The motion is the JSON's ``trajectory``,
    resampled every ``period`` s; a result without one (``--no-motion``) shows its configurations
    one after the other, which the page's caption says.
    """
    source = str(path)
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InvalidInputError(f"{source}: no such file") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise InvalidInputError(f"{source}: not a readable JSON file: {exc}") from None
    if not isinstance(data, dict):
        raise InvalidInputError(f"{source}: expected a JSON object, found {type(data).__name__}")
    if cell is None:
        spec = cell_override if cell_override is not None else data.get("cell_spec")
        if spec is None:
            raise InvalidInputError(
                f"{source}: the result names no cell (key 'cell_spec', written by 'ompl-tamp rtsp --json'); "
                "say which with --cell NAME [--robot NAME --points N --seed S]"
            )
        cell = load_cell_from_spec(spec)
    configurations = _array(data, "configurations", source).reshape(-1, cell.arm.dof)
    sequence = _array(data, "sequence", source, np.intp).reshape(-1)
    labels = _array(data, "labels", source, np.intp).reshape(-1)
    home = _array(data, "home", source).reshape(-1)
    if home.size != cell.arm.dof:
        raise InvalidInputError(
            f"{source}: the result is for a {home.size}-joint arm, the cell's {cell.arm.name} has {cell.arm.dof}"
        )
    points = _array(data, "points", source).reshape(-1, 3) if "points" in data else cell.points
    notes: list[str] = []
    used = cell_override if cell_override is not None else data.get("cell_spec")
    from_cell = "points" in data and (not isinstance(used, Mapping) or used.get("points_file") is None)
    if from_cell and (points.shape != cell.points.shape or not np.allclose(points, cell.points, atol=1e-9)):
        raise InvalidInputError(
            f"{source}: the reloaded cell {cell.name} has other task points than the result "
            f"({cell.points.shape[0]} against {points.shape[0]}): a different cell, seed or point count"
        )
    trajectory = data.get("trajectory")
    if isinstance(trajectory, Mapping) and trajectory.get("t"):
        t = np.asarray(trajectory["t"], dtype=np.float64).reshape(-1)
        q = np.asarray(trajectory["q"], dtype=np.float64).reshape(t.size, -1)
        if q.shape[1] != cell.arm.dof:
            raise InvalidInputError(f"{source}: trajectory 'q' has {q.shape[1]} joints, the arm {cell.arm.dof}")
        steps = max(1, math.ceil(t[-1] / period))
        t_new = np.linspace(0.0, t[-1], steps + 1)
        q = np.stack([np.interp(t_new, t, q[:, j]) for j in range(q.shape[1])], axis=1)
        t = t_new
        if data.get("status") != "success":
            notes.append(f"plan status {data.get('status')}: failed segments are left out of the motion")
    else:
        t, q = _poses_timed(home, configurations)
        notes.append(f"no motion in the result: the task configurations are shown {POSE_HOLD_S:g} s apart")
    return ArmScene(
        arm=cell.arm,
        obstacles=tuple(cell.obstacles),
        times=t,
        configurations=q,
        points=points,
        point_clusters=_point_clusters(points.shape[0], sequence, labels),
        visit_order=sequence,
        title=f"{data.get('method', 'plan')} on {cell.name}",
        notes=tuple(notes),
    )
