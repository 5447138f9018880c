"""Dynamic re-planning while driving (thesis 5.5.3, Table 5.2): DA-TPP vs re-planning from scratch vs hindsight.

Seeded runs over the built-in office world (thesis Fig. 5.12-like, 5 unknown obstacles) and
variants of the thesis clutter worlds with 4 of their obstacles unknown.  Each run simulates
the same world and planner seed three ways, with the same planners, budgets, sensor and speed:

* DA-TPP: local correction (Algorithm 2) -> Eq. 5.2 (eta_d = 1.05) -> global re-plan
  (Algorithm 3) on the motion layer given by ``--motion`` (``repair``: the tree repair
  operations; ``scratch``: new planners at every event; ``auto``: repair when available -
  the JSON records which), with anytime improvement (eta_a = 0.95) between events;
* (a) from scratch: every event is a new Multi-T-RRT* plus task plan at the robot's position
  (the robot waits for it), same anytime improvement;
* (b) hindsight: the plan made knowing every obstacle from the start (its tour length).

Speed and sensor scale with the world (speed 1.5 % of the extent per second: the P3DX's
0.15 m/s in the 10 m office; sensor range 30 %: 3 m, 240 degrees).  Targets (issue 13): local
correction median <= 50 ms; global re-plan mean <= 0.3 x the initial planning time and <= 0.3 x
re-planning from scratch; executed length <= 1.10 x hindsight (median) and shorter than (a)'s
(median); zero collisions; every reachable landmark visited; the robot never waits longer than
the local-correction budget.  Planner times are CPU time of the worker process
(``time.process_time``: the simulated waits are charged from it, and the machine is shared);
compare within a run.  ``--office-runs N --clutter-runs M`` interleaves N office and M clutter
variants (the issue's "office world AND generated worlds").

A DA-TPP global re-plan has a deadline (the robot drives to its virtual landmark meanwhile,
``--replan-deadline``) and may leave landmarks it has not connected yet to the growth while the
robot drives; ``global_replan_total_*`` adds that later planner time to each re-plan (the
like-for-like comparison with (a), whose re-plan connects everything before the robot moves).
Every wait of the robot is in the run's ``waits`` with its cause; ``replan_phases`` says where
each re-plan's time went (repair, virtual landmark, growth, checks).

The ``--json`` report is rewritten atomically after every finished run (``complete``,
``runs_done`` / ``runs_total``, the ``config`` it was made with); ``--resume`` keeps the runs of
an existing report made with the same configuration and runs only the missing ones (a run that
ended in ``ERROR`` is run again), so an interrupted benchmark loses one run per worker at most.
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from _bench_common import check_output_path, read_report_to_resume, write_json_atomic

faulthandler.enable()

KPIS = (
    "initial_length",
    "executed_length",
    "hindsight_length",
    "collisions",
    "local_corrections",
    "global_replans",
    "initial_planning_time_s",
    "mean_local_correction_s",
    "mean_global_replan_s",
    "max_wait_s",
)


ITEM_KEYS = ("world", "world_seed", "seed")
"""The fields of a work item that identify a run (``--resume`` skips the runs already in the report)."""


def _key(row: dict[str, Any]) -> tuple[Any, ...]:
    return tuple(row["item"][k] for k in ITEM_KEYS) if "item" in row else ()


def _resume(path: Path, config: dict[str, Any]) -> list[dict[str, Any]]:
    """The finished runs of an earlier report with the same configuration (exit 2 when it differs)."""

    def differences(old: dict[str, Any]) -> list[str]:
        old_config = old.get("config")
        if old_config is None:
            return ["no config recorded"]
        return sorted(k for k in set(config) | set(old_config) if old_config.get(k) != config.get(k))

    old = read_report_to_resume(path, "bench_dynamic_tour", differences)
    if old is None:
        return []
    return [r for r in old.get("runs", []) if r.get("status") != "ERROR" and _key(r)]


def _world(item: dict[str, Any]) -> Any:
    from robots.generators import thesis_world
    from robots.office_world import office_world, with_unknown_obstacles

    if item["world"] == "office":
        return office_world(item["world_seed"], landmarks=item["landmarks"])
    base = thesis_world(item["world"], landmarks=item["landmarks"], seed=item["world_seed"])
    return with_unknown_obstacles(base, 4, item["world_seed"])


def run_item(item: dict[str, Any]) -> dict[str, Any]:
    """One seeded world: DA-TPP, from scratch, hindsight (module level for the Dask workers).

    An exception is recorded in the row (``status: ERROR``) and counted in the summary."""
    import traceback

    try:
        return _run_item(item)
    except Exception as exc:
        return {
            "item": {k: item[k] for k in ITEM_KEYS},
            "world": item["world"],
            "world_seed": item["world_seed"],
            "seed": item["seed"],
            "status": "ERROR",
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": traceback.format_exc(limit=6),
        }


def _run_item(item: dict[str, Any]) -> dict[str, Any]:
    from ompl_ext.logs import set_ompl_log_level
    from tasks.tpp.motion import MotionOptions, ScratchMotionLayer
    from tasks.tpp.repairing import make_motion_layer
    from tasks.tpp.tour import TourOptions, hindsight_length, run_tour

    set_ompl_log_level("error")
    world = _world(item)
    extent = float(max(world.extent))
    motion_options = MotionOptions(
        connect_time_s=item["connect_s"],
        correction_time_s=item["correction_s"],
        range=0.025 * extent,
        max_nodes=item["max_nodes"],
    )
    common = {
        "engine": item["engine"],
        "eta_a": 0.95,
        "eta_d": 1.05,
        "speed": 0.015 * extent,
        "seed": item["seed"],
        "anytime_share": item["anytime_share"],
        # a global re-plan after a failed local correction stands the robot still for at most the
        # local-correction budget, then returns once the robot can go on (tasks.tpp.tour)
        "wait_budget_s": item["wait_budget_s"],
        "replan_deadline_s": item["replan_deadline_s"],
    }
    started, cpu_started = time.perf_counter(), time.process_time()
    motion, layer = make_motion_layer(item["motion"], world, item["seed"], motion_options)
    ours = run_tour(world, motion, TourOptions(policy="da-tpp", **common))
    scratch = run_tour(
        world, ScratchMotionLayer(world, item["seed"], motion_options), TourOptions(policy="from-scratch", **common)
    )
    hind = hindsight_length(world, item["seed"], motion_options, item["engine"])
    reachable = list(range(1, len(world.landmarks)))  # the office and clutter variants keep all reachable

    def kpis(result: Any) -> dict[str, Any]:
        data = result.to_json()
        data.pop("executed_path")
        data["visited_all"] = sorted(set(result.executed_order[1:-1])) == reachable and result.executed_order[-1] == 0
        data["local_correction_s"] = [e.duration_s for e in result.events if e.kind == "local_correction"]
        data["global_replan_s"] = [
            e.duration_s for e in result.events if e.kind in ("global_replan", "replan_from_scratch")
        ]
        return data

    row = {
        "item": {k: item[k] for k in ITEM_KEYS},
        "world": world.name,
        "seed": item["seed"],
        "motion_layer": layer,
        **kpis(ours),
    }
    row["hindsight_length"] = hind
    row["from_scratch"] = kpis(scratch)
    row["wall_s"] = time.perf_counter() - started
    row["cpu_s"] = time.process_time() - cpu_started
    return row


def _median(values: list[float]) -> float | None:
    finite = [v for v in values if v is not None]
    return statistics.median(finite) if finite else None


def summarise(all_runs: list[dict[str, Any]], correction_budget: float) -> dict[str, Any]:
    runs = [r for r in all_runs if r["status"] != "ERROR"]
    errors = len(all_runs) - len(runs)
    if not runs:
        return {"medians": {}, "targets": {}, "numbers": {"errors": errors}}
    local = [t for r in runs for t in r["local_correction_s"]]
    glob = [t for r in runs for t in r["global_replan_s"]]
    scratch_glob = [t for r in runs for t in r["from_scratch"]["global_replan_s"]]
    initial = [r["initial_planning_time_s"] for r in runs]
    ratio_h = [r["executed_length"] / r["hindsight_length"] for r in runs if r["hindsight_length"]]
    ratio_a = [
        r["executed_length"] / r["from_scratch"]["executed_length"]
        for r in runs
        if r["from_scratch"]["executed_length"]
    ]
    mean = statistics.fmean
    med: dict[str, Any] = {k: _median([r[k] for r in runs]) for k in KPIS}
    med["from_scratch"] = {k: _median([r["from_scratch"][k] for r in runs]) for k in KPIS if k != "hindsight_length"}
    med.update(
        local_correction_s=_median(local),
        executed_over_hindsight=_median(ratio_h),
        executed_over_from_scratch=_median(ratio_a),
    )
    targets = {
        "local_correction_median_le_50ms": (statistics.median(local) <= 0.05) if local else None,
        "global_replan_mean_le_0.3x_initial": (mean(glob) <= 0.3 * mean(initial)) if glob else None,
        "global_replan_mean_le_0.3x_from_scratch": (mean(glob) <= 0.3 * mean(scratch_glob))
        if glob and scratch_glob
        else None,
        "executed_le_1.10x_hindsight_median": (statistics.median(ratio_h) <= 1.10) if ratio_h else None,
        "executed_shorter_than_from_scratch_median": (statistics.median(ratio_a) < 1.0) if ratio_a else None,
        "zero_collisions_every_run": all(r["collisions"] == 0 for r in runs) and not errors,
        "every_reachable_landmark_visited": all(r["visited_all"] for r in runs) and not errors,
        "max_wait_le_local_correction_budget": all(r["max_wait_s"] <= correction_budget for r in runs),
    }
    total = [t for r in runs for t in r.get("global_replan_total_s", [])]
    waits = [w for r in runs for w in r.get("waits", [])]
    causes = sorted({w["cause"] for w in waits})
    phases = [p for r in runs for p in r.get("replan_phases", [])]
    phase_keys = ("repair", "virtual_landmark", "growth", "checks", "total")
    numbers = {
        "runs": len(all_runs),
        "errors": errors,
        # a tour that hit a bound of tasks.tpp.tour (max_events, max_steps) ends ABORTED, its
        # reason in the run's abort_reason; counted here and failing every_reachable_landmark_visited
        "aborted": [
            {"world": r["world"], "seed": r["seed"], "policy": policy, "reason": row.get("abort_reason", "")}
            for r in runs
            for policy, row in (("da-tpp", r), ("from_scratch", r["from_scratch"]))
            if row.get("status") == "ABORTED"
        ],
        "local_correction_median_s": statistics.median(local) if local else None,
        "global_replan_mean_s": mean(glob) if glob else None,
        "initial_planning_mean_s": mean(initial),
        "from_scratch_replan_mean_s": mean(scratch_glob) if scratch_glob else None,
        "global_over_initial": mean(glob) / mean(initial) if glob else None,
        "global_over_from_scratch": mean(glob) / mean(scratch_glob) if glob and scratch_glob else None,
        "max_wait_s": max(r["max_wait_s"] for r in runs),
        "from_scratch_max_wait_s": max(r["from_scratch"]["max_wait_s"] for r in runs),
        "global_replan_total_mean_s": mean(total) if total else None,
        "global_total_over_initial": mean(total) / mean(initial) if total else None,
        "global_total_over_from_scratch": mean(total) / mean(scratch_glob) if total and scratch_glob else None,
        "replans_left_tasks_to_the_drive": sum(1 for p in phases if not p.get("all_connected", True)),
        "replan_phase_mean_s": {k: mean([p[k] for p in phases]) for k in phase_keys} if phases else None,
        "waits_by_cause": {
            c: {
                "count": sum(w["cause"] == c for w in waits),
                "max_s": max(w["duration_s"] for w in waits if w["cause"] == c),
                "over_budget": sum(w["cause"] == c and w["duration_s"] > correction_budget for w in waits),
            }
            for c in causes
        },
        "from_scratch_collisions": sum(r["from_scratch"]["collisions"] for r in runs),
        "local_corrections_failed": sum(
            e["kind"] == "local_correction" and ": FAILED" in e["detail"] for r in runs for e in r["events"]
        ),
        "waits": len(waits),
        "waits_over_budget": sum(w["duration_s"] > correction_budget for w in waits),
        "waits_over_budget_without_detail": sum(
            w["duration_s"] > correction_budget and not w.get("detail") for w in waits
        ),
        "longest_waits": [
            {"world": r["world"], "seed": r["seed"], **w}
            for r, w in sorted(((r, w) for r in runs for w in r.get("waits", [])), key=lambda rw: -rw[1]["duration_s"])[
                :5
            ]
        ],
    }
    return {"medians": med, "targets": targets, "numbers": numbers}


def summarise_by_world(all_runs: list[dict[str, Any]], correction_budget: float) -> dict[str, Any]:
    """:func:`summarise` over all runs, plus its targets and numbers per kind of world (office, clutter)."""
    out = summarise(all_runs, correction_budget)
    kinds: dict[str, list[dict[str, Any]]] = {}
    for run in all_runs:
        kinds.setdefault("office" if str(run["world"]).startswith("office") else "clutter", []).append(run)
    out["by_world"] = {kind: summarise(rows, correction_budget) for kind, rows in sorted(kinds.items())}
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="2 runs (one office, one clutter), short budgets")
    parser.add_argument(
        "--json", type=Path, default=None, help="write the runs and medians here (rewritten after every run)"
    )
    parser.add_argument(
        "--resume", action="store_true", help="keep the runs of an existing --json report made with the same flags"
    )
    parser.add_argument("--runs", type=int, default=None, help="number of runs (default 50: 35 office + 15 clutter)")
    parser.add_argument("--motion", choices=("auto", "repair", "scratch"), default="auto", help="DA-TPP's motion layer")
    parser.add_argument("--engine", default="auto", help="task-planning engine")
    parser.add_argument("--landmarks", type=int, default=6, help="landmarks per world (base included)")
    parser.add_argument(
        "--worlds",
        choices=("mixed", "office"),
        default="mixed",
        help="mixed: 7 office variants and 3 clutter variants in every 10 runs; office: office variants only",
    )
    parser.add_argument(
        "--correction-budget",
        type=float,
        default=0.05,
        help="local-correction budget the robot may wait (s; the target's 50 ms)",
    )
    parser.add_argument(
        "--replan-deadline",
        type=float,
        default=0.5,
        help="longest deadline (s) of a DA-TPP global re-plan while the robot drives (TourOptions.replan_deadline_s)",
    )
    parser.add_argument(
        "--office-runs",
        type=int,
        default=None,
        help="office variants (seeds 0..N-1); with --clutter-runs instead of --runs/--worlds, interleaved",
    )
    parser.add_argument(
        "--clutter-runs",
        type=int,
        default=None,
        help="clutter variants (seeds 0..N-1, clutter25_100 and clutter20_50 alternating), "
        "interleaved with the office ones",
    )
    parser.add_argument(
        "--office-first",
        action="store_true",
        help="with --office-runs/--clutter-runs: every office variant before the clutter ones (not interleaved)",
    )
    parser.add_argument("--max-nodes", type=int, default=0, help="Multi-T-RRT* max_nodes (pruning N_max)")
    parser.add_argument("--workers", type=int, default=None, help="Dask worker processes (default: one per core)")
    parser.add_argument("--serial", action="store_true", help="run in this process")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--summarise",
        default=None,
        metavar="JSON",
        help="recompute the medians and targets of the runs in an existing JSON (e.g. a run "
        "stopped early) and write them back to it",
    )
    args = parser.parse_args(argv)
    from robots.parallel import EngineOptions, iter_items

    if args.summarise:
        path = Path(args.summarise)
        data = json.loads(path.read_text(encoding="utf-8"))
        data.update(summarise_by_world(data["runs"], args.correction_budget))
        path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        _print_summary(data)
        return 0

    count = args.runs or (2 if args.quick else 50)
    worlds: list[tuple[str, int]] = []
    if args.office_runs is not None or args.clutter_runs is not None:
        office_n, clutter_n = args.office_runs or 0, args.clutter_runs or 0
        office_list = [("office", k) for k in range(office_n)]
        clutter_list = [("clutter20_50" if k % 2 else "clutter25_100", k) for k in range(clutter_n)]
        # interleaved in proportion (so that a run stopped early still covers both kinds), or
        # every office variant first
        keyed = [(0.0 if args.office_first else k / max(1, office_n), 0, k, w) for k, w in enumerate(office_list)]
        keyed += [(1.0 if args.office_first else k / max(1, clutter_n), 1, k, w) for k, w in enumerate(clutter_list)]
        worlds = [w for *_, w in sorted(keyed)]
    else:
        for k in range(count):
            office = args.worlds == "office" or k % 10 < 7
            worlds.append(("office" if office else ("clutter20_50" if k % 2 else "clutter25_100"), k))
    items = []
    for name, k in worlds:
        items.append(
            {
                "world": name,
                "world_seed": k,
                "seed": k + 1,
                "landmarks": args.landmarks,
                "motion": args.motion,
                "engine": args.engine,
                "connect_s": 30.0 if args.quick else 120.0,
                "correction_s": 10.0,
                "max_nodes": args.max_nodes,
                "anytime_share": 0.05,
                "wait_budget_s": args.correction_budget,
                "replan_deadline_s": args.replan_deadline,
            }
        )
    # the settings every run shares (a resumed report must have been made with the same ones); the
    # runs are matched by their ITEM_KEYS, so a resumed run may ask for more or fewer worlds
    config = {k: v for k, v in items[0].items() if k not in ITEM_KEYS} if items else {}
    wanted = {tuple(item[k] for k in ITEM_KEYS) for item in items}
    if args.resume and not args.json:
        parser.error("--resume needs --json")
    if args.json:
        check_output_path(args.json)
    runs: list[dict[str, Any]] = _resume(args.json, config) if args.resume and args.json else []
    runs = [r for r in runs if _key(r) in wanted]
    done = {_key(r) for r in runs}
    todo = [item for item in items if tuple(item[k] for k in ITEM_KEYS) not in done]
    if runs:
        print(f"bench_dynamic_tour: resuming {args.json}: {len(runs)} runs done, {len(todo)} to run", file=sys.stderr)
    out: dict[str, Any] = {
        "machine": {"cpus": os.cpu_count(), "note": "shared machine; compare within this run", "code": _code_version()},
        "config": config,
        "complete": False,
        "runs_total": len(items),
        "runs_done": len(runs),
        "runs": runs,
    }

    def write() -> None:
        if args.json:
            out["runs_done"] = len(runs)
            out["complete"] = len(runs) == len(items)
            if runs:  # the medians and targets of the runs so far, so that a stopped run is readable
                out.update(summarise_by_world(runs, args.correction_budget))
            write_json_atomic(args.json, out, allow_nan=True)

    write()
    options = EngineOptions(
        workers=args.workers, serial=args.serial, progress=False if args.quiet else None, description="tours"
    )
    try:
        for _, row in iter_items(run_item, todo, options):
            runs.append(row)
            write()  # a crash loses the runs in flight at most
    except KeyboardInterrupt:
        print(
            f"bench_dynamic_tour: interrupted; {len(runs)} of {len(items)} runs kept in {args.json} "
            "(run again with --resume)",
            file=sys.stderr,
        )
        return 130
    out.update(summarise_by_world(runs, args.correction_budget))
    write()
    _print_summary(out)
    return 0


def _code_version() -> str | None:
    """The git commit of the code that ran (with ``+dirty`` for uncommitted changes), if known."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return commit + ("+dirty" if dirty else "")


def _print_summary(out: dict[str, Any]) -> None:
    runs = out["runs"]
    n = out["numbers"]
    layers = sorted({r["motion_layer"] for r in runs if "motion_layer" in r})
    print(f"{len(runs)} runs, DA-TPP motion layer(s): {layers}")
    for key, value in n.items():
        print(f"  {key}: {value if not isinstance(value, float) else round(value, 4)}")
    print(
        "medians:",
        {k: (round(v, 3) if isinstance(v, float) else v) for k, v in out["medians"].items() if k != "from_scratch"},
    )
    print("targets:", out["targets"])
    for kind, part in out.get("by_world", {}).items():
        print(f"{kind}: {part['numbers'].get('runs')} runs; targets: {part['targets']}")


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)
