"""``ompl-tamp drm build|query|pick-place``: the JSON contract and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from ompl_tamp.cli import main
from ompl_tamp.output import load_schema

START = "--start=0.6,-0.7,2.1,-3.0,-1.57,-2.2"
GOAL = "--goal=-0.6,-0.64,1.79,-2.72,-1.57,-0.96"


@pytest.fixture(scope="module")
def roadmap_file(tmp_path_factory) -> Path:  # type: ignore[no-untyped-def]
    out = tmp_path_factory.mktemp("drm") / "ur5.npz"
    code = main(
        ["drm", "build", "table", "--robot", "ur5", "--nodes", "80", "--voxel", "0.12", "--serial", "--out", str(out)]
    )
    assert code == 0 and out.is_file()
    return out


def test_query_contract(roadmap_file, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "q.json"
    code = main(
        [
            "drm",
            "query",
            str(roadmap_file),
            START,
            GOAL,
            "--obstacle",
            "box:0.45,0.0,-0.15,0.12,0.06,0.21",
            "--json",
            str(out),
        ]
    )
    data = json.loads(out.read_text())
    jsonschema.validate(data, load_schema("drm_query.schema.json"))
    assert data["planner_status"] == ("EXACT_SOLUTION" if data["status"] == "exact" else data["planner_status"])
    assert set(data) >= {"status", "path", "execution_time_s", "query_time_s", "breakdown_s", "fallback"}
    assert set(data["breakdown_s"]) >= {"update", "insert", "search", "smooth", "parameterise"}
    assert code == (0 if data["status"] == "exact" else 1)
    if data["status"] == "exact":
        assert len(data["path"]) >= 2 and len(data["path"][0]) == 6 and data["execution_time_s"] > 0


def test_user_mistakes_give_one_line_and_exit_2(roadmap_file, tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    cases = [
        ["drm", "query", str(roadmap_file), "--start=1,2", GOAL],
        ["drm", "query", str(tmp_path / "missing.npz"), START, GOAL],
        ["drm", "query", str(roadmap_file), START, GOAL, "--obstacle", "cube:1,2,3"],
        ["drm", "build", "table", "--voxel", "0", "--out", str(tmp_path / "x.npz")],
    ]
    for argv in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "error" in err[0]
    cut = tmp_path / "cut.npz"
    cut.write_bytes(roadmap_file.read_bytes()[:1000])
    assert main(["drm", "query", str(cut), START, GOAL]) == 2
    assert "truncated" in capsys.readouterr().err


def test_pick_place_contract(roadmap_file, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "pp.json"
    code = main(
        [
            "drm",
            "pick-place",
            "--robot",
            "ur5",
            "--seed",
            "0",
            "--static",
            "--roadmap",
            str(roadmap_file),
            "--json",
            str(out),
        ]
    )
    data = json.loads(out.read_text())
    jsonschema.validate(data, load_schema("drm_pick_place.schema.json"))
    assert code == 0 and data["status"] == "done" and data["collisions"] == 0 and data["replans"] == 0
