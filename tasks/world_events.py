"""Obstacles appearing during a multi-goal run: an events file, applied with tree repair (thesis 5.4).

An events file (YAML or JSON) is ``{"events": [{"at_s": SECONDS, "obstacles": [...]}, ...]}``
(or ``at_iteration: N`` instead of ``at_s``; one kind per file).  The obstacles are written
exactly as in a world file's ``obstacles`` list and parsed by the world-file reader (same
checks and messages).  :func:`run_with_events` plans, and at each event adds the obstacles to
the validity checker, repairs the trees over the obstacles' regions
(:meth:`planners.multi_trrt_star.MultiTrrtStar.repair`) and continues to the budget.  Every
event's record says what the repair changed and checks the returned paths independently
(dense samples against the analytic signed distance of every obstacle now known).
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.disc_robot import signed_distance_2d
from robots.errors import InvalidInputError, WorldFileError
from robots.world import Box, Obstacle, World
from robots.world_file import world_from_dict, world_to_dict

FloatArray = NDArray[np.float64]

logger = logging.getLogger(__name__)

__all__ = ["WorldEvent", "count_invalid_paths", "load_events", "obstacle_region", "run_with_events"]


@dataclass(frozen=True)
class WorldEvent:
    """Obstacles that appear at a time (seconds of planning) or at an iteration of the planner."""

    obstacles: tuple[Obstacle, ...]
    at_s: float | None = None
    at_iteration: int | None = None


def load_events(path: str | Path, world: World) -> list[WorldEvent]:
    """Read and check an events file for ``world`` (sorted by their time or iteration)."""
    source = str(path)
    file = Path(path)
    if not file.is_file():
        raise WorldFileError(source, "<file>", "an existing events file", source)
    text = file.read_text(encoding="utf-8")
    try:
        if file.suffix.lower() == ".json":
            data = json.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text)
    except Exception as exc:  # a parse error: name the file and the parser's words
        raise WorldFileError(source, "<root>", "valid YAML or JSON", str(exc)) from None
    return events_from_dict(data, world, source)


def events_from_dict(data: object, world: World, source: str = "<events>") -> list[WorldEvent]:
    if not isinstance(data, Mapping):
        raise WorldFileError(source, "<root>", "a mapping with the key 'events'", type(data).__name__)
    for key in data:
        if key != "events":
            raise WorldFileError(source, str(key), "only the field 'events'", key)
    items = data.get("events")
    if not isinstance(items, Sequence) or isinstance(items, str) or not items:
        raise WorldFileError(source, "events", "a non-empty list of {at_s | at_iteration, obstacles}", items)
    base = world_to_dict(world)
    events: list[WorldEvent] = []
    kinds: set[str] = set()
    for k, item in enumerate(items):
        where = f"events[{k}]"
        if not isinstance(item, Mapping):
            raise WorldFileError(source, where, "a mapping {at_s | at_iteration, obstacles}", item)
        for key in item:
            if key not in ("at_s", "at_iteration", "obstacles"):
                raise WorldFileError(source, f"{where}.{key}", "one of the fields at_s, at_iteration, obstacles", key)
        has_s, has_it = "at_s" in item, "at_iteration" in item
        if has_s == has_it:
            raise WorldFileError(source, where, "exactly one of at_s and at_iteration", dict(item))
        kinds.add("at_s" if has_s else "at_iteration")
        at = item["at_s"] if has_s else item["at_iteration"]
        if isinstance(at, bool) or not isinstance(at, int | float) or not math.isfinite(at) or at < 0:
            raise WorldFileError(source, f"{where}.{'at_s' if has_s else 'at_iteration'}", "a number >= 0", at)
        if has_it and int(at) != at:
            raise WorldFileError(source, f"{where}.at_iteration", "an integer >= 0", at)
        raw = item.get("obstacles")
        if not isinstance(raw, Sequence) or isinstance(raw, str) or not raw:
            raise WorldFileError(source, f"{where}.obstacles", "a non-empty list of obstacles", raw)
        names = [
            {**o, "name": o.get("name", f"event{k}_{i}")} if isinstance(o, Mapping) else o for i, o in enumerate(raw)
        ]
        spec = {**base, "obstacles": [*base.get("obstacles", []), *names]}
        try:
            parsed = world_from_dict(spec, source=f"{source} {where}")
        except WorldFileError as exc:
            raise WorldFileError(
                source, f"{where}.obstacles", "obstacles written as in a world file", str(exc)
            ) from None
        new = parsed.obstacles[len(world.obstacles) :]
        events.append(WorldEvent(tuple(new), float(at) if has_s else None, int(at) if has_it else None))
    if len(kinds) > 1:
        raise WorldFileError(source, "events", "one kind of trigger per file (at_s or at_iteration)", sorted(kinds))
    return sorted(events, key=lambda e: e.at_s if e.at_s is not None else float(e.at_iteration or 0))


def obstacle_region(obstacle: Obstacle, robot_radius: float, margin: float = 0.0) -> FloatArray:
    """The (2, 2) box [low, high] of 2-D states whose validity the obstacle can change: its
    footprint's bounding box grown by the robot's radius and ``margin``."""
    shape = obstacle.shape
    center = obstacle.pose[:2, 3]
    rot = obstacle.pose[:2, :2]
    if isinstance(shape, Box):
        half = np.abs(rot) @ np.array(shape.half_extents[:2])
    elif hasattr(shape, "radius"):
        half = np.full(2, float(shape.radius))
    elif hasattr(shape, "vertices"):
        pts = np.asarray(shape.vertices, dtype=np.float64) @ rot.T + center
        grow = robot_radius + margin
        return np.array([pts.min(axis=0) - grow, pts.max(axis=0) + grow])
    else:
        raise InvalidInputError(f"obstacle '{obstacle.name}': a 2-D event takes boxes, circles, cylinders, polygons")
    grow = half + robot_radius + margin
    return np.array([center - grow, center + grow])


def count_invalid_paths(
    world_low: FloatArray,
    world_high: FloatArray,
    obstacles: Sequence[Obstacle],
    radius: float,
    paths: Mapping[tuple[int, int], FloatArray],
    spacing: float,
) -> int:
    """Unordered pairs whose path leaves the bounds or touches an obstacle (dense analytic check)."""
    bad = 0
    for (i, j), states in paths.items():
        if i > j:
            continue
        pts = [states[:1]]
        for a, b in itertools.pairwise(states):
            n = max(2, math.ceil(float(np.linalg.norm(b - a)) / spacing) + 1)
            pts.append(a + np.linspace(0.0, 1.0, n)[1:, None] * (b - a))
        dense = np.vstack(pts)
        inside = bool(np.all((dense >= world_low) & (dense <= world_high)))
        clear = bool(np.all(signed_distance_2d(tuple(obstacles), dense) - radius > 0)) if obstacles else True
        bad += int(not (inside and clear))
    return bad


def _plan_until(
    planner: Any, started: float, deadline_s: float, until_iteration: int | None, recorder: Any = None
) -> Any:
    """One ``solve`` until the deadline (seconds since ``started``) or the iteration count; None if none is left.

    ``recorder``: polled at each termination check (``poll()``, see
    :class:`tasks.multigoal_animation.FrameRecorder`); without one the C++ timed condition is used."""
    from ompl import base as ob

    remaining = deadline_s - (time.perf_counter() - started)
    if remaining <= 0:
        return None
    left = 0
    if until_iteration is not None:
        left = until_iteration - planner.iterations
        if left <= 0:
            return None
    planner.set_param("max_iterations", left)
    if recorder is None:
        return planner.solve(ob.timedPlannerTerminationCondition(remaining))
    end = time.perf_counter() + remaining

    def stop() -> bool:
        recorder.poll()
        return time.perf_counter() >= end

    ptc = ob.PlannerTerminationCondition(stop)
    try:
        return planner.solve(ptc)
    finally:
        del ptc


def run_with_events(
    planner: Any,
    checker: Any,
    world: World,
    events: list[WorldEvent],
    seconds: float,
    iterations: int = 0,
    recorder: Any = None,
) -> tuple[Any, list[dict[str, Any]]]:
    """Plan for ``seconds`` (and at most ``iterations`` of Algorithm 1 when > 0), applying each
    event when its time or iteration comes (or when planning ends earlier, e.g. all pairs
    connected with ``stop_when_connected``), then continue to the budget.

    Returns the last ``solve`` status and one record per event (the JSON of ``ompl-tamp
    multigoal --events``).  The final result is that of the changed world.  ``recorder`` (a
    :class:`tasks.multigoal_animation.FrameRecorder`) is polled while planning and told about
    each event (``before_event`` with the new obstacles, ``after_event`` after the repair).
    """
    records: list[dict[str, Any]] = []
    started = time.perf_counter()
    status = None
    budget_it = iterations if iterations > 0 else None
    spacing = max(float(np.max(world.high - world.low)) / 4000.0, 1e-4)
    for event in events:
        deadline = seconds if event.at_s is None else min(seconds, event.at_s)
        targets = [x for x in (budget_it, event.at_iteration) if x is not None]
        until = min(targets) if targets else None
        planned = _plan_until(planner, started, deadline, until, recorder)
        status = planned if planned is not None else status
        if planner.context is None:  # an event before any planning: one iteration builds the trees
            status = _plan_until(
                planner, started, time.perf_counter() - started + max(seconds, 1.0), planner.iterations + 1
            )
        at = time.perf_counter() - started
        if recorder is not None:
            recorder.before_event(event.obstacles)
        checker.add_obstacles(list(event.obstacles))
        regions = np.stack([obstacle_region(o, checker.radius, checker.grid_spacing) for o in event.obstacles])
        report = planner.repair(regions)
        result = planner.result()
        records.append(
            {
                "at_s": at,
                "at_iteration": int(planner.iterations),
                "obstacles": len(event.obstacles),
                "repair_time_s": report.time_s,
                "invalidated_nodes": report.invalidated_nodes,
                "orphans": report.orphans,
                "reconnected_orphans": report.reconnected_orphans,
                "removed_nodes": report.removed_nodes,
                "dropped_connections": report.dropped_connections,
                "invalid_pairs": [list(p) for p in report.invalid_pairs],
                "pairs_connected": result.pairs_connected,
                "mean_pair_cost": result.mean_pair_cost(),
                "invalid_paths": count_invalid_paths(
                    world.low, world.high, checker.obstacles, checker.radius, result.paths, spacing
                ),
            }
        )
        if recorder is not None:
            recorder.after_event(event.obstacles, records[-1])
        logger.info("event at %.2f s: %d obstacles, repair %.3f s", at, len(event.obstacles), report.time_s)
    planned = _plan_until(planner, started, seconds, budget_it, recorder)
    status = planned if planned is not None else status
    planner.set_param("max_iterations", iterations)
    return status, records
