"""The ompl-tamp command: demo, world generate/show/check, version."""

from __future__ import annotations

import json
from pathlib import Path

from ompl_tamp.cli import main


def test_demo_writes_summary_and_picture(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    code = main(["demo", "--out", str(out), "--time", "0.7"])
    summary = json.loads((out / "summary.json").read_text())
    for key in ("status", "path_cost", "path_length", "planner", "world"):
        assert key in summary
    assert code in (0, 1)
    if code == 0:
        assert summary["path_valid"] is True
        assert summary["path_length"] >= 0.0
    assert list(out.glob("*.png"))


def test_world_generate_show_check(tmp_path: Path) -> None:
    world_file = tmp_path / "maze.yaml"
    assert main(["world", "generate", "--kind", "maze", "--size", "50", "--seed", "3", "--out", str(world_file)]) == 0
    assert main(["world", "check", str(world_file)]) == 0
    png = tmp_path / "maze.png"
    assert main(["world", "show", str(world_file), "--png", str(png)]) == 0
    assert png.stat().st_size > 1000


def test_world_check_invalid_exits_2(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"bounds": {"low": [0, 0], "high": [1, 1]}, "obstacles": [{"type": "box"}]}))
    assert main(["world", "check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err and "obstacles[0].size" in err


def test_version_and_help(capsys) -> None:
    assert main(["version"]) == 0
    assert "ompl 2.0.1" in capsys.readouterr().out
    assert main([]) == 0
