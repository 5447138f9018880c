"""The ``ompl-tamp ik`` contract and the IK benchmark script's JSON."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ompl_tamp.cli import main
from robots.arm.loading import load_arm

REPO = Path(__file__).resolve().parents[1]


def test_ik_command_writes_the_contract(tmp_path: Path) -> None:
    out = tmp_path / "ik.json"
    code = main(
        [
            "ik",
            "ur5",
            "--point",
            "0.5",
            "0.1",
            "0.3",
            "--normal",
            "-1",
            "0",
            "0",
            "--yaw-step",
            "1.0",
            "--json",
            str(out),
        ]
    )
    assert code == 0
    data = json.loads(out.read_text())
    assert set(data) >= {"solutions", "reachable", "max_position_error_m", "max_orientation_error_rad"}
    assert data["reachable"] and len(data["solutions"]) > 0
    assert data["max_position_error_m"] < 1e-6
    ur5 = load_arm("ur5")
    T = ur5.fk_batch(np.array(data["solutions"]))
    assert np.allclose(T[:, :3, 3], [0.5, 0.1, 0.3], atol=1e-6)
    assert np.allclose(T[:, :3, 2], [1.0, 0.0, 0.0], atol=1e-6)


def test_ik_command_unreachable_and_bad_robot(tmp_path: Path) -> None:
    out = tmp_path / "far.json"
    assert (
        main(["ik", "kr6", "--point", "5", "5", "5", "--normal", "0", "0", "1", "--cell", "C", "--json", str(out)]) == 0
    )
    data = json.loads(out.read_text())
    assert data["reachable"] is False and data["solutions"] == []
    assert main(["ik", "no_such_robot", "--point", "0", "0", "0", "--normal", "0", "0", "1"]) == 2


@pytest.mark.shared_data
def test_ik_in_the_erica_cell(tmp_path: Path) -> None:
    out = tmp_path / "erica.json"
    argv = ["ik", "kr6r900sixx", "--point", "0.4375", "-0.16", "0.7", "--normal", "1", "0", "0"]
    assert main(["ik", *argv[1:], "--cell", "erica", "--json", str(out)]) == 2  # not a robot name
    assert main(["ik", "kr6", *argv[2:], "--cell", "erica", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["robot"] == "kr6" and data["reachable"]


def test_builtin_robot_and_cell_commands_need_no_shared_data(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("OMPL_TAMP_SHARED", str(tmp_path / "nothing_here"))  # hides ../shared
    out = tmp_path / "ik.json"
    point = ["--point", "0.5", "0.1", "0.6", "--normal", "-1", "0", "0"]
    assert main(["ik", "kr6", *point, "--json", str(out)]) == 0
    assert json.loads(out.read_text())["reachable"]
    assert main(["ik", "kr6", *point, "--cell", "D", "--json", str(out)]) == 0
    plan = tmp_path / "plan.json"
    capsys.readouterr()
    assert main(["rtsp", "C", "--points", "12", "--no-motion", "--json", str(plan)]) == 0
    assert "on C:kr6 (kr6)" in capsys.readouterr().out
    assert json.loads(plan.read_text())["points_requested"] == 12
    # the benchmarks' cluster-rtsp-t from the command: move durations and the whole-tour cluster order
    argv = ["rtsp", "C", "--points", "12", "--no-motion", "--metric", "trapezoid", "--cluster-order", "tour"]
    assert main([*argv, "--json", str(plan)]) == 0
    tour = json.loads(plan.read_text())
    assert tour["extra"]["cluster_order"] == "tour" and tour["extra"]["metric"] == "trapezoid"
    assert sorted(tour["sequence"]) == sorted(set(tour["sequence"]))  # every reached point once
    capsys.readouterr()
    # the ERICA cell without the data: one error line naming OMPL_TAMP_SHARED, exit code 2
    for argv in (["rtsp", "erica", "--points", "5", "--no-motion"], ["ik", "kr6", *point, "--cell", "erica"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "OMPL_TAMP_SHARED" in err and "ERICA pipe cell not found" in err


@pytest.mark.shared_data
def test_bench_script_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "bench_ik.py"), "--poses", "20", "--json", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    rows = {r["robot"]: r for r in json.loads(out.read_text())["robots"]}
    assert set(rows) >= {"ur5", "kr6"}
    for row in rows.values():
        if "skipped" in row:  # the KR6's ERICA cell is optional shared data: reported, not silently dropped
            assert "ERICA" in row["skipped"]
            continue
        assert row["poses"] == 20
        assert row["mean_solutions_per_pose"] > 0 and row["mean_time_per_pose_s"] > 0
        assert row["max_position_error_m"] < 1e-6
    from test_bench_scripts import validate_report

    validate_report("bench_ik", json.loads(out.read_text()))
