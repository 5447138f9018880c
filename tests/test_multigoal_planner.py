"""Multi-T-RRT* behaviour (issue 4): seeded runs on small worlds, properties not timings."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from ompl import base as ob
from ompl import geometric as og

from ompl_ext.multigoal import make_disc_problem, make_multigoal_problem
from ompl_ext.spaces import array_to_state, path_to_array
from planners.multi_trrt_star import MultiTrrtOptions, MultiTrrtStar, best_parent_exhaustive
from planners.registry import allocate_planner, planner_names
from robots.disc_robot import signed_distance_2d
from robots.world_file import world_from_dict


def _world(obstacles: list[dict[str, Any]], landmarks: list[list[float]], size: tuple[float, float] = (20, 20)) -> Any:
    return world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": list(size)},
            "robot": {"radius": 0.3},
            "landmarks": landmarks,
            "obstacles": obstacles,
        }
    )


CLUTTER = [
    {"type": "box", "center": [6, 6], "size": [3, 3]},
    {"type": "box", "center": [14, 12], "size": [4, 2]},
    {"type": "circle", "center": [8, 15], "radius": 2},
    {"type": "box", "center": [15, 4], "size": [2, 5]},
]
CLUTTER_MARKS = [[2, 2], [18, 18], [2, 18], [18, 2]]


def _plan(world: Any, iterations: int, seed: int = 0, **params: Any) -> tuple[MultiTrrtStar, Any]:
    problem = make_disc_problem(world, resolution=0.1)
    planner = MultiTrrtStar(problem.si, seed=seed)
    planner.set_param("range", 1.0)
    planner.set_param("max_iterations", iterations)
    # a warm start: at the thesis' H = 1e-9 the first ~3000 iterations per tree only heat up
    planner.set_param("initial_temperature", 0.1)
    for name, value in params.items():
        planner.set_param(name, value)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    planner.solve(ob.timedPlannerTerminationCondition(60.0))
    planner._problem = problem  # keep the OMPL objects alive with the planner
    return planner, problem


def _independently_free(world: Any, states: np.ndarray, spacing: float = 0.01) -> bool:
    """Dense samples along the path, checked with the analytic signed distance."""
    pts = [states[:1]]
    for a, b in itertools.pairwise(states):
        n = max(2, math.ceil(np.linalg.norm(b - a) / spacing))
        t = np.linspace(0.0, 1.0, n)[1:, None]
        pts.append(a + t * (b - a))
    dense = np.vstack(pts)
    inside = np.all((dense >= world.low) & (dense <= world.high))
    return bool(inside and np.all(signed_distance_2d(world.known_obstacles, dense) - world.robot_radius > 0))


@pytest.fixture(scope="module")
def clutter_run() -> tuple[MultiTrrtStar, Any]:
    return _plan(_world(CLUTTER, CLUTTER_MARKS), iterations=6000, seed=3)


def test_open_world_connects_every_pair_near_the_straight_line() -> None:
    marks = [[2, 2], [18, 3], [10, 17]]
    planner, problem = _plan(_world([], marks), iterations=3000, seed=1)
    result = planner.result()
    assert planner.last_status_name == "EXACT_SOLUTION"
    assert result.all_connected
    for i, j in result.pairs:
        straight = problem.objective.path_cost(np.array([marks[i], marks[j]], dtype=float))
        assert result.cost_matrix[i, j] <= straight * 1.03
        assert result.cost_matrix[i, j] == pytest.approx(result.cost_matrix[j, i])
        np.testing.assert_allclose(result.path(i, j)[0], marks[i])
        np.testing.assert_allclose(result.path(i, j)[-1], marks[j])


def test_every_path_is_collision_free_by_an_independent_check(clutter_run: tuple[MultiTrrtStar, Any]) -> None:
    planner, problem = clutter_run
    result = planner.result()
    assert result.pairs_connected >= 5
    for (i, j), states in result.paths.items():
        assert _independently_free(problem.world, states), (i, j)
        # the reported cost is the objective's cost of the returned path
        assert result.cost_matrix[i, j] == pytest.approx(problem.objective.path_cost(states))


def test_tree_invariant_after_random_runs(clutter_run: tuple[MultiTrrtStar, Any]) -> None:
    planner, problem = clutter_run
    forest = planner.forest
    assert forest is not None
    assert forest.invariant_error() < 1e-9
    alive = np.flatnonzero(forest.alive & (forest.parents >= 0))
    # stored edge costs are the objective's segment costs (rewiring kept them exact)
    recomputed = problem.objective.segment_costs(forest.positions[forest.parents[alive]], forest.positions[alive])
    np.testing.assert_allclose(forest.edge_costs[alive], recomputed, rtol=1e-9, atol=1e-12)
    # every node reaches the root of its own tree; trees are exposed as arrays
    for tree, arrays in enumerate(planner.tree_arrays()):
        assert arrays.parents[0] == -1 and np.all(arrays.parents[1:] >= 0)
        np.testing.assert_allclose(arrays.nodes[0], planner.landmarks[tree])
    for slot in alive[:: max(1, len(alive) // 200)].tolist():
        chain = forest.path_to_root(slot)
        assert chain[-1] == forest.roots[int(forest.tree_ids[slot])]
        assert np.all(forest.tree_ids[chain] == forest.tree_ids[slot])


def test_rewiring_lowers_costs_compared_with_multi_trrt() -> None:
    world = _world(CLUTTER, CLUTTER_MARKS)
    star, _ = _plan(world, iterations=4000, seed=11)
    plain, _ = _plan(world, iterations=4000, seed=11, rewire=False)
    assert plain.forest is not None and plain.forest.invariant_error() < 1e-9
    both = np.isfinite(star.result().tree_costs) & np.isfinite(plain.result().tree_costs)
    # same seed, same samples until the trees differ: rewiring gives cheaper tree paths overall
    assert np.sum(star.result().tree_costs[both]) <= np.sum(plain.result().tree_costs[both])


def test_sorted_neighbours_give_the_exhaustive_best_parent(clutter_run: tuple[MultiTrrtStar, Any]) -> None:
    planner, _problem = clutter_run
    forest = planner.forest
    assert forest is not None
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(200):
        q = rng.uniform(0.5, 19.5, 2)
        tree = int(rng.integers(forest.tree_count))
        nearest, _ = forest.nearest(tree, q)
        found = planner.parent_candidates(q, [tree], [nearest])
        cand = found.cand[found.starts_at[0] : found.ends_at[0]]
        through = found.through[found.starts_at[0] : found.ends_at[0]]
        valid = planner._edges_valid(forest.positions[cand], np.repeat(q[None], len(cand), axis=0))
        expected = best_parent_exhaustive(cand, through, valid)
        got = int(found.cand[found.parent_at[0]]) if found.parent_at[0] >= 0 else -1
        if expected < 0:
            assert got < 0
            continue
        assert through[cand == got][0] == pytest.approx(through[cand == expected][0])
        # no collision check for candidates worse than the chosen parent
        assert found.checked == int(found.parent_at[0]) + 1
        checked += 1
    assert checked > 50


def test_more_iterations_never_raise_a_best_cost() -> None:
    problem = make_disc_problem(_world(CLUTTER, CLUTTER_MARKS), resolution=0.1)
    planner = MultiTrrtStar(problem.si, seed=5)
    planner.set_param("range", 1.0)
    planner.set_param("initial_temperature", 0.1)
    planner.set_param("max_iterations", 800)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    previous = None
    nodes = 0
    for _ in range(6):
        planner.solve(ob.timedPlannerTerminationCondition(60.0))
        matrix = planner.result().cost_matrix
        assert planner.result().nodes >= nodes  # anytime: the same trees keep growing
        nodes = planner.result().nodes
        if previous is not None:
            assert np.all(matrix <= previous + 1e-12)
        previous = matrix
    assert np.isfinite(previous).sum() > len(previous)


@pytest.mark.parametrize("graph_paths", [True, False])
def test_maze_path_uses_the_only_corridor(graph_paths: bool) -> None:
    # a wall across the world at x = 10 with one gap at y in [6, 10]
    walls = [
        {"type": "box", "center": [10, 3.0], "size": [1, 6]},
        {"type": "box", "center": [10, 15.0], "size": [1, 10]},
    ]
    world = _world(walls, [[3, 15], [17, 15], [17, 2]])
    planner, _ = _plan(world, iterations=30000, seed=2, stop_when_connected=True, graph_paths=graph_paths)
    result = planner.result()
    assert result.all_connected
    for i, j in [(0, 1), (0, 2)]:
        states = result.path(i, j)
        assert states is not None
        crossing = np.flatnonzero(np.diff(np.sign(states[:, 0] - 10.0)) != 0)
        assert crossing.size >= 1
        for k in crossing.tolist():
            a, b = states[k], states[k + 1]
            t = (10.0 - a[0]) / (b[0] - a[0])
            assert 6.0 <= a[1] + t * (b[1] - a[1]) <= 10.0


@pytest.mark.parametrize(
    ("landmarks", "status", "words"),
    [
        ([[2, 2], [6, 6], [18, 18]], "INVALID_START", ["landmark 1", "collision"]),
        ([[2, 2], [25, 6], [18, 18]], "INVALID_START", ["landmark 1", "outside"]),
        ([[2, 2], [18, 18], [2, 2]], "INVALID_START", ["duplicates"]),
        ([[2, 2]], "INVALID_START", ["at least two"]),
    ],
)
def test_bad_input_gives_the_right_status(landmarks: list[list[float]], status: str, words: list[str]) -> None:
    world = _world(CLUTTER, [[1, 1], [19, 19]])
    problem = make_disc_problem(world, resolution=0.1, landmarks=np.array(landmarks, dtype=float))
    planner = MultiTrrtStar(problem.si)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    got = planner.solve(ob.timedPlannerTerminationCondition(1.0))
    assert got == ob.PlannerStatus(getattr(ob.PlannerStatus, status))
    assert planner.last_status_name == status
    for word in words:
        assert word in planner.last_message


def test_registry_names_and_variants() -> None:
    problem = make_disc_problem(_world([], [[1, 1], [9, 9]]), resolution=0.1)
    assert {"multi-trrt-star", "multi-trrt", "trrt-star", "rrtstar", "bitstar"} <= set(planner_names())
    plain = allocate_planner("multi-trrt", problem.si)
    assert plain.get_param("rewire") == "False"
    single = allocate_planner("trrt-star", problem.si)
    assert single.get_param("single_tree") == "True"
    with pytest.raises(Exception, match="unknown planner"):
        allocate_planner("nope", problem.si)
    with pytest.raises(Exception, match="goal_bias"):
        MultiTrrtOptions(goal_bias=2.0)


def test_trrt_star_single_pair_through_simple_setup() -> None:
    world = _world(CLUTTER, [[2, 2], [18, 18]])
    problem = make_disc_problem(world, resolution=0.1)
    ss = og.SimpleSetup(problem.si)
    start, goal = array_to_state(problem.si, [2, 2]), array_to_state(problem.si, [18, 18])
    ss.setStartAndGoalStates(start, goal)
    ss.setOptimizationObjective(problem.objective)
    planner = allocate_planner("trrt-star", problem.si, seed=4)
    planner.set_param("range", 1.0)
    planner.set_param("stop_when_connected", True)
    ss.setPlanner(planner)
    status = ss.solve(30.0)
    assert bool(status) and ss.haveExactSolutionPath()
    states = path_to_array(ss.getSolutionPath(), problem.si)
    np.testing.assert_allclose(states[0], [2, 2])
    np.testing.assert_allclose(states[-1], [18, 18])
    assert _independently_free(world, states)
    # one tree grows; the goal tree only receives connection nodes next to its root
    trees = planner.tree_arrays()
    assert len(trees) == 2 and len(trees[0].nodes) > len(trees[1].nodes)


def test_multigoal_problem_convention() -> None:
    world = _world([], [[1, 1], [9, 9], [1, 9]])
    problem = make_disc_problem(world, resolution=0.1)
    assert problem.pdef.getStartStateCount() == 3
    pdef2 = make_multigoal_problem(problem.si, np.array([[1.0, 1.0], [9.0, 9.0]]))
    assert pdef2.getStartStateCount() == 2
    planner = MultiTrrtStar(problem.si)
    planner.set_param("range", 1.0)
    planner.set_param("stop_when_connected", True)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    planner.solve(ob.timedPlannerTerminationCondition(30.0))
    data = planner.result().to_json()
    assert set(data) >= {"status", "landmarks", "cost_matrix", "paths", "nodes", "time_s"}
    assert len(data["paths"]) == 6 and data["cost_matrix"][0][0] == 0.0
    # the solution given to OMPL is landmark 0 -> goal landmark (the last one)
    path = path_to_array(problem.pdef.getSolutionPath(), problem.si)
    np.testing.assert_allclose(path[0], [1, 1])
    np.testing.assert_allclose(path[-1], [1, 9])


def test_trrt_star_and_multi_trrt_star_run_in_ompl_benchmark(tmp_path: Any) -> None:
    from ompl_ext.benchmark import BenchmarkRequest, run_benchmark

    world = _world(CLUTTER, [[2, 2], [18, 18]])
    problem = make_disc_problem(world, resolution=0.1)
    ws = problem.setup
    ws.set_pair(0, 1)

    def ours(name: str) -> Any:
        def allocate(si: Any) -> Any:
            planner = allocate_planner(name, si, seed=2)
            planner.set_param("range", 1.0)
            planner.set_param("initial_temperature", 0.1)
            return planner

        return allocate

    summary = run_benchmark(
        ws.setup,
        {"trrt-star": ours("trrt-star"), "multi-trrt-star": ours("multi-trrt-star")},
        BenchmarkRequest(max_time_s=1.0, runs=1),
        tmp_path / "bench.log",
    )
    assert set(summary) == {"geometric_trrt-star", "geometric_multi-trrt-star"}
    assert all(row.solved == 1 for row in summary.values())
    assert (tmp_path / "bench.db").is_file()
