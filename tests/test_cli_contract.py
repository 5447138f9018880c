"""The ompl-tamp command's contract (issue 11, parts 2 and 3): every documented exit code of every
command, one-line errors for the user mistakes that used to give a traceback, output paths checked
before any work, atomic writes, the JSON schemas, no leak report, a closed pipe."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest

from ompl_tamp.cli import main
from ompl_tamp.output import SCHEMAS, atomic_path, check_output_file, load_schema, write_json, write_text

REPO = Path(__file__).resolve().parents[1]


def _run(argv: list[str], capsys: Any) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _one_line_error(err: str, *needles: str) -> None:
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith(("Warning:", "Info:", "   "))]
    assert len(lines) == 1, err
    assert "error" in lines[0] and "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def _validate(data: Any, schema_name: str) -> None:
    schema = load_schema(schema_name)
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(data, schema, cls=jsonschema.Draft202012Validator)


def _world(tmp_path: Path, name: str = "w.json", **changes: Any) -> Path:
    world: dict[str, Any] = {
        "name": "small",
        "bounds": {"low": [0, 0], "high": [20, 20]},
        "robot": {"radius": 0.3},
        "landmarks": [[2, 2], [18, 18], [2, 18]],
        "obstacles": [{"type": "box", "name": "block", "center": [10, 10], "size": [4, 4]}],
    }
    world.update(changes)
    path = tmp_path / name
    path.write_text(json.dumps(world))
    return path


# --------------------------------------------------------------------------- world


def test_world_generate_clutter_yaml_round_trips(tmp_path: Path, capsys: Any) -> None:
    out = tmp_path / "c.yaml"
    code, _, err = _run(["world", "generate", "--kind", "clutter", "--size", "30", "--out", str(out)], capsys)
    assert code == 0, err
    assert main(["world", "check", str(out)]) == 0
    import yaml

    _validate(yaml.safe_load(out.read_text()), "world.schema.json")


@pytest.mark.parametrize("kind", ["clutter", "maze", "mountain"])
def test_world_generate_zero_landmarks(tmp_path: Path, kind: str, capsys: Any) -> None:
    out = tmp_path / f"{kind}.json"
    code, _, err = _run(
        ["world", "generate", "--kind", kind, "--size", "30", "--landmarks", "0", "--out", str(out)], capsys
    )
    assert code == 0, err
    data = json.loads(out.read_text())
    assert data["landmarks"] == []
    _validate(data, "world.schema.json")


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["--kind", "office", "--size", "30"], ["--size", "office"]),
        (["--kind", "maze", "--occupancy", "0.3"], ["--occupancy", "maze"]),
        (["--kind", "clutter", "--variant", "2"], ["--variant", "clutter"]),
        (["--kind", "office", "--landmarks", "12"], ["--landmarks", "office"]),
        (["--kind", "clutter", "--size", "0"], ["--size", "> 0"]),
        (["--kind", "clutter", "--occupancy", "nan"], ["--occupancy"]),
        (["--kind", "clutter", "--landmarks", "-1"], ["--landmarks"]),
    ],
)
def test_world_generate_rejects_what_it_would_ignore(
    tmp_path: Path, argv: list[str], needles: list[str], capsys: Any
) -> None:
    out = tmp_path / "w.json"
    code, _, err = _run(["world", "generate", *argv, "--out", str(out)], capsys)
    assert code == 2
    _one_line_error(err, *needles)
    assert not out.exists()


def test_world_output_paths_checked_before_work(tmp_path: Path, capsys: Any) -> None:
    world = _world(tmp_path)
    cases = [
        (["world", "generate", "--kind", "maze", "--out", str(tmp_path / "missing" / "w.json")], "--out", "missing"),
        (["world", "generate", "--kind", "maze", "--out", str(tmp_path)], "--out", "directory"),
        (["world", "generate", "--kind", "maze", "--out", str(tmp_path / "w.txt")], "--out", ".yaml"),
        (["world", "show", str(world), "--png", str(tmp_path / "w.jpgx")], "--png", ".png"),
        (["world", "show", str(world), "--png", str(tmp_path / "nowhere" / "w.png")], "--png", "does not exist"),
        (["world", "show", str(world), "--png", str(tmp_path)], "--png", "directory"),
    ]
    for argv, *needles in cases:
        code, out, err = _run(argv, capsys)
        assert code == 2, argv
        _one_line_error(err, *needles)
        assert "wrote" not in out
    assert not (tmp_path / "missing").exists() and not (tmp_path / "nowhere").exists()


def test_world_check_rejects_a_landmark_in_an_obstacle(tmp_path: Path, capsys: Any) -> None:
    bad = _world(tmp_path, landmarks=[[2, 2], [10, 10.5]])
    code, _, err = _run(["world", "check", str(bad)], capsys)
    assert code == 2
    _one_line_error(err, "landmarks[1]", "'l1'", "'block'")
    near = _world(tmp_path, "near.json", landmarks=[[2, 2], [12.1, 10]])  # 0.1 from the box, radius 0.3
    code, _, err = _run(["world", "check", str(near)], capsys)
    assert code == 2
    _one_line_error(err, "within the robot radius", "'block'")
    assert main(["world", "check", str(_world(tmp_path, "ok.json"))]) == 0


# --------------------------------------------------------------------------- multigoal


def test_multigoal_exit_codes(tmp_path: Path, capsys: Any) -> None:
    world = _world(tmp_path)
    out = tmp_path / "mg.json"
    code, _, err = _run(
        ["multigoal", str(world), "--time", "20", "--until-connected", "--seed", "2", "--json", str(out)], capsys
    )
    assert code == 0, err
    data = json.loads(out.read_text())
    _validate(data, "multigoal.schema.json")
    assert data["pairs_connected"] == data["pairs_total"] == 3 and data["planner_status"] == "EXACT_SOLUTION"

    code, _, _ = _run(["multigoal", str(world), "--iterations", "1", "--json", str(out)], capsys)
    assert code == 1
    data = json.loads(out.read_text())
    _validate(data, "multigoal.schema.json")
    assert data["pairs_connected"] < data["pairs_total"]

    inside = _world(tmp_path, "inside.json", landmarks=[[2, 2], [10, 10], [2, 18]])
    code, _, err = _run(["multigoal", str(inside), "--time", "1", "--json", str(out)], capsys)
    assert code == 2
    _one_line_error(err, "landmarks[1]", "'block'")


def test_multigoal_rejects_ignored_flags_and_bad_outputs(tmp_path: Path, capsys: Any) -> None:
    world = _world(tmp_path)
    for argv, needle in [
        ([str(world), "--landmarks", "3"], "--landmarks"),
        ([str(world), "--world-seed", "3"], "--world-seed"),
        ([str(world), "--json", str(tmp_path / "no" / "x.json")], "--json"),
        ([str(world), "--png", str(tmp_path / "x.json")], "--png"),
        ([str(world), "--json", str(tmp_path / "a.json"), "--png", str(tmp_path / "a.json")], "--png"),
        ([str(world), "--time", "0"], "--time"),
        ([str(world), "--iterations", "0"], "--iterations"),
        (["clutter", "--landmarks", "1", "--iterations", "5"], "at least 2"),
        ([str(tmp_path / "absent.yaml")], "absent.yaml"),
    ]:
        code, out, err = _run(["multigoal", *argv], capsys)
        assert code == 2, argv
        _one_line_error(err, needle)
        assert "iterations," not in out  # nothing planned


# --------------------------------------------------------------------------- demo


def test_demo_exit_codes_summary_schema_and_picture(tmp_path: Path, capsys: Any) -> None:
    out = tmp_path / "demo"
    # the cap is generous: the demo plans until connected, which takes far longer on a loaded machine
    code, _, err = _run(["demo", "--out", str(out), "--time", "0.5", "--max-time", "120"], capsys)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    _validate(summary, "demo_summary.schema.json")
    _validate(json.loads((out / "path.json").read_text()), "demo_path.schema.json")
    assert summary["exact"] and summary["path_valid"] and summary["planner_status"] == "EXACT_SOLUTION"
    assert summary["seed"] == 1 and summary["iterations"] > 0 and summary["time_s"] <= 120 + 1
    assert (out / "demo.png").stat().st_size > 10_000

    # a goal walled in: no exact path within the cap, exit 1, files still written
    walled = _world(
        tmp_path,
        "walled.json",
        landmarks=[[2, 2], [10, 10]],
        obstacles=[
            {"type": "box", "name": "s", "center": [10, 8], "size": [6, 1]},
            {"type": "box", "name": "n", "center": [10, 12], "size": [6, 1]},
            {"type": "box", "name": "w", "center": [8, 10], "size": [1, 6]},
            {"type": "box", "name": "e", "center": [12, 10], "size": [1, 6]},
        ],
    )
    out2 = tmp_path / "demo2"
    code, _, err = _run(
        ["demo", "--out", str(out2), "--world", str(walled), "--time", "0.3", "--max-time", "0.6"], capsys
    )
    assert code == 1, err
    summary = json.loads((out2 / "summary.json").read_text())
    _validate(summary, "demo_summary.schema.json")
    assert not summary["exact"] and summary["solve_calls"] >= 2

    for argv, needle in [
        (["--goal", "7"], "--goal"),
        (["--start", "1", "--goal", "1"], "--goal"),
        (["--time", "0"], "--time"),
        (["--time", "5", "--max-time", "1"], "--max-time"),
        (["--planner", "NoSuchPlanner"], "NoSuchPlanner"),
        (["--world", str(tmp_path / "absent.json")], "absent.json"),
        (["--out", str(out / "summary.json")], "--out"),
    ]:
        target = tmp_path / "never"
        full = ["demo", "--out", str(target), *argv] if "--out" not in argv else ["demo", *argv]
        code, _, err = _run(full, capsys)
        assert code == 2, argv
        _one_line_error(err, needle)
        assert not target.exists()


# --------------------------------------------------------------------------- ik


def test_ik_accepts_any_float_notation_and_validates(tmp_path: Path, capsys: Any) -> None:
    out = tmp_path / "ik.json"
    code, _, err = _run(
        ["ik", "ur5", "--point", "4.0e-01", "-1.0e-01", "3.0e-01", "--normal", "-1", "0", "0", "--json", str(out)],
        capsys,
    )
    assert code == 0, err
    data = json.loads(out.read_text())
    _validate(data, "ik.schema.json")
    assert data["reachable"] and data["planner_status"] == "EXACT_SOLUTION"
    far = tmp_path / "far.json"
    assert main(["ik", "ur5", "--point", "5", "5", "5", "--normal", "0", "0", "1", "--json", str(far)]) == 0
    data = json.loads(far.read_text())
    _validate(data, "ik.schema.json")
    assert not data["reachable"] and data["planner_status"] in ("INFEASIBLE", "UNKNOWN")
    for argv, needle in [
        (["--point", "0.4", "0", "nan", "--normal", "0", "0", "1"], "--point"),
        (["--point", "0.4", "0", "0.3", "--normal", "0", "0", "0"], "--normal"),
        (["--point", "0.4", "0", "0.3", "--normal", "0", "0", "1", "--yaw-step", "0"], "--yaw-step"),
        (["--point", "0.4", "0", "0.3", "--normal", "0", "0", "1", "--json", str(tmp_path)], "--json"),
        (["--point", "0.4", "0", "0.3", "--normal", "0", "0", "1", "--cell", "A", "--flange", "tool0"], "--flange"),
        (["--point", "0.4", "0", "--normal", "0", "0", "1"], "--point"),
    ]:
        code, _, err = _run(["ik", "ur5", *argv], capsys)
        assert code == 2, argv
        _one_line_error(err, needle)


# --------------------------------------------------------------------------- rtsp


def test_rtsp_rejects_ignored_flags_and_bad_outputs_before_work(tmp_path: Path, capsys: Any) -> None:
    for argv, needle in [
        (["--k", "4"], "--k"),
        (["--no-motion", "--csv", str(tmp_path / "t.csv")], "--csv"),
        (["--no-motion", "--planner", "RRTstar"], "--planner"),
        (["--no-motion", "--time-limit", "1"], "--time-limit"),
        (["--period", "0.01"], "--period"),
        (["--csv", str(tmp_path / "t.csv"), "--period", "0"], "--period"),
        (["--png", str(tmp_path / "t.pngx")], "--png"),
        (["--json", str(tmp_path / "nowhere" / "p.json")], "--json"),
        (["--csv", str(tmp_path)], "--csv"),
        (["--json", str(tmp_path / "x.json"), "--csv", str(tmp_path / "x.json")], "--csv"),
        (["--points", "0"], "--points"),
        (["--scale", "1.5"], "--scale"),
    ]:
        code, out, err = _run(["rtsp", "C", "--points", "5", *argv], capsys)
        assert code == 2, argv
        _one_line_error(err, needle)
        assert "status" not in out


def test_rtsp_exit_codes_and_schema(tmp_path: Path, capsys: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    plan_file, png, csv = tmp_path / "plan.json", tmp_path / "tour.png", tmp_path / "traj.csv"
    code, _, err = _run(
        ["rtsp", "A", "--points", "6", "--json", str(plan_file), "--png", str(png), "--csv", str(csv)], capsys
    )
    assert code == 0, err
    data = json.loads(plan_file.read_text())
    _validate(data, "rtsp.schema.json")
    assert data["status"] == "success" and data["planner_status"] == "EXACT_SOLUTION"
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert table.shape[1] == 7 and np.all(np.diff(table[:, 0]) > 0)
    assert png.stat().st_size > 10_000

    code, _, err = _run(["rtsp", "A", "--points", "6", "--no-motion", "--json", str(plan_file)], capsys)
    assert code == 0, err
    data = json.loads(plan_file.read_text())
    _validate(data, "rtsp.schema.json")
    assert data["status"] == "sequenced"

    # exit 1 (partial plan): every segment fails, as with a planner that always runs out of time
    # (injected: a real failure depends on the machine's speed)
    from tasks.rtsp import motion
    from tasks.rtsp.result import SegmentResult

    real_plan = motion.SegmentPlanner.plan

    def failing_plan(self: Any, a: Any, b: Any) -> SegmentResult:
        return SegmentResult("failed", np.vstack([a, b]), float("nan"), 0.0, 0.0, False)

    monkeypatch.setattr(motion.SegmentPlanner, "plan", failing_plan)
    code, _, err = _run(["rtsp", "A", "--points", "6", "--json", str(plan_file)], capsys)
    monkeypatch.setattr(motion.SegmentPlanner, "plan", real_plan)
    assert code == 1, err
    data = json.loads(plan_file.read_text())
    _validate(data, "rtsp.schema.json")
    assert data["status"] == "partial" and data["planner_status"] == "APPROXIMATE_SOLUTION"

    bad = tmp_path / "bad.csv"
    bad.write_text("0.4,0,0.3,1,0\n")
    code, _, err = _run(["rtsp", "A", "--points-file", str(bad), "--no-motion"], capsys)
    assert code == 2
    _one_line_error(err, "bad.csv:1", "6 columns")


# --------------------------------------------------------------------------- usage errors, version


@pytest.mark.parametrize(
    "argv",
    [
        ["multigoal", "maze", "--seed", "-1", "--iterations", "5"],
        ["multigoal", "maze", "--world-seed", "-1", "--iterations", "5"],
        ["world", "generate", "--kind", "maze", "--seed", "-2", "--out", "never.json"],
        ["demo", "--seed", "-1", "--out", "never"],
        ["rtsp", "A", "--seed", "-1", "--no-motion"],
    ],
)
def test_negative_seeds_are_rejected(argv: list[str], capsys: Any) -> None:
    """Found by scripts/fuzz_cli.py: numpy's generators take seeds >= 0 only."""
    code, _, err = _run(argv, capsys)
    assert code == 2
    _one_line_error(err, "--seed" if "--seed" in argv else "--world-seed")


