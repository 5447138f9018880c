"""What every benchmark script shares: the output path check and the atomic JSON write.

Scripts import this as ``_bench_common`` (their own folder is first on ``sys.path`` when run as
``python scripts/<name>.py``).  The report is written after every finished work item through
:func:`write_json_atomic` (a temporary file in the same folder, then ``os.replace``), so an
interrupted run keeps the last complete report and loses one item at most.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any


def check_output_path(path: Path | None, flag: str = "--json") -> None:
    """Exit with code 2 and one line before any work when ``path`` cannot be written."""
    if path is None:
        return
    folder = path.resolve().parent
    problem = None
    if path.is_dir():
        problem = "is a directory"
    elif not folder.is_dir():
        problem = f"its folder {folder} does not exist"
    elif not os.access(folder, os.W_OK):
        problem = f"its folder {folder} is not writable"
    if problem:
        print(f"error: {flag} {path}: expected a writable file path, but {problem}", file=sys.stderr)
        raise SystemExit(2)


def check_json_file(path: Path | None) -> None:
    """Exit with code 2 and one line before any work when ``--json`` is not a writable ``.json``
    path (:func:`ompl_tamp.output.check_output_file`; the scripts then write it atomically)."""
    from ompl_tamp.errors import InvalidInputError
    from ompl_tamp.output import check_output_file

    try:
        check_output_file(path, "--json", suffixes=(".json",))
    except InvalidInputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


def write_json_atomic(path: Path, data: Any, allow_nan: bool = False) -> None:
    """Write ``data`` as JSON to ``path`` atomically (temporary file, then rename).  ``allow_nan``:
    infinite and NaN floats are written as ``Infinity``/``NaN`` (Python's JSON) instead of raising."""
    text = json.dumps(data, indent=1, allow_nan=allow_nan) + "\n"
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.resolve().parent))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_report_to_resume(
    path: Path, kind: str, differences: Callable[[dict[str, Any]], list[str]]
) -> dict[str, Any] | None:
    """The earlier report at ``path`` for ``--resume`` (None when there is none yet).

    Exit with code 2 and one line when it is unreadable, or when ``differences(report)`` names the
    settings in which it differs from this run's (a resumed report must hold runs of one
    configuration only)."""
    if not path.is_file():
        return None
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        print(f"error: --resume {path}: expected a {kind} report, got unreadable JSON ({exc})", file=sys.stderr)
        raise SystemExit(2) from None
    differs = differences(old)
    if differs:
        print(
            f"error: --resume {path}: the report was made with other settings ({', '.join(differs)}); "
            "use the same flags or another --json",
            file=sys.stderr,
        )
        raise SystemExit(2)
    report: dict[str, Any] = old
    return report
