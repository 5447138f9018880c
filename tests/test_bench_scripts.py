"""The benchmark scripts: tiny runs validate against their JSON Schemas, the distributed engine
gives the serial results for the same seeds, and the equal-rules bookkeeping holds."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import jsonschema
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"
SCHEMAS = ROOT / "ompl_tamp" / "schemas"
BENCH_SCRIPTS = (
    "bench_ik",
    "bench_multigoal",
    "bench_optimality_budget",
    "bench_partial_rtsp",
    "bench_rtsp",
    "bench_tsplib",
    "bench_validity",
    "summarise_rtsp",
)


def _script(name: str) -> ModuleType:
    import cloudpickle

    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    cloudpickle.register_pickle_by_value(module)  # Dask workers cannot import scripts/ by name
    return module


def _validate(schema_name: str, data: Any) -> None:
    schema = json.loads((SCHEMAS / f"{schema_name}.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(data, schema, cls=jsonschema.Draft202012Validator)


def test_every_script_follows_the_conventions() -> None:
    for name in BENCH_SCRIPTS:
        text = (SCRIPTS / f"{name}.py").read_text()
        assert "description=__doc__" in text, name
        assert '"--quick"' in text and '"--json"' in text, name
        for banned in ("multiprocessing", "ProcessPoolExecutor", "concurrent.futures"):
            assert banned not in text, f"{name} manages processes by hand ({banned})"
        assert (SCHEMAS / f"{name}.schema.json").is_file(), name
        if name != "summarise_rtsp":  # the summary reads files; it has no work items
            assert "iter_items" in text and "add_engine_arguments" in text, name


def test_bench_multigoal_tiny_run_matches_its_schema_and_rules(tmp_path: Path) -> None:
    bench = _script("bench_multigoal")
    out = tmp_path / "mg.json"
    argv = ["--worlds", "clutter25_50", "--seeds", "1", "--budget", "0.4", "--cap", "0.8", "--pair-cap", "0.2"]
    argv += ["--reference-cells", "200", "--skip-table42", "--skip-profile", "--serial", "--quiet", "--json", str(out)]
    assert bench.main(argv) == 0
    report = json.loads(out.read_text())
    _validate("bench_multigoal", report)
    assert report["complete"] and report["bench_refine_rounds"] == 0
    _check_arena_database(tmp_path / "mg.db", report)
    (world,) = report["worlds_done"]
    multi = world["methods"]["multi_trrt_star"]
    if multi["time_all_pairs_s"] is not None:
        assert multi["pairs_connected"] == 10 and multi["mean_pair_cost"] is not None
        if multi["time_all_pairs_graph_s"] is not None:
            # the graph-path measure cannot come later than the direct one (the same seeded search)
            assert multi["iterations_at_connection_graph"] <= multi["iterations_at_connection"]
    ref = world["reference"]
    assert all(c is not None and c > 0 for c in ref["pair_costs"])
    slack = max(0.05, 3.0 * ref["discretisation_change_max"])
    for row in world["methods"].values():
        opt = row["optimality_ratio_at_budget"]
        for ratio in opt["per_pair"]:
            # a feasible path cannot beat the reference by more than its discretisation error
            assert ratio is None or ratio > 1.0 - slack
        assert row["peak_rss_mb"] > 0


def _check_arena_database(db: Path, report: dict[str, Any]) -> None:
    """The Planner Arena database: its tables, one experiment per pair holding OMPL's planners,
    per-pair T-RRT* (through ompl.tools.Benchmark) and Multi-T-RRT* (one run per pair)."""
    import sqlite3

    assert report["planner_arena_db"] == str(db) and report["planner_arena"]["path"] == str(db)
    connection = sqlite3.connect(str(db))
    try:
        tables = {r[0] for r in connection.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        assert {"experiments", "plannerConfigs", "runs", "progress"} <= tables
        experiments = [r[0] for r in connection.execute("SELECT name FROM experiments")]
        assert len(experiments) == 10 and all(name.startswith("clutter25_50_s0_pair_") for name in experiments)
        rows = connection.execute(
            "SELECT experiments.name, plannerConfigs.name, plannerConfigs.settings, runs.time, runs.solved,"
            " runs.best_cost FROM runs JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id"
            " JOIN experiments ON runs.experimentid = experiments.id"
        ).fetchall()
    finally:
        connection.close()
    by_planner: dict[str, list[tuple[Any, ...]]] = {}
    for row in rows:
        by_planner.setdefault(row[1], []).append(row)
    assert set(by_planner) == {
        "geometric_trrt-star",
        "geometric_RRTstar",
        "geometric_kBITstar",
        "geometric_multi-trrt-star",
    }
    assert all(len(runs) == 10 for runs in by_planner.values())  # one run per pair (experiment)
    multi = by_planner["geometric_multi-trrt-star"]
    share = report["budget_s"] / 10
    assert all(abs(r[3] - share) < 1e-9 and "shared_planning_time_s" in r[2] for r in multi)
    # every solved run has a cost, our Python planner's too (written after the conversion)
    for runs in by_planner.values():
        assert all(r[5] is not None and r[5] > 0 for r in runs if r[4])
    # the database's costs are the report's raw tree costs of Multi-T-RRT*
    (world,) = report["worlds_done"]
    solved = [r for r in multi if r[4]]
    assert all(r[5] is not None and r[5] > 0 for r in solved)
    assert len(solved) == sum(c is not None for c in world["methods"]["multi_trrt_star"]["pair_costs_at_budget"])


def test_local_cluster_gives_the_serial_results() -> None:
    from robots.parallel import EngineOptions, map_items

    bench = _script("bench_multigoal")
    base = {"kind": "per_pair_ompl_rrtstar", "world": "clutter20_50", "budget": 0.1, "cap": 0.1, "pair_cap": 5.0}
    items = [{**base, "seed": 1}, {**base, "seed": 1}]
    # serially the second case runs after the first in one process; on the cluster each runs first
    serial = map_items(bench.run_item, items, EngineOptions(serial=True, progress=False))
    cluster = map_items(bench.run_item, items, EngineOptions(workers=2, progress=False))
    reference = serial[0]["connect_pair_costs"]
    for run in (serial[1], *cluster):
        # first solutions (cost threshold inf) depend on the case's seed only, not on time or on
        # the cases run before in the same process (a pair that hit the time cap has no value)
        both = [(x, y) for x, y in zip(reference, run["connect_pair_costs"], strict=True) if x and y]
        assert len(both) >= 8
        assert all(x == y for x, y in both)


def test_bench_validity_tiny_run_matches_its_schema(tmp_path: Path) -> None:
    # bench_tsplib, bench_ik and bench_rtsp run in their own tests (test_rtsp_algorithms,
    # test_arm_cli, test_rtsp_motion), which validate their JSON with these schemas
    val_out = tmp_path / "val.json"
    assert _script("bench_validity").main(["--quick", "--samples", "300", "--serial", "--json", str(val_out)]) == 0
    report = json.loads(val_out.read_text())
    _validate("bench_validity", report)
    assert report["complete"] and all(w["batch_equals_single"] for w in report["worlds"])


def validate_report(schema_name: str, data: Any) -> None:
    """For the scripts' other tests: ``data`` against ``ompl_tamp/schemas/<schema_name>.schema.json``."""
    _validate(schema_name, data)


