"""Independent work items on a distributed engine: one helper for every script and offline build.

Benchmark campaigns (worlds x seeds x planners) and offline builds (a roadmap's voxel mapping in
chunks) are lists of independent items.  They run through Dask distributed: a local cluster of
one single-threaded worker process per core by default (OMPL's ``solve`` holds the GIL, so
processes, not threads), or an existing cluster named by its scheduler address.  ``serial=True``
runs the items in this process, in order, which gives the same results for the same seeds
(every item owns its seed; nothing depends on which worker ran which item before).

Results come back through :func:`iter_items` as ``(index, result)`` pairs as soon as each item
finishes, so a caller can write its JSON after every item and a crash loses one item at most;
:func:`map_items` collects them in item order.

A Dask worker process runs many items one after the other, so the process's peak resident
memory (``ru_maxrss``) is not one item's.  :func:`peak_memory` measures one item: it resets
the kernel's peak counter (``/proc/self/clear_refs``, Linux >= 4.0) before the item and reads
``VmHWM`` after it; where that is unavailable it records the process peak and says so.

:func:`add_engine_arguments` and :func:`engine_options_from_args` give every script the same
flags: ``--scheduler ADDRESS``, ``--workers N``, ``--serial``, ``--quiet``.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import resource
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from robots.errors import InvalidInputError

__all__ = [
    "EngineOptions",
    "add_engine_arguments",
    "engine_options_from_args",
    "iter_items",
    "map_items",
    "peak_memory",
]

_log = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class EngineOptions:
    """Where the items run.

    Attributes:
        scheduler: address of an existing Dask scheduler (``tcp://host:8786``); ``None`` starts
            a local cluster on this machine for the duration of the call.
        workers: local worker processes; ``None`` = one per core (``os.cpu_count()``).
        serial: run every item in this process, in order (no Dask at all).
        progress: show a progress bar on stderr (tqdm); ``None`` = only when stderr is a terminal.
        description: the progress bar's label.
    """

    scheduler: str | None = None
    workers: int | None = None
    serial: bool = False
    progress: bool | None = None
    description: str = "items"

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            raise InvalidInputError(f"EngineOptions.workers: expected a positive count or None, found {self.workers}")
        if self.scheduler is not None and self.serial:
            raise InvalidInputError("EngineOptions: expected either scheduler or serial, found both")

    def worker_count(self) -> int:
        return self.workers if self.workers is not None else max(1, os.cpu_count() or 1)


def _progress_bar(total: int, options: EngineOptions) -> Any:
    import sys

    from tqdm import tqdm

    enabled = options.progress if options.progress is not None else sys.stderr.isatty()
    return tqdm(total=total, desc=options.description, disable=not enabled, file=sys.stderr, dynamic_ncols=True)


def iter_items(
    func: Callable[[T], R], items: Sequence[T], options: EngineOptions | None = None
) -> Iterator[tuple[int, R]]:
    """Run ``func`` on every item; yield ``(index, result)`` as each finishes (any order).

    ``func`` and the items must be picklable (a module-level function and plain data) unless
    ``serial`` is set.  An exception in an item is raised here, with the item's index added to
    the log, after the items already finished have been yielded.
    """
    opts = options or EngineOptions()
    bar = _progress_bar(len(items), opts)
    try:
        if opts.serial or len(items) == 0:
            for index, item in enumerate(items):
                yield index, func(item)
                bar.update(1)
            return
        yield from _iter_dask(func, items, opts, bar)
    finally:
        bar.close()


def _iter_dask(func: Callable[[T], R], items: Sequence[T], opts: EngineOptions, bar: Any) -> Iterator[tuple[int, R]]:
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if opts.scheduler is None:
        # One single-threaded process per worker: OMPL's solve holds the GIL.
        cluster = LocalCluster(
            n_workers=min(opts.worker_count(), len(items)),
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.WARNING,
        )
        client = Client(cluster)
    else:
        client = Client(opts.scheduler)
    try:
        # pure=False: two equal items (a repeated seed) are two runs, not one cached result.
        futures = [client.submit(func, item, pure=False) for item in items]
        index_of = {future.key: index for index, future in enumerate(futures)}
        for future in as_completed(futures):
            index = index_of[future.key]
            try:
                result = future.result()
            except Exception:
                _log.error("work item %d failed", index)
                for other in futures:
                    other.cancel()
                raise
            bar.update(1)
            yield index, result
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def map_items(func: Callable[[T], R], items: Sequence[T], options: EngineOptions | None = None) -> list[R]:
    """Run ``func`` on every item and return the results in item order (see :func:`iter_items`)."""
    results: dict[int, R] = {}
    for index, result in iter_items(func, items, options):
        results[index] = result
    return [results[index] for index in range(len(items))]


def add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    """The engine flags every script shares: --scheduler, --workers, --serial, --quiet."""
    group = parser.add_argument_group("where the work items run (robots.parallel, Dask distributed)")
    group.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="address of an existing Dask scheduler (tcp://host:8786)"
    )
    group.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    group.add_argument("--serial", action="store_true", help="run every item in this process, in order (no Dask)")
    group.add_argument("--quiet", action="store_true", help="no progress bar on stderr")


def engine_options_from_args(args: argparse.Namespace, description: str) -> EngineOptions:
    """:class:`EngineOptions` from the flags of :func:`add_engine_arguments`."""
    return EngineOptions(
        scheduler=args.scheduler,
        workers=args.workers,
        serial=bool(args.serial),
        progress=False if args.quiet else None,
        description=description,
    )


_CLEAR_REFS = Path("/proc/self/clear_refs")
_STATUS = Path("/proc/self/status")


def _status_kib(field: str) -> float | None:
    try:
        for line in _STATUS.read_text().splitlines():
            if line.startswith(field + ":"):
                return float(line.split()[1])
    except OSError:
        return None
    return None


@contextlib.contextmanager
def peak_memory() -> Iterator[dict[str, Any]]:
    """Measure the peak resident memory of the enclosed work; fills the yielded dict on exit.

    Keys: ``peak_rss_mb`` (the process's peak resident set during the work), ``delta_mb``
    (that peak minus the resident set at the start: what the work added) and ``method``
    (``"VmHWM after clear_refs"``: reset per item; ``"ru_maxrss of the process"``: the
    process's lifetime peak, not per item, when the reset is unavailable).
    """
    out: dict[str, Any] = {}
    start_kib = _status_kib("VmRSS")
    per_item = False
    try:
        _CLEAR_REFS.write_text("5")  # reset the peak RSS counter (VmHWM) to the current RSS
        per_item = start_kib is not None
    except OSError:
        per_item = False
    try:
        yield out
    finally:
        peak_kib = _status_kib("VmHWM") if per_item else None
        if peak_kib is not None and start_kib is not None:
            out.update(
                peak_rss_mb=peak_kib / 1024.0,
                delta_mb=max(0.0, peak_kib - start_kib) / 1024.0,
                method="VmHWM after clear_refs",
            )
        else:
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            out.update(
                peak_rss_mb=peak,
                delta_mb=None if start_kib is None else max(0.0, peak - start_kib / 1024.0),
                method="ru_maxrss of the process",
            )
