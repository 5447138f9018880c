"""Fuzz the ompl-tamp command with malformed inputs, each case in its own subprocess.

Generates cases from the strategies of ``tests/fuzz_inputs.py`` (world files in JSON and YAML,
raw bytes, task-point CSVs, scenario folders, argument lists), runs ``python -m ompl_tamp.cli``
on each in its own process (so a segfault or an abort is caught, not only a Python traceback)
and reports::

    {"cases": N, "tracebacks": k, "crashes": k, "timeouts": k, "exit_codes": {...},
     "examples": [{"kind", "argv", "files", "exit_code", "stderr"}, ...], "seed": S, ...}

A *traceback* is a ``Traceback`` on stderr; a *crash* an exit by a signal or an exit code other
than 0, 1, 2; a *timeout* a case still running after ``--case-timeout`` seconds.  Cases run
``--workers`` at a time.  ``--isolation fork`` (the default) forks each case from a parent that
has imported the stack once (milliseconds per case instead of seconds of interpreter start-up;
the case still dies alone); ``--isolation spawn`` starts a fresh ``python -m ompl_tamp.cli`` per
case, exactly as a user would.  Example::

    python scripts/fuzz_cli.py --cases 3000 --seed 7 --json /work/notes/fuzz_cli.json
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

KINDS = ("world", "world_multigoal", "csv", "scenario", "argv")
WEIGHTS = (0.35, 0.1, 0.15, 0.1, 0.3)


PLACEHOLDER = "@CASE@"
"""Stands for the case's folder in generated argument lists (replaced when the case runs)."""


def generate(kind: str, count: int, seed: int) -> list[Any]:
    """``count`` examples of the strategy of ``kind``, drawn by hypothesis from ``seed``."""
    from fuzz_inputs import argv_cases, csv_texts, scenario_cases, world_cases
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hypothesis_seed
    from hypothesis import strategies as st

    folder = Path(PLACEHOLDER)
    strategy = {
        "world": world_cases(),
        "world_multigoal": world_cases(),
        "csv": csv_texts(),
        "scenario": scenario_cases(),
        "argv": argv_cases(folder, folder / "small.json"),
    }[kind]
    drawn: list[Any] = []

    @hypothesis_seed(seed)
    @settings(
        max_examples=count,
        database=None,
        deadline=None,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
    )
    @given(st.data())
    def collect(data: st.DataObject) -> None:
        drawn.append(data.draw(strategy))

    collect()
    return drawn[:count]


def materialise(kind: str, value: Any, folder: Path) -> tuple[list[str], dict[str, str]]:
    """Write the files of one case into ``folder``; return (argv, {file: its first bytes})."""
    from fuzz_inputs import write_case

    shown: dict[str, str] = {}
    if kind in ("world", "world_multigoal"):
        suffix, data = value
        path = folder / f"world{suffix or '.json'}"
        path.write_bytes(data)
        shown[path.name] = data[:300].decode("utf-8", "replace")
        if kind == "world":
            return ["world", "check", str(path)], shown
        return ["multigoal", str(path), "--iterations", "30", "--json", str(folder / "o.json")], shown
    if kind == "csv":
        path = folder / "points.csv"
        path.write_bytes(value)
        shown[path.name] = value[:300].decode("utf-8", "replace")
        return ["rtsp", "A", "--robot", "nosuch", "--no-motion", "--points-file", str(path)], shown
    if kind == "scenario":
        write_case(folder / "cell", value)
        shown.update({k: (v or b"<absent>")[:300].decode("utf-8", "replace") for k, v in value.items()})
        return ["rtsp", str(folder / "cell"), "--robot", "kr6", "--no-motion", "--points", "2"], shown
    (folder / "small.json").write_text(
        '{"bounds": {"low": [0, 0], "high": [20, 20]}, "robot": {"radius": 0.3},'
        ' "landmarks": [[2, 2], [18, 18]], "obstacles": [{"type": "box", "center": [10, 10], "size": [4, 4]}]}'
    )
    return [a.replace(PLACEHOLDER, str(folder)) for a in value], shown


