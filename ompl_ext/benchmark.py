"""Glue over ``ompl.tools.Benchmark``: our Python planners and OMPL's C++ planners side by side.

``run_benchmark`` runs every planner on the same ``SimpleSetup`` (same problem, objective and
validity checker), seeds OMPL before every run when the request has a seed (each run is one
case: its result does not depend on the runs before it in the process), writes OMPL's
benchmark log, converts it to the SQLite database that
Planner Arena (plannerarena.org) reads, and returns a per-planner summary read back from that
database.  Python planners must not override ``getPlannerData`` (Benchmark calls it from C++;
a Python override aborts the interpreter in OMPL 2.0.1) — :class:`ompl_ext.planner_base.TampPlanner`
does not.
"""

from __future__ import annotations

import contextlib
import io
import logging
import math
import sqlite3
import statistics
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ompl import base as ob
from ompl import geometric as og
from ompl import tools as ot
from ompl import util as ou

from robots.errors import InvalidInputError

logger = logging.getLogger(__name__)

__all__ = [
    "ARENA_TABLES",
    "BenchmarkRequest",
    "ExternalRun",
    "PlannerSummary",
    "add_external_runs",
    "case_seed",
    "log_to_database",
    "reseed_ompl",
    "run_benchmark",
    "set_run_costs",
    "summarize_database",
]

PlannerAllocator = Callable[[ob.SpaceInformation], ob.Planner]


@dataclass(frozen=True)
class BenchmarkRequest:
    """What each planner gets per run."""

    max_time_s: float = 1.0
    """Time limit of one run (s)."""
    runs: int = 10
    """Runs per planner."""
    max_memory_mb: float = 4096.0
    """Memory limit of one run (MB), as OMPL's Benchmark understands it."""
    time_between_updates_s: float = 0.05
    """Sampling period of progress properties (s)."""
    simplify: bool = False
    """Whether OMPL simplifies each solution after the run (off: measure the planner alone)."""
    seed: int | None = None
    """Seed of run r of the k-th planner: ``case_seed(seed, k, r)``, set just before that run
    (:func:`reseed_ompl`); ``None``: OMPL's own seeding (one stream through all runs)."""

    def __post_init__(self) -> None:
        if not (self.max_time_s > 0 and math.isfinite(self.max_time_s)):
            raise InvalidInputError(f"max_time_s: expected a finite number > 0, got {self.max_time_s}")
        if self.runs < 1:
            raise InvalidInputError(f"runs: expected at least 1, got {self.runs}")


def case_seed(*parts: int) -> int:
    """A positive 31-bit seed from integers (a world seed, a pair or run index, ...).

    Different tuples give different seeds with high probability; OMPL rejects the seed 0.
    """
    import hashlib

    digest = hashlib.blake2b(",".join(str(int(p)) for p in parts).encode(), digest_size=4).digest()
    return int.from_bytes(digest, "little") % (2**31 - 2) + 1


def reseed_ompl(seed: int) -> None:
    """Seed OMPL's seed generator before one benchmark case.

    OMPL's ``RNG.setSeed`` reseeds the generator that seeds every RNG created afterwards (each
    planner's samplers are created at its first solve after ``clear()``), so a case seeded
    this way repeats exactly whatever ran before it in the process.  OMPL logs "Random number
    generation already started" on a reseed because RNGs created earlier keep their streams;
    that is the intended use here, so the message is silenced for this one call.
    """
    if not 0 < int(seed) < 2**32:
        raise InvalidInputError(f"seed: expected an integer in 1..2**32-1 (OMPL rejects 0), got {seed}")
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed))
    finally:
        ou.setLogLevel(level)


@dataclass(frozen=True)
class PlannerSummary:
    """Medians over the runs of one planner, read from the benchmark database."""

    planner: str
    runs: int
    solved: int
    exact: int
    median_time_s: float
    median_best_cost: float | None


