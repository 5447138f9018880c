"""The report of scripts/bench_multigoal.py: per-world assembly, ratios, optimality, targets, tables.

Plain data in, plain data out (the work items' results as the JSON holds them); imported by the
script as ``_multigoal_report`` (its folder is first on ``sys.path``).
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

METHODS = ("multi_trrt_star", "per_pair_trrt_star", "per_pair_ompl_rrtstar", "per_pair_ompl_bitstar")


def _world(world_name: str, seed: int) -> Any:
    """The generated world of a benchmark world name (thesis worlds and the Table 4.2 ones)."""
    from robots.generators import generate_clutter, generate_mountain, thesis_world

    if world_name == "table42_clutter":
        return generate_clutter(100.0, 0.25, 5, seed=1000 + seed)
    if world_name == "table42_mountain":
        return generate_mountain(100.0, 5, seed=1000 + seed)
    return thesis_world(world_name, seed=seed)


def _mean(costs: list[float | None]) -> float | None:
    """Mean over pairs, only when every pair has a path (a partial mean is not comparable)."""
    if not costs or any(c is None for c in costs):
        return None
    return float(np.mean([c for c in costs if c is not None]))


def _worst_diff(ours: list[float | None], base: list[float | None]) -> float | None:
    """Eq. 4.5: max over pairs of (c_ours - c_base) / c_base, where both have a path."""
    diffs = [(a - b) / b for a, b in zip(ours, base, strict=True) if a is not None and b is not None and b > 0]
    return float(max(diffs)) if diffs else None


def _common_mean_ratio(ours: list[float | None], base: list[float | None]) -> float | None:
    both = [(a, b) for a, b in zip(ours, base, strict=True) if a is not None and b is not None]
    if not both:
        return None
    return float(np.mean([a for a, _ in both]) / np.mean([b for _, b in both]))


def _ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a is not None and b else None


def optimality(costs: list[float | None], reference: list[float | None]) -> dict[str, Any]:
    """Planner / reference per pair; mean and worst over the pairs both have (all: ``complete``)."""
    per_pair = [
        None if c is None or r is None or r <= 0 else float(c / r) for c, r in zip(costs, reference, strict=True)
    ]
    known = [v for v in per_pair if v is not None]
    return {
        "per_pair": per_pair,
        "mean": float(np.mean(known)) if known else None,
        "worst": float(max(known)) if known else None,
        "complete": bool(known) and len(known) == len(per_pair),
    }


def assemble_world(name: str, seed: int, budget_s: float, results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    world = _world(name, seed)
    reference = results.get("reference")
    ref_costs = reference["fine"]["pair_costs"] if reference else None
    methods: dict[str, Any] = {}
    at_budget: dict[str, Any] = {}
    for method in METHODS:
        r = results.get(method)
        if r is None:
            continue
        connect = r["connect_pair_costs"]
        row: dict[str, Any] = {
            "time_all_pairs_s": r["time_all_pairs_s"],
            "mean_pair_cost": _mean(connect),
            "pairs_connected": sum(c is not None for c in connect),
            "pairs_connected_at_budget": sum(c is not None for c in r["budget_pair_costs"]),
            "mean_pair_cost_at_budget": _mean(r["budget_pair_costs"]),
            "checks_per_s": r.get("checks_per_s"),
            "peak_rss_mb": r.get("peak_rss_mb"),
            "peak_rss_delta_mb": r.get("peak_rss_delta_mb"),
            "nodes": r.get("nodes"),
            "pair_costs": connect,
            "pair_costs_at_budget": r["budget_pair_costs"],
        }
        if method == "multi_trrt_star":
            graph = r["connect_pair_costs_graph"]
            row.update(
                time_all_pairs_graph_s=r["time_all_pairs_graph_s"],
                mean_pair_cost_graph=_mean(graph),
                pair_costs_graph=graph,
                iterations_at_connection=r["iterations_at_connection"],
                iterations_at_connection_graph=r["iterations_at_connection_graph"],
            )
        if r.get("anytime"):  # the anytime curve (Fig. 5.9 style): mean pair cost at each checkpoint
            row["anytime"] = [{"time_s": p["time_s"], "mean_pair_cost": p["mean_pair_cost"]} for p in r["anytime"]]
        if "budget_pair_costs_raw" in r:
            row["mean_pair_cost_raw"] = _mean(r["connect_pair_costs_raw"])
            row["mean_pair_cost_at_budget_raw"] = _mean(r["budget_pair_costs_raw"])
        if ref_costs is not None:
            row["optimality_ratio_at_budget"] = optimality(r["budget_pair_costs"], ref_costs)
            if "budget_pair_costs_graph" in r:  # Multi-T-RRT*'s trees read with graph paths
                row["optimality_ratio_at_budget_graph"] = optimality(r["budget_pair_costs_graph"], ref_costs)
        methods[method] = row
        at_budget[method] = row["mean_pair_cost_at_budget"]
    entry: dict[str, Any] = {
        "name": name,
        "seed": seed,
        "size": float(world.extent[0]),
        "landmarks": len(world.landmarks),
        "methods": methods,
        "budget_s": budget_s,
        "mean_pair_cost_at_budget": at_budget,
        "ratios_vs": {},
        "worst_pair_cost_diff_vs": {},
        "optimality_ratio": None,
        "reference": None,
    }
    if reference is not None:
        fine, coarse = reference["fine"], reference["coarse"]
        change = [
            abs(c - f) / f if f and c is not None else None
            for f, c in zip(fine["pair_costs"], coarse["pair_costs"], strict=True)
        ]
        known = [v for v in change if v is not None]
        entry["reference"] = {
            "pair_costs": fine["pair_costs"],
            "pair_grid_costs": fine["pair_grid_costs"],
            "spacing": fine["spacing"],
            "connectivity": reference["connectivity"],
            "nodes": fine["nodes"],
            "build_time_s": fine["build_time_s"],
            "coarse_spacing": coarse["spacing"],
            "coarse_pair_costs": coarse["pair_costs"],
            # |c(2h) - c(h)| / c(h): how much halving the spacing still changed the reference
            "discretisation_change_max": float(max(known)) if known else None,
            "discretisation_change_mean": float(np.mean(known)) if known else None,
        }
        if "multi_trrt_star" in methods:
            entry["optimality_ratio"] = methods["multi_trrt_star"]["optimality_ratio_at_budget"]
    ours = results.get("multi_trrt_star")
    if ours is None:
        return entry
    for method in METHODS[1:]:
        if method not in results:
            continue
        base = results[method]
        t_base = base["time_all_pairs_s"]
        ratios: dict[str, Any] = {
            "time_all_pairs": _ratio(ours["time_all_pairs_s"], t_base),
            "time_all_pairs_graph": _ratio(ours["time_all_pairs_graph_s"], t_base),
            "mean_pair_cost_at_connection": _common_mean_ratio(ours["connect_pair_costs"], base["connect_pair_costs"]),
            "mean_pair_cost_graph_at_connection": _common_mean_ratio(
                ours["connect_pair_costs_graph"], base["connect_pair_costs"]
            ),
            "mean_pair_cost_at_budget": _common_mean_ratio(ours["budget_pair_costs"], base["budget_pair_costs"]),
        }
        if method == "per_pair_trrt_star":
            ratios["time_to_comparable_cost"] = None
            ratios["time_to_comparable_cost_s"] = None
            target = base["connect_pair_costs"]
            if all(c is not None for c in target):
                for point in ours.get("anytime", []):
                    costs = point["pair_costs"]
                    if all(c is not None for c in costs) and np.mean(costs) <= 1.02 * np.mean(target):
                        ratios["time_to_comparable_cost_s"] = point["time_s"]
                        ratios["time_to_comparable_cost"] = _ratio(point["time_s"], t_base)
                        break
        entry["ratios_vs"][method] = ratios
        entry["worst_pair_cost_diff_vs"][method] = {
            "at_connection": _worst_diff(ours["connect_pair_costs"], base["connect_pair_costs"]),
            "at_budget": _worst_diff(ours["budget_pair_costs"], base["budget_pair_costs"]),
        }
    return entry


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def print_world(entry: dict[str, Any]) -> None:
    print(f"\n== {entry['name']} (seed {entry['seed']}, {entry['landmarks']} landmarks, budget {entry['budget_s']} s)")
    header = ("method", "t_all_pairs", "cost@conn", "pairs", "cost@B", "pairs@B", "opt@B", "worst", "checks/s")
    widths = (24, 11, 9, 5, 8, 7, 6, 6, 9)
    print(" ".join(f"{h:{'>' if k else '<'}{w}}" for k, (h, w) in enumerate(zip(header, widths, strict=True))))
    for method, row in entry["methods"].items():
        opt = row.get("optimality_ratio_at_budget") or {}
        print(
            f"{method:24} {_fmt(row['time_all_pairs_s']):>11} {_fmt(row['mean_pair_cost']):>9} "
            f"{row['pairs_connected']:>5} {_fmt(row['mean_pair_cost_at_budget']):>8} "
            f"{row['pairs_connected_at_budget']:>7} {_fmt(opt.get('mean'), 3):>6} {_fmt(opt.get('worst'), 3):>6} "
            f"{_fmt(row['checks_per_s'], 0):>9}"
        )
        if method == "multi_trrt_star":
            print(
                f"{'  (graph paths)':24} {_fmt(row['time_all_pairs_graph_s']):>11} "
                f"{_fmt(row['mean_pair_cost_graph']):>9}"
            )
    ref = entry.get("reference")
    if ref:
        print(
            f"  reference: 16-connected grid h = {ref['spacing']:.3g}, mean pair cost "
            f"{_fmt(_mean(ref['pair_costs']))}; halving h changed it by <= {_fmt(ref['discretisation_change_max'], 4)}"
        )
    for method, ratio in entry["ratios_vs"].items():
        worst = entry["worst_pair_cost_diff_vs"][method]
        if "time_to_comparable_cost" in ratio:
            print(
                f"  multi reaches <= 1.02 x the per-pair T-RRT* mean cost after "
                f"{_fmt(ratio['time_to_comparable_cost_s'])} s = {_fmt(ratio['time_to_comparable_cost'], 3)} x "
                "its time to connect all pairs"
            )
        print(
            f"  multi / {method}: time {_fmt(ratio['time_all_pairs'])} (graph {_fmt(ratio['time_all_pairs_graph'])}), "
            f"cost@conn {_fmt(ratio['mean_pair_cost_at_connection'], 3)}"
            f" (graph {_fmt(ratio['mean_pair_cost_graph_at_connection'], 3)})"
            f", cost@B {_fmt(ratio['mean_pair_cost_at_budget'], 3)} (common pairs); worst Eq. 4.5 diff "
            f"@conn {_fmt(worst['at_connection'], 3)}, @B {_fmt(worst['at_budget'], 3)}"
        )


def summarize(worlds: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for method in METHODS[1:]:
        values: dict[str, list[float]] = {}
        for entry in worlds:
            for key, v in entry["ratios_vs"].get(method, {}).items():
                if v is not None:
                    values.setdefault(key, []).append(v)
        out[method] = {f"median_{k}": statistics.median(v) for k, v in values.items()}
    optimality_rows = []
    for entry in worlds:
        for method, row in entry["methods"].items():
            opt = row.get("optimality_ratio_at_budget")
            if opt is not None:
                optimality_rows.append((entry["size"], method, opt))
    out["optimality"] = {
        method: {
            "median_mean": _median([o["mean"] for _, m, o in optimality_rows if m == method]),
            "max_worst": _max([o["worst"] for _, m, o in optimality_rows if m == method]),
        }
        for method in METHODS
    }
    graph_rows = [
        row["optimality_ratio_at_budget_graph"]
        for entry in worlds
        for row in [entry["methods"].get("multi_trrt_star", {})]
        if row.get("optimality_ratio_at_budget_graph") is not None
    ]
    out["optimality"]["multi_trrt_star_graph_paths"] = {
        "median_mean": _median([o["mean"] for o in graph_rows]),
        "max_worst": _max([o["worst"] for o in graph_rows]),
    }
    big = [w for w in worlds if w["size"] >= 300 and "per_pair_trrt_star" in w["ratios_vs"]]
    targets: dict[str, Any] = {}
    if big:
        t_ratio = [w["ratios_vs"]["per_pair_trrt_star"]["time_all_pairs"] for w in big]
        c_ratio = [w["ratios_vs"]["per_pair_trrt_star"]["mean_pair_cost_at_connection"] for w in big]
        b_ratio = [w["ratios_vs"].get("per_pair_ompl_bitstar", {}).get("mean_pair_cost_at_budget") for w in big]
        b_pairs = [
            (
                w["methods"]["multi_trrt_star"]["pairs_connected_at_budget"],
                w["methods"].get("per_pair_ompl_bitstar", {}).get("pairs_connected_at_budget"),
            )
            for w in big
        ]
        m_ratio = [w["ratios_vs"]["per_pair_trrt_star"].get("time_to_comparable_cost") for w in big]
        opt = [w.get("optimality_ratio") or {} for w in big]
        opt_graph = [w["methods"]["multi_trrt_star"].get("optimality_ratio_at_budget_graph") or {} for w in big]
        targets = {
            "worlds": [f"{w['name']}/s{w['seed']}" for w in big],
            "time_vs_trrt_star_at_most_0.5": [r is not None and r <= 0.5 for r in t_ratio],
            "time_to_comparable_cost_vs_trrt_star_at_most_0.5": [r is not None and r <= 0.5 for r in m_ratio],
            "time_to_comparable_cost_ratios": m_ratio,
            "cost_vs_trrt_star_within_2pct": [r is not None and r <= 1.02 for r in c_ratio],
            # also met when BITstar connected no pair at the budget and Multi-T-RRT* did
            "budget_cost_vs_bitstar_at_most_1": [
                (r is not None and r <= 1.0) or (r is None and mine > 0 and not theirs)
                for r, (mine, theirs) in zip(b_ratio, b_pairs, strict=True)
            ],
            "optimality_mean_at_most_1.02": [o.get("complete") and o["mean"] <= 1.02 for o in opt],
            "optimality_worst_at_most_1.05": [o.get("complete") and o["worst"] <= 1.05 for o in opt],
            "optimality_means": [o.get("mean") for o in opt],
            "optimality_worsts": [o.get("worst") for o in opt],
            "optimality_graph_mean_at_most_1.02": [o.get("complete") and o["mean"] <= 1.02 for o in opt_graph],
            "optimality_graph_worst_at_most_1.05": [o.get("complete") and o["worst"] <= 1.05 for o in opt_graph],
            "optimality_graph_means": [o.get("mean") for o in opt_graph],
            "optimality_graph_worsts": [o.get("worst") for o in opt_graph],
            "time_ratios": t_ratio,
            "cost_ratios": c_ratio,
            "budget_cost_ratios_vs_bitstar": b_ratio,
            "pairs_at_budget_multi_vs_bitstar": b_pairs,
        }
    out["targets_300"] = targets
    return out


def _median(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return float(statistics.median(known)) if known else None


def _max(values: list[float | None]) -> float | None:
    known = [v for v in values if v is not None]
    return float(max(known)) if known else None


def table42_summary(table42: list[dict[str, Any]]) -> list[dict[str, Any]]:
    rows_out: list[dict[str, Any]] = []
    for world in ("table42_clutter", "table42_mountain"):
        for planner in ("multi-trrt", "multi-trrt-star"):
            rows = [r for r in table42 if r["world"] == world and r["planner"] == planner]
            if not rows:
                continue

            def avg(key: str, rows: list[dict[str, Any]] = rows) -> float | None:
                vals = [r[key] for r in rows if r[key] is not None]
                return float(np.mean(vals)) if vals else None

            rows_out.append(
                {
                    "world": world,
                    "planner": planner,
                    "runs": len(rows),
                    "initial_mean_cost": avg("initial_mean_cost"),
                    "initial_mean_tree_cost": avg("initial_mean_tree_cost"),
                    "initial_cpu_s": avg("initial_cpu_s"),
                    "final_mean_cost": avg("final_mean_cost"),
                    "final_mean_tree_cost": avg("final_mean_tree_cost"),
                    "final_cpu_s": avg("final_cpu_s"),
                }
            )
    return rows_out


LESSON = (
    "Per iteration the cost is Python call overhead around small numpy calls: nearest-neighbour "
    "queries (one per tree for connectTrees), the single-state cost-map call of the transition test "
    "and the batch edge checks; batching the insertion of one state into all trees it connects to "
    "keeps those to a few calls per accepted state."
)


def _world_size(name: str) -> float:
    """The side length encoded in a thesis world name (``clutter25_300`` -> 300)."""
    tail = name.rsplit("_", 1)[-1]
    return float(tail) if tail.isdigit() else 0.0


def known_order(name: str) -> int:
    """Position of a thesis world in the thesis's list (unknown names last)."""
    from robots.generators import thesis_world_names

    names = thesis_world_names()
    return names.index(name) if name in names else len(names)