def run_case(argv: list[str], timeout: float) -> tuple[int | None, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONFAULTHANDLER"] = "1"
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "ompl_tamp.cli", *argv],
            env=env,
            capture_output=True,
            text=True,
            errors="replace",
            timeout=timeout,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired as exc:
        err = exc.stderr.decode("utf-8", "replace") if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        return None, err
    return proc.returncode, proc.stderr


def fork_case(argv: list[str], folder: Path) -> tuple[int, Path]:
    """Fork a child that runs ``main(argv)`` with stdout/stderr in files; returns (pid, stderr file)."""
    err_path = folder / "stderr.txt"
    pid = os.fork()
    if pid == 0:  # the child: never returns
        code = 3
        try:
            out_fd = os.open(folder / "stdout.txt", os.O_WRONLY | os.O_CREAT, 0o644)
            err_fd = os.open(err_path, os.O_WRONLY | os.O_CREAT, 0o644)
            os.dup2(out_fd, 1)
            os.dup2(err_fd, 2)
            import traceback

            from ompl_tamp.cli import main as cli_main

            try:
                code = cli_main(argv)
            except BaseException:
                traceback.print_exc()
                code = 3
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)
    return pid, err_path


def run_forked(cases: list[tuple[str, Any]], root: Path, workers: int, timeout: float, bar: Any) -> Any:
    """Yield the finished cases, ``workers`` children at a time (single-threaded parent)."""
    import faulthandler
    import signal

    # the stack, imported once in the parent: what the parser and every command import lazily
    import matplotlib.pyplot  # noqa: F401

    import ompl_ext.multigoal
    import ompl_ext.world_setup  # noqa: F401
    import planners.registry  # noqa: F401
    import robots.generators  # noqa: F401
    import tasks.rtsp.pipeline
    import tasks.rtsp.plot  # noqa: F401
    from ompl_tamp.cli import build_parser
    from robots.arm import cells  # noqa: F401

    build_parser()

    faulthandler.enable()
    running: dict[int, tuple[int, list[str], dict[str, str], Path, float]] = {}
    pending = list(range(len(cases)))
    while pending or running:
        while pending and len(running) < workers:
            index = pending.pop(0)
            folder = root / f"case{index}"
            folder.mkdir()
            kind, value = cases[index]
            argv, shown = materialise(kind, value, folder)
            pid, err_path = fork_case(argv, folder)
            running[pid] = (index, argv, shown, err_path, time.perf_counter())
        pid, status = os.waitpid(-1, os.WNOHANG)
        if pid == 0:
            now = time.perf_counter()
            for child, (index, argv, shown, err_path, started) in list(running.items()):
                if now - started > timeout:
                    os.kill(child, signal.SIGKILL)
                    os.waitpid(child, 0)
                    del running[child]
                    yield _record(cases, index, argv, shown, err_path, None)
            time.sleep(0.005)
            continue
        index, argv, shown, err_path, started = running.pop(pid)
        record = _record(cases, index, argv, shown, err_path, os.waitstatus_to_exitcode(status))
        record["seconds"] = time.perf_counter() - started
        yield record


