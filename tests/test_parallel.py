"""The distributed-engine helper: the same results serially and on a local Dask cluster."""

from __future__ import annotations

import numpy as np
import pytest

from robots.errors import InvalidInputError
from robots.parallel import EngineOptions, iter_items, map_items


def _seeded_draw(seed: int) -> float:
    return float(np.random.default_rng(seed).normal())


def test_local_cluster_matches_serial_run() -> None:
    seeds = [3, 1, 4, 1, 5]
    serial = map_items(_seeded_draw, seeds, EngineOptions(serial=True))
    distributed = map_items(_seeded_draw, seeds, EngineOptions(workers=2))
    assert distributed == serial
    assert serial[1] == serial[3]  # a repeated seed is a repeated result, not a cached one


def test_iter_items_yields_every_index_once() -> None:
    indices = sorted(index for index, _ in iter_items(_seeded_draw, list(range(7)), EngineOptions(workers=2)))
    assert indices == list(range(7))


def test_bad_options_are_rejected() -> None:
    with pytest.raises(InvalidInputError, match="workers"):
        EngineOptions(workers=0)
    with pytest.raises(InvalidInputError, match="scheduler or serial"):
        EngineOptions(scheduler="tcp://127.0.0.1:1", serial=True)
