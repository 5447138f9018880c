"""Coverage-gap exploration of Multi-T-RRT* (planners.gap_exploration, issue 11): properties."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ompl import base as ob
from scipy.spatial import cKDTree

from ompl_ext.multigoal import make_disc_problem
from ompl_tamp.errors import InvalidInputError
from planners.gap_exploration import largest_gap
from planners.multi_trrt_star import MultiTrrtOptions, MultiTrrtStar
from planners.tree_store import Forest
from robots.disc_robot import signed_distance_2d
from robots.world_file import world_from_dict

# a 20 x 20 world with a walled lower-right corner (a narrow door) and a disc
POCKET = [
    {"type": "box", "center": [13.0, 7.0], "size": [0.6, 14.0]},
    {"type": "box", "center": [17.25, 7.0], "size": [5.5, 0.6]},
    {"type": "circle", "center": [6, 14], "radius": 2},
]
POCKET_MARKS = [[2, 2], [18, 18], [2, 18]]


def _world() -> Any:
    return world_from_dict(
        {
            "bounds": {"low": [0, 0], "high": [20, 20]},
            "robot": {"radius": 0.3},
            "landmarks": POCKET_MARKS,
            "obstacles": POCKET,
        }
    )


def _plan(iterations: int, seed: int, **params: Any) -> tuple[MultiTrrtStar, Any]:
    problem = make_disc_problem(_world(), resolution=0.1)
    planner = MultiTrrtStar(problem.si, seed=seed)
    planner.set_param("range", 1.0)
    planner.set_param("max_iterations", iterations)
    planner.set_param("initial_temperature", 0.1)
    for name, value in params.items():
        planner.set_param(name, value)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    planner.solve(ob.timedPlannerTerminationCondition(60.0))
    planner._problem = problem  # keep the OMPL objects alive with the planner
    return planner, problem


def _uncovered_fraction(planner: MultiTrrtStar, problem: Any, reach: float = 2.0) -> float:
    """Share of the free probe points (a 0.25 grid) farther than ``reach`` from every tree node."""
    axis = np.arange(0.125, 20.0, 0.25)
    probes = np.stack(np.meshgrid(axis, axis), axis=-1).reshape(-1, 2)
    probes = probes[problem.checker.is_valid_batch(probes)]
    nodes = np.vstack([t.nodes for t in planner.tree_arrays()])
    return float(np.mean(cKDTree(nodes).query(probes)[0] > reach))


def test_largest_gap_is_the_brute_force_farthest_candidate() -> None:
    rng = np.random.default_rng(4)
    forest = Forest(2)
    for root in ([1.0, 1.0], [9.0, 9.0]):
        forest.add_tree(np.array(root))
    for _ in range(300):
        tree = int(rng.integers(2))
        forest.add_node(tree, rng.uniform(0, 10, 2), forest.roots[tree], 1.0, 0.0)
    for _ in range(20):
        candidates = rng.uniform(-1, 11, (8, 2))
        gap = largest_gap(forest, candidates, [0, 1])
        assert gap is not None
        per_tree = np.stack(
            [cKDTree(forest.positions[forest.tree_slots(t)]).query(candidates)[0] for t in (0, 1)], axis=1
        )
        best = int(np.argmax(per_tree.min(axis=1)))
        np.testing.assert_array_equal(gap.state, candidates[best])
        assert gap.distance == pytest.approx(per_tree[best].min())
        assert gap.trees == [int(t) for t in np.argsort(per_tree[best], kind="stable")]
    assert largest_gap(forest, np.zeros((0, 2)), [0, 1]) is None
    assert largest_gap(forest, candidates, []) is None


def test_gap_exploration_covers_more_free_space_and_keeps_valid_trees() -> None:
    """Same seeds, same iterations: gap samples leave a clearly smaller share of the free space
    more than two steps from every node (measured 0.19-0.23 against 0.37-0.42), every tree stays
    consistent and every pair path is free by an independent check."""
    world = _world()
    for seed in (1, 2, 3):
        plain, problem = _plan(1500, seed)
        explored, problem_on = _plan(1500, seed, gap_bias=0.3)
        assert _uncovered_fraction(explored, problem_on) < 0.75 * _uncovered_fraction(plain, problem)
        assert explored.invariant_violations() == []
        result = explored.result()
        for i, j in itertools.combinations(range(len(POCKET_MARKS)), 2):
            states = result.path(i, j)
            assert states is not None
            pts = [states[:1]]
            for a, b in itertools.pairwise(states):
                n = max(2, math.ceil(np.linalg.norm(b - a) / 0.01))
                pts.append(a + np.linspace(0.0, 1.0, n)[1:, None] * (b - a))
            dense = np.vstack(pts)
            assert np.all(signed_distance_2d(world.known_obstacles, dense) - world.robot_radius > 0)


def test_gap_bias_zero_is_the_thesis_sampling_bit_for_bit() -> None:
    plain, _ = _plan(400, 5)
    zero, _ = _plan(400, 5, gap_bias=0.0, gap_candidates=32)
    for a, b in zip(plain.tree_arrays(), zero.tree_arrays(), strict=True):
        np.testing.assert_array_equal(a.nodes, b.nodes)
        np.testing.assert_array_equal(a.parents, b.parents)


@pytest.mark.parametrize(("field", "value"), [("gap_bias", -0.1), ("gap_bias", 1.5), ("gap_candidates", 0)])
def test_gap_options_are_checked(field: str, value: float) -> None:
    with pytest.raises(InvalidInputError, match=field):
        MultiTrrtOptions(**{field: value})


def test_optimality_budget_script_measures_gap_exploration_on_and_off(tmp_path: Path) -> None:
    """``--gap-bias 0 0.3``: both planners on the same world, seed and reference, schema-valid."""
    import sys
    from importlib import util

    import cloudpickle
    import jsonschema

    root = Path(__file__).resolve().parents[1]
    if str(root / "scripts") not in sys.path:
        sys.path.insert(0, str(root / "scripts"))
    spec = util.spec_from_file_location("bench_optimality_budget", root / "scripts" / "bench_optimality_budget.py")
    assert spec is not None and spec.loader is not None
    bench = util.module_from_spec(spec)
    sys.modules["bench_optimality_budget"] = bench
    spec.loader.exec_module(bench)
    cloudpickle.register_pickle_by_value(bench)
    out = tmp_path / "opt.json"
    argv = ["--quick", "--budgets", "0.4", "--reference-cells", "100", "--gap-bias", "0", "0.3", "--serial", "--quiet"]
    assert bench.main([*argv, "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    schema = json.loads((root / "ompl_tamp" / "schemas" / "bench_optimality_budget.schema.json").read_text())
    jsonschema.validate(report, schema, cls=jsonschema.Draft202012Validator)
    (run,) = report["runs"]
    off, on = run["variants"]
    assert (off["gap_bias"], on["gap_bias"]) == (0.0, 0.3)
    assert run["checkpoints"] == off["checkpoints"]
    assert set(report["met_at_by_gap_bias"]) == {"0.0", "0.3"}
    for variant in (off, on):
        (checkpoint,) = variant["checkpoints"]
        assert checkpoint["iterations"] > 0 and checkpoint["solve_cpu_s"] >= 0.4 - 0.05
        assert checkpoint["gap_expanded"] <= checkpoint["gap_samples"]
        assert (checkpoint["gap_samples"] > 0) == (variant["gap_bias"] > 0)
        # every known pair is feasible, so no planner pair is far below the grid's upper bound
        assert all(r is None or r > 0.9 for r in checkpoint["ratios"])


def test_bench_multigoal_gives_the_gap_bias_to_our_planners_of_one_item_only() -> None:
    import sys

    root = Path(__file__).resolve().parents[1]
    if str(root / "scripts") not in sys.path:
        sys.path.insert(0, str(root / "scripts"))
    import bench_multigoal as bm

    problem = bm._problem("clutter25_50", 0)
    marks = problem.world.landmarks
    with bm._our_options(gap_bias=0.2):
        inside, _ = bm._allocate_ours(problem, marks, "multi-trrt-star", 0, graph_paths=False)
        single, _ = bm._allocate_ours(problem, marks[:2], "trrt-star", 0, graph_paths=False)
    after, _ = bm._allocate_ours(problem, marks, "multi-trrt-star", 0, graph_paths=False)
    assert inside.options.gap_bias == single.options.gap_bias == 0.2
    assert after.options.gap_bias == 0.0
