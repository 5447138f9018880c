"""The robot's waits for the planner in a DA-TPP tour: bounded by the wait budget or recorded with a cause.

Properties, on seeded tours of a small world: every wait is at most the budget or says why it is
longer; the simulated time is exactly the driving time plus the waits (no planner time hidden);
the executed path keeps the robot's radius from every obstacle of the TRUE world, by a distance
computation of its own (not the tour's checker).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from robots.world import Box, Obstacle, World, pose_from_xyz_rpy
from tasks.tpp.base_planner import path_length
from tasks.tpp.motion import Correction, MotionOptions, ScratchMotionLayer
from tasks.tpp.repairing import RepairingMotionLayer, repair_available
from tasks.tpp.tour import TourOptions, TourResult, run_tour

FAST = MotionOptions(connect_time_s=60.0, correction_time_s=10.0, range=0.3)
BUDGET = 0.05


def _box(name: str, cx: float, cy: float, sx: float, sy: float, hidden: bool = False) -> Obstacle:
    return Obstacle(name, Box((sx / 2, sy / 2, 1.0)), pose_from_xyz_rpy((cx, cy)), hidden)


def _world(sensing_range: float = 2.5) -> World:
    """A 10 x 6 room with a block in the middle and a hidden wall across the lower corridor."""
    obstacles = (_box("block", 5.0, 3.0, 6.0, 3.0), _box("blocker", 5.0, 0.75, 0.4, 1.5, hidden=True))
    marks = np.array([[1.0, 0.75], [9.0, 0.75], [9.0, 5.25], [1.0, 5.25]])
    return World(
        "ring",
        2,
        np.zeros(2),
        np.array([10.0, 6.0]),
        obstacles,
        marks,
        ("base", "l1", "l2", "l3"),
        robot_radius=0.2,
        sensing_range=sensing_range,
    )


def _clearance(world: World, points: np.ndarray) -> np.ndarray:
    """Distance from each point to the nearest axis-aligned box of the TRUE world (the bounds
    hold the disc's centre, as in the planners' state space)."""
    assert np.all((points >= world.low) & (points <= world.high))
    out = np.full(len(points), np.inf)
    for o in world.obstacles:  # hidden ones too
        half = np.asarray(o.shape.half_extents[:2])  # type: ignore[union-attr]
        gap = np.maximum(np.abs(points - o.pose[:2, 3]) - half, 0.0)
        out = np.minimum(out, np.linalg.norm(gap, axis=1))
    return out


def _dense(path: np.ndarray, spacing: float) -> np.ndarray:
    parts = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(1, math.ceil(float(np.linalg.norm(b - a)) / spacing))
        parts.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.vstack(parts)


def _check_waits_and_time(result: TourResult, options: TourOptions) -> None:
    for wait in result.waits:
        assert wait["duration_s"] > 0 and wait["cause"]
        if wait["duration_s"] > options.wait_budget_s + 1e-9:
            assert wait["detail"], wait  # longer than the budget: it says why
    assert result.max_wait_s == max([0.0, *(w["duration_s"] for w in result.waits)])
    # nothing hidden: simulated time = driving + waits
    driving = path_length(result.executed_path) / options.speed
    assert result.simulated_time_s == pytest.approx(driving + sum(w["duration_s"] for w in result.waits), rel=1e-9)
    # the waits do not overlap and lie within the run
    starts = [w["time_s"] for w in result.waits]
    assert starts == sorted(starts)
    for a, b in zip(result.waits[:-1], result.waits[1:], strict=True):
        assert a["time_s"] + a["duration_s"] <= b["time_s"] + 1e-9


@pytest.mark.skipif(not repair_available()[0], reason="needs the tree repair operations of the tree repair issue")
@pytest.mark.parametrize(("seed", "sensing"), [(2, 2.5), (5, 0.9)])
def test_waits_are_bounded_or_explained_and_the_executed_path_is_collision_free(seed: int, sensing: float) -> None:
    world = _world(sensing)
    options = TourOptions(anytime=False, speed=1.0, wait_budget_s=BUDGET, seed=seed)
    result = run_tour(world, RepairingMotionLayer(world, seed, FAST), options)
    assert result.status == "COMPLETED", result.events
    assert sorted(result.executed_order[1:-1]) == [1, 2, 3] and result.executed_order[-1] == 0
    _check_waits_and_time(result, options)
    dense = _dense(result.executed_path, 0.01)
    assert np.min(_clearance(world, dense)) >= world.robot_radius - 1e-6
    assert result.collisions == 0


class _SlowCorrections(ScratchMotionLayer):
    """The scratch layer whose local corrections are charged ``charged_s`` of planner time."""

    charged_s = 0.0

    def correct(self, *args, **kwargs) -> Correction:  # type: ignore[no-untyped-def]
        fix = super().correct(*args, **kwargs)
        return replace(fix, time_s=self.charged_s)


@pytest.mark.parametrize("charged", [0.01, 0.3])
def test_the_robot_drives_on_while_it_corrects_and_waits_only_for_the_rest(charged: float) -> None:
    """With a long free route ahead, the correction is planned 2 x the budget of driving ahead:
    the robot waits there only for what the correction took beyond that."""
    world = _world(2.5)
    layer = _SlowCorrections(world, 3, FAST)
    layer.charged_s = charged
    options = TourOptions(anytime=False, speed=1.0, wait_budget_s=BUDGET, eta_d=100.0, seed=3)
    result = run_tour(world, layer, options)
    assert result.status == "COMPLETED", result.events
    corrections = [e for e in result.events if e.kind == "local_correction"]
    assert corrections and all(e.duration_s == charged for e in corrections)
    waits = [w for w in result.waits if w["cause"].startswith("local_correction")]
    lead = 2.0 * BUDGET  # seconds of driving to the correction's start
    if charged <= lead:
        assert waits == []
    else:
        assert len(waits) >= 1
        assert all(w["duration_s"] == pytest.approx(charged - lead, abs=1e-6) for w in waits)
        assert all("correction" in w["detail"] for w in waits)
    _check_waits_and_time(result, options)
