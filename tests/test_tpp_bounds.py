"""Session 8b: a tour always ends (its drive-loop and event bounds are recorded in the result),
and the sensor's culled, batched ray casting agrees with casting against every obstacle."""

from __future__ import annotations

import math

import numpy as np

from robots.geometry2d import obstacle_signed_distance
from robots.world import Box, Obstacle, Polygon, Sphere, World, pose_from_xyz_rpy
from tasks.tpp.motion import MotionOptions, ScratchMotionLayer
from tasks.tpp.sensing import RangeSensor
from tasks.tpp.tour import TourOptions, run_tour

FAST = MotionOptions(connect_time_s=60.0, correction_time_s=10.0, range=0.3)


def _box(name: str, cx: float, cy: float, sx: float, sy: float, hidden: bool = False) -> Obstacle:
    return Obstacle(name, Box((sx / 2, sy / 2, 1.0)), pose_from_xyz_rpy((cx, cy)), hidden)


def _corridor(hidden_box: bool) -> World:
    """Base and one landmark 6 apart in an open 8 x 4 room; a hidden box may stand between them."""
    obstacles = (_box("box", 4.0, 2.0, 0.6, 0.6, hidden=True),) if hidden_box else ()
    marks = np.array([[1.0, 2.0], [7.0, 2.0]])
    return World(
        "corridor", 2, np.zeros(2), np.array([8.0, 4.0]), obstacles, marks, ("base", "l1"),
        robot_radius=0.2, sensing_range=2.0,
    )  # fmt: skip


def _reference_scan(sensor: RangeSensor, origin: np.ndarray, heading: float, obstacles: list[Obstacle]):  # type: ignore[no-untyped-def]
    """Sphere tracing against every obstacle, one ray at a time (the definition)."""
    seen, hits, ends = set(), [], []
    for direction in sensor.directions(heading):
        travelled, hit = 0.0, False
        for _ in range(sensor.max_steps):
            point = (origin + direction * travelled)[None]
            dist = [float(obstacle_signed_distance(o, point)[0]) for o in obstacles]
            k = int(np.argmin(dist))
            if dist[k] <= sensor.hit_tolerance:
                hit = travelled < sensor.range
                if hit:
                    seen.add(k)
                break
            travelled += dist[k]
            if travelled >= sensor.range:
                break
        hits.append(hit)
        ends.append(origin + direction * min(travelled, sensor.range))
    return seen, np.array(hits), np.array(ends)


def test_culled_batched_scan_matches_casting_against_every_obstacle() -> None:
    rng = np.random.default_rng(8)
    obstacles = []
    for k in range(45):  # boxes (rotated), discs and triangles over a 40 x 40 world; most out of range
        cx, cy = rng.uniform(0, 40, 2)
        kind = k % 3
        if kind == 0:
            shape: Box | Sphere | Polygon = Box((rng.uniform(0.2, 1.5), rng.uniform(0.2, 1.5), 1.0))
        elif kind == 1:
            shape = Sphere(float(rng.uniform(0.2, 1.0)))
        else:
            shape = Polygon(((-0.8, -0.5), (0.9, -0.4), (0.1, 0.9)))
        obstacles.append(Obstacle(f"o{k}", shape, pose_from_xyz_rpy((cx, cy), (0.0, 0.0, rng.uniform(-3, 3)))))
    sensor = RangeSensor(6.0, math.radians(240.0), rays=15)
    for trial in range(4):
        origin, heading = rng.uniform(5, 35, 2), float(rng.uniform(-math.pi, math.pi))
        scan = sensor.scan(origin, heading, obstacles)
        seen, hits, ends = _reference_scan(sensor, origin, heading, obstacles)
        assert set(scan.seen) == seen, trial
        assert np.array_equal(scan.hits, hits), trial
        assert np.max(np.abs(scan.ends - ends)) <= 2 * sensor.hit_tolerance, trial
    # nothing within range: every ray ends at the range, no hit
    far = sensor.scan(np.array([-100.0, -100.0]), 0.0, obstacles)
    assert far.seen == () and not far.hits.any()
    assert np.allclose(np.linalg.norm(far.ends - np.array([-100.0, -100.0]), axis=1), sensor.range)


def test_the_drive_loop_bound_ends_the_tour_and_says_so() -> None:
    world = _corridor(hidden_box=False)
    result = run_tour(world, ScratchMotionLayer(world, 1, FAST), TourOptions(anytime=False, speed=1.0, max_steps=7))
    assert result.status == "ABORTED" and result.drive_steps == 7
    assert "max_steps 7" in result.abort_reason
    assert result.to_json()["abort_reason"] == result.abort_reason
    # the robot stopped where the bound caught it: at most 7 steps of half the robot radius
    assert result.executed_length <= 7 * 0.1 + 1e-9 and result.executed_order == [0]


def test_the_automatic_bound_leaves_a_normal_tour_alone_and_the_event_bound_is_recorded() -> None:
    world = _corridor(hidden_box=True)
    done = run_tour(world, ScratchMotionLayer(world, 2, FAST), TourOptions(anytime=False, speed=1.0))
    assert done.status == "COMPLETED" and done.abort_reason == ""
    assert 0 < done.drive_steps < 20 * math.ceil(done.initial_length / 0.1) + 1000
    capped = run_tour(
        world,
        ScratchMotionLayer(world, 2, FAST),
        TourOptions(anytime=False, speed=1.0, policy="from-scratch", max_events=0),
    )
    assert capped.status == "ABORTED" and "max_events = 0" in capped.abort_reason