def markdown_tables(report: dict[str, Any]) -> str:
    """The docs/multigoal.md tables of a report (``--markdown-from REPORT``)."""
    f = _fmt
    out: list[str] = []
    short = {
        "multi_trrt_star": "Multi",
        "per_pair_trrt_star": "T-RRT*",
        "per_pair_ompl_rrtstar": "RRTstar",
        "per_pair_ompl_bitstar": "BITstar",
    }
    worlds = report["worlds_done"]
    out.append(
        "| world, seed | t Multi direct | t Multi graph | t T-RRT* | t RRTstar | t BITstar | cost@conn Multi direct "
        "| cost@conn Multi graph | cost@conn T-RRT* | cost@B Multi | cost@B T-RRT* | cost@B RRTstar | cost@B BITstar "
        "| pairs@B M/T/R/B |"
    )
    out.append("|" + "---|" * 14)
    for w in worlds:
        m = w["methods"]

        def get(method: str, key: str, m: dict[str, Any] = m) -> Any:
            return m.get(method, {}).get(key)

        pairs = "/".join(str(get(k, "pairs_connected_at_budget")) for k in short if k in m)
        values = [
            get("multi_trrt_star", "time_all_pairs_s"),
            get("multi_trrt_star", "time_all_pairs_graph_s"),
            get("per_pair_trrt_star", "time_all_pairs_s"),
            get("per_pair_ompl_rrtstar", "time_all_pairs_s"),
            get("per_pair_ompl_bitstar", "time_all_pairs_s"),
            get("multi_trrt_star", "mean_pair_cost"),
            get("multi_trrt_star", "mean_pair_cost_graph"),
            get("per_pair_trrt_star", "mean_pair_cost"),
            *(get(k, "mean_pair_cost_at_budget") for k in short),
        ]
        out.append(f"| {w['name']}, {w['seed']} | " + " | ".join(f(v) for v in values) + f" | {pairs} |")
    out.append("")
    out.append(
        "| world, seed | t / T-RRT* direct | t / T-RRT* graph | cost@conn / T-RRT* direct | cost@conn / T-RRT* graph "
        "| t to ~cost / T-RRT* | cost@B / T-RRT* | cost@B / BITstar | cost@B / RRTstar |"
    )
    out.append("|" + "---|" * 9)
    for w in worlds:
        t = w["ratios_vs"].get("per_pair_trrt_star", {})
        bit = w["ratios_vs"].get("per_pair_ompl_bitstar", {})
        rrt = w["ratios_vs"].get("per_pair_ompl_rrtstar", {})
        out.append(
            f"| {w['name']}, {w['seed']} | {f(t.get('time_all_pairs'), 3)} | {f(t.get('time_all_pairs_graph'), 3)} "
            f"| {f(t.get('mean_pair_cost_at_connection'), 3)} | {f(t.get('mean_pair_cost_graph_at_connection'), 3)} "
            f"| {f(t.get('time_to_comparable_cost'), 3)} | {f(t.get('mean_pair_cost_at_budget'), 3)} "
            f"| {f(bit.get('mean_pair_cost_at_budget'), 3)} | {f(rrt.get('mean_pair_cost_at_budget'), 3)} |"
        )
    out.append("")
    out.append(
        "| world, seed | reference mean pair cost | h | change at 2h | Multi mean / worst "
        "| T-RRT* mean / worst | RRTstar mean / worst | BITstar mean / worst |"
    )
    out.append("|" + "---|" * 8)
    for w in worlds:
        ref = w.get("reference") or {}
        cells = []
        for method in short:
            opt = w["methods"].get(method, {}).get("optimality_ratio_at_budget") or {}
            known = sum(v is not None for v in opt.get("per_pair", []))
            text = f"{f(opt.get('mean'), 3)} / {f(opt.get('worst'), 3)}"
            if opt and not opt.get("complete"):
                text += f" ({known} pairs)"
            cells.append(text)
        out.append(
            f"| {w['name']}, {w['seed']} | {f(_mean(ref.get('pair_costs') or []))} | {f(ref.get('spacing'), 3)} "
            f"| {f(ref.get('discretisation_change_max'), 4)} | " + " | ".join(cells) + " |"
        )
    out.append("")
    out.append("| method | median peak RSS added per item (MB) | median checks/s |")
    out.append("|---|---|---|")
    for method, label in short.items():
        deltas = [w["methods"][method]["peak_rss_delta_mb"] for w in worlds if method in w["methods"]]
        rates = [w["methods"][method]["checks_per_s"] for w in worlds if method in w["methods"]]
        out.append(f"| {label} | {f(_median(deltas), 1)} | {f(_median(rates), 0)} |")
    rows = report.get("table_4_2", {}).get("rows", [])
    if rows:
        out.append("")
        out.append("| world | planner | runs | initial cost | CPU (s) | 5000 nodes cost | CPU (s) | tree paths |")
        out.append("|---|---|---|---|---|---|---|---|")
        for r in rows:
            costs = [r["initial_mean_cost"], r["initial_cpu_s"], r["final_mean_cost"], r["final_cpu_s"]]
            tree = f"{f(r['initial_mean_tree_cost'])} -> {f(r['final_mean_tree_cost'])}"
            out.append(
                f"| {r['world']} | {r['planner']} | {r['runs']} | " + " | ".join(f(v) for v in costs) + f" | {tree} |"
            )
    return "\n".join(out)


