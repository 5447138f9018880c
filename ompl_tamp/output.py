"""Result files: checked before any work starts, written atomically.

Every command (and benchmark script) that writes a file goes through this module, so that a
long run never ends in a crash that loses its result and an interrupted write never leaves a
half-written file behind:

1. before planning, :func:`check_output_file` (or :func:`check_output_folder`) rejects a path
   in a missing folder, onto a directory, with an unsupported suffix, or not writable, with an
   :class:`~robots.errors.InvalidInputError` whose message names the flag;
   :func:`check_distinct` rejects two flags naming the same file;
2. after planning, :func:`write_text`, :func:`write_json` or :func:`save_figure` write to a
   temporary file in the same folder and move it over the target with ``os.replace`` (atomic
   on POSIX and Windows); :func:`atomic_path` does the same for any writer that takes a file
   name (``np.savetxt``, ``fig.savefig``, ``save_world``).  On failure the temporary file is
   removed and the previous file, if any, is left untouched.

Example::

    from ompl_tamp.output import check_output_file, write_json
    json_path = check_output_file(args.json, "--json", suffixes=(".json",))
    ...  # the long run
    write_json(json_path, result)
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

from robots.errors import InvalidInputError

__all__ = [
    "IMAGE_SUFFIXES",
    "atomic_path",
    "check_distinct",
    "check_output_file",
    "check_output_folder",
    "image_suffixes",
    "json_ready",
    "save_figure",
    "write_json",
    "write_text",
]

IMAGE_SUFFIXES = "image"
"""Pass as ``suffixes`` to accept every image format matplotlib writes (``.png``, ``.svg``, ...)."""


@lru_cache(maxsize=1)
def image_suffixes() -> tuple[str, ...]:
    """The file suffixes matplotlib can write (``.png``, ``.pdf``, ``.svg``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted(f".{ext}" for ext in FigureCanvasBase.get_supported_filetypes()))


def _suffix_list(suffixes: Sequence[str] | str | None) -> tuple[str, ...] | None:
    if suffixes is None:
        return None
    if suffixes == IMAGE_SUFFIXES:
        return image_suffixes()
    return tuple(s.lower() for s in suffixes)


def check_output_file(
    path: str | os.PathLike[str] | None, flag: str, *, suffixes: Sequence[str] | str | None = None
) -> Path | None:
    """Check that ``path`` can be written as a result file; returns it as a ``Path`` (None stays None).

    Raises :class:`InvalidInputError` naming ``flag`` when the folder does not exist, the path
    is a directory, the suffix is not one of ``suffixes`` (case-insensitive; ``IMAGE_SUFFIXES``
    for any image format) or the folder is not writable.  Nothing is created.
    """
    if path is None:
        return None
    text = os.fspath(path)
    if not text.strip():
        raise InvalidInputError(f"{flag}: expected a file name, got an empty string")
    out = Path(text)
    if out.is_dir() or text.endswith(("/", os.sep)):
        raise InvalidInputError(f"{flag}: expected a file name, '{text}' is a directory")
    allowed = _suffix_list(suffixes)
    if allowed is not None and out.suffix.lower() not in allowed:
        shown = ", ".join(allowed)
        raise InvalidInputError(f"{flag}: expected a file name ending in one of {shown}, got '{text}'")
    folder = out.parent if str(out.parent) else Path(".")
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "does not exist"
        raise InvalidInputError(f"{flag}: the folder '{folder}' of '{text}' {what} (create it first)")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InvalidInputError(f"{flag}: the folder '{folder}' of '{text}' is not writable")
    if out.exists() and not os.access(out, os.W_OK):
        raise InvalidInputError(f"{flag}: '{text}' exists and is not writable")
    return out


def check_output_folder(path: str | os.PathLike[str], flag: str) -> Path:
    """Check that ``path`` is an existing writable folder or can be created as one (it is not
    created here).  Raises :class:`InvalidInputError` naming ``flag`` otherwise."""
    text = os.fspath(path)
    if not text.strip():
        raise InvalidInputError(f"{flag}: expected a folder name, got an empty string")
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"{flag}: expected a folder, '{text}' is a file")
    probe = out
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise InvalidInputError(f"{flag}: cannot create '{text}': '{probe}' is a file")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise InvalidInputError(f"{flag}: the folder '{probe}' is not writable")
    return out


