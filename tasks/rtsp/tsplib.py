"""TSPLIB 95 reader (symmetric TSP instances) and the ``best_known.txt`` reader.

Distances follow Reinelt's TSPLIB 95 definitions exactly, since the best known tour lengths are
stated in them: EUC_2D / EUC_3D ``nint(euclidean)``, CEIL_2D ``ceil(euclidean)``, ATT the
pseudo-Euclidean ``ceil``-corrected rule, GEO the geographical distance on the idealised sphere
(coordinates in DDD.MM degrees-minutes), EXPLICIT matrices in FULL_MATRIX, UPPER_ROW, LOWER_ROW,
UPPER_DIAG_ROW and LOWER_DIAG_ROW formats.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError, UnknownNameError

__all__ = ["TsplibInstance", "read_best_known", "read_tsplib", "tour_length", "tsplib_distances"]

FloatArray = NDArray[np.float64]

_COORD_TYPES = ("EUC_2D", "EUC_3D", "CEIL_2D", "ATT", "GEO")
_EXPLICIT_FORMATS = ("FULL_MATRIX", "UPPER_ROW", "LOWER_ROW", "UPPER_DIAG_ROW", "LOWER_DIAG_ROW")


@dataclass(frozen=True)
class TsplibInstance:
    """One TSPLIB instance.

    ``coords`` is (n, 2|3) for coordinate types and None for EXPLICIT; ``distances`` the (n,n) float64
    matrix of integer TSPLIB distances.
    """

    name: str
    dimension: int
    edge_weight_type: str
    coords: FloatArray | None
    distances: FloatArray
    comment: str = ""


def _nint(x: FloatArray) -> FloatArray:
    """TSPLIB's nint: round half up, i.e. ``(int)(x + 0.5)`` for non-negative x."""
    out: FloatArray = np.floor(x + 0.5)
    return out


def tsplib_distances(coords: FloatArray, edge_weight_type: str) -> FloatArray:
    """Integer TSPLIB distance matrix (as float64) of ``coords`` under ``edge_weight_type``."""
    c = np.asarray(coords, dtype=np.float64)
    kind = edge_weight_type.upper()
    if kind not in _COORD_TYPES:
        raise UnknownNameError("TSPLIB edge weight type", edge_weight_type, _COORD_TYPES)
    if kind in ("EUC_2D", "EUC_3D", "CEIL_2D", "ATT"):
        diff = c[:, None, :] - c[None, :, :]
        if kind == "ATT":
            r = np.sqrt((diff * diff).sum(-1) / 10.0)
            t = _nint(r)
            d = np.where(t < r, t + 1.0, t)
        else:
            e = np.sqrt((diff * diff).sum(-1))
            d = np.ceil(e) if kind == "CEIL_2D" else _nint(e)
    else:  # GEO: DDD.MM -> radians, then the TSPLIB great-circle formula with RRR = 6378.388
        deg = np.trunc(c)
        minutes = c - deg
        rad = math.pi * (deg + 5.0 * minutes / 3.0) / 180.0
        lat, lon = rad[:, 0], rad[:, 1]
        q1 = np.cos(lon[:, None] - lon[None, :])
        q2 = np.cos(lat[:, None] - lat[None, :])
        q3 = np.cos(lat[:, None] + lat[None, :])
        arg = np.clip(0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3), -1.0, 1.0)
        d = np.floor(6378.388 * np.arccos(arg) + 1.0)
    np.fill_diagonal(d, 0.0)
    out: FloatArray = d.astype(np.float64)
    return out


def _explicit_matrix(values: list[float], n: int, fmt: str, source: str) -> FloatArray:
    m = np.zeros((n, n))
    if fmt == "FULL_MATRIX":
        if len(values) != n * n:
            raise InvalidInputError(f"{source}: FULL_MATRIX needs {n * n} weights, found {len(values)}")
        return np.asarray(values, dtype=np.float64).reshape(n, n)
    diag = fmt.endswith("DIAG_ROW")
    upper = fmt.startswith("UPPER")
    # Both triangles are listed row by row, the order numpy's triu/tril indices enumerate.
    rows, cols = np.triu_indices(n, 0 if diag else 1) if upper else np.tril_indices(n, 0 if diag else -1)
    if len(values) != rows.size:
        raise InvalidInputError(f"{source}: {fmt} needs {rows.size} weights, found {len(values)}")
    m[rows, cols] = values
    m[cols, rows] = values
    return m


