"""Re-growth at the node cap and the repair's clock (issue 12, session 9); seeded, behavioural.

Budgets are iteration caps (time budgets set high), so the outcomes do not depend on the load.
"""

from __future__ import annotations

import itertools
import math
import time
from typing import Any

import numpy as np
import pytest
from ompl import base as ob

from ompl_ext.multigoal import make_disc_problem
from planners.insertion import remove_nodes
from planners.multi_trrt_options import MultiTrrtOptions
from planners.multi_trrt_star import MultiTrrtStar
from planners.pruning import best_path_slots
from planners.regrowth import disconnected_pairs
from robots.disc_robot import signed_distance_2d
from robots.errors import InvalidInputError
from robots.world_file import world_from_dict
from tasks.world_events import obstacle_region

RADIUS = 0.3
CLUTTER = [
    {"type": "box", "center": [7, 7], "size": [3, 3]},
    {"type": "box", "center": [13, 12], "size": [2, 5]},
    {"type": "circle", "center": [6, 14], "radius": 1.5},
]
WALL = [
    {"type": "box", "center": [10, 4], "size": [1, 8]},
    {"type": "box", "center": [10, 16.5], "size": [1, 7]},
]


def _world(obstacles: list[dict[str, Any]], marks: list[list[float]]) -> Any:
    return world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": [20, 20]},
            "robot": {"radius": RADIUS},
            "landmarks": marks,
            "obstacles": obstacles,
        }
    )


def _planner(world: Any, seed: int, iterations: int) -> tuple[MultiTrrtStar, Any]:
    problem = make_disc_problem(world, resolution=0.1)
    planner = MultiTrrtStar(problem.si, seed=seed)
    planner.set_param("range", 1.0)
    planner.set_param("initial_temperature", 0.1)
    planner.set_param("max_iterations", iterations)
    planner.set_param("regrow_time_s", 60.0)
    planner.set_param("regrow_iterations", 3000)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    planner.solve(ob.timedPlannerTerminationCondition(60.0))
    planner._problem = problem  # keep the OMPL objects alive with the planner
    return planner, problem


def test_deleting_connection_leaves_off_every_best_path_keeps_every_pair_cost() -> None:
    """:func:`best_path_slots` marks every node of every best pair path: deleting all the
    childless connection nodes it leaves unmarked (most of them) changes no pair's tree cost."""
    planner, _ = _planner(_world(CLUTTER, [[2, 2], [18, 18], [2, 18], [18, 2]]), 3, 1500)
    ctx = planner.context
    assert ctx is not None and planner.result().all_connected
    forest = ctx.forest
    before = np.array(planner._pair_tree_costs())
    mask = best_path_slots(ctx)
    alive = np.flatnonzero(forest.alive)
    leaves = alive[(forest.child_counts[alive] == 0) & ctx.connections.connection_mask(alive)]
    off_path = leaves[~mask[leaves]]
    assert off_path.size > 0 and off_path.size > leaves.size // 2  # the connection leaves are mostly redundant
    remove_nodes(ctx, off_path)
    planner._pair_cache = None
    after = np.array(planner._pair_tree_costs())
    np.testing.assert_allclose(after, before, rtol=0, atol=1e-9)
    assert planner.invariant_violations() == []


@pytest.mark.parametrize("seed", [0])
def test_regrowth_at_the_node_cap_reconnects_a_cut_pair_within_the_cap(seed: int) -> None:
    """With the trees at N_max, an obstacle in a wall's gap cuts the pair; the re-growth (at the
    cap: it takes the least useful childless nodes, connection leaves off every best path
    included, never its own new nodes) reconnects it, the cap holds, and no path crosses the box."""
    planner, problem = _planner(_world(WALL, [[5, 10.5], [15, 10.5]]), seed, 3000)
    ctx = planner.context
    assert ctx is not None and planner.result().all_connected
    cap = ctx.forest.node_count
    planner.set_param("max_nodes", cap)
    planner.set_param("max_iterations", 300)
    planner.solve(ob.timedPlannerTerminationCondition(60.0))  # at the cap
    assert ctx.forest.node_count <= cap
    new = list(_world([{"type": "box", "center": [10, 10.5], "size": [3, 2.0]}], []).obstacles)
    problem.checker.add_obstacles(new)
    regions = np.stack([obstacle_region(o, RADIUS, problem.checker.grid_spacing) for o in new])
    report = planner.repair(regions)
    assert report.regrowth_pairs, "the box in the gap cuts a pair (else the test shows nothing)"
    assert disconnected_pairs(planner) == []
    assert ctx.forest.node_count <= cap
    assert planner.invariant_violations() == []
    result = planner.result()
    obstacles = tuple(problem.checker.obstacles)
    for states in result.paths.values():
        dense = np.vstack([a + np.linspace(0, 1, 50)[:, None] * (b - a) for a, b in itertools.pairwise(states)])
        assert np.all(signed_distance_2d(obstacles, dense) - RADIUS > 0)
    assert all(math.isfinite(c) for c in result.cost_matrix[np.triu_indices(2, 1)])


def test_repair_clock_selects_cpu_time_and_rejects_unknown_clocks() -> None:
    assert MultiTrrtOptions().repair_clock_fn() is time.perf_counter
    assert MultiTrrtOptions(repair_clock="cpu").repair_clock_fn() is time.process_time
    with pytest.raises(InvalidInputError, match="repair_clock"):
        MultiTrrtOptions(repair_clock="gpu")
    planner, _ = _planner(_world([], [[2, 2], [18, 18]]), 0, 200)
    planner.set_param("repair_clock", "cpu")
    assert planner.options.repair_clock_fn() is time.process_time
    with pytest.raises(InvalidInputError, match="repair_clock"):
        planner.set_param("repair_clock", "sundial")


def test_pruning_of_connection_leaves_off_every_best_path_caps_nodes_and_never_raises_a_cost() -> None:
    """``prune_connection_leaves``: at the cap, pruning may take childless connection nodes off
    every best path (it does), the count never exceeds N_max, no best pair cost rises, and the
    trees stay valid."""
    planner, _ = _planner(_world(CLUTTER, [[2, 2], [18, 18], [2, 18], [18, 2]]), 4, 1500)
    ctx = planner.context
    assert ctx is not None and planner.result().all_connected
    cap = ctx.forest.node_count
    planner.set_param("max_nodes", cap)
    planner.set_param("prune_refresh", 16)
    planner.set_param("prune_connection_leaves", True)
    connections_before = len(ctx.connections)
    previous = planner.result().tree_costs
    assert previous is not None
    dropped = 0
    for _ in range(4):
        a0, b0, _, _ = ctx.connections.arrays()
        ends = np.concatenate([a0, b0])
        where = ctx.forest.positions[ends].copy()
        planner.set_param("max_iterations", 400)
        planner.solve(ob.timedPlannerTerminationCondition(30.0))
        # gone, or its slot reused by another node
        moved = np.any(ctx.forest.positions[ends] != where, axis=1)
        dropped += int(np.count_nonzero(~ctx.forest.alive[ends] | moved))
        assert ctx.forest.node_count <= cap
        tree_costs = planner.result().tree_costs
        assert tree_costs is not None
        assert np.all(tree_costs <= previous + 1e-9)
        previous = tree_costs
        assert planner.invariant_violations() == []
    assert dropped > 0, "some connection leaves off every best path were pruned"
    assert connections_before > 0 and ctx.pruned > 0
