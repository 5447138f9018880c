"""Figures of the benchmark reports, as a paper would have them.

Reads the JSON reports of ``bench_multigoal.py``, ``bench_rtsp.py``, ``bench_tsplib.py``,
``bench_ik.py``, ``bench_validity.py``, ``bench_anytime.py`` and ``bench_pruning.py`` (the kind is
told by the report's keys) and writes PNGs into ``--out``:

- multigoal: mean pair cost against time per method (Multi-T-RRT*'s anytime curve where the
  report has it, and each method's measured points: when all pairs were connected and at the
  common budget),
  box plots over worlds and seeds of the time to connect all pairs and of the cost ratios, the
  Table 4.2 runs (initial and 5000-node costs) as box plots over seeds;
- rtsp: execution and planning time against the number of task points, per cell and method
  (thesis Fig. 6.9, 6.12), and box plots of the Cluster-RTSP / RoboTSP ratios per cell;
- tsplib: box plots of the gap to the best known tour per solver, time against instance size;
- ik: time per pose (batch, one call per pose) and solutions per pose per robot;
- validity: states checked per second, one at a time and in batches, per world;
- anytime: plan cost against time per eta_a (thesis Fig. 5.9: every run thin, the median thick),
  box plots over seeds of the plan cost after the budget and of the task re-plans (Fig. 5.8);
- pruning: tree memory of the initial solution, standard expansion and pruned expansion as a bar
  chart per setting, and box plots over seeds of their mean pair costs (Fig. 5.10).

Titles carry the measured ratios (medians) the reports give.  Example::

    python scripts/plot_benchmarks.py --json bench_rtsp.json bench_multigoal.json --out plots/
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import statistics
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

log = logging.getLogger("plot_benchmarks")

METHOD_LABELS = {
    "multi_trrt_star": "Multi-T-RRT*",
    "per_pair_trrt_star": "per-pair T-RRT*",
    "per_pair_ompl_rrtstar": "per-pair RRT* (OMPL)",
    "per_pair_ompl_bitstar": "per-pair BIT* (OMPL)",
}


def _label(method: str) -> str:
    return METHOD_LABELS.get(method, method)


def _finite(values: Sequence[Any]) -> list[float]:
    return [float(v) for v in values if v is not None and math.isfinite(float(v))]


def _median_text(values: Sequence[Any], fmt: str = "{:.2f}") -> str:
    vals = _finite(values)
    return fmt.format(statistics.median(vals)) if vals else "n/a"


def _grid(n: int, width: float = 4.2, height: float = 3.4) -> tuple[Figure, list[Any]]:
    cols = min(3, max(1, n))
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False)
    flat = list(axes.ravel())
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def _boxes(ax: Any, groups: dict[str, list[float]], ylabel: str) -> None:
    names = [k for k, v in groups.items() if v]
    ax.boxplot([groups[k] for k in names], tick_labels=names, showmeans=True)
    for i, name in enumerate(names, start=1):  # every measurement, over its box
        ax.plot([i] * len(groups[name]), groups[name], "o", ms=3, alpha=0.5, color="k", label=None)
    ax.set_ylabel(ylabel)
    ax.tick_params(axis="x", rotation=20)
    ax.plot([], [], "o", ms=3, color="k", alpha=0.5, label="one run")
    ax.plot([], [], "^", color="green", label="mean")
    ax.legend(fontsize=7, loc="best")


# --------------------------------------------------------------------------- multigoal


def _multigoal_entries(report: dict[str, Any]) -> list[dict[str, Any]]:
    entries = report.get("worlds_done") or report.get("worlds") or []
    return [e for e in entries if isinstance(e, dict) and "methods" in e]


def multigoal_figures(report: dict[str, Any]) -> dict[str, Figure]:
    """Figures of a ``bench_multigoal.py`` report."""
    figures: dict[str, Figure] = {}
    entries = _multigoal_entries(report)
    summary = report.get("summary", {})
    base = "per_pair_trrt_star"
    if entries:
        worlds = sorted({e["name"] for e in entries})
        fig, axes = _grid(len(worlds))
        for ax, world in zip(axes, worlds, strict=True):
            for i, entry in enumerate(e for e in entries if e["name"] == world):
                for k, (method, m) in enumerate(entry["methods"].items()):
                    curve = [(p["time_s"], p["mean_pair_cost"]) for p in m.get("anytime", [])
                             if p.get("mean_pair_cost") is not None]  # fmt: skip
                    if len(curve) > 1:
                        ax.step(
                            *zip(*curve, strict=True),
                            where="post",
                            color=f"C{k}",
                            lw=1.0,
                            alpha=0.6,
                            label=f"{_label(method)} anytime" if i == 0 else None,
                        )
                    xs = [m.get("time_all_pairs_s"), entry.get("budget_s")]
                    ys = [m.get("mean_pair_cost"), m.get("mean_pair_cost_at_budget")]
                    pts = [(x, y) for x, y in zip(xs, ys, strict=True) if x is not None and y is not None]
                    if pts:
                        ax.plot(
                            *zip(*pts, strict=True),
                            "o-",
                            color=f"C{k}",
                            alpha=0.8,
                            label=_label(method) if i == 0 else None,
                        )
            ax.set_title(world, fontsize=9)
            ax.set_xlabel("planning time (s)")
            ax.set_ylabel("mean pair cost (world units)")
            ax.legend(fontsize=7)
        ratio = summary.get(base, {}).get("median_mean_pair_cost_at_budget")
        fig.suptitle(
            "Mean pair cost when all pairs are connected and at the budget\n"
            f"Multi-T-RRT* / per-pair T-RRT* cost at the budget: median {_fmt(ratio)}"
        )
        fig.tight_layout(rect=(0, 0, 1, 0.9))
        figures["multigoal_cost_vs_time"] = fig

        methods = list(dict.fromkeys(m for e in entries for m in e["methods"]))
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
        _boxes(
            a1,
            {_label(m): _finite([e["methods"].get(m, {}).get("time_all_pairs_s") for e in entries]) for m in methods},
            "time to connect all pairs (s)",
        )
        a1.set_yscale("log")
        a1.set_xlabel("method")
        ratio_groups = {
            f"vs {_label(other)}": _finite(
                [e.get("ratios_vs", {}).get(other, {}).get("time_all_pairs") for e in entries]
            )
            for other in methods
            if other != "multi_trrt_star"
        }
        _boxes(a2, ratio_groups, "time ratio to the baseline (1)")
        a2.axhline(1.0, color="grey", lw=0.8)
        a2.set_xlabel("baseline")
        fig.suptitle(
            f"Time to connect all pairs over {len(entries)} world-seed runs\n"
            "Multi-T-RRT* / per-pair T-RRT*: median "
            f"{_fmt(summary.get(base, {}).get('median_time_all_pairs'))}"
        )
        fig.tight_layout(rect=(0, 0, 1, 0.9))
        figures["multigoal_box_time"] = fig

    runs = report.get("table_4_2", {}).get("runs", [])
    if runs:
        worlds = sorted({r["world"] for r in runs})
        fig, axes = _grid(len(worlds), width=5.5)
        ratios = []
        for ax, world in zip(axes, worlds, strict=True):
            groups: dict[str, list[float]] = {}
            for planner in sorted({r["planner"] for r in runs}):
                sel = [r for r in runs if r["world"] == world and r["planner"] == planner]
                groups[f"{planner}\ninitial"] = _finite([r.get("initial_mean_cost") for r in sel])
                groups[f"{planner}\n5000 nodes"] = _finite([r.get("final_mean_cost") for r in sel])
            _boxes(ax, groups, "mean pair cost (world units)")
            ax.set_xlabel("planner and tree size")
            ax.set_title(world, fontsize=9)
            here = [r for r in runs if r["world"] == world]
            star = _finite([r.get("final_mean_cost") for r in here if r["planner"] == "multi-trrt-star"])
            plain = _finite([r.get("final_mean_cost") for r in here if r["planner"] == "multi-trrt"])
            if star and plain:
                ratios.append(statistics.median(star) / statistics.median(plain))
        fig.suptitle(
            "Table 4.2 over seeds\nMulti-T-RRT* / Multi-T-RRT cost at 5000 nodes, "
            f"median per world {', '.join(f'{r:.3f}' for r in ratios) or 'n/a'}"
        )
        fig.tight_layout(rect=(0, 0, 1, 0.9))
        figures["multigoal_table42_box"] = fig
    return figures


def _fmt(value: Any, digits: int = 3) -> str:
    return "n/a" if value is None else f"{float(value):.{digits}f}"


# --------------------------------------------------------------------------- rtsp


def _ratios(runs: list[dict[str, Any]], cell: str, robot: str, key: str) -> list[float]:
    """Cluster-RTSP / RoboTSP per point count of one cell and robot (the same case, one run)."""
    by = {(r["method"], r["points"]): r.get(key) for r in runs if r["cell"] == cell and r["robot"] == robot}
    out = []
    for (method, n), mine in by.items():
        theirs = by.get(("robotsp", n))
        if method == "cluster-rtsp" and mine is not None and theirs:
            out.append(mine / theirs)
    return out


def rtsp_figures(report: dict[str, Any]) -> dict[str, Figure]:
    """Figures of a ``bench_rtsp.py`` report."""
    runs = [r for r in report.get("runs", []) if r.get("status") != "error"]
    figures: dict[str, Figure] = {}
    if not runs:
        return figures
    cases = sorted({(r["cell"], r["robot"]) for r in runs})
    methods = list(dict.fromkeys(r["method"] for r in runs))
    for key, ylabel, name, what in (
        ("execution_time_s", "execution time (s)", "rtsp_execution_vs_points", "Execution time"),
        ("planning_time_s", "planning time incl. IK (s)", "rtsp_planning_vs_points", "Planning time"),
    ):
        fig, axes = _grid(len(cases))
        for ax, (cell, robot) in zip(axes, cases, strict=True):
            for k, method in enumerate(methods):
                sel = sorted(
                    (r for r in runs if r["cell"] == cell and r["robot"] == robot and r["method"] == method),
                    key=lambda r: r["points"],
                )
                pts = [(r["points"], r[key]) for r in sel if r.get(key) is not None]
                if pts:
                    ax.plot(*zip(*pts, strict=True), "o-", color=f"C{k}", label=method)
            ratio = _median_text(_ratios(runs, cell, robot, key), "{:.3f}")
            ax.set_title(f"{cell} ({robot})\nCluster-RTSP / RoboTSP: median {ratio}", fontsize=9)
            ax.set_xlabel("task points")
            ax.set_ylabel(ylabel)
            ax.legend(fontsize=7)
        fig.suptitle(f"{what} against task points, per cell and method")
        fig.tight_layout(rect=(0, 0, 1, 0.9))
        figures[name] = fig

    ratios = report.get("summary", {}).get("ratios", [])
    if ratios:
        cells = sorted({e["cell"] for e in ratios})
        fig, axes = _grid(len(cells))
        overall = []
        for ax, cell in zip(axes, cells, strict=True):
            sel = [e for e in ratios if e["cell"] == cell]
            groups = {
                "exec vs RoboTSP": _finite([e.get("execution_time_s_vs_robotsp") for e in sel]),
                "exec vs TSP": _finite([e.get("execution_time_s_vs_tsp") for e in sel]),
                "plan vs RoboTSP": _finite([e.get("planning_time_s_vs_robotsp") for e in sel]),
                "bound vs RoboTSP": _finite([e.get("lower_bound_vs_robotsp") for e in sel]),
            }
            overall += groups["exec vs RoboTSP"]
            _boxes(ax, groups, "Cluster-RTSP / baseline (ratio, 1)")
            ax.set_yscale("log")  # planning ratios can be 10x where execution ratios are ~1
            ax.axhline(1.0, color="grey", lw=0.8)
            ax.set_xlabel("ratio")
            ax.set_title(cell, fontsize=9)
        fig.suptitle(
            "Ratios over robots and point counts\n"
            f"execution time Cluster-RTSP / RoboTSP: median {_median_text(overall, '{:.3f}')}"
        )
        fig.tight_layout(rect=(0, 0, 1, 0.9))
        figures["rtsp_ratios_box"] = fig
    return figures


# --------------------------------------------------------------------------- tsplib, ik, validity


def tsplib_figures(report: dict[str, Any]) -> dict[str, Figure]:
    """Figures of a ``bench_tsplib.py`` report."""
    rows = report.get("instances", [])
    if not rows:
        return {}
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    _boxes(a1, {s: _finite([r["gap_pct"] for r in rows if r["solver"] == s]) for s in solvers}, "gap to best known (%)")
    a1.set_xlabel("solver")
    for k, s in enumerate(solvers):
        sel = [r for r in rows if r["solver"] == s]
        a2.plot([r["n"] for r in sel], [r["time_s"] for r in sel], "o", color=f"C{k}", label=s, ms=4)
    a2.set_xscale("log")
    a2.set_yscale("log")
    a2.set_xlabel("cities")
    a2.set_ylabel("solve time (s)")
    a2.legend(fontsize=7)
    medians = ", ".join(f"{s} {_median_text([r['gap_pct'] for r in rows if r['solver'] == s])} %" for s in solvers)
    fig.suptitle(f"TSPLIB, {len({r['name'] for r in rows})} instances\nmedian gap {medians}")
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    return {"tsplib_gaps": fig}


def ik_figures(report: dict[str, Any]) -> dict[str, Figure]:
    """Figures of a ``bench_ik.py`` report."""
    rows = report.get("robots", [])
    if not rows:
        return {}
    names = [r["robot"] for r in rows]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    x = range(len(rows))
    batch = [1e6 * r["batch_time_per_pose_s"] for r in rows]
    single = [1e6 * r.get("single_call_median_s", float("nan")) for r in rows]
    a1.bar([i - 0.2 for i in x], batch, width=0.4, label="batch")
    a1.bar([i + 0.2 for i in x], single, width=0.4, label="one call per pose (median)")
    a1.set_xticks(list(x), names)
    a1.set_yscale("log")
    a1.set_xlabel("robot")
    a1.set_ylabel("time per pose (us)")
    a1.legend(fontsize=7)
    a2.bar([i - 0.2 for i in x], [r["mean_solutions_per_pose"] for r in rows], width=0.4, label="all solutions")
    a2.bar(
        [i + 0.2 for i in x],
        [r.get("collision_free_solutions_per_pose", float("nan")) for r in rows],
        width=0.4,
        label="collision-free",
    )
    a2.set_xticks(list(x), names)
    a2.set_xlabel("robot")
    a2.set_ylabel("IK solutions per pose (1)")
    a2.legend(fontsize=7)
    ratios = ", ".join(f"{n} {s / b:.1f}x" for n, s, b in zip(names, single, batch, strict=True) if b > 0)
    fig.suptitle(f"All-solutions IK\none call per pose / batch time per pose: {ratios}")
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    return {"ik_times": fig}


def validity_figures(report: dict[str, Any]) -> dict[str, Figure]:
    """Figures of a ``bench_validity.py`` report."""
    rows = report.get("worlds", [])
    if not rows:
        return {}
    fig, ax = plt.subplots(figsize=(max(6.0, 0.6 * len(rows) + 2), 4))
    x = list(range(len(rows)))
    for k, (key, label) in enumerate(
        (
            ("single_state_per_s", "one state per call (OMPL)"),
            ("single_state_direct_per_s", "one state per call (coal)"),
            ("batch_state_per_s", "batch"),
        )
    ):
        ax.bar([i + (k - 1) * 0.27 for i in x], [r.get(key, float("nan")) for r in rows], width=0.27, label=label)
    ax.set_xticks(x, [r["world"] for r in rows], rotation=30, ha="right", fontsize=7)
    ax.set_yscale("log")
    ax.set_xlabel("world")
    ax.set_ylabel("states checked per second (1/s)")
    ax.legend(fontsize=7)
    ax.set_title(
        f"Batch / single-state validity checks: median {_fmt(report.get('batch_over_single_median'), 1)}x "
        f"(target {_fmt(report.get('target_batch_over_single'), 0)}x)"
    )
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    return {"validity_rates": fig}


# --------------------------------------------------------------------------- anytime (Fig. 5.8, 5.9)


def anytime_figures(report: dict[str, Any]) -> dict[str, Figure]:
    """Figures of a ``bench_anytime.py`` report (the eta_a sweep of thesis 5.5.1)."""
    import numpy as np

    runs = report.get("runs", [])
    etas = sorted({float(r["eta_a"]) for r in runs})
    if not etas:
        return {}
    figures: dict[str, Figure] = {}
    # the last slice may end past the budget: the curves run to the last query
    budget = max([float(report.get("budget_s") or 0.0), *(float(c[0]) for r in runs for c in r["curve"])]) or 1.0
    grid = np.linspace(0.0, budget, 200)
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    medians_final: dict[float, float] = {}
    for k, eta in enumerate(etas):
        curves = []
        for run in (r for r in runs if float(r["eta_a"]) == eta):
            points = [(float(t), float(c)) for t, c in run["curve"] if c is not None]
            if not points:
                continue
            ts, cs = zip(*points, strict=True)
            ax.step([*ts, budget], [*cs, cs[-1]], where="post", color=f"C{k}", lw=0.6, alpha=0.3)
            index = np.searchsorted(np.asarray(ts), grid, side="right") - 1
            curves.append(np.where(index >= 0, np.asarray(cs)[np.clip(index, 0, None)], np.nan))
        if curves:
            import warnings

            with warnings.catch_warnings():  # before a run's first query its curve is undefined (NaN)
                warnings.simplefilter("ignore", RuntimeWarning)
                median = np.nanmedian(np.vstack(curves), axis=0)
            ax.plot(grid, median, color=f"C{k}", lw=2.0, label=f"eta_a = {eta:.2f} (median of {len(curves)})")
            medians_final[eta] = float(median[-1])
    ax.plot([], [], color="grey", lw=0.6, alpha=0.5, label="one run")
    ax.set_xlabel("time since the initial plan (s)")
    ax.set_ylabel("plan cost (world units)")
    ax.legend(fontsize=7)
    low, high = min(etas), max(etas)
    ratio = medians_final.get(low, math.nan) / medians_final.get(high, math.nan) if medians_final else math.nan
    ax.set_title(
        f"Anytime plan cost over time ({report.get('world', '')}, pruning {report.get('pruning', '?')})\n"
        f"median final cost eta_a {low:.2f} / eta_a {high:.2f}: {_fmt(ratio)}",
        fontsize=9,
    )
    fig.tight_layout()
    figures["anytime_cost_vs_time"] = fig

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    _boxes(a1, {f"{e:.2f}": _finite([r["final_cost"] for r in runs if float(r["eta_a"]) == e]) for e in etas},
           "plan cost after the budget (world units)")  # fmt: skip
    a1.set_xlabel("eta_a")
    _boxes(a2, {f"{e:.2f}": _finite([r["replans"] for r in runs if float(r["eta_a"]) == e]) for e in etas},
           "task re-plans (count)")  # fmt: skip
    a2.set_xlabel("eta_a")
    replans = {e: _median_text([r["replans"] for r in runs if float(r["eta_a"]) == e], "{:.1f}") for e in etas}
    fig.suptitle(
        f"Anytime planning over {len({r['seed'] for r in runs})} seeds, budget {budget:.1f} s: median re-plans "
        + ", ".join(f"{e:.2f}: {v}" for e, v in replans.items())
        + f"; final cost ratio eta_a {low:.2f} / {high:.2f}: {_fmt(ratio)}",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    figures["anytime_box"] = fig
    return figures


# --------------------------------------------------------------------------- pruning (Fig. 5.10)


def pruning_figures(report: dict[str, Any]) -> dict[str, Figure]:
    """Figures of a ``bench_pruning.py`` report: the memory bar chart and the cost box plots."""
    import numpy as np

    settings = [s for s in report.get("settings", []) if "standard" in s and "pruned" in s]
    if not settings:
        return {}
    figures: dict[str, Figure] = {}
    phases = ("initial", "standard", "pruned")
    labels = {"initial": "initial solution", "standard": "standard expansion", "pruned": "pruned expansion"}
    fig, ax = plt.subplots(figsize=(max(6.0, 2.4 * len(settings)), 4.2))
    width = 0.27
    for k, phase in enumerate(phases):
        xs = np.arange(len(settings)) + (k - 1) * width
        heights = [(s[phase].get("memory_bytes") or 0.0) / 1024.0 for s in settings]
        ax.bar(xs, heights, width, color=f"C{k}", label=labels[phase])
        for x, s in zip(xs, settings, strict=True):
            per_seed = s[phase].get("per_seed", {}).get("memory_bytes", [])
            ax.plot([x] * len(per_seed), [v / 1024.0 for v in per_seed], "o", ms=2.5, color="k", alpha=0.5)
    ax.plot([], [], "o", ms=2.5, color="k", alpha=0.5, label="one seed")
    ax.set_xticks(np.arange(len(settings)), [f"N_max = {s['n_a']}\nn_b = {s['n_b']}" for s in settings])
    ax.set_xlabel("setting (node cap, expansion target)")
    ax.set_ylabel("tree memory (KiB)")
    ax.legend(fontsize=7)
    memory = [s.get("pruned_over_standard", {}).get("memory") for s in settings]
    ax.set_title(
        "Tree memory: pruned / standard expansion " + ", ".join(_fmt(m) for m in memory) + " (per setting)",
        fontsize=9,
    )
    fig.tight_layout()
    figures["pruning_memory_bars"] = fig

    fig, axes = _grid(len(settings), width=4.6)
    for ax, s in zip(axes, settings, strict=True):
        _boxes(ax, {labels[p]: _finite(s[p].get("per_seed", {}).get("mean_pair_cost", [])) for p in phases},
               "mean pair cost (world units)")  # fmt: skip
        ax.set_xlabel("solution")
        ax.set_title(f"N_max = {s['n_a']}, n_b = {s['n_b']}", fontsize=9)
    costs = [s.get("pruned_over_standard", {}).get("mean_pair_cost") for s in settings]
    fig.suptitle(
        "Plan cost over seeds (thesis Fig. 5.10)\n"
        f"pruned / standard mean pair cost {', '.join(_fmt(c) for c in costs)}",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.88))
    figures["pruning_cost_box"] = fig
    return figures


def report_kind(report: dict[str, Any]) -> str:
    """Which benchmark wrote ``report``: multigoal, rtsp, tsplib, ik, validity, anytime or pruning."""
    if _multigoal_entries(report) or "table_4_2" in report:
        return "multigoal"
    if "etas" in report and "runs" in report:
        return "anytime"
    if "settings" in report and any(isinstance(s, dict) and "pruned" in s for s in report["settings"]):
        return "pruning"
    if "runs" in report:
        return "rtsp"
    if "instances" in report:
        return "tsplib"
    if "robots" in report:
        return "ik"
    if "worlds" in report and "batch_over_single_median" in report:
        return "validity"
    raise ValueError(f"not a known benchmark report (keys: {sorted(report)[:8]})")


FIGURES: dict[str, Callable[[dict[str, Any]], dict[str, Figure]]] = {
    "multigoal": multigoal_figures,
    "rtsp": rtsp_figures,
    "tsplib": tsplib_figures,
    "ik": ik_figures,
    "validity": validity_figures,
    "anytime": anytime_figures,
    "pruning": pruning_figures,
}


def figures_for(report: dict[str, Any]) -> dict[str, Figure]:
    """Every figure of one report, by file stem."""
    return FIGURES[report_kind(report)](report)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", type=Path, nargs="+", required=True, help="benchmark reports (JSON)")
    ap.add_argument("--out", type=Path, default=Path("plots"), help="folder for the PNGs")
    ap.add_argument("--dpi", type=int, default=110)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    written = 0
    for path in args.json:
        try:
            report = json.loads(path.read_text())
            kind = report_kind(report)
        except (OSError, json.JSONDecodeError, ValueError) as exc:
            print(f"plot_benchmarks: {path}: {exc}", file=sys.stderr)
            return 2
        figures = figures_for(report)
        if not figures:
            print(f"{path}: a {kind} report with nothing to plot yet", file=sys.stderr)
        prefix = path.stem if len(args.json) > 1 else ""
        for name, fig in figures.items():
            out = args.out / f"{prefix + '_' if prefix else ''}{name}.png"
            fig.savefig(out, dpi=args.dpi)
            plt.close(fig)
            print(f"{path} ({kind}): {out}")
            written += 1
    return 0 if written else 1


if __name__ == "__main__":
    sys.exit(main())
