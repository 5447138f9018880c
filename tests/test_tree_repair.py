"""Tree repair, local path correction and virtual landmarks (thesis 5.4.1-5.4.2): seeded, behavioural."""

from __future__ import annotations

import heapq
import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ompl import base as ob

from ompl_ext.multigoal import make_disc_problem
from ompl_tamp.errors import InvalidInputError, OmplTampError
from planners.local_correction import merge_pair_trees
from planners.multi_trrt_star import MultiTrrtStar
from robots.disc_robot import signed_distance_2d
from robots.world_file import world_from_dict
from tasks.world_events import events_from_dict, obstacle_region

BOUNDS = {"low": [0, 0], "high": [20, 20]}
CLUTTER = [
    {"type": "box", "center": [6, 6], "size": [3, 3]},
    {"type": "box", "center": [14, 12], "size": [4, 2]},
    {"type": "circle", "center": [8, 15], "radius": 2},
]
MARKS = [[2, 2], [18, 18], [2, 18], [18, 2]]


def _world(obstacles: list[dict[str, Any]], marks: list[list[float]]) -> Any:
    return world_from_dict({"bounds": BOUNDS, "robot": {"radius": 0.3}, "landmarks": marks, "obstacles": obstacles})


def _plan(world: Any, iterations: int, seed: int) -> tuple[MultiTrrtStar, Any]:
    problem = make_disc_problem(world, resolution=0.1)
    planner = MultiTrrtStar(problem.si, seed=seed)
    planner.set_param("range", 1.0)
    planner.set_param("initial_temperature", 0.1)
    planner.set_param("max_iterations", iterations)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    planner.solve(ob.timedPlannerTerminationCondition(60.0))
    planner._problem = problem  # keep the OMPL objects alive with the planner
    return planner, problem


def _free(world_obstacles: list[Any], states: np.ndarray, radius: float = 0.3, spacing: float = 0.01) -> bool:
    """Dense samples along the path, checked with the analytic signed distance (independent of the planner)."""
    pts = [states[:1]]
    for a, b in itertools.pairwise(states):
        n = max(2, math.ceil(np.linalg.norm(b - a) / spacing))
        pts.append(a + np.linspace(0.0, 1.0, n)[1:, None] * (b - a))
    dense = np.vstack(pts)
    inside = bool(np.all((dense >= 0) & (dense <= 20)))
    return inside and bool(np.all(signed_distance_2d(tuple(world_obstacles), dense) - radius > 0))


def _add_obstacles(problem: Any, specs: list[dict[str, Any]]) -> tuple[list[Any], np.ndarray]:
    """Add obstacles to the checker the way a caller does; returns (all obstacles, changed regions)."""
    new = _world(specs, []).obstacles
    problem.checker.add_obstacles(list(new))
    regions = np.stack([obstacle_region(o, 0.3, problem.checker.grid_spacing) for o in new])
    return list(problem.checker.obstacles), regions


def _far_point(path: np.ndarray, marks: list[list[float]]) -> np.ndarray:
    d = np.min(np.linalg.norm(path[:, None, :] - np.array(marks, dtype=float)[None], axis=2), axis=1)
    return np.asarray(path[int(np.argmax(d))])


def test_obstacle_on_a_path_is_avoided_and_the_pair_reconnected() -> None:
    planner, problem = _plan(_world(CLUTTER, MARKS), 4000, seed=3)
    before = planner.result()
    assert before.all_connected
    hit = _far_point(before.path(0, 1), MARKS)
    obstacles, regions = _add_obstacles(problem, [{"type": "box", "center": hit.tolist(), "size": [1.2, 1.2]}])
    report = planner.repair(regions)
    assert report.invalidated_nodes > 0 and (0, 1) in report.invalid_pairs
    assert planner.invariant_violations() == []
    after = planner.result()
    assert after.all_connected  # a way around exists and the repaired trees hold it
    for states in after.paths.values():
        assert _free(obstacles, states)
    # the reported cost is the objective's cost of the returned path in the changed cost field
    for i, j in after.pairs:
        assert after.cost_matrix[i, j] == pytest.approx(problem.objective.path_cost(after.path(i, j)))
    # planning continues on the repaired trees
    planner.set_param("max_iterations", 300)
    planner.solve(ob.timedPlannerTerminationCondition(30.0))
    assert planner.invariant_violations() == []
    assert all(_free(obstacles, s) for s in planner.result().paths.values())


def test_fully_blocked_pair_reports_no_path() -> None:
    wall = [
        {"type": "box", "center": [10, 4], "size": [1, 8]},
        {"type": "box", "center": [10, 16.5], "size": [1, 7]},
    ]  # a wall at x = 10 with a gap at y in (8, 13)
    marks = [[5, 10.5], [15, 10.5]]
    planner, problem = _plan(_world(wall, marks), 3000, seed=1)
    assert planner.result().all_connected
    _obstacles, regions = _add_obstacles(problem, [{"type": "box", "center": [10, 10.5], "size": [1, 5.4]}])
    report = planner.repair(regions)
    result = planner.result()
    assert report.invalid_pairs == ((0, 1),)
    assert math.isinf(result.cost_matrix[0, 1]) and result.path(0, 1) is None
    planner.set_param("max_iterations", 500)
    planner.solve(ob.timedPlannerTerminationCondition(30.0))
    assert planner.result().path(0, 1) is None
    assert planner.invariant_violations() == []