def log_to_database(log_paths: Sequence[str | Path], db_path: str | Path) -> Path:
    """Convert OMPL benchmark logs into a Planner Arena SQLite database (appends if it exists)."""
    for path in log_paths:
        if not Path(path).is_file():
            raise InvalidInputError(f"benchmark log: expected an existing file, got '{path}'")
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured):  # the converter prints progress lines
        ot.readBenchmarkLog(str(db_path), [str(p) for p in log_paths], False)
    for line in captured.getvalue().splitlines():
        logger.debug("readBenchmarkLog: %s", line)
    return Path(db_path)


ARENA_TABLES = ("experiments", "plannerConfigs", "runs", "progress", "enums")
"""The tables of a Planner Arena database (``ompl_benchmark_statistics.py`` / ``ot.readBenchmarkLog``)."""


@dataclass(frozen=True)
class ExternalRun:
    """One run of a planner that did not run under ``ompl.tools.Benchmark`` (e.g. one pair of a
    multi-goal planner's shared search), in the columns Planner Arena reads."""

    time_s: float
    """The run's time (the ``runs.time`` column; say in the planner's settings what it means)."""
    best_cost: float | None
    """Cost of the solution under the experiment's objective; None: not solved."""
    exact: bool = True
    iterations: int | None = None
    graph_states: int | None = None
    memory_mb: float | None = None
    solution_length: float | None = None
    solution_segments: int | None = None
    progress: tuple[tuple[float, float | None], ...] = ()
    """(time, best cost) samples for the ``progress`` table."""


def add_external_runs(
    db_path: str | Path, experiment: str, planner: str, settings: Mapping[str, object], runs: Sequence[ExternalRun]
) -> int:
    """Add ``runs`` of ``planner`` (a new ``plannerConfigs`` row with ``settings`` in OMPL's
    ``key = value\n;`` form) to the experiment named ``experiment`` of a Planner Arena database.

    Returns the number of runs added.  Raises :class:`InvalidInputError` when the database lacks
    the experiment or the Planner Arena tables.
    """
    connection = sqlite3.connect(str(db_path))
    try:
        tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        missing = [t for t in ARENA_TABLES if t not in tables]
        if missing:
            raise InvalidInputError(
                f"Planner Arena database {db_path}: expected the tables {missing}, found {sorted(tables)}"
            )
        row = connection.execute("SELECT id FROM experiments WHERE name = ?", (experiment,)).fetchone()
        if row is None:
            names = [r[0] for r in connection.execute("SELECT name FROM experiments")]
            raise InvalidInputError(f"Planner Arena database {db_path}: no experiment '{experiment}' (has {names})")
        experiment_id = int(row[0])
        status = {
            str(d).lower(): int(v)
            for v, d in connection.execute("SELECT value, description FROM enums WHERE name='status'")
        }
        exact_code = next((v for d, v in status.items() if d.startswith("exact")), None)
        approximate_code = next((v for d, v in status.items() if d.startswith("approximate")), None)
        timeout_code = next((v for d, v in status.items() if "timeout" in d), None)
        text = "".join(f"{key} = {value}\n;" for key, value in settings.items())
        cursor = connection.execute("INSERT INTO plannerConfigs (name, settings) VALUES (?, ?)", (planner, text))
        planner_id = int(cursor.lastrowid or 0)
        columns = {r[1] for r in connection.execute("PRAGMA table_info(runs)")}
        progress_columns = {r[1] for r in connection.execute("PRAGMA table_info(progress)")}
        for run in runs:
            solved = run.best_cost is not None and math.isfinite(run.best_cost)
            values: dict[str, object] = {
                "experimentid": experiment_id,
                "plannerid": planner_id,
                "solved": int(solved),
                "status": (exact_code if run.exact else approximate_code) if solved else timeout_code,
                "time": float(run.time_s),
                "best_cost": float(run.best_cost) if solved and run.best_cost is not None else None,
                "approximate_solution": int(solved and not run.exact),
                "correct_solution": int(solved),
                "iterations": run.iterations,
                "graph_states": run.graph_states,
                "memory": run.memory_mb,
                "solution_length": run.solution_length,
                "solution_segments": run.solution_segments,
            }
            kept = {k: v for k, v in values.items() if k in columns}
            cursor = connection.execute(
                f"INSERT INTO runs ({', '.join(kept)}) VALUES ({', '.join('?' for _ in kept)})", tuple(kept.values())
            )
            run_id = int(cursor.lastrowid or 0)
            if "best_cost" in progress_columns:
                seen: set[float] = set()
                for t, cost in run.progress:
                    if t in seen:  # (runid, time) is the primary key
                        continue
                    seen.add(t)
                    connection.execute(
                        "INSERT INTO progress (runid, time, best_cost) VALUES (?, ?, ?)", (run_id, float(t), cost)
                    )
        total_runs = connection.execute("SELECT COUNT(*) FROM runs WHERE experimentid = ?", (experiment_id,)).fetchone()
        logger.debug("experiment %s now holds %s runs", experiment, total_runs[0])
        connection.commit()
    finally:
        connection.close()
    return len(runs)


