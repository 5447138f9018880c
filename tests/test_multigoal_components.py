"""Multi-T-RRT* building blocks: tree storage, transition test (Eq. 4.2-4.3), shortcutting."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from ompl_ext.costmaps import ClearanceCostMap
from ompl_ext.objectives import segment_costs
from ompl_ext.validity import check_edges
from ompl_tamp.errors import InvalidInputError
from planners.multi_trrt_star import shrinking_ball_radius
from planners.shortcut import RefineOptions, ShortcutOptions, refine_path, shortcut_path
from planners.transition_test import TransitionOptions, TransitionTest
from planners.tree_store import Forest, ForestOptions
from robots.disc_robot import DiscRobotChecker, signed_distance_2d
from robots.world_file import world_from_dict

# ----------------------------------------------------------------------------- tree store


def _random_forest(rng: np.random.Generator, n: int = 400) -> Forest:
    forest = Forest(2, ForestOptions(initial_capacity=8, rebuild_min=8, rebuild_ratio=0.2))
    for root in rng.uniform(0, 10, (2, 2)):
        forest.add_tree(root)
    for _ in range(n):
        tree = int(rng.integers(2))
        slots = forest.tree_slots(tree)
        parent = int(rng.choice(slots))
        q = forest.positions[parent] + rng.normal(0, 0.5, 2)
        forest.add_node(tree, q, parent, float(np.linalg.norm(q - forest.positions[parent])), 0.0)
    return forest


def test_forest_queries_match_brute_force() -> None:
    rng = np.random.default_rng(1)
    forest = _random_forest(rng)
    for _ in range(50):
        q = rng.uniform(-2, 12, 2)
        tree = int(rng.integers(2))
        slots = forest.tree_slots(tree)
        dist = np.linalg.norm(forest.positions[slots] - q, axis=1)
        slot, d = forest.nearest(tree, q)
        assert d == pytest.approx(dist.min())
        assert slot == slots[np.argmin(dist)]
        near = np.sort(forest.near(tree, q, 1.5))
        np.testing.assert_array_equal(near, np.sort(slots[dist <= 1.5]))


def test_forest_rewire_propagates_costs_and_keeps_children_lookup() -> None:
    rng = np.random.default_rng(2)
    forest = _random_forest(rng)
    for _ in range(100):
        tree = int(rng.integers(2))
        slots = forest.tree_slots(tree)
        node = int(rng.choice(slots[slots != forest.roots[tree]]))
        subtree = set(forest.subtree(node).tolist())
        options = [s for s in slots.tolist() if s not in subtree]
        parent = int(rng.choice(options))
        forest.set_parent(node, parent, float(rng.uniform(0.1, 1.0)))
        assert forest.invariant_error() < 1e-9
    # children lookup agrees with the parent array
    for slot in range(forest.used):
        np.testing.assert_array_equal(np.sort(forest.children(slot)), np.flatnonzero(forest.parents == slot))


def test_forest_remove_orphans_and_reuses_slots() -> None:
    rng = np.random.default_rng(3)
    forest = _random_forest(rng, 200)
    before = forest.node_count
    victims = forest.tree_slots(0)[1:6]
    orphans = forest.remove_nodes(victims)
    assert forest.node_count == before - len(victims)
    assert np.all(forest.parents[orphans] == -1)
    assert np.all(np.isinf(forest.costs[orphans]))
    used = forest.used
    slot = forest.add_node(1, np.array([5.0, 5.0]), forest.roots[1], 1.0, 0.0)
    assert forest.used == used and slot in victims.tolist()  # a freed slot is reused
    # the index forgets removed nodes
    for v in victims.tolist():
        if v != slot:
            assert v not in forest.near(0, forest.positions[v], 1e-9).tolist()
    with pytest.raises(InvalidInputError):
        forest.remove_nodes(np.array([forest.roots[0]]))


def test_shrinking_ball_radius_decreases_and_is_capped() -> None:
    radii = [shrinking_ball_radius(n, 2, 100.0, 1.1, 5.0) for n in (10, 100, 1000, 10000)]
    assert all(a >= b for a, b in itertools.pairwise(radii))
    assert radii[0] == 5.0


# ----------------------------------------------------------------------------- transition test


def test_transition_test_rejects_above_max_cost_and_accepts_downhill() -> None:
    test = TransitionTest(1, TransitionOptions(initial_temperature=1e3, rate=0.1, max_cost=5.0))
    test.record_node(0, 1.0)
    for u in (0.0, 0.5, 0.999):
        assert not test(0, 1.0, 5.5, 1.0, u)  # above c_max: always rejected
        assert test(0, 3.0, 2.0, 1.0, u)  # downhill: always accepted


def test_transition_temperature_adapts() -> None:
    test = TransitionTest(1, TransitionOptions(initial_temperature=1e-9, rate=0.5))
    test.record_node(0, 1.0)
    test.record_node(0, 2.0)
    h0 = float(test.temperature[0])
    assert not test(0, 1.0, 1.5, 1.0, 0.5)  # uphill at a tiny temperature: rejected
    assert test.temperature[0] == pytest.approx(h0 * 2**0.5)
    hot = TransitionTest(1, TransitionOptions(initial_temperature=1e9))
    hot.record_node(0, 1.0)
    hot.record_node(0, 2.0)
    assert hot(0, 1.0, 1.5, 1.0, 0.5)  # uphill at a huge temperature: accepted, then cooled
    assert hot.temperature[0] < 1e9


def test_transition_options_are_checked() -> None:
    with pytest.raises(InvalidInputError):
        TransitionOptions(initial_temperature=0.0)
    with pytest.raises(InvalidInputError):
        TransitionOptions(rate=-1.0)


# ----------------------------------------------------------------------------- shortcutting


@pytest.fixture(scope="module")
def clutter() -> tuple[DiscRobotChecker, ClearanceCostMap]:
    world = world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": [20, 20]},
            "robot": {"radius": 0.3},
            "obstacles": [
                {"type": "box", "center": [6, 6], "size": [3, 3]},
                {"type": "box", "center": [14, 12], "size": [4, 2]},
                {"type": "circle", "center": [8, 15], "radius": 2},
            ],
        }
    )
    checker = DiscRobotChecker(world)
    return checker, ClearanceCostMap(checker, min_clearance=0.01)


def test_shortcut_never_raises_cost_and_stays_valid(clutter: tuple[DiscRobotChecker, ClearanceCostMap]) -> None:
    checker, cost_map = clutter
    rng = np.random.default_rng(5)

    def costs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return segment_costs(cost_map, a, b, 0.99, 0.01, 0.1)

    def valid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return check_edges(checker, a, b, 0.05)

    done = 0
    while done < 15:
        # a random valid polyline: a random walk kept only where its edges are valid
        start = rng.uniform(1, 19, 2)
        if not checker.is_valid(start):
            continue
        pts = [start]
        while len(pts) < 25:
            q = np.clip(pts[-1] + rng.normal(0, 1.0, 2), 0.5, 19.5)
            if valid(pts[-1][None], q[None])[0]:
                pts.append(q)
        path = np.array(pts)
        before = float(np.sum(costs(path[:-1], path[1:])))
        refined = refine_path(path, costs, valid, RefineOptions(rounds=10, max_segment=1.0, seed=done))
        outs = [shortcut_path(path, costs, valid, ShortcutOptions(random_rounds=r, seed=done)) for r in (0, 20)]
        for out in [*outs, refined]:
            assert out.cost <= before + 1e-9
            assert out.cost == pytest.approx(float(np.sum(costs(out.states[:-1], out.states[1:]))))
            np.testing.assert_array_equal(out.states[0], path[0])
            np.testing.assert_array_equal(out.states[-1], path[-1])
            assert np.all(valid(out.states[:-1], out.states[1:]))
        done += 1


def test_shortcut_removes_a_detour_in_open_space() -> None:
    path = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])

    def costs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.linalg.norm(b - a, axis=1)

    out = shortcut_path(path, costs, lambda a, b: np.ones(len(a), dtype=bool))
    assert len(out.states) == 2 and out.cost == pytest.approx(2.0)
    assert out.initial_cost == pytest.approx(2 * math.sqrt(2))


def test_independent_clearance_reference(clutter: tuple[DiscRobotChecker, ClearanceCostMap]) -> None:
    checker, _ = clutter
    # the analytic signed distance (used by the planner tests as the independent check)
    # agrees with the checker on sampled states
    pts = np.random.default_rng(0).uniform(0, 20, (500, 2))
    sd = signed_distance_2d(checker.obstacles, pts) - checker.radius
    valid = checker.is_valid_batch(pts)
    assert np.all(valid[sd > 1e-6]) and not np.any(valid[sd < -1e-6])