def _dijkstra_over_both_trees(planner: MultiTrrtStar, i: int, j: int) -> dict[int, float]:
    """Reference: plain heapq Dijkstra from the goal root over the two trees' edges and shared states."""
    forest, conns = planner.forest, planner.connections
    assert forest is not None and conns is not None
    adj: dict[int, list[tuple[int, float]]] = {}
    for s in np.flatnonzero(forest.alive & np.isin(forest.tree_ids, [i, j])).tolist():
        p = int(forest.parents[s])
        if p >= 0:
            adj.setdefault(s, []).append((p, float(forest.edge_costs[s])))
            adj.setdefault(p, []).append((s, float(forest.edge_costs[s])))
    a, b, ta, tb = conns.arrays()
    for x, y, u, v in zip(a.tolist(), b.tolist(), ta.tolist(), tb.tolist(), strict=True):
        if {u, v} == {i, j}:
            adj.setdefault(x, []).append((y, 0.0))
            adj.setdefault(y, []).append((x, 0.0))
    root = forest.roots[j]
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
    return dist


def test_merged_tree_is_a_tree_rooted_at_the_goal_with_dijkstra_costs() -> None:
    planner, _ = _plan(_world(CLUTTER, MARKS), 1500, seed=2)
    assert planner.forest is not None and planner.connections is not None
    sizes = [planner.forest.tree_size(t) for t in (0, 2)]
    merged = merge_pair_trees(planner.forest, planner.connections, 0, 2)
    forest = merged.forest
    assert forest.tree_count == 1
    np.testing.assert_allclose(forest.positions[forest.roots[0]], MARKS[2])
    assert forest.invariant_violations() == []
    reference = _dijkstra_over_both_trees(planner, 0, 2)
    slots = forest.tree_slots(0)
    source = merged.source_slot[slots]
    for s, src in zip(slots.tolist(), source.tolist(), strict=True):
        assert forest.costs[s] == pytest.approx(reference[src], rel=1e-9, abs=1e-9)
    # every reachable state of both trees is in the merged tree once (shared states collapse)
    shared = int(np.count_nonzero(np.isin(source, [src for src in reference])))
    assert shared == len(slots) and len(slots) <= sum(sizes)
    # the original trees are untouched
    assert [planner.forest.tree_size(t) for t in (0, 2)] == sizes