def set_run_costs(db_path: str | Path, experiment: str, planner: str, costs: Sequence[float | None]) -> int:
    """Write ``costs`` (in run order) into ``runs.best_cost`` of ``planner``'s runs in
    ``experiment`` where the log had none (a Python planner's runs, see :func:`run_benchmark`);
    adds the column when no planner of the database reported one.  Returns the rows changed."""
    connection = sqlite3.connect(str(db_path))
    try:
        columns = {r[1] for r in connection.execute("PRAGMA table_info(runs)")}
        if "best_cost" not in columns:
            connection.execute("ALTER TABLE runs ADD COLUMN best_cost REAL")
        ids = [
            int(r[0])
            for r in connection.execute(
                "SELECT runs.id FROM runs JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id"
                " JOIN experiments ON runs.experimentid = experiments.id"
                " WHERE experiments.name = ? AND plannerConfigs.name = ? ORDER BY runs.id",
                (experiment, planner),
            )
        ]
        if len(ids) != len(costs):
            raise InvalidInputError(
                f"set_run_costs: {experiment}/{planner} has {len(ids)} runs in {db_path}, got {len(costs)} costs"
            )
        changed = 0
        for run_id, cost in zip(ids, costs, strict=True):
            if cost is not None and math.isfinite(cost):
                changed += connection.execute(
                    "UPDATE runs SET best_cost = ? WHERE id = ? AND best_cost IS NULL", (float(cost), run_id)
                ).rowcount
        connection.commit()
    finally:
        connection.close()
    return changed


def summarize_database(db_path: str | Path) -> dict[str, PlannerSummary]:
    """Per-planner medians (time, best cost) and solved counts from a benchmark database."""
    connection = sqlite3.connect(str(db_path))
    try:
        columns = {row[1] for row in connection.execute("PRAGMA table_info(runs)")}
        cost_column = "best_cost" if "best_cost" in columns else None
        rows = connection.execute(
            "SELECT plannerConfigs.name, runs.time, runs.solved, runs.status"
            + (f", runs.{cost_column}" if cost_column else ", NULL")
            + " FROM runs JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id"
        ).fetchall()
        exact_code = None
        for value, description in connection.execute("SELECT value, description FROM enums WHERE name='status'"):
            if str(description).lower().startswith("exact"):
                exact_code = int(value)
    finally:
        connection.close()
    by_planner: dict[str, list[tuple[float, int, int | None, float | None]]] = {}
    for name, run_time, solved, status, cost in rows:
        by_planner.setdefault(str(name), []).append((float(run_time), int(solved or 0), status, cost))
    summary: dict[str, PlannerSummary] = {}
    for name, runs in by_planner.items():
        costs = [float(c) for _, s, _, c in runs if s and c is not None and math.isfinite(float(c))]
        summary[name] = PlannerSummary(
            planner=name,
            runs=len(runs),
            solved=sum(s for _, s, _, _ in runs),
            exact=sum(1 for _, _, st, _ in runs if exact_code is not None and st == exact_code),
            median_time_s=statistics.median(t for t, _, _, _ in runs),
            median_best_cost=statistics.median(costs) if costs else None,
        )
    return summary


