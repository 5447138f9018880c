"""Benchmark multi-goal tree pruning (thesis 5.4.3, the experiment of 5.5.2 and Table 5.1).

Per seed, on one thesis world (the same world for every seed, the planner seed varies):

1. **initial solution**: Multi-T-RRT* until the trees hold n_a nodes (and every pair is connected);
2. **standard expansion**: the same planner continues without pruning until the trees hold
   n_b nodes, for each n_b in turn (one run passes 10 000, 20 000, 30 000);
3. **expansion with pruning**: a second planner with the same seed rebuilds the same initial
   solution (the search is deterministic for a seed), then continues with pruning at
   N_max = n_a for the CPU time standard expansion needed to reach n_b.

One work item is one (n_b, seed); the items of the smallest n_b run first, so a run cut short
still reports whole settings.

Both sides play by the same rules: the same world, seeds, initial solution and post-processing
(cost-aware shortcutting of the final paths), the same success definition (the mean over the
landmark pairs of the shortcut path cost, Eq. 4.1) and the same CPU time of the worker process
(the thesis says wall time; on a shared machine a wall-time budget hands each side whatever the
other jobs leave it, so both budgets and the time per iteration are CPU seconds).  The timed
phases run without ``tracemalloc``: tracing every Python allocation made each phase about 5x
longer in CPU time (standard expansion reached 30 000 nodes in 20.5 CPU-s traced against 3.9
untraced, session 8, docs/repair.md), a budget spent mostly on the tracer, and taxes the side
with more Python work per iteration (the pruned one) more.  The ``tracemalloc`` peak comes from a replay of each
phase afterwards (same seed and chunk sizes, so the same trees; ``replay_matches`` checks it).
Measured: mean pair cost, tree memory
(bytes of every array and spatial index the planner holds for its trees and connections, and
the ``tracemalloc`` peak of the phase), node count, and the time per iteration along the run
(chunks of ``--chunk`` iterations).

Targets (issue 12): at n_b = 30 000 pruned memory <= 3 % of standard expansion's at a mean
pair cost within 1 % of it (median over seeds); time per iteration with pruning flat (last
chunk within 20 % of the first) while standard expansion's grows; at every n_b the pruned cost
<= the initial cost in every seed.  Thesis (Table 5.1): 1 340 KB initial, 60 529 KB standard,
1 825 KB pruned at n_b = 30 000.

``--quick``: 3 seeds, n_b = 10 000.  Seeds run in parallel processes through
``robots.parallel`` (Dask); ``--workers 1`` or ``--serial`` for one process.
"""

from __future__ import annotations

import argparse
import json
import logging
import statistics
import sys
import time
import tracemalloc
from pathlib import Path
from typing import Any

WORLD = "clutter20_100"
TEMPERATURE = 0.1
"""Start temperature of the transition test (see scripts/bench_multigoal.py: 0.1 is where the
trees settle on these worlds; the thesis' 1e-9 spends ~3000 iterations heating up)."""


def _planner(world: str, seed: int) -> tuple[Any, Any]:
    from ompl_ext.logs import set_ompl_log_level
    from ompl_ext.multigoal import make_disc_problem
    from planners.multi_trrt_star import MultiTrrtStar
    from robots.generators import thesis_world

    set_ompl_log_level("error")
    problem = make_disc_problem(thesis_world(world, seed=0))
    planner = MultiTrrtStar(problem.si, seed=seed)
    planner.set_param("initial_temperature", TEMPERATURE)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    return planner, problem


def _initial(planner: Any, n_a: int, cap_s: float) -> dict[str, Any]:
    from ompl import base as ob

    planner.set_param("stop_at_nodes", n_a)
    planner.solve(ob.timedPlannerTerminationCondition(cap_s))
    planner.set_param("stop_at_nodes", 0)
    if not planner.result().all_connected:  # n_a nodes did not connect every pair: continue until they do
        planner.set_param("stop_when_connected", True)
        planner.solve(ob.timedPlannerTerminationCondition(cap_s))
        planner.set_param("stop_when_connected", False)
    result = planner.result()
    return {
        "mean_pair_cost": result.mean_pair_cost() if result.all_connected else None,
        "memory_bytes": planner.memory_bytes(),
        "memory_breakdown": planner.memory_breakdown(),
        "nodes": result.nodes,
        "iterations": planner.iterations,
    }


