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
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = ROOT / "scripts"
SCHEMAS = ROOT / "ompl_tamp" / "schemas"
BENCH_SCRIPTS = ("bench_ik", "bench_multigoal", "bench_rtsp", "bench_tsplib", "bench_validity", "summarise_rtsp")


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
    argv = ["--worlds", "clutter25_50", "--seeds", "1", "--budget", "0.6", "--cap", "1.5", "--pair-cap", "0.3"]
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


def _tsplib_folder(tmp: Path) -> Path:
    rng = np.random.default_rng(5)
    folder = tmp / "tsplib"
    folder.mkdir()
    coords = rng.uniform(0, 100, (14, 2)).round()
    lines = ["NAME : tiny14", "TYPE : TSP", "DIMENSION : 14", "EDGE_WEIGHT_TYPE : EUC_2D", "NODE_COORD_SECTION"]
    lines += [f"{k + 1} {x:.0f} {y:.0f}" for k, (x, y) in enumerate(coords)] + ["EOF"]
    (folder / "tiny14.tsp").write_text("\n".join(lines) + "\n")
    bench = _script("bench_tsplib")
    from tasks.rtsp.tsplib import read_tsplib

    inst = read_tsplib(folder / "tiny14.tsp")
    best, _ = bench.solve(inst, "lkh", 0)
    (folder / "best_known.txt").write_text(f"tiny14 : {best:.0f}\n")
    return folder


def test_bench_tsplib_validity_ik_tiny_runs_match_their_schemas(tmp_path: Path) -> None:
    folder = _tsplib_folder(tmp_path)
    tsp_out = tmp_path / "tsp.json"
    tsp = _script("bench_tsplib")
    assert tsp.main(["--tsplib", str(folder), "--serial", "--quiet", "--json", str(tsp_out)]) == 0
    report = json.loads(tsp_out.read_text())
    _validate("bench_tsplib", report)
    assert report["complete"] and {r["solver"] for r in report["instances"]} == set(tsp.SOLVERS)
    assert all(r["gap_pct"] >= -1e-9 for r in report["instances"])
    val_out = tmp_path / "val.json"
    assert _script("bench_validity").main(["--quick", "--samples", "300", "--serial", "--json", str(val_out)]) == 0
    _validate("bench_validity", json.loads(val_out.read_text()))
    ik_out = tmp_path / "ik.json"
    assert _script("bench_ik").main(["--poses", "8", "--rounds", "1", "--serial", "--json", str(ik_out)]) == 0
    ik = json.loads(ik_out.read_text())
    _validate("bench_ik", ik)
    assert ik["complete"] and [r["robot"] for r in ik["robots"]] == ["ur5", "kr6"]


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