def test_usage_errors_are_one_line_exit_2(capsys: Any) -> None:
    for argv in (
        ["nosuch"],
        ["multigoal"],
        ["world"],
        ["ik", "ur5", "--point", "a", "b", "c", "--normal", "0", "0", "1"],
    ):
        code, _, err = _run(argv, capsys)
        assert code == 2, argv
        _one_line_error(err)
    code, out, _ = _run(["version"], capsys)
    assert code == 0 and "ompl-tamp" in out
    code, out, _ = _run(["--help"], capsys)
    assert code == 0 and "COMMAND" in out


# --------------------------------------------------------------------------- output helper


def test_check_output_file_names_the_flag(tmp_path: Path) -> None:
    from ompl_tamp.errors import InvalidInputError

    assert check_output_file(None, "--json") is None
    assert check_output_file(tmp_path / "a.json", "--json", suffixes=(".json",)) == tmp_path / "a.json"
    for path, expected in [
        (tmp_path / "missing" / "a.json", "does not exist"),
        (tmp_path, "directory"),
        (tmp_path / "a.txt", ".json"),
        ("", "empty"),
    ]:
        with pytest.raises(InvalidInputError, match="--json") as info:
            check_output_file(path, "--json", suffixes=(".json",))
        assert expected in str(info.value)


