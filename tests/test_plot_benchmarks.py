"""scripts/plot_benchmarks.py on small reports in the benchmark scripts' own formats.

The reports are minimal hand-made JSON with the keys the writers of bench_multigoal.py,
bench_rtsp.py, bench_tsplib.py, bench_ik.py and bench_validity.py put there.  Every figure must
have axis labels with units, a legend and the measured ratio in its title.
"""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path
from typing import Any

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "plot_benchmarks.py"


@pytest.fixture(scope="module")
def plotter() -> Any:
    spec = importlib.util.spec_from_file_location("plot_benchmarks", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["plot_benchmarks"] = module
    spec.loader.exec_module(module)
    return module


def _method(t: float, cost: float, cost_budget: float | None) -> dict[str, Any]:
    return {"time_all_pairs_s": t, "mean_pair_cost": cost, "mean_pair_cost_at_budget": cost_budget}


MULTIGOAL = {
    "quick": True,
    "budget_s": 10.0,
    "worlds": [
        {
            "name": world,
            "seed": seed,
            "budget_s": 10.0,
            "methods": {
                "multi_trrt_star": _method(2.0 + seed, 30.0, 28.0),
                "per_pair_trrt_star": _method(9.0 + seed, 31.0, 30.0),
                "per_pair_ompl_bitstar": _method(8.0, 50.0, None),
            },
            "ratios_vs": {
                "per_pair_trrt_star": {"time_all_pairs": (2.0 + seed) / (9.0 + seed)},
                "per_pair_ompl_bitstar": {"time_all_pairs": (2.0 + seed) / 8.0},
            },
        }
        for world in ("clutter25_50", "clutter25_300")
        for seed in range(2)
    ],
    "summary": {"per_pair_trrt_star": {"median_time_all_pairs": 0.26, "median_mean_pair_cost_at_budget": 0.93}},
    "table_4_2": {
        "rows": [],
        "runs": [
            {"world": "table42_clutter", "seed": s, "planner": p, "initial_mean_cost": 50 + s, "final_mean_cost": c + s}
            for s in range(3)
            for p, c in (("multi-trrt-star", 47.0), ("multi-trrt", 49.0))
        ],
    },
}


def _rtsp_run(cell: str, n: int, method: str, exe: float) -> dict[str, Any]:
    return {
        "cell": cell,
        "robot": "kr6",
        "points": n,
        "method": method,
        "status": "success",
        "execution_time_s": exe,
        "planning_time_s": exe / 2,
        "points_reached": n,
        "clusters": 4,
    }


RTSP = {
    "runs": [
        _rtsp_run(cell, n, method, n * f)
        for cell in ("A", "C")
        for n in (150, 300)
        for method, f in (("cluster-rtsp", 0.1), ("robotsp", 0.13), ("tsp", 0.12))
    ]
    + [{"cell": "A", "robot": "kr6", "points": 150, "method": "alternating", "status": "error", "message": "x"}],
    "summary": {
        "ratios": [
            {"cell": c, "robot": "kr6", "points": n, "execution_time_s_vs_robotsp": 0.77, "execution_time_s_vs_tsp": 1}
            for c in ("A", "C")
            for n in (150, 300)
        ],
        "medians": {"A": {"execution_time_s_vs_robotsp": 0.77}, "C": {"execution_time_s_vs_robotsp": 0.77}},
    },
    "complete": True,
}

TSPLIB = {
    "instances": [
        {"name": name, "n": n, "solver": solver, "gap_pct": gap, "time_s": n / 1000, "thesis_set": True}
        for name, n in (("eil51", 51), ("kroA100", 100))
        for solver, gap in (("2opt", 4.0), ("lkh", 0.0))
    ],
    "summary": {},
}

IK = {
    "robots": [
        {
            "robot": r,
            "batch_time_per_pose_s": 2e-5,
            "single_call_median_s": 8e-5,
            "mean_solutions_per_pose": 8.0,
            "collision_free_solutions_per_pose": 5.0,
        }
        for r in ("ur5", "kr6")
    ]
}

VALIDITY = {
    "single_state_per_s": 9e4,
    "batch_state_per_s": 1.2e6,
    "batch_over_single_median": 13.3,
    "target_batch_over_single": 10.0,
    "worlds": [
        {"world": w, "single_state_per_s": 9e4, "single_state_direct_per_s": 1e5, "batch_state_per_s": 1.2e6}
        for w in ("clutter25_50", "office")
    ],
}


ANYTIME = {
    "world": "clutter20_50",
    "etas": [0.8, 0.97],
    "budget_s": 2.0,
    "pruning": "max_nodes=3000",
    "summary": {},
    "runs": [
        {
            "eta_a": eta,
            "seed": seed,
            "final_cost": 90.0 - 5 * eta - seed,
            "initial_cost": 100.0,
            "replans": int(10 * (1 - eta)) + seed,
            "curve": [[0.0, 100.0], [0.5 + seed, 95.0 - seed], [1.5, 90.0 - 5 * eta - seed]],
        }
        for eta in (0.8, 0.97)
        for seed in range(3)
    ],
}


def _phase(cost: float, memory: float | None) -> dict[str, Any]:
    per_seed: dict[str, Any] = {"mean_pair_cost": [cost, cost * 1.01, cost * 0.99]}
    if memory is not None:
        per_seed["memory_bytes"] = [memory, memory * 1.02, memory * 0.98]
    return {"mean_pair_cost": cost, "memory_bytes": memory or 650_000.0, "per_seed": per_seed}


PRUNING = {
    "world": "clutter20_50",
    "rules": "same seeds",
    "settings": [
        {
            "n_a": 3000,
            "n_b": n_b,
            "seeds": 3,
            "initial": _phase(20.0, None),
            "standard": _phase(18.8, 2.5e6 * n_b / 10000),
            "pruned": _phase(19.7, 6.6e5),
            "pruned_over_standard": {"memory": 6.6e5 / (2.5e6 * n_b / 10000), "mean_pair_cost": 19.7 / 18.8},
        }
        for n_b in (10000, 30000)
    ],
}


@pytest.mark.parametrize(
    ("report", "kind", "names"),
    [
        (ANYTIME, "anytime", {"anytime_cost_vs_time", "anytime_box"}),
        (PRUNING, "pruning", {"pruning_memory_bars", "pruning_cost_box"}),
        (MULTIGOAL, "multigoal", {"multigoal_cost_vs_time", "multigoal_box_time", "multigoal_table42_box"}),
        (RTSP, "rtsp", {"rtsp_execution_vs_points", "rtsp_planning_vs_points", "rtsp_ratios_box"}),
        (TSPLIB, "tsplib", {"tsplib_gaps"}),
        (IK, "ik", {"ik_times"}),
        (VALIDITY, "validity", {"validity_rates"}),
    ],
)
def test_figures_have_units_legend_and_ratio(plotter: Any, report: dict[str, Any], kind: str, names: set[str]) -> None:
    import matplotlib.pyplot as plt

    assert plotter.report_kind(report) == kind
    figures = plotter.figures_for(report)
    assert set(figures) == names
    for name, fig in figures.items():
        axes = [ax for ax in fig.axes if ax.get_visible()]
        title = " ".join([fig._suptitle.get_text() if fig._suptitle else ""] + [ax.get_title() for ax in axes])
        assert re.search(r"\d\.\d", title), f"{name}: no measured ratio in the title {title!r}"
        for ax in axes:
            assert re.search(r"\(.+\)", ax.get_ylabel()), f"{name}: y label without unit: {ax.get_ylabel()!r}"
            assert ax.get_xlabel(), f"{name}: no x label"
            assert ax.get_legend() is not None, f"{name}: no legend"
        plt.close(fig)


def test_rtsp_curves_hold_the_measured_points(plotter: Any) -> None:
    import matplotlib.pyplot as plt

    fig = plotter.figures_for(RTSP)["rtsp_execution_vs_points"]
    ax = fig.axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert set(lines) == {"cluster-rtsp", "robotsp", "tsp"}  # the errored method has no curve
    assert list(lines["robotsp"].get_xdata()) == [150, 300]
    assert list(lines["robotsp"].get_ydata()) == pytest.approx([150 * 0.13, 300 * 0.13])
    plt.close(fig)


def test_command_line_writes_pngs(tmp_path: Path, plotter: Any) -> None:
    paths = []
    for name, report in (("bench_rtsp", RTSP), ("bench_tsplib", TSPLIB)):
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(report))
        paths.append(str(path))
    out = tmp_path / "plots"
    assert plotter.main(["--json", *paths, "--out", str(out)]) == 0
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert "bench_rtsp_rtsp_execution_vs_points.png" in pngs and "bench_tsplib_tsplib_gaps.png" in pngs
    assert all((out / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"hello": 1}))
    assert plotter.main(["--json", str(bad), "--out", str(out)]) == 2


