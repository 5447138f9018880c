"""Repair quality (issue 12): frontier bridges, re-growth, local correction growth; seeded, behavioural.

Every returned path is checked independently: dense samples against the analytic signed
distance of every obstacle (not the planner's checker).  Budgets are iteration caps (time
budgets set high), so the outcomes do not depend on the machine's load.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from ompl import base as ob

from ompl_ext.multigoal import make_disc_problem
from ompl_ext.validity import check_edges
from planners.grid_reference import grid_connectivity
from planners.multi_trrt_star import MultiTrrtStar
from robots.disc_robot import signed_distance_2d
from robots.world_file import world_from_dict
from tasks.world_events import obstacle_region

BOUNDS = {"low": [0, 0], "high": [20, 20]}
RADIUS = 0.3
# a block in the middle: two ways between the left and the right landmarks (above, below)
BLOCK = [{"type": "box", "center": [10, 10], "size": [8, 12]}]
# a wall at x = 10 with one gap at y in (8, 13)
WALL = [
    {"type": "box", "center": [10, 4], "size": [1, 8]},
    {"type": "box", "center": [10, 16.5], "size": [1, 7]},
]


def _world(obstacles: list[dict[str, Any]], marks: list[list[float]]) -> Any:
    return world_from_dict({"bounds": BOUNDS, "robot": {"radius": RADIUS}, "landmarks": marks, "obstacles": obstacles})


def _planner(world: Any, seed: int, iterations: int) -> tuple[MultiTrrtStar, Any]:
    problem = make_disc_problem(world, resolution=0.1)
    planner = MultiTrrtStar(problem.si, seed=seed)
    planner.set_param("range", 1.0)
    planner.set_param("initial_temperature", 0.1)
    planner.set_param("max_iterations", iterations)
    # iteration budgets only: the outcome must not depend on the machine's load
    planner.set_param("regrow_time_s", 60.0)
    planner.set_param("regrow_iterations", 3000)
    planner.set_param("correction_grow_time_s", 60.0)
    planner.set_param("correction_grow_iterations", 3000)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    planner.solve(ob.timedPlannerTerminationCondition(60.0))
    planner._problem = problem  # keep the OMPL objects alive with the planner
    return planner, problem


def _add(problem: Any, specs: list[dict[str, Any]]) -> tuple[list[Any], np.ndarray]:
    new = list(_world(specs, []).obstacles)
    problem.checker.add_obstacles(new)
    regions = np.stack([obstacle_region(o, RADIUS, problem.checker.grid_spacing) for o in new])
    return list(problem.checker.obstacles), regions


def _free(obstacles: list[Any], states: np.ndarray, spacing: float = 0.01) -> bool:
    pts = [states[:1]]
    for a, b in itertools.pairwise(states):
        n = max(2, math.ceil(np.linalg.norm(b - a) / spacing))
        pts.append(a + np.linspace(0.0, 1.0, n)[1:, None] * (b - a))
    dense = np.vstack(pts)
    inside = bool(np.all((dense >= 0) & (dense <= 20)))
    return inside and bool(np.all(signed_distance_2d(tuple(obstacles), dense) - RADIUS > 0))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_way_around_is_found_and_no_path_crosses_the_obstacle(seed: int) -> None:
    marks = [[2, 10], [18, 10], [10, 1.5]]
    planner, problem = _planner(_world(BLOCK, marks), seed, 2500)
    before = planner.result()
    assert before.all_connected
    cap = planner.forest.node_count
    planner.set_param("max_nodes", cap)  # pruning at the cap during the re-growth
    # close the way the best 0-1 path takes (above or below the block) with a full-width wall
    path = before.path(0, 1)
    above = float(np.mean(path[:, 1])) > 10
    y = 18 if above else 2
    obstacles, regions = _add(problem, [{"type": "box", "center": [10, y], "size": [1.0, 4.2]}])
    report = planner.repair(regions)
    after = planner.result()
    assert planner.invariant_violations() == []
    assert planner.forest.node_count <= cap
    joined = grid_connectivity(
        np.array(marks, dtype=float),
        np.zeros(2),
        np.full(2, 20.0),
        problem.checker.is_valid_batch,
        lambda a, b: check_edges(problem.checker, a, b, 0.02),
        400,
    ).joined
    for i, j in after.pairs:
        if joined[i, j]:  # a way exists: the repaired trees hold one (rewire queue, bridges or re-growth)
            assert math.isfinite(after.cost_matrix[i, j]), (i, j, report)
    assert joined[0, 1] and math.isfinite(after.cost_matrix[0, 1])
    for states in after.paths.values():
        assert _free(obstacles, states)
    # the detour goes the other way round the block
    assert (float(np.mean(after.path(0, 1)[:, 1])) > 10) != above


def test_a_pair_blocked_everywhere_reports_no_path_not_an_invalid_one() -> None:
    marks = [[5, 10.5], [15, 10.5]]
    planner, problem = _planner(_world(WALL, marks), 1, 3000)
    assert planner.result().all_connected
    planner.set_param("regrow_iterations", 300)
    planner.set_param("correction_grow_iterations", 300)
    obstacles, regions = _add(problem, [{"type": "box", "center": [10, 10.5], "size": [1, 5.4]}])
    robot = np.array([6.0, 10.5])
    correction = planner.local_path_correction(0, 1, robot, regions=regions)
    assert correction.status == "TIMEOUT" and len(correction.path) == 0
    assert math.isinf(correction.new_cost)
    report = planner.repair(regions)
    assert report.regrowth_pairs == ((0, 1),) and report.regrowth_reconnected == ()
    assert 0 < report.regrowth_iterations <= 300
    result = planner.result()
    assert math.isinf(result.cost_matrix[0, 1]) and result.path(0, 1) is None
    for states in result.paths.values():
        assert _free(obstacles, states)
    assert planner.invariant_violations() == []
    joined = grid_connectivity(
        np.array(marks, dtype=float),
        np.zeros(2),
        np.full(2, 20.0),
        problem.checker.is_valid_batch,
        lambda a, b: check_edges(problem.checker, a, b, 0.02),
        400,
    ).joined
    assert not joined[0, 1]  # the independent check agrees: no way exists


def test_local_correction_grows_the_merged_tree_to_a_robot_it_does_not_reach() -> None:
    marks = [[2, 10], [2, 18]]
    planner, problem = _planner(_world(BLOCK, marks), 4, 40)  # tiny trees left of the block
    sizes = [planner.forest.tree_size(t) for t in range(2)]
    robot = np.array([18.0, 10.0])  # behind the block: no straight edge to either tree
    assert (
        min(
            np.linalg.norm(planner.forest.positions[planner.forest.tree_slots(t)] - robot, axis=1).min()
            for t in range(2)
        )
        > 3
    )
    correction = planner.local_path_correction(0, 1, robot)
    assert correction.status == "EXACT_SOLUTION", correction.message
    assert correction.grown_nodes > 0 and "short growth" in correction.message
    np.testing.assert_allclose(correction.path[0], robot)
    np.testing.assert_allclose(correction.path[-1], marks[1])
    assert _free(list(problem.checker.obstacles), correction.path)
    assert correction.new_cost == pytest.approx(problem.objective.path_cost(correction.path))
    assert [planner.forest.tree_size(t) for t in range(2)] == sizes  # the planner's trees are untouched
    planner.set_param("correction_grow_time_s", 0.0)  # no growth allowed: the caller must re-plan
    assert planner.local_path_correction(0, 1, robot).status == "TIMEOUT"


def test_grid_connectivity_sees_a_gap_and_a_closed_wall() -> None:
    marks = np.array([[5, 10.5], [15, 10.5]])
    world = _world(WALL, marks.tolist())
    problem = make_disc_problem(world, resolution=0.1)

    def joined() -> bool:
        grid = grid_connectivity(
            marks,
            np.zeros(2),
            np.full(2, 20.0),
            problem.checker.is_valid_batch,
            lambda a, b: check_edges(problem.checker, a, b, 0.02),
            200,
        )
        assert grid.spacing == pytest.approx(0.1)
        return bool(grid.joined[0, 1])

    assert joined()
    problem.checker.add_obstacles(list(_world([{"type": "box", "center": [10, 10.5], "size": [1, 5.4]}], []).obstacles))
    assert not joined()


def test_merge_over_every_tree_has_the_dijkstra_costs_of_all_trees_edges() -> None:
    import heapq

    from planners.local_correction import merge_pair_trees

    marks = [[2, 2], [18, 18], [2, 18], [18, 2]]
    planner, _ = _planner(_world(BLOCK, marks), 2, 1500)
    forest, conns = planner.forest, planner.connections
    assert forest is not None and conns is not None
    trees = tuple(range(4))
    merged = merge_pair_trees(forest, conns, 0, 1, via_trees=trees)
    assert merged.forest.invariant_violations() == []
    # reference: heapq Dijkstra from root 1 over every tree edge and every connection
    adj: dict[int, list[tuple[int, float]]] = {}
    for s in np.flatnonzero(forest.alive).tolist():
        p = int(forest.parents[s])
        if p >= 0:
            adj.setdefault(s, []).append((p, float(forest.edge_costs[s])))
            adj.setdefault(p, []).append((s, float(forest.edge_costs[s])))
    a, b, _, _ = conns.arrays()
    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        adj.setdefault(x, []).append((y, 0.0))
        adj.setdefault(y, []).append((x, 0.0))
    root = forest.roots[1]
    dist = {root: 0.0}
    heap = [(0.0, root)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist.get(u, math.inf):
            continue
        for v, w in adj.get(u, []):
            if d + w < dist.get(v, math.inf):
                dist[v] = d + w
                heapq.heappush(heap, (d + w, v))
    slots = merged.forest.tree_slots(0)
    for s, src in zip(slots.tolist(), merged.source_slot[slots].tolist(), strict=True):
        assert merged.forest.costs[s] == pytest.approx(dist[src], rel=1e-9, abs=1e-9)
    two = merge_pair_trees(forest, conns, 0, 1)
    assert merged.forest.node_count >= two.forest.node_count


def test_regrowth_left_out_of_a_repair_is_done_by_a_later_call_within_its_budget() -> None:
    """``repair(regions, regrow_time_s=0)`` (a caller with a deadline) re-grows nothing; a later
    :func:`planners.regrowth.regrow` with the budget left reconnects the cut pair; a zero budget
    does nothing and says the budget is spent."""
    from planners.regrowth import disconnected_pairs, regrow

    marks = [[5, 10.5], [15, 10.5]]
    planner, problem = _planner(_world(WALL, marks), 0, 3000)
    # half the gap in the wall closed: ways remain above and below the new box
    obstacles, regions = _add(problem, [{"type": "box", "center": [10, 10.5], "size": [3, 2.0]}])
    report = planner.repair(regions, regrow_time_s=0.0)
    assert report.regrowth_iterations == 0 and report.regrowth_reconnected == ()
    cut = disconnected_pairs(planner)
    assert cut == list(report.regrowth_pairs) == [(0, 1)]  # the trees' ways through the gap are cut
    nothing = regrow(planner, regions, cut, time_s=0.0)
    assert nothing.iterations == 0 and nothing.budget_spent == bool(cut)
    grown = regrow(planner, regions, cut)
    assert set(grown.reconnected_pairs) == set(cut) and disconnected_pairs(planner) == []
    after = planner.result()
    assert math.isfinite(after.cost_matrix[0, 1]) and planner.invariant_violations() == []
    for states in after.paths.values():
        assert _free(obstacles, states)