def test_local_path_correction_returns_a_valid_path_from_the_robot_to_the_goal() -> None:
    planner, problem = _plan(_world(CLUTTER, MARKS), 4000, seed=3)
    old = planner.result().path(0, 1)
    robot = old[max(1, len(old) // 4)]
    hit = _far_point(old, MARKS)
    obstacles, regions = _add_obstacles(problem, [{"type": "box", "center": hit.tolist(), "size": [1.2, 1.2]}])
    sizes = [planner.forest.tree_size(t) for t in range(4)] if planner.forest else []
    correction = planner.local_path_correction(0, 1, robot, regions=regions)
    assert correction.status == "EXACT_SOLUTION"
    np.testing.assert_allclose(correction.path[0], robot)
    np.testing.assert_allclose(correction.path[-1], MARKS[1])
    assert _free(obstacles, correction.path)
    assert correction.new_cost == pytest.approx(problem.objective.path_cost(correction.path))
    assert math.isfinite(correction.old_cost) and correction.repair is not None
    # the planner's trees are not changed by a local correction
    assert [planner.forest.tree_size(t) for t in range(4)] == sizes if planner.forest else True
    # Algorithm 3: repair every tree, then the robot as a virtual landmark
    replanned = planner.global_replanning(regions, robot)
    assert replanned.robot_landmark == 4 and replanned.costs_from_robot.shape == (5,)
    assert np.isfinite(replanned.costs_from_robot[1])
    for states in planner.result().paths.values():
        assert _free(obstacles, states)
    assert planner.invariant_violations() == []


def test_virtual_landmark_is_incremental_and_changes_no_other_pair() -> None:
    planner, _ = _plan(_world(CLUTTER, MARKS), 3000, seed=5)
    before = planner.result()
    robot = np.array([10.0, 3.0])
    index = planner.add_virtual_landmark(robot)
    after = planner.result()
    assert index == 4 and after.cost_matrix.shape == (5, 5)
    np.testing.assert_array_equal(after.cost_matrix[:4, :4], before.cost_matrix)
    assert planner.virtual_landmarks == [4]
    assert np.isfinite(after.cost_matrix[4, :4]).any()
    for k in range(4):
        path = after.path(4, k)
        if path is not None:
            np.testing.assert_allclose(path[0], robot)
            np.testing.assert_allclose(path[-1], MARKS[k])
    planner.set_param("max_iterations", 300)
    planner.solve(ob.timedPlannerTerminationCondition(30.0))
    assert planner.result().all_connected and planner.invariant_violations() == []
    planner.remove_virtual_landmark(4)
    assert planner.result().cost_matrix.shape == (4, 4) and planner.invariant_violations() == []


def test_bad_input_gives_a_clear_error() -> None:
    planner, problem = _plan(_world(CLUTTER, MARKS), 300, seed=0)
    with pytest.raises(InvalidInputError, match="outside the bounds"):
        planner.repair(np.array([[[30.0, 30.0], [31.0, 31.0]]]))
    with pytest.raises(InvalidInputError, match="shape"):
        planner.repair(np.zeros((1, 3, 2)))
    with pytest.raises(InvalidInputError, match="in collision"):
        planner.local_path_correction(0, 1, np.array([6.0, 6.0]))
    with pytest.raises(InvalidInputError, match="in collision"):
        planner.add_virtual_landmark(np.array([6.0, 6.0]))
    with pytest.raises(InvalidInputError, match="not virtual"):
        planner.remove_virtual_landmark(0)
    with pytest.raises(InvalidInputError, match="landmark index"):
        planner.local_path_correction(0, 9, np.array([3.0, 3.0]))
    fresh = MultiTrrtStar(problem.si)
    with pytest.raises(InvalidInputError, match="no trees"):
        fresh.repair(np.array([[[1.0, 1.0], [2.0, 2.0]]]))
    world = _world(CLUTTER, MARKS)
    with pytest.raises(OmplTampError, match="colour"):
        events_from_dict({"events": [{"at_s": 1, "obstacles": [], "colour": 1}]}, world)
    with pytest.raises(OmplTampError, match="size"):
        events_from_dict({"events": [{"at_s": 1, "obstacles": [{"type": "box", "center": [1, 1]}]}]}, world)
    with pytest.raises(OmplTampError, match="at_s"):
        events_from_dict({"events": [{"obstacles": [{"type": "circle", "center": [1, 1], "radius": 1}]}]}, world)


def test_cli_events_write_the_contract(tmp_path: Path) -> None:
    from ompl_tamp.cli import main

    world_file = tmp_path / "w.json"
    world_file.write_text(
        json.dumps({"bounds": BOUNDS, "robot": {"radius": 0.3}, "landmarks": MARKS, "obstacles": CLUTTER})
    )
    events = tmp_path / "events.yaml"
    events.write_text(
        "events:\n"
        "  - at_iteration: 1500\n"
        "    obstacles:\n"
        "      - {type: box, center: [10, 10], size: [2, 2]}\n"
        "      - {type: circle, center: [4, 12], radius: 1}\n"
    )
    out = tmp_path / "out.json"
    code = main(
        [
            "multigoal",
            str(world_file),
            "--iterations",
            "3000",
            "--param",
            "initial_temperature=0.1",
            "--param",
            "range=1",
            "--events",
            str(events),
            "--json",
            str(out),
        ]
    )
    data = json.loads(out.read_text())
    assert code in (0, 1)
    (event,) = data["events"]
    for key in (
        "at_s",
        "obstacles",
        "repair_time_s",
        "invalidated_nodes",
        "orphans",
        "pairs_connected",
        "mean_pair_cost",
        "invalid_paths",
    ):
        assert key in event
    assert event["obstacles"] == 2 and event["invalid_paths"] == 0
    changed = _world(
        [
            *CLUTTER,
            {"type": "box", "center": [10, 10], "size": [2, 2]},
            {"type": "circle", "center": [4, 12], "radius": 1},
        ],
        MARKS,
    )
    for item in data["paths"]:
        assert _free(list(changed.obstacles), np.array(item["states"]))
    bad = tmp_path / "bad.yaml"
    bad.write_text("events:\n  - at_s: 1\n    obstacles: [{type: box, center: [1, 1], size: [1, 1]}]\n    when: now\n")
    assert main(["multigoal", str(world_file), "--iterations", "10", "--events", str(bad)]) == 2


def test_swept_segment_test_finds_every_segment_that_meets_a_box() -> None:
    from planners.repair import segments_meet_boxes

    rng = np.random.default_rng(11)
    a = rng.uniform(0, 10, (400, 2))
    b = a + rng.normal(0, 1.5, (400, 2))
    boxes = np.array([[[3.0, 3.0], [4.0, 5.0]], [[7.0, 1.0], [7.5, 9.0]]])
    hit = segments_meet_boxes(a, b, boxes)
    t = np.linspace(0.0, 1.0, 2001)[None, :, None]
    pts = a[:, None, :] + t * (b - a)[:, None, :]
    sampled = np.zeros(len(a), dtype=bool)
    for lo, hi in boxes:
        sampled |= np.any(np.all((pts >= lo) & (pts <= hi), axis=2), axis=1)
    assert np.all(hit[sampled])  # nothing a dense sampling sees is missed
    assert np.count_nonzero(hit & ~sampled) <= 2  # at most grazing contacts between samples
