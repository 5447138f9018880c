"""Joint-space distance matrices used to sequence configurations.

* ``"euclidean"``: ``||q - q'||`` in radians, the C-space TSP metric of the thesis (Table 6.3);
* ``"weighted"``: ``sqrt(sum_j w_j (q_j - q'_j)^2)``, the square root of Eq. 6.1;
* ``"max_time"``: ``max_j |q_j - q'_j| / v_max_j`` in seconds, the time the slowest joint needs
  at full speed (RoboTSP's C-space metric, thesis Table 6.3), a closer proxy of execution time;
* ``"trapezoid"``: the exact time-optimal duration (s) of the straight joint-space move from rest
  to rest under velocity *and* acceleration limits - what TOPP-RA gives a collision-free direct
  segment.  Along ``q(s) = q + s (q' - q)``, ``s in [0, 1]``, the limits bound ``ds/dt <= V =
  min_j v_j / |dq_j|`` and ``d2s/dt2 <= A = min_j a_j / |dq_j|``, so the duration is
  ``2 sqrt(1/A)`` when ``V^2 >= A`` (triangular profile) and ``1/V + V/A`` otherwise.
"""

from __future__ import annotations

import itertools
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError, UnknownNameError

__all__ = ["METRICS", "MetricName", "configuration_distances", "time_metric_cost"]

FloatArray = NDArray[np.float64]
MetricName = Literal["euclidean", "weighted", "max_time", "trapezoid"]
METRICS: tuple[str, ...] = ("euclidean", "weighted", "max_time", "trapezoid")


def configuration_distances(
    a: FloatArray,
    b: FloatArray | None = None,
    *,
    metric: str = "euclidean",
    weights: FloatArray | None = None,
    velocity_limits: FloatArray | None = None,
    acceleration_limits: FloatArray | None = None,
) -> FloatArray:
    """Distances between the rows of ``a`` (n,d) and ``b`` (m,d) (``b=a`` when None), shape (n,m)."""
    if metric not in METRICS:
        raise UnknownNameError("configuration metric", metric, METRICS)
    x = np.atleast_2d(np.asarray(a, dtype=np.float64))
    y = x if b is None else np.atleast_2d(np.asarray(b, dtype=np.float64))
    if x.shape[1] != y.shape[1]:
        raise InvalidInputError(f"configurations of different dimension: {x.shape[1]} and {y.shape[1]}")
    d = x.shape[1]
    if metric == "trapezoid":
        if velocity_limits is None or acceleration_limits is None:
            raise InvalidInputError("metric 'trapezoid' needs velocity_limits and acceleration_limits")
        v = _positive(velocity_limits, d, "velocity_limits")
        a = _positive(acceleration_limits, d, "acceleration_limits")
        inv_v = np.zeros((x.shape[0], y.shape[0]))  # 1/V = max_j |dq_j| / v_j
        inv_a = np.zeros_like(inv_v)  # 1/A = max_j |dq_j| / a_j
        for j in range(d):
            dq = np.abs(x[:, j, None] - y[None, :, j])
            np.maximum(inv_v, dq / v[j], out=inv_v)
            np.maximum(inv_a, dq / a[j], out=inv_a)
        # triangular when the peak speed sqrt(A) stays below V, i.e. inv_v^2 <= inv_a
        tri = 2.0 * np.sqrt(inv_a)
        with np.errstate(divide="ignore", invalid="ignore"):
            trap = inv_v + np.where(inv_v > 0, inv_a / np.where(inv_v > 0, inv_v, 1.0), 0.0)
        out_t: FloatArray = np.where(inv_v * inv_v <= inv_a, tri, trap)
        return out_t
    if metric == "max_time":
        if velocity_limits is None:
            raise InvalidInputError("metric 'max_time' needs velocity_limits")
        v = _positive(velocity_limits, d, "velocity_limits")
        out = np.zeros((x.shape[0], y.shape[0]))
        for j in range(d):  # d passes of (n,m) keep memory at one matrix
            np.maximum(out, np.abs(x[:, j, None] - y[None, :, j]) / v[j], out=out)
        return out
    s = np.ones(d) if (metric == "euclidean" or weights is None) else np.sqrt(np.asarray(weights, dtype=np.float64))
    xs, ys = x * s, y * s
    sq = (xs * xs).sum(1)[:, None] + (ys * ys).sum(1)[None, :] - 2.0 * xs @ ys.T
    res: FloatArray = np.sqrt(np.maximum(sq, 0.0))
    if b is None:
        res = 0.5 * (res + res.T)
        np.fill_diagonal(res, 0.0)
    return res


def time_metric_cost(
    configurations: FloatArray,
    home: FloatArray,
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray | None = None,
) -> float:
    """Estimated execution time (s) along home -> configurations -> home with straight joint moves:
    the sum of the rest-to-rest trapezoid durations (``"trapezoid"`` metric), or of
    ``max_j |dq_j| / v_max_j`` when no acceleration limits are given."""
    q = np.vstack([home[None, :], configurations, home[None, :]])
    if acceleration_limits is None:
        return float((np.abs(np.diff(q, axis=0)) / velocity_limits).max(axis=1).sum())
    total = 0.0
    for a, b in itertools.pairwise(q):
        total += float(
            configuration_distances(
                a, b, metric="trapezoid", velocity_limits=velocity_limits, acceleration_limits=acceleration_limits
            )[0, 0]
        )
    return total


def _positive(values: FloatArray, d: int, what: str) -> FloatArray:
    v = np.asarray(values, dtype=np.float64)
    if v.shape != (d,) or np.any(v <= 0) or not np.all(np.isfinite(v)):
        raise InvalidInputError(f"{what} must be {d} positive numbers")
    return v
