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


def test_peak_memory_is_per_item() -> None:
    """In a fresh process: what earlier tests allocated (and the allocator kept) must not hide the
    block's pages, so the measurement does not depend on the suite's order."""
    import json
    import subprocess
    import sys

    code = """
import json
import numpy as np
from robots.parallel import peak_memory
with peak_memory() as big:
    block = np.ones(40_000_000)  # 320 MB
    del block
with peak_memory() as small:
    small_block = np.ones(1000)
assert small_block.sum() == 1000
print(json.dumps({"big": big, "small": small}))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    out = json.loads(done.stdout.strip().splitlines()[-1])
    big, small = out["big"], out["small"]
    assert big["delta_mb"] > 250
    if small["method"] == "VmHWM after clear_refs":
        assert small["delta_mb"] < 50  # the earlier, larger peak is not counted again


def test_engine_flags_build_options() -> None:
    import argparse

    from robots.parallel import add_engine_arguments, engine_options_from_args

    parser = argparse.ArgumentParser()
    add_engine_arguments(parser)
    opts = engine_options_from_args(parser.parse_args(["--workers", "3", "--quiet"]), "cases")
    assert opts.workers == 3 and opts.progress is False and not opts.serial and opts.description == "cases"
    opts = engine_options_from_args(parser.parse_args(["--scheduler", "tcp://127.0.0.1:8786"]), "cases")
    assert opts.scheduler == "tcp://127.0.0.1:8786" and opts.progress is None