def _record(cases: Any, index: int, argv: Any, shown: Any, err_path: Path, code: int | None) -> dict[str, Any]:
    """One finished (or, with ``code`` None, timed-out and killed) case with its stderr."""
    err = err_path.read_text(errors="replace") if err_path.exists() else ""
    return {"index": index, "kind": cases[index][0], "argv": argv, "files": shown, "exit_code": code, "stderr": err}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=1000, help="number of cases (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="campaign seed (the same cases for the same seed)")
    parser.add_argument("--json", type=Path, default=None, help="write the report here")
    parser.add_argument("--quick", action="store_true", help="60 cases (a smoke run)")
    parser.add_argument("--workers", type=int, default=2, help="cases run at a time (processes, default 2)")
    parser.add_argument(
        "--isolation",
        choices=("fork", "spawn"),
        default="fork",
        help="fork each case from a parent with the stack imported (fast), or spawn a fresh interpreter",
    )
    parser.add_argument("--case-timeout", type=float, default=120.0, help="seconds before a case counts as hung")
    parser.add_argument("--examples", type=int, default=20, help="failing cases kept in the report")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args()
    if args.quick:
        args.cases = min(args.cases, 60)
    if args.cases < 1 or args.workers < 1 or not args.case_timeout > 0:
        parser.error("--cases and --workers must be >= 1, --case-timeout > 0")
    if args.json is not None:
        from ompl_tamp.output import check_output_file

        try:
            check_output_file(args.json, "--json", suffixes=(".json",))
        except Exception as exc:
            parser.error(str(exc))

    from tqdm import tqdm

    rng = random.Random(args.seed)
    counts = dict.fromkeys(KINDS, 0)
    for kind in rng.choices(KINDS, weights=WEIGHTS, k=args.cases):
        counts[kind] += 1
    cases: list[tuple[str, Any]] = []
    for kind in KINDS:
        if counts[kind]:
            cases += [(kind, value) for value in generate(kind, counts[kind], rng.getrandbits(32))]
    rng.shuffle(cases)
    args.cases = len(cases)  # hypothesis may stop short when a strategy's space is exhausted
    report: dict[str, Any] = {
        "cases": args.cases,
        "tracebacks": 0,
        "crashes": 0,
        "timeouts": 0,
        "exit_codes": {},
        "by_kind": {k: 0 for k in KINDS},
        "examples": [],
        "seed": args.seed,
        "workers": args.workers,
        "case_timeout_s": args.case_timeout,
        "isolation": args.isolation,
    }
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="ompl_tamp_fuzz_") as root:

        def one(index: int) -> dict[str, Any]:
            folder = Path(root) / f"case{index}"
            folder.mkdir()
            kind, value = cases[index]
            argv, shown = materialise(kind, value, folder)
            code, err = run_case(argv, args.case_timeout)
            return {"index": index, "kind": kind, "argv": argv, "files": shown, "exit_code": code, "stderr": err}

        bar = tqdm(
            total=args.cases,
            desc="fuzz ompl-tamp",
            unit="case",
            file=sys.stderr,
            disable=args.quiet or not sys.stderr.isatty(),
        )
        if args.isolation == "fork":
            finished: Any = run_forked(cases, Path(root), args.workers, args.case_timeout, bar)
        else:

            def one(index: int) -> dict[str, Any]:
                folder = Path(root) / f"case{index}"
                folder.mkdir()
                kind, value = cases[index]
                argv, shown = materialise(kind, value, folder)
                code, err = run_case(argv, args.case_timeout)
                return {"index": index, "kind": kind, "argv": argv, "files": shown, "exit_code": code, "stderr": err}

            pool = ThreadPoolExecutor(max_workers=args.workers)  # threads only wait on subprocesses
            finished = (f.result() for f in as_completed([pool.submit(one, i) for i in range(args.cases)]))
        slowest: list[tuple[float, list[str]]] = []
        for case in finished:
            bar.update(1)
            slowest = sorted([*slowest, (case.get("seconds", 0.0), case["argv"])], key=lambda x: -x[0])[:5]
            report["by_kind"][case["kind"]] += 1
            code = case["exit_code"]
            key = "timeout" if code is None else str(code)
            report["exit_codes"][key] = report["exit_codes"].get(key, 0) + 1
            problem = None
            if code is None:
                report["timeouts"] += 1
                problem = "timeout"
            elif code < 0 or code not in (0, 1, 2):
                report["crashes"] += 1
                problem = "crash"
            elif "Traceback" in case["stderr"]:
                report["tracebacks"] += 1
                problem = "traceback"
            if problem and len(report["examples"]) < args.examples:
                case["problem"] = problem
                case["stderr"] = case["stderr"][-3000:]
                report["examples"].append(case)
                bar.write(f"{problem}: {case['argv']}")
        bar.close()
        report["slowest_cases"] = [{"seconds": t, "argv": a} for t, a in slowest]
    report["elapsed_s"] = time.perf_counter() - started
    report["examples"].sort(key=lambda c: c["index"])
    text = json.dumps(report, indent=1)
    if args.json is not None:
        from ompl_tamp.output import write_text

        write_text(args.json, text + "\n")
    summary = {k: report[k] for k in ("cases", "tracebacks", "crashes", "timeouts", "exit_codes", "elapsed_s")}
    print(json.dumps(summary))
    return 0 if not (report["tracebacks"] or report["crashes"] or report["timeouts"]) else 1


if __name__ == "__main__":
    sys.exit(main())