def _rtsp_row(method: str, status: str, execution: float | None, cell: str = "A") -> dict[str, Any]:
    return {
        "cell": cell,
        "robot": "ur5",
        "points": 50,
        "method": method,
        "status": status,
        "execution_time_s": execution,
        "planning_time_s": 2.0,
        "points_reached": 50,
        "clusters": 3,
        "estimated_time_s": 10.0,
        "lower_bound_s": 5.0,
    }


def test_partial_plans_are_left_out_not_compared_as_complete(tmp_path: Path) -> None:
    runs = [
        _rtsp_row("robotsp", "success", 20.0),
        _rtsp_row("cluster-rtsp", "partial", 12.0),  # a failed segment: its 12 s is not a complete plan
        _rtsp_row("tsp", "success", 25.0),
        _rtsp_row("robotsp", "partial", 30.0, cell="B"),  # the baseline is incomplete: the case goes
        _rtsp_row("cluster-rtsp", "success", 20.0, cell="B"),
    ]
    bench = _script("bench_rtsp")
    summary = bench.summarise(runs)
    (case_a,) = [e for e in summary["ratios"] if e["cell"] == "A"]
    assert "execution_time_s_vs_robotsp" not in case_a  # nothing from the partial plan
    (case_b,) = [e for e in summary["ratios"] if e["cell"] == "B"]
    assert not any(k.endswith("_vs_robotsp") for k in case_b)
    assert {(r["cell"], r["method"]) for r in summary["left_out"]} == {("A", "cluster-rtsp"), ("B", "robotsp")}
    path = tmp_path / "rtsp_s0.json"
    path.write_text(json.dumps({"runs": runs, "summary": summary, "complete": True}))
    _validate("bench_rtsp", json.loads(path.read_text()))
    summarise = _script("summarise_rtsp")
    out = tmp_path / "summary.json"
    assert summarise.main([str(path), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    _validate("summarise_rtsp", result)
    methods = {m for c in result["execution_time_s"]["cases"] for m in c["median"]}
    assert "cluster-rtsp" not in methods and "tsp" in methods
    assert {(r["cell"], r["method"], r["status"]) for r in result["left_out"]} == {
        ("A", "cluster-rtsp", "partial"),
        ("B", "robotsp", "partial"),
    }


def test_plans_that_left_out_other_points_are_not_compared(tmp_path: Path) -> None:
    def row(method: str, execution: float, cell: str, unreached: list[int]) -> dict[str, Any]:
        return {**_rtsp_row(method, "success", execution, cell=cell), "motion_unreached": unreached}

    runs = [
        row("robotsp", 20.0, "D", [4, 9]),
        row("cluster-rtsp", 18.0, "D", [9, 4]),  # the same points left unreached: compared
        row("cluster-rtsp+", 15.0, "D", [4]),  # one more point visited: another task, not compared
    ]
    bench = _script("bench_rtsp")
    (case,) = bench.summarise(runs)["ratios"]
    assert case["execution_time_s_vs_robotsp"] == pytest.approx(0.9)
    assert not any(k.startswith("plus_") for k in case)
    path = tmp_path / "rtsp_s0.json"
    path.write_text(json.dumps({"runs": runs, "summary": bench.summarise(runs), "complete": True}))
    _validate("bench_rtsp", json.loads(path.read_text()))
    out = tmp_path / "summary.json"
    assert _script("summarise_rtsp").main([str(path), "--json", str(out)]) == 0
    methods = {m for c in json.loads(out.read_text())["execution_time_s"]["cases"] for m in c["median"]}
    assert "cluster-rtsp" in methods and "cluster-rtsp+" not in methods


def test_an_unwritable_json_path_exits_before_any_work(tmp_path: Path) -> None:
    bench = _script("bench_multigoal")
    with pytest.raises(SystemExit) as exit_info:
        bench.main(["--worlds", "clutter25_50", "--json", str(tmp_path / "missing" / "out.json"), "--serial"])
    assert exit_info.value.code == 2


def test_bench_multigoal_refine_mode_gives_every_side_the_same_refinement(tmp_path: Path) -> None:
    bench = _script("bench_multigoal")
    out = tmp_path / "mg_refine.json"
    argv = ["--worlds", "clutter25_50", "--seeds", "1", "--budget", "0.4", "--cap", "0.8", "--pair-cap", "0.2"]
    argv += ["--reference-cells", "200", "--skip-table42", "--skip-profile", "--skip-ompl", "--serial", "--quiet"]
    argv += ["--post-processing", "refine", "--refine-rounds", "5", "--clock", "cpu", "--json", str(out)]
    assert bench.main(argv) == 0
    report = json.loads(out.read_text())
    _validate("bench_multigoal", report)
    assert report["post_processing_mode"] == "refine" and report["bench_refine_rounds"] == 5
    assert "refine_path" in report["post_processing"] and report["clock"] == "cpu"
    multi = report["worlds_done"][0]["methods"]["multi_trrt_star"]
    direct, graph = multi["optimality_ratio_at_budget"], multi["optimality_ratio_at_budget_graph"]
    # the same trees read with graph paths: a pair's graph path never costs more than its direct one
    for d, g in zip(direct["per_pair"], graph["per_pair"], strict=True):
        assert d is None or (g is not None and g <= d + 1e-9)


def test_bench_multigoal_post_processing_never_raises_a_cost() -> None:
    """The OMPL side's post-processing: refinement after shortcutting, never above either."""
    bench = _script("bench_multigoal")
    problem = bench._problem("clutter25_50", 0)
    marks = problem.world.landmarks
    # a zig-zag between two landmarks through valid states (the grid reference's path is valid)
    from planners.grid_reference import GridReferenceOptions, grid_reference

    ref = grid_reference(
        marks[:2],
        problem.world.low,
        problem.world.high,
        problem.objective.segment_costs,
        bench._edges_valid(problem),
        problem.checker.is_valid_batch,
        GridReferenceOptions(cells=60, shortcut=False),
    )
    states = ref.paths[(0, 1)]
    raw, short = bench._post_process(problem, states, 3)
    raw2, refined = bench._post_process(problem, states, 3, refine_rounds=20)
    assert raw == raw2 and short <= raw and refined <= short + 1e-9


def test_bench_optimality_budget_quick_matches_its_schema(tmp_path: Path) -> None:
    bench = _script("bench_optimality_budget")
    out = tmp_path / "opt.json"
    argv = ["--quick", "--budgets", "0.3", "0.6", "--reference-cells", "100", "--serial", "--quiet"]
    assert bench.main([*argv, "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    _validate("bench_optimality_budget", report)
    (run,) = report["runs"]
    first, second = run["checkpoints"]
    # one planner continued: iterations grow and a pair's cost never rises from one checkpoint to the next
    assert second["iterations"] >= first["iterations"]
    for a, b in zip(first["ratios"], second["ratios"], strict=True):
        assert a is None or (b is not None and b <= a + 1e-9)


def test_bench_iteration_rate_against_itself_gives_the_same_forest(tmp_path: Path) -> None:
    # this tree as its own baseline: the same seed and iteration count must give the same
    # forest, bit for bit, and the report must match its schema
    bench = _script("bench_iteration_rate")
    out = tmp_path / "rate.json"
    argv = ["--baseline", str(ROOT), "--worlds", "clutter25_50", "--seeds", "0", "--budget", "0.3", "--quiet"]
    assert bench.main([*argv, "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    _validate("bench_iteration_rate", report)
    (run,) = report["runs"]
    same = run["equal_iterations"]
    assert same["same_states_and_costs"] and same["same_pair_tree_costs"] and same["parents_differing"] == 0
    assert run["this"]["iterations"] > 0 and run["baseline"]["iterations"] > 0