def build_report(
    config: dict[str, Any], items: list[dict[str, Any]], done: dict[int, dict[str, Any]], started: float
) -> dict[str, Any]:
    by_world: dict[tuple[str, int], dict[str, dict[str, Any]]] = {}
    expected: dict[tuple[str, int], set[str]] = {}
    table42: list[dict[str, Any]] = []
    profile = None
    failed = [
        {"item": items[index], "error": result["error"], "traceback": result["traceback"]}
        for index, result in sorted(done.items())
        if "error" in result
    ]
    for index, item in enumerate(items):
        if "error" in done.get(index, {}):
            continue  # its world is left incomplete (not assembled) and the failure is listed
        kind = item["kind"]
        if kind == "arena":  # Planner Arena runs: written to the database, not to the report's tables
            continue
        if kind in ("table42", "profile"):
            if index in done:
                if kind == "table42":
                    table42.append(done[index])
                else:
                    profile = done[index]
            continue
        key = (item["world"], item["seed"])
        expected.setdefault(key, set()).add(kind)
        if index in done:
            by_world.setdefault(key, {})[kind] = done[index]
    order = {
        (w, s): k for k, (w, s) in enumerate(sorted(expected, key=lambda ws: (config["worlds"].index(ws[0]), ws[1])))
    }
    entries = [
        assemble_world(name, seed, config["budget_s"], res)
        for (name, seed), res in sorted(by_world.items(), key=lambda kv: order[kv[0]])
        if set(res) == expected[(name, seed)]
    ]
    return {
        **config,
        "complete": len(done) == len(items),
        "items_done": len(done),
        "items_total": len(items),
        "failed_items": failed,
        "worlds_done": entries,
        "summary": summarize(entries),
        "table_4_2": {"rows": table42_summary(table42), "runs": table42},
        "profile": {**profile, "lesson": LESSON} if profile else None,
        "wall_time_s": time.perf_counter() - started,
    }
