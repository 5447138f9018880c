"""Anytime task planning: the eta_a sweep of thesis 5.5.1 (Fig. 5.8-5.9).

For each seed the base planner makes an initial plan (Multi-T-RRT* until every pair is
connected: deterministic for a seed, so every eta_a value starts from the same plan, as in the
thesis), then the trees keep expanding for a fixed wall-clock budget in slices; after every
slice Eq. 5.1 decides whether the remaining tasks are re-planned.  Task-planning time is part
of the budget (the thesis's trade-off: more queries, less expansion).  Reported per eta_a: plan
cost after the budget and number of task re-plans (median, quartiles over the seeds), and the
plan cost over time of every run.

Tree pruning: ``--max-nodes`` (N_max, default 3000 as in the thesis's run) is set on
Multi-T-RRT* as ``max_nodes`` (planners.pruning, thesis 5.4.3) for the anytime phase, after the
initial plan (made without pruning, capped at ``--connect-cap`` s; ``initial_all_connected``
says whether it connected every pair); ``--max-nodes 0`` turns it off.  The JSON says which was used.

The report (``--json``, schema ``ompl_tamp/schemas/bench_anytime.schema.json``) is rewritten
atomically after every finished trial, so an interrupted sweep keeps every trial done;
``--resume`` reads such a report and runs only the trials it lacks (the same configuration).
Trials run through robots.parallel (a local Dask cluster, ``--scheduler`` for an existing one,
``--serial`` in this process) with a progress bar on stderr.

``--fork-etas`` (POSIX): one initial plan per seed instead of one per trial; the process forks
after it, once per eta_a, one child at a time, so every eta_a starts from the very same trees
(the initial plan dominates a trial: ~27 s of planning against a 6 s budget on clutter20_50)
and the budget is spent by one child alone.  The report says which (``initial_plan``).
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import logging
import math
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_output_path, read_report_to_resume, write_json_atomic

ETAS = (0.80, 0.85, 0.90, 0.93, 0.95, 0.97)


def _initial_plan(item: dict[str, Any]) -> tuple[Any, Any, float]:
    """The motion layer of a trial after its initial plan: ``(motion, result, seconds)``."""
    from ompl_ext.logs import set_ompl_log_level
    from robots.generators import thesis_world
    from tasks.tpp.motion import MotionOptions, ScratchMotionLayer

    set_ompl_log_level("error")
    _enable_faulthandler()
    world = thesis_world(item["world"], landmarks=item["landmarks"], seed=item["world_seed"])
    # the initial plan without pruning (until every pair is connected, as in the thesis), then the
    # anytime phase with N_max (pruning while connecting can keep a pair from ever connecting:
    # measured, 600 s without all pairs at N_max = 3000 on clutter20_50 with 7 landmarks)
    motion = ScratchMotionLayer(world, item["seed"], MotionOptions(connect_time_s=item["connect_cap_s"]))
    started = time.perf_counter()
    result = motion.plan()
    initial_s = time.perf_counter() - started
    if item["max_nodes"]:
        motion.set_max_nodes(item["max_nodes"])
    return motion, result, initial_s


def _anytime_phase(item: dict[str, Any], motion: Any, result: Any, initial_s: float) -> dict[str, Any]:
    """The anytime phase of one trial on ``motion``'s trees, as the trial's row."""
    from tasks.tpp.anytime import AnytimeOptions, AnytimeTaskPlanner

    planner = AnytimeTaskPlanner(motion, AnytimeOptions(eta_a=item["eta_a"], engine=item["engine"], seed=item["seed"]))
    initial = planner.query(result)
    clock = time.perf_counter()
    while time.perf_counter() - clock < item["budget_s"]:
        planner.improve(item["slice_s"])
    return {
        **item,
        "initial_planning_s": initial_s,
        "initial_all_connected": bool(result.all_connected),
        "initial_cost": _finite(initial.cost),
        "final_cost": _finite(planner.plan.cost),
        "replans": planner.replans,
        "task_time_s": planner.task_time_total_s,
        "nodes": motion.nodes,
        "curve": [[round(h.time_s, 3), _finite(h.cost)] for h in planner.history],
    }


def run_trial(item: dict[str, Any]) -> dict[str, Any]:
    """One (seed, eta_a) trial; module level so that Dask workers can run it."""
    motion, result, initial_s = _initial_plan(item)
    return _anytime_phase(item, motion, result, initial_s)


def run_seed(group: dict[str, Any]) -> list[dict[str, Any]]:
    """The trials of one seed (``group["trials"]``, equal but for eta_a) from ONE initial plan:
    after it the process forks once per trial, one child at a time; a child runs the anytime
    phase and sends its row back through a pipe (module level for the Dask workers)."""
    trials = group["trials"]
    motion, result, initial_s = _initial_plan(trials[0])
    rows = []
    for item in trials:
        read_end, write_end = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: the anytime phase on the parent's trees, then exit at once
            code = 1
            try:
                os.close(read_end)
                data = json.dumps(_anytime_phase(item, motion, result, initial_s)).encode("utf-8")
                with os.fdopen(write_end, "wb") as pipe:
                    pipe.write(data)
                code = 0
            finally:
                os._exit(code)
        os.close(write_end)
        with os.fdopen(read_end, "rb") as pipe:
            data = pipe.read()
        _, status = os.waitpid(pid, 0)
        if status != 0 or not data:
            raise RuntimeError(
                f"bench_anytime: the forked trial (seed {item['seed']}, eta_a {item['eta_a']}) failed "
                f"(wait status {status}, {len(data)} bytes of result)"
            )
        rows.append(json.loads(data))
    return rows


def _enable_faulthandler() -> None:
    """Tracebacks of a crash in a long run (e.g. inside OMPL), where stderr is a real file."""
    if not faulthandler.is_enabled():
        try:
            faulthandler.enable()
        except (AttributeError, ValueError, OSError):  # stderr without a file descriptor (captured)
            logging.getLogger(__name__).debug("faulthandler not enabled: stderr has no file descriptor")


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


ITEM_KEYS = (
    "world",
    "landmarks",
    "world_seed",
    "seed",
    "eta_a",
    "budget_s",
    "slice_s",
    "engine",
    "max_nodes",
    "connect_cap_s",
)
"""The fields that identify a trial (``--resume`` skips the trials of the report with equal fields)."""


def _key(item: dict[str, Any]) -> tuple[Any, ...]:
    return tuple(item[k] for k in ITEM_KEYS)


def _quartiles(values: list[float | None]) -> dict[str, float | None]:
    values = [v for v in values if v is not None]
    if not values:
        return {"median": None, "q1": None, "q3": None}
    if len(values) < 2:
        return {"median": values[0], "q1": values[0], "q3": values[0]}
    q = statistics.quantiles(values, n=4)
    return {"median": statistics.median(values), "q1": q[0], "q3": q[2]}


def summarize(runs: list[dict[str, Any]], etas: tuple[float, ...]) -> dict[str, Any]:
    """Per eta_a: quartiles over the seeds of the final and initial plan cost, re-plans, task time."""
    summary = {}
    for eta in etas:
        mine = [r for r in runs if r["eta_a"] == eta]
        if not mine:
            continue
        summary[f"{eta:.2f}"] = {
            "trials": len(mine),
            "final_cost": _quartiles([r["final_cost"] for r in mine]),
            "initial_cost": _quartiles([r["initial_cost"] for r in mine]),
            "replans": _quartiles([float(r["replans"]) for r in mine]),
            "task_time_s": _quartiles([r["task_time_s"] for r in mine]),
        }
    return summary


def _report(config: dict[str, Any], items: list[dict[str, Any]], runs: list[dict[str, Any]]) -> dict[str, Any]:
    order = {_key(item): k for k, item in enumerate(items)}
    runs = sorted(runs, key=lambda r: order.get(_key(r), len(order)))
    etas = tuple(config["etas"])
    return {
        **config,
        "complete": len(runs) == len(items),
        "trials_total": len(items),
        "trials_done": len(runs),
        "summary": summarize(runs, etas),
        "runs": runs,
    }


def _resume(path: Path, config: dict[str, Any]) -> list[dict[str, Any]]:
    """The trials of an earlier report with the same configuration (exit 2 when it differs)."""
    old = read_report_to_resume(
        path, "bench_anytime", lambda old: [k for k in config if k != "machine" and old.get(k) != config[k]]
    )
    if old is None:
        return []
    runs: list[dict[str, Any]] = old.get("runs", [])
    return runs


def main(argv: list[str] | None = None) -> int:
    from robots.parallel import add_engine_arguments, engine_options_from_args, iter_items

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="2 seeds, eta_a 0.8 and 0.97, 1 s budget")
    parser.add_argument(
        "--json",
        dest="json_out",
        type=Path,
        default=Path("bench_anytime.json"),
        help="report path (rewritten per trial)",
    )
    parser.add_argument("--resume", action="store_true", help="keep the trials of an existing --json report")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per eta_a (default 20)")
    parser.add_argument("--budget", type=float, default=None, help="anytime budget per run (s; default 6)")
    parser.add_argument("--etas", type=float, nargs="*", default=None, help="eta_a values (default: the thesis's six)")
    parser.add_argument("--slice", type=float, default=0.25, help="expansion between Eq. 5.1 checks (s)")
    parser.add_argument("--world", default="clutter20_50", help="thesis world name")
    parser.add_argument("--landmarks", type=int, default=7, help="landmarks (base included)")
    parser.add_argument("--engine", default="auto", help="task-planning engine")
    parser.add_argument(
        "--connect-cap", type=float, default=600.0, help="time cap of the initial plan (all pairs connected; s)"
    )
    parser.add_argument(
        "--max-nodes", type=int, default=3000, help="Multi-T-RRT* max_nodes (pruning N_max; 0: no pruning)"
    )
    parser.add_argument(
        "--fork-etas",
        action="store_true",
        help="one initial plan per seed, forked for every eta_a (POSIX; see the module doc)",
    )
    add_engine_arguments(parser)
    args = parser.parse_args(argv)
    if args.fork_etas and not hasattr(os, "fork"):
        parser.error("--fork-etas: this platform has no os.fork")
    _enable_faulthandler()
    for flag, value, low in (
        ("--seeds", args.seeds, 1),
        ("--landmarks", args.landmarks, 2),
        ("--max-nodes", args.max_nodes, 0),
    ):
        if value is not None and value < low:
            parser.error(f"{flag}: expected an integer >= {low}, got {value}")
    for flag, value in (("--budget", args.budget), ("--slice", args.slice), ("--connect-cap", args.connect_cap)):
        if value is not None and not (math.isfinite(value) and value > 0):
            parser.error(f"{flag}: expected a number > 0, got {value}")
    if args.etas is not None and not all(0 < e <= 1 for e in args.etas):
        parser.error(f"--etas: expected values in (0, 1], got {args.etas}")
    check_output_path(args.json_out)

    seeds = args.seeds or (2 if args.quick else 20)
    etas = tuple(args.etas) if args.etas else (0.80, 0.97) if args.quick else ETAS
    budget = args.budget or (1.0 if args.quick else 6.0)
    items = [
        {
            "world": args.world,
            "landmarks": args.landmarks,
            "world_seed": 1,
            "seed": s,
            "eta_a": eta,
            "budget_s": budget,
            "slice_s": args.slice,
            "engine": args.engine,
            "max_nodes": args.max_nodes,
            "connect_cap_s": args.connect_cap,
        }
        for s in range(1, seeds + 1)
        for eta in etas
    ]
    config = {
        "quick": bool(args.quick),
        "world": args.world,
        "landmarks": args.landmarks,
        "seeds": seeds,
        "etas": list(etas),
        "budget_s": budget,
        "slice_s": args.slice,
        "engine": args.engine,
        "pruning": f"max_nodes={args.max_nodes}" if args.max_nodes else "none",
        "pruning_phase": "anytime phase only (the initial plan is made without pruning)",
        "connect_cap_s": args.connect_cap,
        "initial_plan": "one per seed, forked for every eta_a" if args.fork_etas else "one per trial",
        "machine": {"cpus": os.cpu_count(), "note": "shared machine"},
    }
    runs = _resume(args.json_out, config) if args.resume else []
    done = {_key(r) for r in runs}
    todo = [item for item in items if _key(item) not in done]
    if runs:
        print(f"bench_anytime: resuming {args.json_out}: {len(runs)} trials done, {len(todo)} to run", file=sys.stderr)
    write_json_atomic(args.json_out, _report(config, items, runs))
    options = engine_options_from_args(args, "anytime trials")
    try:
        if args.fork_etas:
            groups = [{"trials": [t for t in todo if t["seed"] == s]} for s in sorted({t["seed"] for t in todo})]
            for _, rows in iter_items(run_seed, groups, options):
                runs.extend(rows)
                write_json_atomic(args.json_out, _report(config, items, runs))
        else:
            for _, result in iter_items(run_trial, todo, options):
                runs.append(result)
                write_json_atomic(args.json_out, _report(config, items, runs))
    except KeyboardInterrupt:
        print(
            f"bench_anytime: interrupted; {len(runs)} of {len(items)} trials kept in {args.json_out} "
            "(run again with --resume)",
            file=sys.stderr,
        )
        return 130
    report = _report(config, items, runs)
    write_json_atomic(args.json_out, report)
    print(f"{'eta_a':>6} {'final cost (median [q1, q3])':>32} {'re-plans (median [q1, q3])':>28}")
    for eta, row in report["summary"].items():
        fc, rp = row["final_cost"], row["replans"]
        cost = f"{fc['median']:>14.3f} [{fc['q1']:.3f}, {fc['q3']:.3f}]" if fc["median"] is not None else f"{'-':>14}"
        print(f"{eta:>6} {cost} {rp['median']:>12.1f} [{rp['q1']:.1f}, {rp['q3']:.1f}]")
    print(f"wrote {args.json_out}")
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)