def test_atomic_write_keeps_the_old_file_when_the_writer_fails(tmp_path: Path) -> None:
    target = tmp_path / "result.json"
    write_json(target, {"version": 1})
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text('{"version": 2, "trunc')
        raise RuntimeError("the writer died")
    assert json.loads(target.read_text()) == {"version": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]  # no temporary left
    write_text(target, "new\n")
    assert target.read_text() == "new\n"
    assert oct(target.stat().st_mode & 0o777) != oct(0o600)  # usual permissions, not mkstemp's


def test_a_killed_write_leaves_the_previous_file_intact(tmp_path: Path) -> None:
    target = tmp_path / "big.json"
    write_json(target, {"complete": True})
    script = textwrap.dedent(
        f"""
        import os, signal
        from ompl_tamp.output import atomic_path
        with atomic_path({str(target)!r}) as tmp:
            with open(tmp, "w") as handle:
                handle.write('{{"complete": fal')
                handle.flush()
                os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], env=_env(), capture_output=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL
    assert json.loads(target.read_text()) == {"complete": True}


def test_every_schema_is_valid_and_listed() -> None:
    shipped = sorted(p.name for p in (REPO / "ompl_tamp" / "schemas").glob("*.json"))
    assert shipped == sorted(set(SCHEMAS.values()))
    for name in shipped:
        jsonschema.Draft202012Validator.check_schema(load_schema(name))
    default_world = json.loads((REPO / "ompl_tamp" / "data" / "default_world.json").read_text())
    _validate(default_world, "world.schema.json")


# --------------------------------------------------------------------------- process level


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def test_no_leak_report_for_a_plain_script() -> None:
    script = textwrap.dedent(
        """
        from ompl import base as ob
        from ompl_ext.multigoal import make_disc_problem
        from ompl_ext.world_setup import setup_for_world
        from ompl_tamp.commands.demo import default_world_path
        from planners.registry import allocate_planner
        from robots.world_file import load_world

        world = load_world(default_world_path())
        single = setup_for_world(world)
        single.set_pair(0, 1)
        single.setup.setPlanner(allocate_planner("trrt-star", single.si, 1))
        single.setup.solve(0.3)
        problem = make_disc_problem(world)
        planner = allocate_planner("multi-trrt-star", problem.si, 1)
        planner.setProblemDefinition(problem.pdef)
        planner.setup()
        print(planner.solve(ob.timedPlannerTerminationCondition(0.3)))
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "leaked" not in proc.stderr, proc.stderr


def test_closed_pipe_exits_quietly_and_keeps_the_files(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    proc = subprocess.Popen(
        [sys.executable, "-m", "ompl_tamp.cli", "demo", "--out", str(out), "--time", "0.3", "--max-time", "10"],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.readline()  # like `| head -1`: read one line, then go away
    proc.stdout.close()
    err = proc.stderr.read()
    code = proc.wait(timeout=300)
    assert code in (0, 1), err
    assert "Traceback" not in err and "BrokenPipe" not in err and "leaked" not in err, err
    assert (out / "summary.json").is_file() and (out / "demo.png").is_file()


def test_progress_only_on_a_terminal_and_not_quiet(monkeypatch: pytest.MonkeyPatch) -> None:
    import argparse
    import io

    from ompl_tamp.arguments import progress_bar, progress_enabled

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    loud = argparse.Namespace(quiet=False, command_quiet=False)
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert not progress_enabled(loud)  # not a terminal
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert progress_enabled(loud)
    assert not progress_enabled(argparse.Namespace(quiet=True, command_quiet=False))
    assert not progress_enabled(argparse.Namespace(quiet=False, command_quiet=True))
    bar = progress_bar(loud, total=4, desc="IK", unit="point")
    bar.update(2)
    bar.refresh()
    bar.close()
    assert "IK" in terminal.getvalue() and "2/4" in terminal.getvalue()