def read_tsplib(path: str | Path) -> TsplibInstance:
    """Read a symmetric TSPLIB ``.tsp`` file; raise :class:`InvalidInputError` when malformed."""
    p = Path(path)
    if not p.is_file():
        raise InvalidInputError(f"TSPLIB file not found: {p}")
    header: dict[str, str] = {}
    lines = p.read_text().splitlines()
    k = 0
    section = ""
    while k < len(lines):
        line = lines[k].strip()
        k += 1
        if not line:
            continue
        if line.upper().startswith(("NODE_COORD_SECTION", "EDGE_WEIGHT_SECTION", "DISPLAY_DATA_SECTION")):
            section = line.split()[0].upper()
            break
        if line.upper() == "EOF":
            break
        if ":" not in line:
            raise InvalidInputError(f"{p}: unexpected header line '{line}'")
        key, value = line.split(":", 1)
        header[key.strip().upper()] = value.strip()
    name = header.get("NAME", p.stem)
    if header.get("TYPE", "TSP").split()[0].upper() != "TSP":
        raise InvalidInputError(f"{p}: only symmetric TSP instances are supported, TYPE is {header['TYPE']}")
    try:
        n = int(header["DIMENSION"])
    except (KeyError, ValueError) as exc:
        raise InvalidInputError(f"{p}: missing or bad DIMENSION") from exc
    kind = header.get("EDGE_WEIGHT_TYPE", "").upper()
    body: list[str] = []
    while k < len(lines):
        line = lines[k].strip()
        k += 1
        if not line or line.upper() == "EOF" or re.match(r"^[A-Z_]+_SECTION", line.upper()):
            if line.upper() == "EOF" or re.match(r"^[A-Z_]+_SECTION", line.upper()):
                break
            continue
        body.append(line)
    if kind in _COORD_TYPES:
        if section != "NODE_COORD_SECTION":
            raise InvalidInputError(f"{p}: {kind} instance without NODE_COORD_SECTION")
        rows = [ln.split() for ln in body]
        width = 4 if kind == "EUC_3D" else 3
        if len(rows) != n or any(len(r) != width for r in rows):
            raise InvalidInputError(f"{p}: expected {n} coordinate lines of {width} fields")
        data = np.asarray([[float(v) for v in r] for r in rows])
        order = np.argsort(data[:, 0], kind="stable")
        coords = data[order, 1:]
        if not np.all(np.isfinite(coords)):
            raise InvalidInputError(f"{p}: non-finite coordinates")
        return TsplibInstance(name, n, kind, coords, tsplib_distances(coords, kind), header.get("COMMENT", ""))
    if kind == "EXPLICIT":
        fmt = header.get("EDGE_WEIGHT_FORMAT", "").upper()
        if fmt not in _EXPLICIT_FORMATS:
            raise UnknownNameError("TSPLIB edge weight format", fmt, _EXPLICIT_FORMATS)
        values = [float(v) for ln in body for v in ln.split()]
        return TsplibInstance(name, n, kind, None, _explicit_matrix(values, n, fmt, str(p)), header.get("COMMENT", ""))
    raise UnknownNameError("TSPLIB edge weight type", kind or "(missing)", (*_COORD_TYPES, "EXPLICIT"))


def read_best_known(path: str | Path) -> dict[str, float]:
    """Read ``name : length`` lines (trailing remarks in parentheses ignored) into a dict."""
    p = Path(path)
    if not p.is_file():
        raise InvalidInputError(f"best-known file not found: {p}")
    out: dict[str, float] = {}
    for number, raw in enumerate(p.read_text().splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.match(r"^([A-Za-z0-9_.-]+)\s*:\s*([0-9.eE+]+)", line)
        if m is None:
            raise InvalidInputError(f"{p}:{number}: expected 'name : length', found '{raw}'")
        out[m.group(1)] = float(m.group(2))
    return out


def tour_length(instance: TsplibInstance, tour: NDArray[np.intp] | list[int]) -> float:
    """Length of a closed tour (the first node may or may not be repeated at the end)."""
    t = np.asarray(tour, dtype=np.intp)
    if t.size and t[0] != t[-1]:
        t = np.append(t, t[0])
    return float(instance.distances[t[:-1], t[1:]].sum())
