"""The RTSP scripts' session-8 options: bench_rtsp's CPU clock, measure_cells's tour comparison."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import time
from pathlib import Path
from types import ModuleType

from test_bench_scripts import validate_report

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def _script(name: str) -> ModuleType:
    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_cpu_clock_charges_the_processes_children() -> None:
    bench = _script("bench_rtsp")
    before = bench.cpu_seconds()
    busy = "import time\nt = time.process_time()\nwhile time.process_time() - t < 0.3: pass"
    wall = time.perf_counter()
    subprocess.run([sys.executable, "-c", busy], check=True)
    wall = time.perf_counter() - wall
    spent = bench.cpu_seconds() - before
    assert spent >= 0.25  # the child's 0.3 s of CPU time (not the parent's, which only waited)
    assert spent <= wall + 0.5  # and not more than could have been spent on one core meanwhile


def test_bench_rtsp_cpu_clock_rows(tmp_path: Path) -> None:
    bench = _script("bench_rtsp")
    out = tmp_path / "runs.json"
    methods = ["cluster-rtsp", "cluster-rtsp-t", "cluster-rtsp-t-lkh", "robotsp"]
    argv = ["--cells", "A", "--robots", "kr6", "--points", "8", "--methods", *methods]
    assert bench.main([*argv, "--no-motion", "--serial", "--clock", "cpu", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    validate_report("bench_rtsp", data)
    solvers = {r["method"]: (r["tsp_solver"], r["tsp_metric"]) for r in data["runs"]}
    # the LKH variant fixes its solver whatever --solver says (default 2opt); the rest follow it
    assert solvers["cluster-rtsp-t-lkh"] == ("lkh", "trapezoid")
    assert solvers["cluster-rtsp-t"] == ("2opt", "trapezoid") and solvers["cluster-rtsp"][0] == "2opt"
    for row in data["runs"]:
        assert row["planning_clock"] == row["budget_clock"] == "cpu"
        assert row["planning_time_s"] == row["planning_cpu_s"] > 0
        assert row["planning_cpu_s"] >= row["ik_cpu_s"] >= 0 and row["planning_wall_s"] > 0
    summarise = _script("summarise_rtsp")
    summary = tmp_path / "summary.json"
    assert summarise.main([str(out), "--quick", "--json", str(summary)]) == 0
    assert json.loads(summary.read_text())["planning_clock"] == ["cpu"]


def test_measure_cells_tours_compare_the_same_points(tmp_path: Path) -> None:
    script = _script("measure_cells")
    out = tmp_path / "cells.json"
    assert script.main(["--cells", "C", "--sizes", "16", "--bic", "--tours", "--quiet", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    validate_report("measure_cells", data)
    tours = {r["method"]: r for r in data["tours"]}
    assert set(tours) == {"cluster-rtsp", "robotsp"}
    reached = next(r["reached"] for r in data["rows"] if r["cell"] == "C")
    for r in tours.values():
        assert r["cell"] == "C" and r["visited"] == reached  # both tours visit every reached point
        assert r["estimate_s"] >= max(r["longest_10_s"]) > 0
        assert 0 <= r["elbow_switches"] <= r["visited"] + 1