def _chunk(planner: Any, iterations: int, seconds: float) -> float:
    """Run ``iterations`` (at most ``seconds`` of wall time); returns the CPU seconds spent.

    CPU time of this process, not wall time: the machine is shared, and a budget in wall time
    would hand each side whatever share of the cores the other jobs left it."""
    from ompl import base as ob

    planner.set_param("max_iterations", iterations)
    started = time.process_time()
    planner.solve(ob.timedPlannerTerminationCondition(seconds))
    return time.process_time() - started


def _replay_peak(item: dict[str, Any], n_a: int, marks: list[tuple[int, list[int]]], max_nodes: bool) -> dict[int, Any]:
    """Replay a phase (same seed, initial solution and chunk sizes) under ``tracemalloc``.

    The search is deterministic for a seed and an iteration count, so the replay builds the same
    trees; returns per n_b the peak of traced memory and the node count and mean pair cost the
    replay reached (they must equal the timed phase's: checked by the caller)."""
    planner, _problem = _planner(item["world"], item["seed"])
    _initial(planner, n_a, item["cap_s"])
    if max_nodes:
        planner.set_param("max_nodes", planner.forest.node_count)
    out: dict[int, Any] = {}
    tracemalloc.start()
    for n_b, sizes in marks:
        for size in sizes:
            _chunk(planner, size, 1e9)
        result = planner.result()
        out[n_b] = {
            "tracemalloc_peak_bytes": tracemalloc.get_traced_memory()[1],
            "nodes": result.nodes,
            "mean_pair_cost": result.mean_pair_cost(),
        }
    tracemalloc.stop()
    return out


def _timed_chunk(planner: Any, size: int, sizes: list[int], per_iter: list[dict[str, Any]]) -> float:
    """Run ``size`` iterations; record the chunk size and the CPU time per iteration; return the CPU time."""
    before = planner.iterations
    dt: float = _chunk(planner, size, 1e9)
    sizes.append(size)
    per_iter.append({"nodes": planner.forest.node_count, "s_per_iteration": dt / max(planner.iterations - before, 1)})
    return dt


def _phase_record(planner: Any, trace: str, elapsed: float, initial_iterations: int) -> dict[str, Any]:
    """What both expansions report at each n_b: cost, memory, nodes, CPU time, iterations since the initial solution."""
    result = planner.result()
    return {
        "mean_pair_cost": result.mean_pair_cost(),
        "memory_bytes": planner.memory_bytes(),
        "memory_breakdown": planner.memory_breakdown(),
        "tracemalloc_peak_bytes": tracemalloc.get_traced_memory()[1] if trace == "timed" else None,
        "nodes": result.nodes,
        "cpu_s": elapsed,
        "iterations": planner.iterations - initial_iterations,
    }


def _pruned_phase(
    item: dict[str, Any],
    standard: dict[int, dict[str, Any]],
    initial: dict[str, Any],
    params: dict[str, Any],
    trace: str,
) -> dict[str, Any]:
    """Expansion with pruning at N_max = n_a from the same initial solution, for the CPU time
    standard expansion needed to reach each n_b; ``params`` are set on the planner as well
    (a variant of the pruning, e.g. ``prune_connection_leaves``)."""
    n_a, chunk, cap_s = item["n_a"], item["chunk"], item["cap_s"]
    planner, _problem = _planner(item["world"], item["seed"])
    again = _initial(planner, n_a, cap_s)
    if again["mean_pair_cost"] != initial["mean_pair_cost"]:
        return {"error": f"the initial solution is not reproducible ({again['mean_pair_cost']} != {initial})"}
    planner.set_param("max_nodes", planner.forest.node_count)
    for name, value in params.items():
        planner.set_param(name, value)
    if trace == "timed":
        tracemalloc.start()
    elapsed = 0.0
    per_iter: list[dict[str, Any]] = []
    pruned: dict[int, dict[str, Any]] = {}
    pruned_marks: list[tuple[int, list[int]]] = []
    for n_b in sorted(standard):
        budget = standard[n_b]["cpu_s"]
        sizes = []
        while elapsed < budget - 1e-3:
            rate = per_iter[-1]["s_per_iteration"] if per_iter else None
            # the last chunk only as long as the CPU budget left (no overshoot in favour of pruning)
            size = chunk if rate is None else max(16, min(chunk, int((budget - elapsed) / max(rate, 1e-9))))
            elapsed += _timed_chunk(planner, size, sizes, per_iter)
        pruned_marks.append((n_b, sizes))
        pruned[n_b] = {
            **_phase_record(planner, trace, elapsed, again["iterations"]),
            "statistics": planner.planner_statistics(),
            "params": {k: str(v) for k, v in params.items()},
        }
    if trace == "timed":
        tracemalloc.stop()
    return {"records": pruned, "per_iter": per_iter, "marks": pruned_marks}


