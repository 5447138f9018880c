"""Tree storage under removal, re-parenting and pruning (thesis 5.4.3): seeded, behavioural."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from ompl import base as ob

from ompl_ext.costmaps import UniformCostMap
from ompl_ext.multigoal import make_disc_problem
from planners.connections import ConnectionSet
from planners.insertion import SearchContext, remove_nodes
from planners.multi_trrt_options import CostFunctions, MultiTrrtOptions
from planners.multi_trrt_star import MultiTrrtStar
from planners.pruning import make_room, usefulness
from planners.transition_test import TransitionTest
from planners.tree_store import Forest, ForestOptions
from robots.world_file import world_from_dict

CLUTTER = [
    {"type": "box", "center": [6, 6], "size": [3, 3]},
    {"type": "box", "center": [14, 12], "size": [4, 2]},
    {"type": "circle", "center": [8, 15], "radius": 2},
]
MARKS = [[2, 2], [18, 18], [2, 18], [18, 2]]


def _random_forest(rng: np.random.Generator, n: int = 300) -> Forest:
    forest = Forest(2, ForestOptions(initial_capacity=8, rebuild_min=8, rebuild_ratio=0.2))
    for root in rng.uniform(0, 10, (2, 2)):
        forest.add_tree(root)
    for _ in range(n):
        tree = int(rng.integers(2))
        slots = forest.tree_slots(tree)
        slots = slots[~forest.orphaned[slots]]
        parent = int(rng.choice(slots))
        q = forest.positions[parent] + rng.normal(0, 0.5, 2)
        forest.add_node(tree, q, parent, float(np.linalg.norm(q - forest.positions[parent])), 0.0)
    return forest


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_orphan_reparenting_keeps_the_invariant_without_nan(seed: int) -> None:
    rng = np.random.default_rng(seed)
    forest = _random_forest(rng)
    for _ in range(5):
        tree = int(rng.integers(2))
        slots = forest.tree_slots(tree)
        slots = slots[(slots != forest.roots[tree]) & ~forest.orphaned[slots]]
        forest.remove_nodes(rng.choice(slots, size=min(8, len(slots)), replace=False))
        orphaned = np.flatnonzero(forest.alive & forest.orphaned)
        assert np.all(np.isinf(forest.costs[orphaned]))
        # an orphan is never offered as a parent
        for q in rng.uniform(0, 10, (20, 2)):
            assert not np.any(forest.orphaned[forest.near(0, q, 3.0)])
            assert not np.any(forest.orphaned[forest.near(1, q, 3.0)])
            slot, _ = forest.nearest(tree, q)
            assert slot < 0 or not forest.orphaned[slot]
        assert forest.invariant_violations() == []
        # the rewire queue's move: orphan subtree roots hang from rooted nodes of their tree
        roots = [s for s in orphaned.tolist() if forest.parents[s] < 0]
        for o in roots:
            t = int(forest.tree_ids[o])
            rooted = forest.tree_slots(t)
            rooted = rooted[~forest.orphaned[rooted]]
            parent = int(rng.choice(rooted))
            forest.set_parent(o, parent, float(np.linalg.norm(forest.positions[o] - forest.positions[parent])))
        assert not np.any(np.isnan(forest.costs[forest.alive]))
        assert not np.any(forest.orphaned[forest.alive])
        assert forest.invariant_error() < 1e-9
        assert forest.invariant_violations() == []


def test_child_counts_and_top_down_recompute() -> None:
    rng = np.random.default_rng(5)
    forest = _random_forest(rng, 200)
    alive = forest.alive
    counts = np.bincount(forest.parents[alive & (forest.parents >= 0)], minlength=forest.used)
    np.testing.assert_array_equal(forest.child_counts, counts)
    child = np.flatnonzero(alive & (forest.parents >= 0))
    pick = rng.choice(child, 30, replace=False)
    forest.set_edge_costs(pick, forest.edge_costs[pick] * 3.0)
    forest.recompute_costs(pick)
    assert forest.invariant_error() < 1e-9


def test_connections_are_purged_with_their_nodes() -> None:
    conns = ConnectionSet(capacity=2)
    conns.add(0, 5, 1, 9)
    conns.add(2, 7, 0, 5)
    conns.add(1, 11, 2, 3)
    assert conns.is_connection(5) and conns.is_connection(9) and not conns.is_connection(4)
    assert conns.purge(np.array([5])) == 2
    assert not conns.is_connection(5) and not conns.is_connection(9) and conns.is_connection(11)
    assert len(conns) == 1
    direct = conns.direct_matrix(3)
    assert direct[1, 2] and not direct[0, 1]


def test_transition_statistics_forget_a_node() -> None:
    test = TransitionTest(1)
    for c in (1.0, 2.0, 6.0):
        test.record_node(0, c)
    test.forget_node(0, 6.0, np.array([1.0, 2.0]))
    assert test.normaliser(0) == pytest.approx(1.5)
    assert test.cost_high[0] == 2.0


# ----------------------------------------------------------------------------- pruning conditions


@dataclass(frozen=True)
class _StepCost:
    """State cost 1 everywhere except ``high`` inside a disc (condition 2's costly neighbour)."""

    center: tuple[float, float] = (100.0, 100.0)
    high: float = 10.0

    @property
    def lower_bound(self) -> float:
        return 1.0

    def cost_batch(self, states: Any) -> Any:
        q = np.asarray(states, dtype=np.float64).reshape(-1, 2)
        near = np.linalg.norm(q - np.array(self.center), axis=1) < 0.2
        return np.where(near, self.high, 1.0)


def _context(roots: list[list[float]], cost_map: Any = None, eta: float = 1.5) -> SearchContext:
    forest = Forest(2)
    transition = TransitionTest(0)
    for r in roots:
        forest.add_tree(np.array(r, dtype=float), 1.0)
        transition.add_tree()
    cost = CostFunctions(cost_map or UniformCostMap(1.0), 0.0, 1.0, 0.05)
    return SearchContext(
        forest=forest,
        connections=ConnectionSet(),
        transition=transition,
        cost=cost,
        edges_valid=lambda a, b: np.ones(len(a), dtype=bool),
        states_valid=lambda q: np.ones(len(q), dtype=bool),
        options=MultiTrrtOptions(max_nodes=1),
        step=1.0,
        eta=eta,
        volume=400.0,
        best_pair_cost=np.full((len(roots), len(roots)), np.inf),
    )


def _add(ctx: SearchContext, tree: int, q: list[float], parent: int) -> int:
    pos = np.array(q, dtype=float)
    edge = float(np.linalg.norm(pos - ctx.forest.positions[parent]))
    c = float(ctx.cost.states(pos[None])[0])
    return ctx.forest.add_node(tree, pos, parent, edge, c)


def _room(ctx: SearchContext, q: list[float], parent: int) -> int | None:
    forest = ctx.forest
    pos = np.array(q, dtype=float)
    cost_new = float(forest.costs[parent] + np.linalg.norm(pos - forest.positions[parent]))
    nbrs = forest.near(0, pos, ctx.radius(0))
    return make_room(ctx, 0, pos, float(ctx.cost.states(pos[None])[0]), parent, cost_new, nbrs)


def test_condition_1_deletes_a_single_child_parent_and_adopts_its_child() -> None:
    ctx = _context([[0, 0], [10, 0]])
    root = ctx.forest.roots[0]
    a = _add(ctx, 0, [0, 1], root)
    c = _add(ctx, 0, [1, 1], a)
    adopt = _room(ctx, [0.6, 0.6], root)
    assert adopt == c
    assert not ctx.forest.alive[a] and ctx.pruned_by[1] == 1 and ctx.pruned_by[2] == ctx.pruned_by[3] == 0


def test_condition_2_deletes_a_costlier_childless_neighbour() -> None:
    ctx = _context([[0, 0], [10, 0]], cost_map=_StepCost(center=(1.0, 0.5)))
    root = ctx.forest.roots[0]
    leaf = _add(ctx, 0, [1, 0.5], root)
    assert ctx.forest.state_costs[leaf] == 10.0
    assert _room(ctx, [0.8, 0.0], root) == -1
    assert not ctx.forest.alive[leaf] and ctx.pruned_by[2] == 1 and ctx.pruned_by[1] == ctx.pruned_by[3] == 0


def test_condition_3_deletes_the_least_useful_leaf_by_eq_5_3() -> None:
    ctx = _context([[0, 0], [10, 0]], eta=0.5)
    ctx.best_pair_cost = np.array([[0.0, 10.0], [10.0, 0.0]])
    root = ctx.forest.roots[0]
    far = _add(ctx, 0, [-0.4, 0], root)  # within no neighbourhood of q_new
    far2 = _add(ctx, 0, [-2.0, 0], far)
    # usefulness of the leaf: (2 + 12) / 10 = 1.4; of q_new at (1, 0): (1 + 9) / 10 = 1.0
    mu = usefulness(ctx, 0, ctx.forest.positions[[far2]], ctx.forest.costs[[far2]])
    assert mu[0] == pytest.approx(1.4)
    assert _room(ctx, [1.0, 0.0], root) == -1
    assert not ctx.forest.alive[far2] and ctx.forest.alive[far] and ctx.pruned_by[3] == 1
    assert ctx.pruned_by[1] == ctx.pruned_by[2] == 0


def test_no_condition_rejects_and_connection_nodes_are_kept() -> None:
    ctx = _context([[0, 0], [10, 0]], eta=0.5)
    ctx.best_pair_cost = np.array([[0.0, 10.0], [10.0, 0.0]])
    root = ctx.forest.roots[0]
    far = _add(ctx, 0, [-2.0, 0], root)
    other = _add(ctx, 1, [-2.0, 0], ctx.forest.roots[1])
    ctx.connections.add(0, far, 1, other)  # the only leaf is a connection node
    assert _room(ctx, [1.0, 0.0], root) is None
    assert ctx.forest.alive[far]
    # an unconnected pair (best cost inf): its straight-line lower bound (10) stands in, so the
    # leaf behind the root (mu = (2 + 12) / 10) still gives way to q_new (mu = (1 + 9) / 10)
    ctx2 = _context([[0, 0], [10, 0]], eta=0.5)
    leaf = _add(ctx2, 0, [-2.0, 0], ctx2.forest.roots[0])
    assert usefulness(ctx2, 0, ctx2.forest.positions[[leaf]], ctx2.forest.costs[[leaf]])[0] == pytest.approx(1.4)
    assert _room(ctx2, [1.0, 0.0], ctx2.forest.roots[0]) == -1
    assert not ctx2.forest.alive[leaf]
    # a leaf more useful than q_new stays: q_new is rejected
    ctx3 = _context([[0, 0], [10, 0]], eta=0.5)
    ctx3.best_pair_cost = np.array([[0.0, 10.0], [10.0, 0.0]])
    near_goal = _add(ctx3, 0, [-0.6, 0.0], ctx3.forest.roots[0])
    keep = _add(ctx3, 0, [0.2, 3.0], near_goal)
    assert _room(ctx3, [-3.0, 0.0], ctx3.forest.roots[0]) is None
    assert ctx3.forest.alive[keep]


def test_remove_nodes_forgets_everywhere() -> None:
    ctx = _context([[0, 0], [10, 0]])
    a = _add(ctx, 0, [1, 0], ctx.forest.roots[0])
    ctx.transition.record_node(0, 1.0)
    b = _add(ctx, 1, [1, 0], ctx.forest.roots[1])
    ctx.connections.add(0, a, 1, b)
    _orphans, dropped = remove_nodes(ctx, np.array([a]))
    assert dropped == 1 and len(ctx.connections) == 0 and ctx.transition.node_count(0) == 0


# ----------------------------------------------------------------------------- pruning in a planner


def test_pruning_caps_nodes_keeps_connections_and_never_raises_a_cost() -> None:
    world = world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": [20, 20]},
            "robot": {"radius": 0.3},
            "landmarks": MARKS,
            "obstacles": CLUTTER,
        }
    )
    problem = make_disc_problem(world, resolution=0.1)
    planner = MultiTrrtStar(problem.si, seed=4)
    planner.set_param("range", 1.0)
    planner.set_param("initial_temperature", 0.1)
    planner.set_param("stop_when_connected", True)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    planner.solve(ob.timedPlannerTerminationCondition(30.0))
    assert planner.result().all_connected
    ctx = planner.context
    assert ctx is not None
    cap = ctx.forest.node_count
    planner.set_param("stop_when_connected", False)
    planner.set_param("max_nodes", cap)
    planner.set_param("prune_refresh", 16)
    a0, b0, _, _ = ctx.connections.arrays()
    kept = ctx.forest.positions[a0].copy()
    previous = planner.result().tree_costs
    assert previous is not None
    for _ in range(4):
        planner.set_param("max_iterations", 400)
        planner.solve(ob.timedPlannerTerminationCondition(30.0))
        assert ctx.forest.node_count <= cap
        tree_costs = planner.result().tree_costs
        assert tree_costs is not None
        assert np.all(tree_costs <= previous + 1e-9)
        previous = tree_costs
        assert planner.invariant_violations() == []
    assert ctx.pruned > 0
    # every connection node present before pruning is still there, as a connection
    assert np.all(ctx.forest.alive[a0]) and np.all(ctx.forest.alive[b0])
    assert np.all(ctx.connections.connection_mask(a0)) and np.all(ctx.connections.connection_mask(b0))
    np.testing.assert_array_equal(ctx.forest.positions[a0], kept)