def check_distinct(paths: Iterable[tuple[str, Path | None]]) -> None:
    """Reject two flags that name the same output file (one would overwrite the other)."""
    seen: dict[Path, str] = {}
    for flag, path in paths:
        if path is None:
            continue
        key = Path(os.path.abspath(path))
        if key in seen:
            raise InvalidInputError(f"{flag}: '{path}' is also the file of {seen[key]}; give each output its own file")
        seen[key] = flag


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` (same suffix); on success move it over ``path``.

    Use it for writers that take a file name::

        with atomic_path(out) as tmp:
            np.savetxt(tmp, table)

    If the block raises, the temporary file is removed and ``path`` keeps its old content.
    """
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=folder)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        # mkstemp creates the file 0600; a result file gets the usual permissions
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    target = Path(path)
    with atomic_path(target) as tmp, open(tmp, "w", encoding="utf-8") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    return target


def json_ready(value: Any) -> Any:
    """``value`` with numpy scalars and arrays as Python numbers and lists, tuples as lists and
    non-finite floats as ``None`` (strict JSON has no NaN or Infinity)."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return json_ready(value.item())
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: str | os.PathLike[str], data: Any, *, indent: int | None = 1) -> Path:
    """Write ``data`` as strict JSON (see :func:`json_ready`) to ``path`` atomically."""
    return write_text(path, json.dumps(json_ready(data), indent=indent, allow_nan=False) + "\n")


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 120, **savefig_kwargs: Any) -> Path:
    """Save a matplotlib figure to ``path`` atomically (format from the suffix) and close it."""
    import matplotlib.pyplot as plt

    target = Path(path)
    try:
        with atomic_path(target) as tmp:
            fig.savefig(tmp, dpi=dpi, format=target.suffix.lstrip(".").lower() or None, **savefig_kwargs)
    finally:
        plt.close(fig)
    return target


SCHEMAS = {
    "demo summary.json": "demo_summary.schema.json",
    "demo path.json": "demo_path.schema.json",
    "multigoal --json": "multigoal.schema.json",
    "rtsp --json": "rtsp.schema.json",
    "rtsp --dynamic --json": "rtsp_dynamic.schema.json",
    "scripts/bench_dynamic_rtsp.py --json": "bench_dynamic_rtsp.schema.json",
    "rtsp --plan-json / RTSPPlan.save_json": "rtsp_plan.schema.json",
    "ik --json": "ik.schema.json",
    "world files": "world.schema.json",
    "tour --json": "tour.schema.json",
    "scripts/bench_task_planning.py --json": "bench_task_planning.schema.json",
    "scripts/bench_dynamic_tour.py --json": "bench_dynamic_tour.schema.json",
    "drm query --json": "drm_query.schema.json",
    "drm pick-place --json": "drm_pick_place.schema.json",
    "scripts/bench_drm.py --json": "bench_drm.schema.json",
    "scripts/bench_pruning.py --json": "bench_pruning.schema.json",
    "scripts/bench_repair.py --json": "bench_repair.schema.json",
    "scripts/fuzz_cli.py --json": "fuzz_cli.schema.json",
    "scripts/bench_ik.py --json": "bench_ik.schema.json",
    "scripts/bench_multigoal.py --json": "bench_multigoal.schema.json",
    "scripts/bench_rtsp.py --json": "bench_rtsp.schema.json",
    "scripts/bench_partial_rtsp.py --json": "bench_partial_rtsp.schema.json",
    "scripts/bench_tsplib.py --json": "bench_tsplib.schema.json",
    "scripts/bench_validity.py --json": "bench_validity.schema.json",
    "scripts/summarise_rtsp.py --json": "summarise_rtsp.schema.json",
    "scripts/bench_anytime.py --json": "bench_anytime.schema.json",
    "scripts/bench_optimality_budget.py --json": "bench_optimality_budget.schema.json",
    "scripts/bench_iteration_rate.py --json": "bench_iteration_rate.schema.json",
    "scripts/measure_cells.py --json": "measure_cells.schema.json",
    "scripts/erica_reachability.py --json": "erica_reachability.schema.json",
    "scripts/compare_bic.py --json": "compare_bic.schema.json",
    "scripts/fit_kr6_primitives.py --json": "fit_kr6_primitives.schema.json",
    "scripts/measure_frame_capture.py --json": "measure_frame_capture.schema.json",
}
"""The JSON Schema (in ``ompl_tamp/schemas/``) of every JSON file a command or benchmark script writes."""


def load_schema(name: str) -> dict[str, Any]:
    """A JSON Schema shipped in ``ompl_tamp/schemas/`` by file name (e.g. ``"rtsp.schema.json"``)."""
    from importlib import resources

    names = sorted(set(SCHEMAS.values()))
    resource = resources.files("ompl_tamp") / "schemas" / name
    if name not in names and not resource.is_file():
        raise InvalidInputError(f"schema: expected one of {', '.join(names)}, got '{name}'")
    loaded: dict[str, Any] = json.loads(resource.read_text(encoding="utf-8"))
    return loaded


__all__ += ["SCHEMAS", "load_schema"]