def run_seed(item: dict[str, Any]) -> dict[str, Any]:
    """One seed: initial solution, standard expansion to every n_b, pruned expansion for the same times.

    The timed phases run without ``tracemalloc`` (it slows every Python allocation, about 5x in
    CPU time here, and the side with more Python work per iteration more: see the module docstring); with
    ``item["tracemalloc"] == "replay"`` each phase is replayed afterwards under ``tracemalloc``
    (same seed and chunk sizes: the same trees) for its peak, ``"timed"`` traces the timed
    phases as before, ``"off"`` skips the peak."""
    import faulthandler

    faulthandler.enable()
    seed, n_a, n_bs, chunk, cap_s = item["seed"], item["n_a"], sorted(item["n_b"]), item["chunk"], item["cap_s"]
    trace = item.get("tracemalloc", "replay")
    out: dict[str, Any] = {"seed": seed, "tracemalloc": trace}
    # standard expansion
    planner, problem = _planner(item["world"], seed)
    out["initial"] = _initial(planner, n_a, cap_s)
    if out["initial"]["mean_pair_cost"] is None:
        out["error"] = "the initial solution does not connect every pair"
        return out
    if trace == "timed":
        tracemalloc.start()
    elapsed, per_iter = 0.0, []
    standard: dict[int, dict[str, Any]] = {}
    standard_marks: list[tuple[int, list[int]]] = []
    for n_b in n_bs:
        sizes: list[int] = []
        while planner.forest.node_count < n_b and elapsed < cap_s:
            elapsed += _timed_chunk(planner, chunk, sizes, per_iter)
        standard_marks.append((n_b, sizes))
        standard[n_b] = _phase_record(planner, trace, elapsed, out["initial"]["iterations"])
    if trace == "timed":
        tracemalloc.stop()
    standard_iter = per_iter
    del planner, problem
    # expansion with pruning, from the same initial solution, for the same CPU times
    thesis = _pruned_phase(item, standard, out["initial"], {}, trace)
    if "error" in thesis:
        out["error"] = thesis["error"]
        return out
    pruned, per_iter, pruned_marks = thesis["records"], thesis["per_iter"], thesis["marks"]
    if trace == "replay":
        for phase, marks, capped in (("standard", standard_marks, False), ("pruned", pruned_marks, True)):
            target = standard if phase == "standard" else pruned
            for n_b, replay in _replay_peak(item, n_a, marks, capped).items():
                target[n_b]["tracemalloc_peak_bytes"] = replay["tracemalloc_peak_bytes"]
                target[n_b]["replay_matches"] = (
                    replay["nodes"] == target[n_b]["nodes"]
                    and replay["mean_pair_cost"] == target[n_b]["mean_pair_cost"]
                )
    out["standard"] = {str(k): v for k, v in standard.items()}
    out["pruned"] = {str(k): v for k, v in pruned.items()}
    out["iteration_time_s"] = {"standard": standard_iter, "pruned": per_iter}
    if item.get("variant"):
        # the same phase with the variant's parameters, the same CPU budgets (not replayed under tracemalloc)
        extra = _pruned_phase(item, standard, out["initial"], item["variant"], "off" if trace == "replay" else trace)
        if "error" in extra:
            out["error"] = extra["error"]
            return out
        out["pruned_variant"] = {str(k): v for k, v in extra["records"].items()}
        out["iteration_time_s"]["pruned_variant"] = extra["per_iter"]
    return out


