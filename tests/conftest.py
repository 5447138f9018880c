"""Shared fixtures: small seeded 2-D worlds."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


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