def test_anytime_median_curve_and_multigoal_anytime_curve(plotter: Any) -> None:
    import matplotlib.pyplot as plt

    fig = plotter.figures_for(ANYTIME)["anytime_cost_vs_time"]
    lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
    median = lines["eta_a = 0.80 (median of 3)"]
    # the median over seeds at the end of the budget is the median final cost
    finals = sorted(r["final_cost"] for r in ANYTIME["runs"] if r["eta_a"] == 0.8)
    assert median.get_ydata()[-1] == pytest.approx(finals[1])
    plt.close(fig)
    report = json.loads(json.dumps(MULTIGOAL))
    report["worlds"][0]["methods"]["multi_trrt_star"]["anytime"] = [
        {"time_s": 2.0, "mean_pair_cost": 30.0},
        {"time_s": 5.0, "mean_pair_cost": 29.0},
        {"time_s": 10.0, "mean_pair_cost": 28.0},
    ]
    fig = plotter.figures_for(report)["multigoal_cost_vs_time"]
    labels = [line.get_label() for ax in fig.axes for line in ax.get_lines()]
    assert "Multi-T-RRT* anytime" in labels
    plt.close(fig)


def test_pruning_bars_hold_the_reported_memory(plotter: Any) -> None:
    import matplotlib.pyplot as plt

    fig = plotter.figures_for(PRUNING)["pruning_memory_bars"]
    heights = sorted(round(p.get_height()) for p in fig.axes[0].patches)
    expected = sorted(
        round(s[k]["memory_bytes"] / 1024) for s in PRUNING["settings"] for k in ("initial", "standard", "pruned")
    )
    assert heights == expected
    plt.close(fig)