def run_benchmark(
    setup: og.SimpleSetup,
    planners: Mapping[str, PlannerAllocator],
    request: BenchmarkRequest,
    log_path: str | Path,
    db_path: str | Path | None = None,
    experiment: str = "ompl-tamp",
    convert: bool = True,
    solution_costs: dict[str, list[float | None]] | None = None,
) -> dict[str, PlannerSummary]:
    """Run each planner ``request.runs`` times on ``setup``; write the log (and database).

    ``solution_costs``: filled with planner name -> the cost of each run's exact solution under
    the problem's objective (None: none), read after every run.  OMPL's Benchmark takes a run's
    ``best cost`` from the planner's progress properties, which a Python planner cannot declare,
    and a post-run event cannot add properties from Python (the run is passed by copy); write
    these with :func:`set_run_costs` after the conversion.

    ``convert=False``: write the log only (many logs are converted into one database with
    :func:`log_to_database` afterwards) and return an empty summary.  ``experiment`` must not
    contain spaces (OMPL's log reader keeps only the last word of the name).

    ``planners`` maps a display name to an allocator ``si -> planner``; the planner's own
    ``getName()`` is what OMPL records, so allocators should name their planner (e.g.
    ``lambda si: make_ompl_planner("BITstar", si)``).  Returns the per-planner summary.
    """
    if not planners:
        raise InvalidInputError("planners: expected at least one planner allocator")
    if not experiment or any(c.isspace() for c in experiment):
        raise InvalidInputError(f"experiment: expected a name without spaces (OMPL's log format), got '{experiment}'")
    benchmark = ot.Benchmark(setup, experiment)
    keep_alive: list[ob.Planner] = []

    def wrap(allocate: PlannerAllocator) -> PlannerAllocator:
        def allocator(si: ob.SpaceInformation) -> ob.Planner:
            planner = allocate(si)
            keep_alive.append(planner)  # C++ holds the planner; Python must too
            return planner

        return allocator

    for name, allocate in planners.items():
        logger.info("benchmark: adding planner %s", name)
        benchmark.addPlannerAllocator(wrap(allocate))
    if request.seed is not None:
        base = int(request.seed)
        order = {name: k for k, name in enumerate(planners)}
        runs_done: dict[str, int] = {}

        def before_run(planner: ob.Planner) -> None:
            name = planner.getName()
            run = runs_done.get(name, 0)
            runs_done[name] = run + 1
            reseed_ompl(case_seed(base, order.get(name, len(order)), run))

        benchmark.setPreRunEvent(before_run)
    if solution_costs is not None:

        def after_run(planner: ob.Planner, _run: object) -> None:
            pdef = planner.getProblemDefinition()
            cost = None
            if pdef.hasExactSolution():
                cost = float(pdef.getSolutionPath().cost(pdef.getOptimizationObjective()).value())
            solution_costs.setdefault(planner.getName(), []).append(cost)

        benchmark.setPostRunEvent(after_run)
    ot_request = ot.Request(
        request.max_time_s,
        request.max_memory_mb,
        request.runs,
        request.time_between_updates_s,
        False,
        False,
        request.simplify,
    )
    benchmark.benchmark(ot_request)
    log = Path(log_path)
    log.parent.mkdir(parents=True, exist_ok=True)
    benchmark.saveResultsToFile(str(log))
    if not convert:
        return {}
    database = Path(db_path) if db_path is not None else log.with_suffix(".db")
    if database.exists():
        database.unlink()
    log_to_database([log], database)
    return summarize_database(database)
