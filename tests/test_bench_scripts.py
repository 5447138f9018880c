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


def test_an_unwritable_json_path_exits_before_any_work(tmp_path: Path) -> None:
    bench = _script("bench_multigoal")
    with pytest.raises(SystemExit) as exit_info:
        bench.main(["--worlds", "clutter25_50", "--json", str(tmp_path / "missing" / "out.json"), "--serial"])
    assert exit_info.value.code == 2
