"""Task-point input: validation and CSV reading (``x, y, z, nx, ny, nz`` per row, no header)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

__all__ = ["check_task_points", "read_points_csv"]

FloatArray = NDArray[np.float64]


def check_task_points(points: object, normals: object, source: str = "task points") -> tuple[FloatArray, FloatArray]:
    """``points`` and ``normals`` as float64 (N,3) arrays, finite, normals of non-zero length
    (returned normalised); raises :class:`InvalidInputError` saying what is wrong."""
    p = np.asarray(points, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InvalidInputError(f"{source}: points must have shape (N, 3), got {p.shape}")
    if n.shape != p.shape:
        raise InvalidInputError(f"{source}: normals must have the shape of the points {p.shape}, got {n.shape}")
    if p.shape[0] == 0:
        raise InvalidInputError(f"{source}: no task point given")
    bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1) | ~np.all(np.isfinite(n), axis=1))
    if bad.size:
        raise InvalidInputError(f"{source}: rows {bad[:10].tolist()} contain NaN or infinite values")
    length = np.linalg.norm(n, axis=1)
    zero = np.flatnonzero(length < 1e-9)
    if zero.size:
        raise InvalidInputError(f"{source}: rows {zero[:10].tolist()} have a zero-length normal")
    return p, n / length[:, None]


def read_points_csv(path: str | Path) -> tuple[FloatArray, FloatArray]:
    """Read task points from a CSV file of six columns ``x, y, z, nx, ny, nz`` (m; no header)."""
    f = Path(path)
    if not f.is_file():
        raise InvalidInputError(f"points file not found: {f}")
    rows: list[list[float]] = []
    try:
        text = f.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        reason = exc.reason
        raise InvalidInputError(f"{f}: expected a text CSV file, found bytes that are not UTF-8 ({reason})") from None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = [v for v in line.replace(";", ",").split(",")] if "," in line or ";" in line else line.split()
        if len(fields) != 6:
            raise InvalidInputError(f"{f}:{number}: expected 6 columns (x, y, z, nx, ny, nz), found {len(fields)}")
        try:
            rows.append([float(v) for v in fields])
        except ValueError:
            raise InvalidInputError(f"{f}:{number}: not a number in '{line}'") from None
    if not rows:
        raise InvalidInputError(f"{f}: no task point in the file")
    data = np.asarray(rows, dtype=np.float64)
    return check_task_points(data[:, :3], data[:, 3:], str(f))
