"""The analysis scripts (bench_anytime, measure_cells, compare_bic, erica_reachability,
fit_kr6_primitives): tiny runs validate against their shipped JSON Schemas; bench_anytime keeps
every finished trial and resumes."""

from __future__ import annotations

import importlib.util
import itertools
import json
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import jsonschema
import pytest

from ompl_tamp.output import SCHEMAS, load_schema

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def _script(name: str) -> ModuleType:
    import cloudpickle

    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    cloudpickle.register_pickle_by_value(module)
    return module


def _validate(data: Any, script: str) -> None:
    name = SCHEMAS[f"scripts/{script}.py --json"]
    schema = load_schema(name)
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(data, schema, cls=jsonschema.Draft202012Validator)


ANYTIME = ["--world", "clutter20_50", "--landmarks", "3", "--budget", "0.3", "--slice", "0.1", "--connect-cap", "30"]
ANYTIME += ["--serial", "--quiet"]


def test_bench_anytime_writes_every_trial_and_resumes(tmp_path: Path, capsys: Any) -> None:
    bench = _script("bench_anytime")
    out = tmp_path / "anytime.json"
    argv = [*ANYTIME, "--seeds", "1", "--etas", "0.8", "1.0", "--max-nodes", "3000", "--json", str(out)]
    assert bench.main(argv) == 0
    report = json.loads(out.read_text())
    _validate(report, "bench_anytime")
    assert report["complete"] and report["trials_done"] == report["trials_total"] == 2
    assert report["pruning"] == "max_nodes=3000"
    assert set(report["summary"]) == {"0.80", "1.00"}
    for run in report["runs"]:
        assert run["initial_all_connected"]
        # anytime never makes the remaining plan worse (issue 13)
        costs = [c for _, c in run["curve"] if c is not None]
        assert costs and all(b <= a + 1e-9 for a, b in itertools.pairwise(costs))
        assert run["final_cost"] <= run["initial_cost"] + 1e-9
    # an interrupted sweep: the report holds one trial; --resume runs only the missing one
    kept = report["runs"][0]
    partial = {**report, "runs": [kept], "complete": False, "trials_done": 1}
    out.write_text(json.dumps(partial))
    assert bench.main([*argv, "--resume"]) == 0
    resumed = json.loads(out.read_text())
    _validate(resumed, "bench_anytime")
    assert resumed["complete"] and resumed["runs"][0] == kept and len(resumed["runs"]) == 2
    # --resume with other settings is refused before any work
    with pytest.raises(SystemExit) as exit_info:
        bench.main([*ANYTIME, "--seeds", "2", "--etas", "0.8", "1.0", "--json", str(out), "--resume"])
    assert exit_info.value.code == 2
    assert "other settings" in capsys.readouterr().err


def test_bench_anytime_rejects_bad_flags_before_work(tmp_path: Path) -> None:
    bench = _script("bench_anytime")
    for bad in (["--etas", "1.5"], ["--budget", "0"], ["--json", str(tmp_path / "no" / "a.json")]):
        with pytest.raises(SystemExit) as exit_info:
            bench.main([*ANYTIME, *bad])
        assert exit_info.value.code == 2


def test_measure_cells_tiny_run_matches_its_schema(tmp_path: Path) -> None:
    script = _script("measure_cells")
    out = tmp_path / "cells.json"
    assert script.main(["--cells", "A", "C", "--sizes", "12", "--bic", "--quiet", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    _validate(data, "measure_cells")
    assert [r["cell"] for r in data["rows"]] == ["A", "C"]
    assert all(0 <= r["reached"] <= r["points"] == 12 for r in data["rows"])


def test_compare_bic_tiny_run_matches_its_schema(tmp_path: Path) -> None:
    script = _script("compare_bic")
    out = tmp_path / "bic.json"
    argv = ["--cells", "A", "--points", "8", "--seeds", "0", "--readings", "eq6.7", "--quiet", "--json", str(out)]
    assert script.main(argv) == 0
    data = json.loads(out.read_text())
    _validate(data, "compare_bic")
    assert {r["method"] for r in data["rows"]} == {"robotsp", "cluster-rtsp[eq6.7]"}


@pytest.mark.shared_data
def test_erica_reachability_tiny_run_matches_its_schema(tmp_path: Path) -> None:
    script = _script("erica_reachability")
    out = tmp_path / "erica.json"
    assert script.main(["--every", "150", "--quiet", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    _validate(data, "erica_reachability")
    assert data["contacts"]["unreachable"] <= data["rows"][0]["points"]


@pytest.mark.skipif(
    not os.environ.get("OMPL_TAMP_SLOW"),
    reason="fit_kr6_primitives subdivides every link mesh (~5 min on 2 loaded cores); set OMPL_TAMP_SLOW=1",
)
def test_fit_kr6_primitives_matches_its_schema(tmp_path: Path) -> None:
    from robots.shared_data import locate_dataset

    script = _script("fit_kr6_primitives")
    out = tmp_path / "fit.json"
    erica = locate_dataset("erica_pipe_cell")
    if erica is None:
        pytest.skip("needs the optional shared ERICA pipe cell (its meshes)")
    assert script.main(["--erica", str(erica), "--check", "--json", str(out)]) == 0  # the shipped URDF is current
    data = json.loads(out.read_text())
    _validate(data, "fit_kr6_primitives")
    assert sum(data["primitives"].values()) > 0


def test_analysis_scripts_reject_an_unwritable_json(tmp_path: Path) -> None:
    for name in ("measure_cells", "compare_bic", "erica_reachability"):
        with pytest.raises(SystemExit) as exit_info:
            _script(name).main(["--json", str(tmp_path / "missing" / "x.json")])
        assert exit_info.value.code == 2, name


def test_measure_frame_capture_tiny_run_matches_its_schema(tmp_path: Path) -> None:
    script = _script("measure_frame_capture")
    out = tmp_path / "fc.json"
    argv = ["--iterations", "600", "--repeats", "1", "--frames", "5", "--landmarks", "3", "--quiet", "--json", str(out)]
    assert script.main(argv) == 0
    data = json.loads(out.read_text())
    _validate(data, "measure_frame_capture")
    assert data["same_search"] and data["rounds"][0]["on"]["frames"] <= 5


@pytest.mark.skipif(not hasattr(os, "fork"), reason="--fork-etas needs os.fork")
def test_bench_anytime_fork_etas_starts_every_eta_from_one_initial_plan(tmp_path: Path) -> None:
    bench = _script("bench_anytime")
    out = tmp_path / "forked.json"
    assert bench.main([*ANYTIME, "--seeds", "1", "--etas", "0.8", "1.0", "--fork-etas", "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    _validate(report, "bench_anytime")
    assert report["complete"] and report["initial_plan"] == "one per seed, forked for every eta_a"
    first, second = report["runs"]
    assert {first["eta_a"], second["eta_a"]} == {0.8, 1.0}
    # one initial plan: the same planning time and cost in both rows
    assert first["initial_planning_s"] == second["initial_planning_s"]
    assert first["initial_cost"] == second["initial_cost"]
    for run in report["runs"]:
        assert run["final_cost"] <= run["initial_cost"] + 1e-9
