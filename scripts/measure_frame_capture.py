"""What ``ompl-tamp multigoal --gif`` costs the planner: CPU time of the same seeded run without
the animation (the termination condition of the command before it had one, and with frame capture
off), and with ``--frames N`` snapshots taken.

Each variant plans the same world with the same seed for a fixed number of iterations (so every
variant does the same search: snapshots only read the planner), in this process, interleaved over
``--repeats`` rounds; the CPU time of the solve (``time.process_time``, robust on a shared
machine, unlike wall time) is compared as medians of per-round ratios.  Rendering is not planning
time and is not counted (it happens after the run).

    python scripts/measure_frame_capture.py --json /work/notes/s6_frame_capture.json
    python scripts/measure_frame_capture.py --quick
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from ompl_tamp.output import write_json


def _solve(world: Any, seed: int, iterations: int, variant: str, frames: int) -> dict[str, Any]:
    from ompl import base as ob

    from ompl_ext.multigoal import make_disc_problem
    from planners.registry import allocate_planner
    from tasks.multigoal_animation import FrameOptions, FrameRecorder

    problem = make_disc_problem(world)
    planner = allocate_planner("multi-trrt-star", problem.si, seed)
    planner.set_param("initial_temperature", 0.1)
    planner.set_param("max_iterations", iterations)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    recorder = FrameRecorder(planner, FrameOptions(max_frames=frames), budget_iterations=iterations)
    seconds = math.inf
    started = time.perf_counter()

    if variant == "before":  # the command's condition before --gif existed

        def stop() -> bool:
            return time.perf_counter() - started >= seconds
    elif variant == "off":  # --gif not given: the command's recorder is None
        absent: FrameRecorder | None = None

        def stop() -> bool:
            elapsed = time.perf_counter() - started
            if absent is not None:
                absent.poll()
            return elapsed >= seconds
    else:

        def stop() -> bool:
            elapsed = time.perf_counter() - started
            recorder.poll()
            return elapsed >= seconds

    ptc = ob.PlannerTerminationCondition(stop)
    cpu = time.process_time()
    recorder.start()
    planner.solve(ptc)
    if variant == "on":
        recorder.finish(planner.result())
    cpu = time.process_time() - cpu
    del ptc
    result = planner.result()
    return {
        "cpu_s": cpu,
        "capture_s": recorder.capture_time_s if variant == "on" else 0.0,
        "frames": len(recorder.frames),
        "nodes": int(result.nodes),
        "mean_pair_cost": result.mean_pair_cost(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="3 rounds of 4000 iterations")
    parser.add_argument("--json", type=Path, default=None, help="write the measurements here")
    parser.add_argument("--world", default="clutter25_100", help="thesis world name")
    parser.add_argument("--landmarks", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=None, help="iterations per run (default 15000)")
    parser.add_argument("--frames", type=int, default=40, help="--frames of the 'on' variant")
    parser.add_argument("--repeats", type=int, default=None, help="interleaved rounds (default 5)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    from ompl_tamp.errors import InvalidInputError
    from ompl_tamp.output import check_output_file

    try:
        check_output_file(args.json, "--json", suffixes=(".json",))
    except InvalidInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from tqdm import tqdm

    from ompl_ext.logs import set_ompl_log_level
    from robots.generators import thesis_world

    set_ompl_log_level("error")
    iterations = args.iterations or (4000 if args.quick else 15000)
    repeats = args.repeats or (3 if args.quick else 5)
    world = thesis_world(args.world, landmarks=args.landmarks, seed=0)
    variants = ("before", "off", "on")
    rounds: list[dict[str, dict[str, Any]]] = []
    bar = tqdm(
        total=repeats * len(variants), desc="runs", file=sys.stderr, disable=args.quiet or not sys.stderr.isatty()
    )
    for _ in range(repeats):
        row = {}
        for variant in variants:
            row[variant] = _solve(world, args.seed, iterations, variant, args.frames)
            bar.update(1)
        rounds.append(row)
    bar.close()
    same = all(r[v]["nodes"] == r["before"]["nodes"] for r in rounds for v in variants)

    def ratio(a: str, b: str) -> dict[str, float]:
        values = [r[a]["cpu_s"] / r[b]["cpu_s"] for r in rounds]
        return {"median": statistics.median(values), "min": min(values), "max": max(values)}

    out = {
        "world": args.world,
        "landmarks": args.landmarks,
        "iterations": iterations,
        "frames": args.frames,
        "repeats": repeats,
        "seed": args.seed,
        "same_search": same,
        "median_cpu_s": {v: statistics.median(r[v]["cpu_s"] for r in rounds) for v in variants},
        "off_vs_before": ratio("off", "before"),
        "on_vs_off": ratio("on", "off"),
        "median_capture_s": statistics.median(r["on"]["capture_s"] for r in rounds),
        "rounds": rounds,
        "machine": "shared (CPU time of this process; other processes ran beside it)",
    }
    print(
        f"{args.world}, {iterations} iterations, {repeats} rounds: CPU s median "
        f"before {out['median_cpu_s']['before']:.2f}, "
        f"off {out['median_cpu_s']['off']:.2f}, on ({args.frames} frames) {out['median_cpu_s']['on']:.2f}; "
        f"off / before {out['off_vs_before']['median']:.3f}, on / off {out['on_vs_off']['median']:.3f} "
        f"(capture {out['median_capture_s']:.3f} s); same search: {same}"
    )
    if args.json is not None:
        write_json(args.json, out)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
