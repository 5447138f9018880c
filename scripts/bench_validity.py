"""Validity checks per second for the 2-D disc robot: one state at a time vs the batch API.

Measures, on the same random states of each world: (1) single-state checks through the OMPL
``StateValidityChecker`` (what C++ planners call), (2) the checker's own single-state coal
query, (3) the batch API (signed-distance grid + exact coal query near boundaries), and (4)
edges per second through ``check_edges``.  Batch and single answers are compared on every
state (they must agree exactly).  Worlds run through robots.parallel, one at a time by default
(rates); the JSON is rewritten after every world.  Writes a JSON report with ``single_state_per_s`` and
``batch_state_per_s``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_output_path, write_json_atomic

from robots.parallel import add_engine_arguments, engine_options_from_args, iter_items


def _rate(count: int, seconds: float) -> float:
    return count / seconds if seconds > 0 else float("inf")


def bench_world(name: str, samples: int, seed: int) -> dict[str, object]:
    from ompl_ext.spaces import array_to_state
    from ompl_ext.validity import check_edges
    from ompl_ext.world_setup import setup_for_world
    from robots.generators import thesis_world

    world = thesis_world(name)
    started = time.perf_counter()
    problem = setup_for_world(world)
    build_s = time.perf_counter() - started
    checker = problem.checker
    rng = np.random.default_rng(seed)
    states = rng.uniform(world.low, world.high, (samples, 2))
    ompl_states = [array_to_state(problem.si, q) for q in states]

    started = time.perf_counter()
    through_ompl = np.array([problem.si.isValid(s) for s in ompl_states])
    single_s = time.perf_counter() - started

    started = time.perf_counter()
    direct = np.array([checker.is_valid(q) for q in states])
    direct_s = time.perf_counter() - started

    checker.checks = checker.exact_checks = 0
    repeats = 20
    started = time.perf_counter()
    for _ in range(repeats):
        batch = checker.is_valid_batch(states)
    batch_s = time.perf_counter() - started
    exact_fraction = checker.exact_checks / max(1, checker.checks)

    ends = states + rng.normal(0.0, 2.0, states.shape)
    ends = np.clip(ends, world.low, world.high)
    started = time.perf_counter()
    edge_ok = check_edges(checker, states, ends, problem.edge_resolution)
    edges_s = time.perf_counter() - started
    mean_edge = float(np.mean(np.linalg.norm(ends - states, axis=1)))

    agree = bool(np.array_equal(through_ompl, batch) and np.array_equal(direct, batch))
    return {
        "world": name,
        "obstacles": len(world.obstacles),
        "samples": samples,
        "checker_build_s": build_s,
        "single_state_per_s": _rate(samples, single_s),
        "single_state_direct_per_s": _rate(samples, direct_s),
        "batch_state_per_s": _rate(samples * repeats, batch_s),
        "batch_over_single": _rate(samples * repeats, batch_s) / _rate(samples, single_s),
        "batch_exact_fraction": exact_fraction,
        "edges_per_s": _rate(samples, edges_s),
        "mean_edge_length": mean_edge,
        "edge_valid_fraction": float(edge_ok.mean()),
        "free_fraction": float(batch.mean()),
        "batch_equals_single": agree,
    }


def run_item(item: dict[str, Any]) -> dict[str, Any]:
    from ompl_ext.logs import set_ompl_log_level

    set_ompl_log_level("error")
    return bench_world(item["world"], item["samples"], item["seed"])


def report_of(rows: list[dict[str, Any]], complete: bool) -> dict[str, Any]:
    single = float(np.median([r["single_state_per_s"] for r in rows]))
    batch = float(np.median([r["batch_state_per_s"] for r in rows]))
    return {
        "complete": complete,
        "single_state_per_s": single,
        "batch_state_per_s": batch,
        "batch_over_single_median": batch / single,
        "target_batch_over_single": 10.0,
        "target_met": batch / single >= 10.0,
        "worlds": rows,
        "profile_lesson": "single-state checks cost one Python->coal broadphase call each (~10 us); the batch "
        "path answers most states from the signed-distance grid with array lookups and sends only "
        "states within about half a cell of an obstacle boundary to coal",
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer samples and worlds")
    parser.add_argument("--json", type=Path, default=None, help="write the report here")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--samples", type=int, default=None, help="states per world (default 30000, quick 5000)")
    add_engine_arguments(parser)
    args = parser.parse_args(argv)
    check_output_path(args.json)
    if args.workers is None and args.scheduler is None:
        args.workers = 1  # rates: one world at a time unless asked otherwise
    worlds = (
        ["clutter25_100", "clutter25_300"]
        if args.quick
        else ["clutter20_50", "clutter25_100", "maze2_100", "clutter25_300", "clutter30_300"]
    )
    samples = args.samples or (5000 if args.quick else 30000)
    items = [{"world": name, "samples": samples, "seed": args.seed} for name in worlds]
    rows: list[dict[str, Any] | None] = [None] * len(items)
    for index, row in iter_items(run_item, items, engine_options_from_args(args, "bench_validity worlds")):
        rows[index] = row
        print(
            f"{row['world']}: single via OMPL {row['single_state_per_s']:,.0f}/s, "
            f"direct coal {row['single_state_direct_per_s']:,.0f}/s, "
            f"batch {row['batch_state_per_s']:,.0f}/s ({row['batch_over_single']:.0f}x), "
            f"exact coal queries for {100 * float(row['batch_exact_fraction']):.1f}% of batch states, "
            f"edges {row['edges_per_s']:,.0f}/s, agree={row['batch_equals_single']}",
            flush=True,
        )
        if args.json:
            done = [r for r in rows if r is not None]
            write_json_atomic(args.json, report_of(done, len(done) == len(rows)))
    report = report_of([r for r in rows if r is not None], True)
    single, batch = report["single_state_per_s"], report["batch_state_per_s"]
    print(f"median: single {single:,.0f}/s, batch {batch:,.0f}/s, ratio {batch / single:.1f}x (target >= 10x)")
    if args.json:
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
