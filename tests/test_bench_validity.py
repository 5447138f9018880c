"""The validity benchmark script runs and its measurements are consistent."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path


def test_bench_world_measures_agreeing_rates() -> None:
    path = Path(__file__).resolve().parents[1] / "scripts" / "bench_validity.py"
    spec = importlib.util.spec_from_file_location("bench_validity", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_validity"] = module
    spec.loader.exec_module(module)
    row = module.bench_world("clutter25_50", samples=400, seed=1)
    assert row["batch_equals_single"] is True
    assert row["single_state_per_s"] > 0 and row["batch_state_per_s"] > 0
    assert 0.0 <= row["batch_exact_fraction"] <= 1.0
    assert 0.3 < row["free_fraction"] < 1.0
