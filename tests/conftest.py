"""Shared fixtures (small seeded 2-D worlds) and the ``shared_data`` marker.

Tests that read the optional shared benchmark data (the ERICA pipe cell, TSPLIB instances; see
the README's "Optional data" section) carry ``@pytest.mark.shared_data`` (default data set
``erica_pipe_cell``; ``@pytest.mark.shared_data("tsplib")`` for others).  When the data is
absent they are skipped, all with the one reason :data:`SKIP_REASON`.  With
``OMPL_TAMP_REQUIRE_SHARED=1`` (``.ci/run`` sets it when ``../shared/benchmarks`` exists) a
skipped ``shared_data`` test is a failure instead, so CI never skips them silently.
"""

from __future__ import annotations

import os
from collections.abc import Generator
from functools import cache

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

REQUIRE_ENV = "OMPL_TAMP_REQUIRE_SHARED"
SKIP_REASON = "needs the optional shared benchmark data (../shared/benchmarks or $OMPL_TAMP_SHARED): not found"


@cache
def _present(name: str) -> bool:
    from robots.shared_data import locate_dataset

    return locate_dataset(name) is not None


def _datasets(item: pytest.Item) -> tuple[str, ...]:
    marker = item.get_closest_marker("shared_data")
    if marker is None:
        return ()
    return tuple(marker.args) or ("erica_pipe_cell",)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        names = _datasets(item)
        if names and not all(_present(n) for n in names):
            item.add_marker(pytest.mark.skip(reason=SKIP_REASON))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Generator[None, None, None]:
    outcome = yield
    report = outcome.get_result()  # type: ignore[attr-defined]
    if report.skipped and os.environ.get(REQUIRE_ENV) == "1" and _datasets(item):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = (
            f"{REQUIRE_ENV}=1 (the shared benchmark data should be present) but this shared_data test "
            f"was skipped: {reason}"
        )


@pytest.fixture(autouse=True)
def _quiet_ompl() -> None:
    from ompl_ext.logs import set_ompl_log_level

    set_ompl_log_level("error")


@pytest.fixture
def box_world_dict() -> dict:
    return {
        "name": "box",
        "bounds": {"low": [0, 0], "high": [10, 10]},
        "robot": {"radius": 0.5},
        "landmarks": [[1, 1], [9, 9], [1, 9]],
        "obstacles": [
            {"type": "box", "center": [5, 5], "size": [2, 2]},
            {"type": "circle", "center": [2, 7], "radius": 0.8},
            {"type": "polygon", "vertices": [[7, 1], [9, 1], [8, 3]]},
        ],
    }
