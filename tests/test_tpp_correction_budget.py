"""The local correction's wait budget is a hard bound up to one bounded step (issue 13).

Session 8 measured a clutter correction of 51 ms against its 50 ms budget: the deadline was
looked at only between the chunks of collision checks and before the shortcut, so the merges
of the trees after the last chunk and the whole shortcut ran past it.  Here a work clock makes
the steps' costs deterministic (every collision check, merge and shortcut pass advances it by a
fixed amount; reading it advances it a little), and every deadline between 0 and the whole
correction's duration must be kept to within the longest single step.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from ompl import base as ob

import planners.dynamic_ops as dynamic_ops
import planners.local_correction as local_correction
from ompl_ext.multigoal import make_disc_problem
from planners.multi_trrt_star import MultiTrrtStar
from robots.disc_robot import signed_distance_2d
from robots.world_file import world_from_dict
from tasks.world_events import obstacle_region

MARKS = [[2, 2], [18, 18], [2, 18], [18, 2]]
EDGE = 2e-5
"""Seconds per edge or state check (a chunk of 256: 5 ms)."""
MERGE = 5e-3
"""Seconds per merge of the pair's trees."""
SHORTCUT_PASS = 1e-3
"""Seconds per shortcut pass."""
READ = 1e-6
"""Seconds per reading of the clock."""


class WorkClock:
    def __init__(self) -> None:
        self.now = 0.0
        self.starts: list[tuple[str, float]] = []
        self.part_of = ""
        """The step the checks now belong to (the attachment after a merge is the merge's end)."""

    def __call__(self) -> float:
        self.now += READ
        return self.now

    def spend(self, what: str, units: float) -> None:
        self.starts.append((self.part_of or what, self.now))
        self.now += units


CASES = {
    # the merge reaches the robot: local repair, one merge, the shortcut passes
    "merge": (3, 3000, 0.1, 0.5, [4.0, 4.0]),
    # a wall across a sparse pair of trees: the bypass edges, a second merge, the growth
    "bypass": (4, 1000, 0.1, 0.3, [0.6, 8.0]),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request: Any) -> dict[str, Any]:
    seed, iterations, robot_at, block_at, size = CASES[request.param]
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
    planner.set_param("max_iterations", iterations)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    planner.solve(ob.timedPlannerTerminationCondition(60.0))
    old = planner.result().path(0, 1)
    dense = np.vstack([a + np.linspace(0.0, 1.0, 30)[:-1, None] * (b - a) for a, b in itertools.pairwise(old)])
    blocker = world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": [20, 20]},
            "obstacles": [
                {"type": "box", "center": dense[int(len(dense) * block_at)].tolist(), "size": size, "name": "blocker"}
            ],
        }
    ).obstacles
    problem.checker.add_obstacles(list(blocker))
    regions = np.stack([obstacle_region(o, 0.3 + 1e-6) for o in blocker])
    return {
        "name": request.param,
        "planner": planner,
        "old": old,
        "robot": dense[int(len(dense) * robot_at)],
        "regions": regions,
        "obstacles": [*world.obstacles, *blocker],
    }


def _correct(case: dict[str, Any], deadline_s: float | None, monkeypatch: Any) -> tuple[Any, WorkClock]:
    clock = WorkClock()
    planner = case["planner"]
    ctx = planner.context

    def costed(what: str, check: Any) -> Any:
        def run(*arrays: np.ndarray) -> np.ndarray:
            clock.spend(what, EDGE * len(arrays[0]))
            return np.asarray(check(*arrays))

        return run

    merge = local_correction.merge_pair_trees
    shortcut = dynamic_ops.shortcut_path

    def merge_costed(*args: Any, **kwargs: Any) -> Any:
        clock.spend("merge", MERGE)
        return merge(*args, **kwargs)

    def shortcut_costed(*args: Any, **kwargs: Any) -> Any:
        clock.spend("shortcut", SHORTCUT_PASS)
        return shortcut(*args, **kwargs)

    monkeypatch.setattr(
        planner,
        "context",
        replace(ctx, edges_valid=costed("edges", ctx.edges_valid), states_valid=costed("states", ctx.states_valid)),
    )
    attach = local_correction._attach

    def attach_after_merge(*args: Any, **kwargs: Any) -> Any:
        clock.part_of = "attach"
        try:
            return attach(*args, **kwargs)
        finally:
            clock.part_of = ""

    monkeypatch.setattr(local_correction, "merge_pair_trees", merge_costed)
    monkeypatch.setattr(local_correction, "_attach", attach_after_merge)
    monkeypatch.setattr(dynamic_ops, "shortcut_path", shortcut_costed)
    planner.rng = np.random.default_rng(0)
    fix = planner.local_path_correction(
        0, 1, case["robot"], regions=case["regions"], old_path=case["old"], deadline_s=deadline_s, clock=clock
    )
    monkeypatch.undo()
    return fix, clock


def _free(obstacles: list[Any], states: np.ndarray, radius: float = 0.3) -> bool:
    pts = [states[:1]]
    for a, b in itertools.pairwise(states):
        n = max(2, math.ceil(np.linalg.norm(b - a) / 0.01))
        pts.append(a + np.linspace(0.0, 1.0, n)[1:, None] * (b - a))
    return bool(np.all(signed_distance_2d(tuple(obstacles), np.vstack(pts)) - radius > 0))


def test_every_deadline_is_kept_to_within_one_step(case: dict[str, Any], monkeypatch: Any) -> None:
    full, clock = _correct(case, None, monkeypatch)
    merges = sum(kind == "merge" for kind, _ in clock.starts)
    assert full.deadline_hit == ""
    if case["name"] == "merge":
        assert full.status == "EXACT_SOLUTION" and merges == 1
        assert sum(kind == "shortcut" for kind, _ in clock.starts) >= 2  # the shortcut takes several passes
    else:
        assert full.repair is not None and full.repair.bypass_edges > 0 and merges >= 2
    # the robot's attachment ends a merge: at most its neighbours and 64 wider candidates
    longest_step = max(MERGE + 200 * EDGE, SHORTCUT_PASS, EDGE * local_correction.CHECK_CHUNK)
    stopped_in = set()
    for deadline_s in np.linspace(0.0, full.time_s, 30):
        fix, clock = _correct(case, float(deadline_s), monkeypatch)
        stopped_in.add(fix.deadline_hit)
        # no step starts past the deadline (the attachment is the end of the merge before it), so
        # none ends later than one step after it
        late = [(kind, t) for kind, t in clock.starts if t >= deadline_s + 20 * READ and kind != "attach"]
        assert not late, (deadline_s, late, fix.message)
        assert fix.time_s <= deadline_s + longest_step + 100 * READ, (deadline_s, fix.time_s, fix.message)
        if fix.status == "EXACT_SOLUTION":
            assert _free(case["obstacles"], fix.path)
            np.testing.assert_allclose(fix.path[0], case["robot"])
    assert len(stopped_in - {""}) >= 2, stopped_in  # the deadlines stopped several different steps
