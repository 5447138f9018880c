"""Per-case seeding of OMPL: a case's result does not depend on the cases run before it."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from ompl_ext.benchmark import BenchmarkRequest, case_seed, reseed_ompl, run_benchmark
from ompl_ext.ompl_planners import make_ompl_planner
from ompl_ext.world_setup import setup_for_world
from robots.errors import InvalidInputError
from robots.generators import thesis_world


def _lengths(seed: int, tmp: Path, name: str) -> list[float]:
    ws = setup_for_world(thesis_world("clutter25_50", seed=0))
    ws.set_pair(0, 3)
    summary = run_benchmark(
        ws.setup,
        {"RRTConnect": lambda si: make_ompl_planner("RRTConnect", si)},
        # RRTConnect stops at its first solution: the generous cap only matters on a loaded machine
        BenchmarkRequest(max_time_s=30.0, runs=2, seed=seed),
        tmp / f"{name}.log",
    )
    assert next(iter(summary.values())).solved == 2
    connection = sqlite3.connect(str(tmp / f"{name}.db"))
    try:
        return [float(row[0]) for row in connection.execute("SELECT solution_length FROM runs ORDER BY id")]
    finally:
        connection.close()


def test_a_seeded_case_repeats_whatever_ran_before_it(tmp_path: Path) -> None:
    first = _lengths(11, tmp_path, "a")
    other = _lengths(12, tmp_path, "b")
    again = _lengths(11, tmp_path, "c")
    # RRTConnect stops at its first solution: its path depends on the seed only, not on time
    assert again == first
    assert other != first
    assert first[0] != first[1]  # each run of a case has its own seed


def test_case_seeds_are_positive_and_distinct() -> None:
    seeds = {case_seed(w, s, p) for w in range(5) for s in range(3) for p in range(10)}
    assert len(seeds) == 150 and min(seeds) >= 1 and max(seeds) < 2**31
    with pytest.raises(InvalidInputError, match="seed"):
        reseed_ompl(0)
