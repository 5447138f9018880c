"""Task-planning engines on Multi-T-RRT* cost matrices (thesis Table 4.1, then beyond it).

For each landmark count (5, 7, 9, 12, 15, 20, base included) one seeded clutter world
(clutter25_100 layout) is planned with Multi-T-RRT* until every pair is connected plus a fixed
improvement time; that one cost matrix is given to every engine, without and with random
precedence constraints (about m/3 pairs).  Deterministic engines run once, stochastic ones
(LPG-td) 20 times with different seeds.  The optimum is Held-Karp's (exact); gap_pct is each
engine's mean plan cost above it.  Time: wall clock of the call, and CPU time (this process
plus the engine subprocesses).  Targets (issue 13): the default engine (``auto``) optimal on
every instance up to 12 landmarks in < 1 s, and within 1 % of the best known plan at 20
landmarks in < 2 s; ``--clock cpu`` judges them on the CPU time (a shared machine charges other
processes' work to the wall clock), ``--engines`` runs a subset (``held-karp`` always runs: it
gives the optimum).  The report is rewritten after every instance.
"""

from __future__ import annotations

import argparse
import faulthandler
import logging
import math
import os
import resource
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

faulthandler.enable()
logger = logging.getLogger("bench_task_planning")


def _cpu() -> float:
    own = time.process_time()
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own + kids.ru_utime + kids.ru_stime


def _precedence(m: int, seed: int) -> tuple[tuple[int, int], ...]:
    rng = np.random.default_rng(seed)
    order = rng.permutation(np.arange(1, m))
    pairs: set[tuple[int, int]] = set()
    while len(pairs) < max(1, m // 3):
        a, b = sorted(rng.choice(len(order), 2, replace=False))
        pairs.add((int(order[a]), int(order[b])))
    return tuple(sorted(pairs))


def _cost_matrix(m: int, seed: int, connect_s: float, extra_s: float) -> tuple[np.ndarray, dict[str, Any]]:
    from robots.generators import thesis_world
    from tasks.tpp.motion import MotionOptions, plan_all_pairs

    world = thesis_world("clutter25_100", landmarks=m, seed=seed)
    started = time.perf_counter()
    _, _, result = plan_all_pairs(
        world, world.landmarks, seed, MotionOptions(connect_time_s=connect_s, extra_time_s=extra_s)
    )
    info = {
        "world": world.name,
        "world_seed": seed,
        "multi_trrt_star_s": time.perf_counter() - started,
        "pairs_connected": result.pairs_connected,
        "pairs": len(result.pairs),
        "nodes": result.nodes,
    }
    return np.asarray(result.cost_matrix), info


def _run_engine(problem: Any, engine: str, time_limit: float, seed: int) -> dict[str, Any]:
    from tasks.tpp.engines import solve_tour

    cpu = _cpu()
    plan = solve_tour(problem, engine, time_limit, seed)
    return {
        "status": plan.status,
        "cost": plan.cost,
        "time_s": plan.time_s,
        "cpu_s": _cpu() - cpu,
        "order": list(plan.order),
        "message": plan.message,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="5 and 7 landmarks, 3 LPG runs, short budgets")
    parser.add_argument("--json", default=None, help="write the results here")
    parser.add_argument("--landmarks", type=int, nargs="*", default=None, help="landmark counts (base included)")
    parser.add_argument("--runs", type=int, default=None, help="runs per stochastic engine (default 20; quick 3)")
    parser.add_argument("--lpg-time", type=float, default=0.5, help="LPG-td search time per run (s; thesis 0.5)")
    parser.add_argument("--seed", type=int, default=1, help="world and precedence seed")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--clock", choices=("wall", "cpu"), default="wall", help="the time the targets are judged on (default wall)"
    )
    parser.add_argument(
        "--engines", nargs="*", default=None, help="engines to run (default all; held-karp always runs)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    from tqdm import tqdm

    from ompl_ext.logs import set_ompl_log_level
    from tasks.tpp.exact import MAX_EXACT_TASKS
    from tasks.tpp.problem import TourProblem

    set_ompl_log_level("error")
    counts = args.landmarks or ([5, 7] if args.quick else [5, 7, 9, 12, 15, 20])
    runs = args.runs or (3 if args.quick else 20)
    connect_s, extra_s = (20.0, 1.0) if args.quick else (120.0, 5.0)
    limits = {
        "auto": 2.0,
        "held-karp": 60.0,
        "lkh": 2.0,
        "fast-downward-opt": 5.0 if args.quick else 30.0,
        "lama": 1.0,
        "lpg": args.lpg_time,
    }
    if args.engines is not None:
        unknown = sorted(set(args.engines) - set(limits))
        if unknown:
            parser.error(f"--engines: expected names among {', '.join(limits)}, got {', '.join(unknown)}")
        limits = {k: v for k, v in limits.items() if k in args.engines or k == "held-karp"}
    if args.json:
        from _bench_common import check_output_path

        check_output_path(Path(args.json))
    stochastic = {"lpg"}
    jobs = len(counts) * 2 * (len(limits) - ("lpg" in limits) + runs * ("lpg" in limits))
    bar = tqdm(total=jobs, desc="engine runs", file=sys.stderr, disable=args.quiet or not sys.stderr.isatty())
    out: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "note": "shared machine; compare engines within one run"},
        "time_limits_s": limits,
        "clock": args.clock,
        "instances": [],
    }
    for m in counts:
        matrix, info = _cost_matrix(m, args.seed + m, connect_s, extra_s)
        for with_prec in (False, True):
            prec = _precedence(m, args.seed * 100 + m) if with_prec else ()
            problem = TourProblem(matrix, base=0, precedence=prec)
            row: dict[str, Any] = {
                "landmarks": m,
                "precedence": with_prec,
                "precedence_pairs": [list(p) for p in prec],
                **info,
                "engines": {},
            }
            optimum = None
            for engine, limit in limits.items():
                seeds = range(1, runs + 1) if engine in stochastic else [args.seed]
                results = []
                for s in seeds:
                    results.append(_run_engine(problem, engine, limit, s))
                    bar.update(1)
                solved = [r for r in results if math.isfinite(r["cost"])]
                costs = [r["cost"] for r in solved]
                entry: dict[str, Any] = {
                    "runs": len(results),
                    "solved": len(solved),
                    "statuses": sorted({r["status"] for r in results}),
                    "cost": statistics.fmean(costs) if costs else None,
                    "cost_sd": statistics.stdev(costs) if len(costs) > 1 else 0.0 if costs else None,
                    "cost_best": min(costs) if costs else None,
                    "time_s": statistics.fmean(r["time_s"] for r in results),
                    "time_max_s": max(r["time_s"] for r in results),
                    "cpu_s": statistics.fmean(r["cpu_s"] for r in results),
                    "cpu_max_s": max(r["cpu_s"] for r in results),
                    "message": next((r["message"] for r in results if r["message"]), ""),
                }
                if engine == "held-karp" and m - 1 <= MAX_EXACT_TASKS and solved:
                    optimum = costs[0]
                row["engines"][engine] = entry
            best_known = min(
                (e["cost_best"] for e in row["engines"].values() if e["cost_best"] is not None), default=None
            )
            row["optimum"] = optimum
            row["best_known"] = best_known
            reference = optimum if optimum is not None else best_known
            for entry in row["engines"].values():
                entry["gap_pct"] = (
                    (100.0 * (entry["cost"] / reference - 1.0)) if entry["cost"] is not None and reference else None
                )
            out["instances"].append(row)
            out["targets"] = _targets(out["instances"], args.clock)
            if args.json:
                _write(Path(args.json), out)
    bar.close()
    if args.json:
        _write(Path(args.json), out)
    _print_table(out)
    return 0


