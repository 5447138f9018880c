"""Task-point input: validation, CSV reading (``x, y, z, nx, ny, nz`` per row, no header) and
the even subsets of the thesis's point-set sizes (:func:`even_subset`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError

__all__ = ["ERICA_SIZES", "check_task_points", "even_subset", "read_points_csv", "surface_groups"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

ERICA_SIZES: tuple[int | None, ...] = (425, 645, 948, None)
"""Point-set sizes of the thesis's pipe-cell runs (6.4: 425, 645, 948 and 1499 points); None is
every point of the cell (1113 in the ERICA data, which has no 1499-point set)."""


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


def surface_groups(points: object, link_distance: float = 0.04) -> IntArray:
    """Label (N,) of the surface each point lies on: the connected components of the points joined
    when closer than ``link_distance`` (m).

    On the ERICA cell (points 1.2-2.5 cm apart on a pipe, pipes at least 10 cm apart) the four
    components are the four pipes.
    """
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InvalidInputError(f"points must have shape (N, 3), got {p.shape}")
    if not (np.isfinite(link_distance) and link_distance > 0):
        raise InvalidInputError(f"link_distance must be > 0 m, got {link_distance}")
    graph = cKDTree(p).sparse_distance_matrix(cKDTree(p), link_distance, output_type="coo_matrix")
    _count, labels = connected_components(graph, directed=False)
    return np.asarray(labels, dtype=np.intp)


def even_subset(points: object, count: int | None, *, groups: object = None, link_distance: float = 0.04) -> IntArray:
    """Indices (sorted) of ``count`` task points spread evenly over the surfaces they lie on.

    The rule (deterministic, no seed): the surfaces are :func:`surface_groups` (or ``groups``, one
    label per point); each surface gets a share of ``count`` proportional to its number of points
    (largest remainders, ties to the larger surface, then the lower label); within a surface the
    share is taken at evenly spaced positions of the surface's points in input order,
    ``round(linspace(0, m - 1, c))`` - the ERICA CSV lists each pipe column by column (18 deg apart)
    and bottom to top, so that walks every column and height.  ``count=None`` or ``count >= N``
    gives every point.  The thesis's pipe-cell sets (425, 645, 948 points, :data:`ERICA_SIZES`)
    were drawn "equally distributed across the outer surfaces of the four pipes" (6.4).
    """
    p = np.asarray(points, dtype=np.float64)
    n = p.shape[0] if p.ndim == 2 else 0
    if count is None or count >= n:
        return np.arange(n, dtype=np.intp)
    if count < 0:
        raise InvalidInputError(f"count must be >= 0, got {count}")
    labels = surface_groups(p, link_distance) if groups is None else np.asarray(groups).reshape(-1)
    if labels.shape[0] != n:
        raise InvalidInputError(f"groups must have one label per point ({n}), got {labels.shape[0]}")
    names, inverse, sizes = np.unique(labels, return_inverse=True, return_counts=True)
    exact = count * sizes / n
    share = np.floor(exact).astype(np.intp)
    remainder = exact - share
    order = np.lexsort((np.arange(names.size), -sizes, -remainder))  # largest remainder first
    share[order[: count - int(share.sum())]] += 1
    picked: list[IntArray] = []
    for g in range(names.size):
        members = np.flatnonzero(inverse == g)
        if share[g]:
            picked.append(members[np.round(np.linspace(0, members.size - 1, int(share[g]))).astype(np.intp)])
    return np.sort(np.concatenate(picked)) if picked else np.zeros(0, dtype=np.intp)
