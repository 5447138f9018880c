"""The whole local correction (repair, bypass, growth, shortcut) stops at its deadline and says so."""

from __future__ import annotations

import itertools
import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from ompl import base as ob

from ompl_ext.multigoal import make_disc_problem
from planners.local_correction import CHECK_CHUNK, _edges_valid_until
from planners.multi_trrt_star import MultiTrrtStar
from robots.disc_robot import signed_distance_2d
from robots.world_file import world_from_dict
from tasks.world_events import obstacle_region

MARKS = [[2, 2], [18, 18], [2, 18], [18, 2]]


class _StepClock:
    """A clock that advances ``step`` per reading: deterministic deadlines in tests."""

    def __init__(self, step: float) -> None:
        self.now, self.step = 0.0, step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def test_chunked_checks_stop_at_the_deadline_and_keep_what_they_checked() -> None:
    calls: list[int] = []

    def edges_valid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        calls.append(len(a))
        return a[:, 0] >= 0.5

    ctx = SimpleNamespace(edges_valid=edges_valid)
    n = 5 * CHECK_CHUNK + 7
    a = np.column_stack([np.linspace(0, 1, n), np.zeros(n)])
    ok, done = _edges_valid_until(ctx, a, a, math.inf, _StepClock(1.0))  # type: ignore[arg-type]
    assert done == n and calls == [n] and np.array_equal(ok, a[:, 0] >= 0.5)
    calls.clear()
    clock = _StepClock(1.0)  # readings 1, 2, 3, ...: the deadline 3.5 allows three chunks
    ok, done = _edges_valid_until(ctx, a, a, 3.5, clock)  # type: ignore[arg-type]
    assert done == 3 * CHECK_CHUNK and calls == [CHECK_CHUNK] * 3
    assert np.array_equal(ok, a[:done, 0] >= 0.5)


def _planner(seed: int) -> tuple[MultiTrrtStar, Any, Any]:
    world = world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": [20, 20]},
            "robot": {"radius": 0.3},
            "landmarks": MARKS,
            "obstacles": [{"type": "box", "center": [6, 6], "size": [3, 3]}],
        }
    )
    problem = make_disc_problem(world, resolution=0.1)
    planner = MultiTrrtStar(problem.si, seed=seed)
    planner.set_param("range", 1.0)
    planner.set_param("initial_temperature", 0.1)
    planner.set_param("max_iterations", 4000)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    planner.solve(ob.timedPlannerTerminationCondition(60.0))
    return planner, problem, world


def _free(obstacles: list[Any], states: np.ndarray, radius: float = 0.3) -> bool:
    pts = [states[:1]]
    for a, b in itertools.pairwise(states):
        n = max(2, math.ceil(np.linalg.norm(b - a) / 0.01))
        pts.append(a + np.linspace(0.0, 1.0, n)[1:, None] * (b - a))
    dense = np.vstack(pts)
    return bool(np.all(signed_distance_2d(tuple(obstacles), dense) - radius > 0))


@pytest.mark.parametrize("seed", [3, 4])
def test_a_correction_past_its_deadline_says_which_step_it_stopped(seed: int) -> None:
    planner, problem, world = _planner(seed)
    old = planner.result().path(0, 1)
    robot = old[max(1, len(old) // 5)]
    middle = old[len(old) // 2]
    blocker = world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": [20, 20]},
            "obstacles": [{"type": "box", "center": middle.tolist(), "size": [3.0, 3.0], "name": "blocker"}],
        }
    ).obstacles
    problem.checker.add_obstacles(list(blocker))
    regions = np.stack([obstacle_region(o, 0.3 + 1e-6) for o in blocker])
    everything = [*world.obstacles, *blocker]
    # no deadline: it runs to its end
    full = planner.local_path_correction(0, 1, robot, regions=regions, old_path=old)
    assert full.deadline_hit == ""
    # a deadline already passed at the first look: every step that looks at it stops
    late = planner.local_path_correction(
        0, 1, robot, regions=regions, old_path=old, deadline_s=0.0, clock=_StepClock(1.0)
    )
    if late.status == "EXACT_SOLUTION":  # the merge alone reached the robot; not shortcut
        assert late.deadline_hit == "shortcut" and "deadline" in late.message
        assert _free(everything, late.path)
        np.testing.assert_allclose(late.path[0], robot)
    else:
        assert late.status == "TIMEOUT" and late.deadline_hit in ("local_repair", "bypass", "growth")
        assert "deadline" in late.message or late.deadline_hit == "growth"
        assert late.grow_iterations == 0  # the growth never started past the deadline
    if full.status == "EXACT_SOLUTION":
        assert _free(everything, full.path)


def test_two_cuts_of_the_old_path_are_corrected_through_the_nodes_between_them() -> None:
    """Obstacles that cut the old path in two places leave valid nodes between the cuts that
    belong to neither side.  Here the merge alone reaches the robot (an open world); the case
    that needs the growth to absorb them (maze1_100 seed 0 event 1 of bench_repair, which failed
    without it) is measured by that benchmark, not here: this is the no-regression check."""
    planner, problem, world = _planner(5)
    old = planner.result().path(0, 1)
    dense = np.vstack([a + np.linspace(0.0, 1.0, 50)[:-1, None] * (b - a) for a, b in itertools.pairwise(old)])
    robot = dense[len(dense) // 10]
    cuts = [dense[int(len(dense) * f)] for f in (0.35, 0.7)]
    blocker = world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": [20, 20]},
            "obstacles": [
                {"type": "box", "center": c.tolist(), "size": [1.2, 1.2], "name": f"cut{i}"} for i, c in enumerate(cuts)
            ],
        }
    ).obstacles
    problem.checker.add_obstacles(list(blocker))
    regions = np.stack([obstacle_region(o, 0.3 + 1e-6) for o in blocker])
    everything = [*world.obstacles, *blocker]
    assert not _free(everything, old)  # the old path is cut
    fixed = planner.local_path_correction(0, 1, robot, regions=regions, old_path=old)
    assert fixed.status == "EXACT_SOLUTION", fixed.message
    np.testing.assert_allclose(fixed.path[0], robot)
    np.testing.assert_allclose(fixed.path[-1], MARKS[1])
    assert _free(everything, fixed.path)
