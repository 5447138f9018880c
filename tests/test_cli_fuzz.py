"""Property-based fuzzing of the ompl-tamp command (issue 11, part 2): malformed world files (JSON,
YAML, raw), task-point CSVs, scenario folders and argument lists.  Every case ends in a success or
a clean error: ``main`` returns 0, 1 or 2 (it never raises), a failure is one ``error:`` line on
stderr, and nothing is logged with a traceback.

Seeded (``derandomize``) and bounded: 2020 generated cases, well under 90 s on a quiet
machine.  Longer campaigns, in subprocesses so that an interpreter crash is caught too:
``scripts/fuzz_cli.py``.
"""

from __future__ import annotations

import contextlib
import io
import logging
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fuzz_inputs import (
    VALID_POINTS,
    argv_cases,
    csv_texts,
    scenario_cases,
    world_cases,
    write_case,
)

from ompl_tamp.cli import main
from ompl_tamp.errors import OmplTampError


def fuzz(max_examples: int) -> Any:
    """Seeded (derandomized), no example database, no per-example deadline (time is bounded by
    the example counts and the short budgets the cases get)."""
    return settings(
        max_examples=max_examples,
        derandomize=True,
        database=None,
        deadline=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large],
    )


class _TracebackLog(logging.Handler):
    """Collects log records that carry an exception (``logger.exception``: a hidden traceback)."""

    def __init__(self) -> None:
        super().__init__(level=logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.exc_info:
            self.records.append(record)


def run_clean(argv: list[str], allowed: tuple[int, ...] = (0, 1, 2)) -> tuple[int, str]:
    """Run ``main(argv)`` in-process; assert a clean outcome; return (code, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    handler = _TracebackLog()
    root = logging.getLogger()
    root.addHandler(handler)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    finally:
        root.removeHandler(handler)
    text = err.getvalue()
    assert code in allowed, (argv, code, text)
    assert "Traceback" not in text, (argv, text)
    assert not handler.records, (argv, [r.getMessage() for r in handler.records])
    if code == 2:
        errors = [line for line in text.splitlines() if ": error: " in line]
        assert len(errors) == 1, (argv, text)
    return code, text


@contextlib.contextmanager
def _folder() -> Any:
    with tempfile.TemporaryDirectory(prefix="ompl_tamp_fuzz_") as name:
        yield Path(name)


# --------------------------------------------------------------------------- world files


@fuzz(1000)
@given(case=world_cases())
def test_world_check_never_crashes(case: tuple[str, bytes]) -> None:
    suffix, data = case
    with _folder() as folder:
        path = folder / f"world{suffix}"
        path.write_bytes(data)
        run_clean(["world", "check", str(path)], allowed=(0, 2))


@fuzz(80)
@given(case=world_cases(), command=st.sampled_from(["multigoal", "show"]))
def test_world_files_through_planning_and_drawing(case: tuple[str, bytes], command: str) -> None:
    """The same malformed worlds given to the commands that use them (a short planning budget)."""
    suffix, data = case
    with _folder() as folder:
        path = folder / f"world{suffix or '.json'}"
        path.write_bytes(data)
        if command == "multigoal":
            run_clean(["multigoal", str(path), "--iterations", "30", "--json", str(folder / "o.json")])
        else:
            run_clean(["world", "show", str(path), "--png", str(folder / "w.png")], allowed=(0, 2))


# --------------------------------------------------------------------------- task points


@fuzz(500)
@given(data=csv_texts())
def test_points_csv_is_read_or_rejected_cleanly(data: bytes) -> None:
    from tasks.rtsp.points import read_points_csv

    with _folder() as folder:
        path = folder / "points.csv"
        path.write_bytes(data)
        try:
            points, normals = read_points_csv(path)
        except OmplTampError:
            return
        assert points.ndim == 2 and points.shape[1] == 3 and points.shape == normals.shape
        assert np.all(np.isfinite(points)) and np.all(np.isfinite(normals))
        assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)


@fuzz(150)
@given(data=csv_texts())
def test_points_csv_through_the_command(data: bytes) -> None:
    """A fuzzed CSV through ``rtsp --points-file``; an unknown robot stops the run after the
    points were read (so a valid file costs no IK here)."""
    with _folder() as folder:
        path = folder / "points.csv"
        path.write_bytes(data)
        run_clean(["rtsp", "A", "--robot", "nosuch", "--no-motion", "--points-file", str(path)], allowed=(2,))


# --------------------------------------------------------------------------- scenario folders


@fuzz(40)
@given(files=scenario_cases())
def test_scenario_folders_never_crash(files: dict[str, bytes | None]) -> None:
    with _folder() as folder:
        cell = folder / "cell"
        write_case(cell, files)
        run_clean(["rtsp", str(cell), "--robot", "kr6", "--no-motion", "--points", "2"])


def test_a_valid_scenario_folder_plans(tmp_path: Path) -> None:
    """The template the scenario fuzzing mutates is itself valid (so mutations start from a
    working case)."""
    import json

    from fuzz_inputs import VALID_CELL

    cell = tmp_path / "cell"
    write_case(cell, {"cell.json": json.dumps(VALID_CELL).encode(), "points.csv": VALID_POINTS.encode()})
    code, _ = run_clean(["rtsp", str(cell), "--robot", "kr6", "--no-motion"], allowed=(0,))
    assert code == 0


# --------------------------------------------------------------------------- argument lists


@fuzz(250)
@given(data=st.data())
def test_argument_combinations_never_crash(data: st.DataObject) -> None:
    with _folder() as folder:
        world = folder / "small.json"
        world.write_text(
            '{"bounds": {"low": [0, 0], "high": [20, 20]}, "robot": {"radius": 0.3},'
            ' "landmarks": [[2, 2], [18, 18]], "obstacles": [{"type": "box", "center": [10, 10], "size": [4, 4]}]}'
        )
        argv = data.draw(argv_cases(folder, world))
        run_clean(argv)
