"""scripts/bench_dynamic_tour.py's summary: targets per kind of world, waits over the budget counted."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import Any

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_dynamic_tour.py"


def _module() -> Any:
    if str(SCRIPT.parent) not in sys.path:  # as when run as python scripts/bench_dynamic_tour.py
        sys.path.insert(0, str(SCRIPT.parent))
    spec = importlib.util.spec_from_file_location("bench_dynamic_tour_summary", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _row(world: str, seed: int, waits: list[float], executed: float) -> dict[str, Any]:
    side = {
        "initial_length": 10.0,
        "executed_length": executed,
        "collisions": 0,
        "local_corrections": 1,
        "global_replans": 1,
        "initial_planning_time_s": 2.0,
        "mean_local_correction_s": 0.01,
        "mean_global_replan_s": 0.2,
        "max_wait_s": max([0.0, *waits]),
        "local_correction_s": [0.01],
        "global_replan_s": [0.2],
        "visited_all": True,
        "events": [{"kind": "local_correction", "detail": "x: FAILED", "time_s": 1.0, "duration_s": 0.01}],
        "waits": [
            {"time_s": 1.0 + k, "duration_s": w, "cause": "virtual_landmark", "detail": "d"}
            for k, w in enumerate(waits)
        ],
    }
    scratch = {**side, "executed_length": 12.0, "global_replan_s": [1.0], "max_wait_s": 1.0}
    return {
        "world": world,
        "seed": seed,
        "status": "COMPLETED",
        "hindsight_length": 10.0,
        **side,
        "from_scratch": scratch,
    }


def test_summary_counts_waits_over_the_budget_and_splits_by_world() -> None:
    bench = _module()
    runs = [_row("office_fig5_12_s0", 1, [0.01], 10.5), _row("clutter20_50_s1", 2, [0.2, 0.03], 11.0)]
    runs.append({"world": "office_fig5_12_s2", "seed": 3, "status": "ERROR", "error": "boom"})
    out = bench.summarise_by_world(runs, 0.05)
    numbers = out["numbers"]
    assert numbers["runs"] == 3 and numbers["errors"] == 1
    assert numbers["waits"] == 3 and numbers["waits_over_budget"] == 1
    assert numbers["waits_over_budget_without_detail"] == 0
    assert numbers["longest_waits"][0]["duration_s"] == 0.2 and numbers["longest_waits"][0]["seed"] == 2
    assert numbers["local_corrections_failed"] == 2
    assert out["targets"]["max_wait_le_local_correction_budget"] is False
    assert out["targets"]["zero_collisions_every_run"] is False  # an errored run is not a success
    assert set(out["by_world"]) == {"office", "clutter"}
    assert out["by_world"]["office"]["targets"]["max_wait_le_local_correction_budget"] is True
    assert out["by_world"]["clutter"]["numbers"]["runs"] == 1
    assert out["targets"]["global_replan_mean_le_0.3x_from_scratch"] is True  # 0.2 vs 1.0


def test_report_is_written_after_every_run_and_resumes(tmp_path: Path, monkeypatch: Any) -> None:
    """An interrupted benchmark keeps its finished runs; --resume runs only the missing ones and
    refuses a report made with other settings."""
    import json

    import pytest

    bench = _module()
    out = tmp_path / "tour.json"
    calls: list[tuple[str, int]] = []
    finished: list[int] = []

    def fake(item: dict[str, Any]) -> dict[str, Any]:
        calls.append((item["world"], item["world_seed"]))
        if out.is_file():  # every finished run is on disk before the next one starts
            assert json.loads(out.read_text())["runs_done"] == len(finished)
        if item["world_seed"] == 1 and item["world"] == "office" and len(calls) == 2:
            raise KeyboardInterrupt
        finished.append(1)
        row = _row(f"{item['world']}_s{item['world_seed']}", item["seed"], [], 10.0)
        return {"item": {k: item[k] for k in bench.ITEM_KEYS}, **row}

    monkeypatch.setattr(bench, "run_item", fake)
    monkeypatch.syspath_prepend(str(SCRIPT.parent))  # as when run as python scripts/bench_dynamic_tour.py
    flags = ["--office-runs", "2", "--clutter-runs", "1", "--office-first", "--serial", "--quiet", "--json", str(out)]
    assert bench.main(flags) == 130
    kept = json.loads(out.read_text())
    assert kept["runs_done"] == 1 and kept["runs_total"] == 3 and kept["complete"] is False
    assert kept["medians"]  # a stopped report already carries its summary
    assert bench.main([*flags, "--resume"]) == 0
    assert calls[2:] == [("office", 1), ("clutter25_100", 0)]  # only the missing runs
    done = json.loads(out.read_text())
    assert done["complete"] is True and len(done["runs"]) == 3
    with pytest.raises(SystemExit) as stop:
        bench.main([*flags, "--resume", "--correction-budget", "0.1"])
    assert stop.value.code == 2