def _write(path: Path, data: Any) -> None:
    from _bench_common import write_json_atomic

    write_json_atomic(path, data)


def _targets(instances: list[dict[str, Any]], clock: str = "wall") -> dict[str, Any]:
    """The issue's two targets for ``auto``, on its longest call in ``clock`` time (wall or cpu)."""
    key = "time_max_s" if clock == "wall" else "cpu_max_s"
    with_auto = [r for r in instances if "auto" in r["engines"]]
    small = [r for r in with_auto if r["landmarks"] <= 12]
    ok_small = all(
        r["engines"]["auto"]["gap_pct"] is not None
        and r["engines"]["auto"]["gap_pct"] <= 1e-6
        and r["engines"]["auto"][key] < 1.0
        for r in small
    )
    large = [r for r in with_auto if r["landmarks"] == 20]
    ok_large = all(
        r["engines"]["auto"]["cost"] is not None
        and r["engines"]["auto"]["cost"] <= 1.01 * r["best_known"]
        and r["engines"]["auto"][key] < 2.0
        for r in large
    )
    return {
        "clock": clock,
        "auto_optimal_up_to_12_under_1s": ok_small if small else None,
        "auto_within_1pct_at_20_under_2s": ok_large if large else None,
    }


def _print_table(out: dict[str, Any]) -> None:
    engines = list(out["time_limits_s"])
    print(f"{'m':>3} {'prec':>5} {'optimum':>10} " + " ".join(f"{e:>24}" for e in engines))
    for r in out["instances"]:
        cells = []
        for e in engines:
            entry = r["engines"][e]
            if entry["cost"] is None:
                cells.append(f"{entry['statuses'][0][:12]:>24}")
            else:
                sd = f"+-{entry['cost_sd']:.1f}" if entry["runs"] > 1 else ""
                cells.append(f"{entry['cost']:>9.1f}{sd:>7} {entry['time_s']:>6.2f}s")
        opt = f"{r['optimum']:.1f}" if r["optimum"] is not None else "-"
        print(f"{r['landmarks']:>3} {r['precedence']!s:>5} {opt:>10} " + " ".join(cells))
    print("targets:", out["targets"])


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)