def _median(values: list[float] | list[float | None]) -> float | None:
    finite = [v for v in values if v is not None]
    return float(statistics.median(finite)) if finite else None


def _flatness(chunks: list[dict[str, Any]]) -> float | None:
    """Time per iteration of the last quarter of the chunks over the first quarter's."""
    if len(chunks) < 4:
        return None
    q = max(1, len(chunks) // 4)
    first = statistics.median(c["s_per_iteration"] for c in chunks[:q])
    last = statistics.median(c["s_per_iteration"] for c in chunks[-q:])
    return float(last / first) if first > 0 else None


def _breakdown(records: list[dict[str, Any]]) -> dict[str, float | None]:
    """Median bytes of each memory component over the seeds."""
    keys = sorted({k for r in records for k in r.get("memory_breakdown", {})})
    return {k: _median([r["memory_breakdown"].get(k) for r in records if "memory_breakdown" in r]) for k in keys}


def _variant_summary(
    ok: list[dict[str, Any]], key: str, std_cost: list[float], init_cost: list[float]
) -> dict[str, Any]:
    """The pruning variant's side (``--variant``), when the runs have one."""
    runs = [r for r in ok if key in r.get("pruned_variant", {})]
    if len(runs) != len(ok):
        return {}
    cost = [r["pruned_variant"][key]["mean_pair_cost"] for r in ok]
    ratio = [v / s for v, s in zip(cost, std_cost, strict=True)]
    thesis = [r["pruned"][key]["mean_pair_cost"] for r in ok]
    stats = [r["pruned_variant"][key].get("statistics", {}) for r in ok]
    return {
        "pruned_variant": {
            "params": ok[0]["pruned_variant"][key].get("params"),
            "mean_pair_cost": _median(cost),
            "memory_bytes": _median([r["pruned_variant"][key]["memory_bytes"] for r in ok]),
            "nodes": _median([r["pruned_variant"][key]["nodes"] for r in ok]),
            "cpu_s": _median([r["pruned_variant"][key]["cpu_s"] for r in ok]),
            "iterations": _median([r["pruned_variant"][key]["iterations"] for r in ok]),
            "per_seed": {"mean_pair_cost": cost, "statistics": stats},
            "not_above_initial_every_seed": all(v <= i + 1e-9 for v, i in zip(cost, init_cost, strict=True)),
            "flatness": _median([_flatness(r["iteration_time_s"]["pruned_variant"]) for r in ok]),
        },
        "variant_over_standard": {"mean_pair_cost": _median(ratio), "per_seed": ratio},
        "variant_over_pruned": {
            "mean_pair_cost": _median([v / t for v, t in zip(cost, thesis, strict=True)]),
        },
    }


def summarise(n_a: int, n_bs: list[int], runs: list[dict[str, Any]]) -> dict[str, Any]:
    settings = []
    for n_b in n_bs:
        key = str(n_b)
        ok = [r for r in runs if "error" not in r and key in r.get("standard", {})]
        if not ok:
            continue
        init_cost = [r["initial"]["mean_pair_cost"] for r in ok]
        std_cost = [r["standard"][key]["mean_pair_cost"] for r in ok]
        pr_cost = [r["pruned"][key]["mean_pair_cost"] for r in ok]
        std_mem = [r["standard"][key]["memory_bytes"] for r in ok]
        pr_mem = [r["pruned"][key]["memory_bytes"] for r in ok]
        memory_ratio = [p / s for p, s in zip(pr_mem, std_mem, strict=True)]
        cost_ratio = [p / s for p, s in zip(pr_cost, std_cost, strict=True)]
        std_flat = [_flatness([c for c in r["iteration_time_s"]["standard"] if c["nodes"] <= n_b * 1.05]) for r in ok]
        pr_flat = [_flatness(r["iteration_time_s"]["pruned"]) for r in ok]
        settings.append(
            {
                "n_a": n_a,
                "n_b": n_b,
                "seeds": len(ok),
                "initial": {
                    "mean_pair_cost": _median(init_cost),
                    "memory_bytes": _median([r["initial"]["memory_bytes"] for r in ok]),
                    "nodes": _median([r["initial"]["nodes"] for r in ok]),
                    "memory_breakdown": _breakdown([r["initial"] for r in ok]),
                    "per_seed": {"mean_pair_cost": init_cost},
                },
                "standard": {
                    "mean_pair_cost": _median(std_cost),
                    "memory_bytes": _median(std_mem),
                    "tracemalloc_peak_bytes": _median([r["standard"][key]["tracemalloc_peak_bytes"] for r in ok]),
                    "nodes": _median([r["standard"][key]["nodes"] for r in ok]),
                    "cpu_s": _median([r["standard"][key]["cpu_s"] for r in ok]),
                    "iterations": _median([r["standard"][key]["iterations"] for r in ok]),
                    "memory_breakdown": _breakdown([r["standard"][key] for r in ok]),
                    "per_seed": {"mean_pair_cost": std_cost, "memory_bytes": std_mem},
                },
                "pruned": {
                    "mean_pair_cost": _median(pr_cost),
                    "memory_bytes": _median(pr_mem),
                    "tracemalloc_peak_bytes": _median([r["pruned"][key]["tracemalloc_peak_bytes"] for r in ok]),
                    "nodes": _median([r["pruned"][key]["nodes"] for r in ok]),
                    "cpu_s": _median([r["pruned"][key]["cpu_s"] for r in ok]),
                    "iterations": _median([r["pruned"][key]["iterations"] for r in ok]),
                    "memory_breakdown": _breakdown([r["pruned"][key] for r in ok]),
                    "per_seed": {"mean_pair_cost": pr_cost, "memory_bytes": pr_mem},
                },
                "pruned_over_standard": {
                    "memory": _median(memory_ratio),
                    # storage linear in the nodes cannot go below the node ratio (N_max / nodes of
                    # standard expansion): what a per-node cost alone would give
                    "nodes": _median([r["pruned"][key]["nodes"] / r["standard"][key]["nodes"] for r in ok]),
                    "mean_pair_cost": _median(cost_ratio),
                    "per_seed": {"memory": memory_ratio, "mean_pair_cost": cost_ratio},
                },
                **_variant_summary(ok, key, std_cost, init_cost),
                "tracemalloc_replay_matches_every_seed": all(
                    r[phase][key].get("replay_matches", True) for r in ok for phase in ("standard", "pruned")
                ),
                "pruned_not_above_initial_every_seed": all(
                    p <= i + 1e-9 for p, i in zip(pr_cost, init_cost, strict=True)
                ),
                "iteration_time_s": {
                    "standard": [r["iteration_time_s"]["standard"] for r in ok],
                    "pruned": [r["iteration_time_s"]["pruned"] for r in ok],
                },
                "iteration_time_last_over_first": {"standard": _median(std_flat), "pruned": _median(pr_flat)},
            }
        )
    return {"settings": settings, "errors": [r for r in runs if "error" in r]}


def targets(summary: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for s in summary["settings"]:
        ratio = s["pruned_over_standard"]
        flat = s["iteration_time_last_over_first"]
        out[str(s["n_b"])] = {
            "memory_ratio_le_3pct": ratio["memory"] is not None and ratio["memory"] <= 0.03,
            "cost_within_1pct": ratio["mean_pair_cost"] is not None and ratio["mean_pair_cost"] <= 1.01,
            "pruned_time_per_iteration_flat_20pct": flat["pruned"] is not None and flat["pruned"] <= 1.2,
            "standard_time_per_iteration_grows": flat["standard"] is not None and flat["standard"] > 1.0,
            "pruned_not_above_initial_every_seed": s["pruned_not_above_initial_every_seed"],
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="3 seeds, n_b = 10 000")
    parser.add_argument("--json", dest="json_out", default=None, help="write the report here")
    parser.add_argument("--seeds", type=int, default=None, help="seeds (default 20, quick 3)")
    parser.add_argument("--n-a", type=int, default=3000, help="nodes of the initial solution (= N_max)")
    parser.add_argument("--n-b", type=int, nargs="+", default=None, help="node counts of standard expansion")
    parser.add_argument("--world", default=WORLD, help="thesis world name")
    parser.add_argument("--chunk", type=int, default=1000, help="iterations per timing chunk")
    parser.add_argument("--cap", type=float, default=1800.0, help="seconds cap per phase")
    parser.add_argument(
        "--tracemalloc",
        choices=("replay", "timed", "off"),
        default="replay",
        help="peak of traced memory: replay each phase under tracemalloc after the timed runs (default), "
        "trace the timed runs themselves (about 5x slower, the pruned side a little more), or skip it",
    )
    parser.add_argument(
        "--variant",
        nargs="*",
        default=None,
        metavar="NAME=VALUE",
        help="also run a pruning variant (planner parameters, e.g. prune_connection_leaves=1) from the same "
        "initial solution for the same CPU budgets, reported as pruned_variant beside the thesis's pruning",
    )
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    parser.add_argument("--serial", action="store_true", help="run the seeds in this process")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    from robots.parallel import EngineOptions, iter_items

    logging.basicConfig(level=logging.WARNING)
    seeds = args.seeds if args.seeds is not None else (3 if args.quick else 20)
    n_bs = args.n_b if args.n_b is not None else ([10000] if args.quick else [10000, 20000, 30000])
    variant: dict[str, str] = {}
    for spec in args.variant or []:
        name, sep, value = spec.partition("=")
        if not sep:
            parser.error(f"--variant: expected NAME=VALUE, got {spec!r}")
        variant[name] = value
    items = [
        {
            "seed": s,
            "n_a": args.n_a,
            "n_b": [n_b],
            "chunk": args.chunk,
            "cap_s": args.cap,
            "world": args.world,
            "tracemalloc": args.tracemalloc,
            "variant": variant,
        }
        for n_b in sorted(n_bs)
        for s in range(seeds)
    ]
    engine = EngineOptions(
        workers=args.workers, serial=args.serial, progress=False if args.quiet else None, description="seeds"
    )
    started = time.perf_counter()
    runs: list[dict[str, Any]] = [{}] * len(items)
    report: dict[str, Any] = {}
    for index, run in iter_items(run_seed, items, engine):
        runs[index] = run
        done = [r for r in runs if r]
        report = summarise(args.n_a, n_bs, done)
        report.update(
            world=args.world,
            quick=args.quick,
            items_done=len(done),
            items_planned=len(items),
            seeds_planned_per_setting=seeds,
            wall_s=time.perf_counter() - started,
            machine="2 cores shared with other processes",
            rules="same world, seed, initial solution, shortcut post-processing and CPU time for both sides; "
            "timed phases without tracemalloc unless --tracemalloc timed",
            tracemalloc=args.tracemalloc,
        )
        report["targets"] = targets(report)
        if args.json_out:
            tmp = Path(args.json_out + ".tmp")
            tmp.write_text(json.dumps(report) + "\n", encoding="utf-8")
            tmp.replace(args.json_out)
    for s in report.get("settings", []):
        r = s["pruned_over_standard"]
        print(
            f"n_b={s['n_b']}: seeds {s['seeds']}, cost initial {s['initial']['mean_pair_cost']:.3f} "
            f"standard {s['standard']['mean_pair_cost']:.3f} pruned {s['pruned']['mean_pair_cost']:.3f}; memory KB "
            f"initial {s['initial']['memory_bytes'] / 1024:.0f} standard {s['standard']['memory_bytes'] / 1024:.0f} "
            f"pruned {s['pruned']['memory_bytes'] / 1024:.0f} "
            f"(ratio {r['memory']:.3f}, cost ratio {r['mean_pair_cost']:.4f}); "
            f"time/iteration last/first standard {s['iteration_time_last_over_first']['standard']} "
            f"pruned {s['iteration_time_last_over_first']['pruned']}",
            file=sys.stdout,
        )
        if "pruned_variant" in s:
            print(
                f"  variant {s['pruned_variant']['params']}: cost {s['pruned_variant']['mean_pair_cost']:.3f} "
                f"(over standard {s['variant_over_standard']['mean_pair_cost']:.4f}, "
                f"over the thesis's pruning {s['variant_over_pruned']['mean_pair_cost']:.4f})",
                file=sys.stdout,
            )
    print(json.dumps(report.get("targets", {}), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
