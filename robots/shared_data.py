"""Where the optional shared benchmark data lives (the ERICA pipe cell, TSPLIB instances).

Nothing in the package needs this data: the built-in robots and cells are complete without it.
It is read in place, never copied.  Lookup, in order:

1. ``$OMPL_TAMP_SHARED`` when it is set, and then *only* there (a user who points somewhere means
   it: no silent fallback to another copy).  It may name the shared root (holding
   ``benchmarks/``), the ``benchmarks`` folder itself or the data set's own folder.
2. ``../shared/benchmarks/<name>`` beside the repository (``robots/`` sits in its root), then
   beside the working directory, then ``./shared/benchmarks/<name>``.

A data set is recognised by its marker file (:data:`DATASETS`).
"""

from __future__ import annotations

import os
from pathlib import Path

from robots.errors import ScenarioError

__all__ = ["DATASETS", "ENV_VAR", "candidate_folders", "find_dataset", "locate_dataset"]

ENV_VAR = "OMPL_TAMP_SHARED"
"""Environment variable naming where the shared data is."""

DATASETS: dict[str, str] = {
    "erica_pipe_cell": "cell.json",
    "tsplib": "best_known.txt",
}
"""Known data sets and the marker file that identifies each folder."""


def _repository_root() -> Path:
    return Path(__file__).resolve().parents[1]


def candidate_folders(name: str) -> list[Path]:
    """Every folder :func:`find_dataset` tries for data set ``name``, in order."""
    env = os.environ.get(ENV_VAR)
    if env:
        root = Path(env).expanduser()
        return [root / "benchmarks" / name, root / name, root]
    tried: list[Path] = []
    for base in (_repository_root(), Path.cwd()):
        for path in (base.parent / "shared" / "benchmarks" / name, base / "shared" / "benchmarks" / name):
            if path not in tried:
                tried.append(path)
    return tried


def locate_dataset(name: str) -> Path | None:
    """The folder of data set ``name`` (a key of :data:`DATASETS`), or None when it is absent."""
    if name not in DATASETS:
        from robots.errors import UnknownNameError

        raise UnknownNameError("shared data set", name, list(DATASETS))
    marker = DATASETS[name]
    for path in candidate_folders(name):
        if (path / marker).is_file():
            return path
    return None


def find_dataset(name: str, what: str | None = None) -> Path:
    """The folder of data set ``name``; raises :class:`ScenarioError` naming OMPL_TAMP_SHARED if absent."""
    found = locate_dataset(name)
    if found is not None:
        return found
    label = what or name
    where = (
        f"{ENV_VAR}={os.environ[ENV_VAR]} holds no {name}/{DATASETS[name]}"
        if os.environ.get(ENV_VAR)
        else f"set {ENV_VAR} to the folder holding benchmarks/{name}, or place it at ../shared/benchmarks/{name}"
    )
    tried = ", ".join(str(p) for p in candidate_folders(name))
    raise ScenarioError(f"{label} not found (optional shared benchmark data): {where}; tried {tried}")
