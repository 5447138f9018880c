"""The optional shared data: where it is looked for, and the suite with and without it.

The subprocess tests run one ``shared_data`` test the way the README's test command does
(``python -m pytest`` from the repository root) with the data hidden (``OMPL_TAMP_SHARED`` at an
empty folder: when it is set nothing else is tried) and with it present.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from robots.errors import ScenarioError
from robots.shared_data import DATASETS, ENV_VAR, find_dataset, locate_dataset

REPO = Path(__file__).resolve().parents[1]
TARGET = "tests/test_shared_data.py::test_the_shared_data_sets_are_found"
REQUIRE = "OMPL_TAMP_REQUIRE_SHARED"
SKIP_REASON = "needs the optional shared benchmark data (../shared/benchmarks or $OMPL_TAMP_SHARED): not found"
"""The one reason of every skipped shared_data test (tests/conftest.py)."""


@pytest.mark.shared_data("erica_pipe_cell", "tsplib")
def test_the_shared_data_sets_are_found() -> None:
    for name, marker in DATASETS.items():
        assert (find_dataset(name) / marker).is_file()


def test_env_var_is_authoritative_and_accepts_three_layouts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cell = tmp_path / "root" / "benchmarks" / "erica_pipe_cell"
    cell.mkdir(parents=True)
    (cell / "cell.json").write_text("{}")
    for where in (tmp_path / "root", tmp_path / "root" / "benchmarks", cell):
        monkeypatch.setenv(ENV_VAR, str(where))
        assert locate_dataset("erica_pipe_cell") == cell
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "empty"))
    assert locate_dataset("erica_pipe_cell") is None  # no fallback to ../shared when the variable is set
    with pytest.raises(ScenarioError, match=ENV_VAR):
        find_dataset("erica_pipe_cell")


def _run(env_changes: dict[str, str | None]) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    for key, value in env_changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", TARGET],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_without_the_data_shared_tests_skip_with_one_reason(tmp_path: Path) -> None:
    proc = _run({ENV_VAR: str(tmp_path), REQUIRE: None})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 skipped" in proc.stdout and SKIP_REASON in proc.stdout, proc.stdout
    # CI's guard: the data should be there (OMPL_TAMP_REQUIRE_SHARED=1) but is not found -> failure
    strict = _run({ENV_VAR: str(tmp_path), REQUIRE: "1"})
    assert strict.returncode == 1, strict.stdout + strict.stderr
    assert "1 error" in strict.stdout and f"{REQUIRE}=1" in strict.stdout


@pytest.mark.shared_data("erica_pipe_cell", "tsplib")
def test_with_the_data_shared_tests_run() -> None:
    proc = _run({REQUIRE: "1"})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 passed" in proc.stdout and "skipped" not in proc.stdout
