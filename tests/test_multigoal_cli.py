"""``ompl-tamp multigoal``: the JSON contract of issue 4, the PNG and the exit codes."""

from __future__ import annotations

import json
from pathlib import Path

from ompl_tamp.cli import main


def _world_file(tmp_path: Path) -> Path:
    world = {
        "name": "small",
        "bounds": {"low": [0, 0], "high": [20, 20]},
        "robot": {"radius": 0.3},
        "landmarks": [[2, 2], [18, 18], [2, 18]],
        "obstacles": [{"type": "box", "center": [10, 10], "size": [4, 4]}],
    }
    path = tmp_path / "small.json"
    path.write_text(json.dumps(world))
    return path


def test_multigoal_writes_the_contract(tmp_path: Path, capsys) -> None:
    out, png = tmp_path / "out.json", tmp_path / "trees.png"
    args = [
        "multigoal",
        str(_world_file(tmp_path)),
        "--planner",
        "multi-trrt-star",
        "--iterations",
        "6000",
        "--seed",
        "1",
        "--json",
        str(out),
        "--png",
        str(png),
        "--param",
        "initial_temperature=0.1",
    ]
    code = main(args)
    data = json.loads(out.read_text())
    assert code == (0 if data["status"] == "EXACT_SOLUTION" else 1)
    assert set(data) >= {"status", "landmarks", "cost_matrix", "paths", "nodes", "time_s"}
    assert len(data["landmarks"]) == 3 and len(data["cost_matrix"]) == 3
    for path in data["paths"]:
        assert set(path) == {"from", "to", "cost", "states"}
        assert data["cost_matrix"][path["from"]][path["to"]] == path["cost"]
        assert path["states"][0] == data["landmarks"][path["from"]]
    unconnected = sum(c is None for row in data["cost_matrix"] for c in row)
    assert len(data["paths"]) == 6 - unconnected
    assert png.stat().st_size > 1000
    assert "cost matrix" in capsys.readouterr().out


def test_multigoal_bad_parameter_exits_2(tmp_path: Path, capsys) -> None:
    code = main(["multigoal", str(_world_file(tmp_path)), "--iterations", "10", "--param", "nope=1"])
    assert code == 2
    assert "nope" in capsys.readouterr().err
