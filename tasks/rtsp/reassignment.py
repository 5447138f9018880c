"""Configuration reassignment of d-Cluster-RTSP (thesis 7.3.2, Algorithm 6).

A task point whose assigned configuration now collides (the obstacle's sensed pose) gets the
collision-free configuration of its stored IK set ``Q_i`` that is most similar to the whole
assignment: the smallest Eq. 6.2 value ``phi(q) = b_s * delta_w(q) + b_0 * delta(q, q_0)`` with
``delta_w`` of Eq. 6.5 over the centroids of the assigned configurations (one per cluster, with
their sizes).  IK is not solved again: the sets were computed once before execution (line 1 of
Algorithm 6 reads them), and every candidate of every point affected in one sensing cycle is
checked in ONE batch call of the collision checker (line 5).  No feasible candidate: the point
is unreachable for now (``None``; Algorithm 6, line 3).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.assignment import similarity

__all__ = ["ReassignmentOptions", "ReassignmentResult", "population_centroids", "reassign_configurations"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class ReassignmentOptions:
    """Options of :func:`reassign_configurations`.

    ``b_s`` / ``b_0``: the similarity and home biases of Eq. 6.2 (dimensionless, sum 1; thesis
    Table 6.3: 0.9 / 0.1).
    """

    b_s: float = 0.9
    b_0: float = 0.1

    def __post_init__(self) -> None:
        if not (0.0 <= self.b_s <= 1.0 and 0.0 <= self.b_0 <= 1.0) or abs(self.b_s + self.b_0 - 1.0) > 1e-9:
            raise InvalidInputError(f"b_s and b_0 must lie in [0,1] and sum to 1, got {self.b_s}, {self.b_0}")


@dataclass(frozen=True)
class ReassignmentResult:
    """One answer per asked point: ``choice[k]`` the row of its IK set (-1: none is feasible),
    ``configurations[k]`` that configuration (NaN row when none), ``feasible[k]`` how many of its
    stored solutions are collision-free now, ``time_s`` the wall time of the call."""

    choice: IntArray
    configurations: FloatArray
    feasible: IntArray
    time_s: float

    @property
    def unreachable(self) -> IntArray:
        """Positions (into the asked points) with no feasible stored solution."""
        out: IntArray = np.flatnonzero(self.choice < 0).astype(np.intp)
        return out


def population_centroids(configurations: FloatArray, labels: IntArray) -> tuple[FloatArray, FloatArray]:
    """Eq. 6.5's population: the centroid (k, d) of the assigned configurations of each cluster
    label present and its size (k,)."""
    Q = np.asarray(configurations, dtype=np.float64)
    lab = np.asarray(labels, dtype=np.intp)
    if Q.ndim != 2 or lab.shape != (Q.shape[0],) or Q.shape[0] == 0:
        raise InvalidInputError(f"need (n, d) configurations and n labels, n >= 1; got {Q.shape} and {lab.shape}")
    keys, inverse, counts = np.unique(lab, return_inverse=True, return_counts=True)
    centers = np.zeros((keys.size, Q.shape[1]))
    np.add.at(centers, inverse, Q)
    centers /= counts[:, None]
    return centers, counts.astype(np.float64)


def reassign_configurations(
    ik_sets: Sequence[FloatArray],
    checker: Any,
    centers: FloatArray,
    counts: FloatArray,
    home: FloatArray,
    weights: FloatArray,
    options: ReassignmentOptions | None = None,
) -> ReassignmentResult:
    """Algorithm 6 for several task points at once.

    ``ik_sets``: the stored IK solutions (S_i, d) of each point to reassign; ``checker``: a
    collision checker with ``is_valid_batch`` holding the world as now sensed; ``centers`` /
    ``counts``: the population of Eq. 6.5 (see :func:`population_centroids`); ``home``: q_0;
    ``weights``: the Eq. 6.1 joint weights.
    """
    opts = options if options is not None else ReassignmentOptions()
    t0 = time.perf_counter()
    q0 = np.asarray(home, dtype=np.float64)
    d = q0.size
    sets = [np.asarray(s, dtype=np.float64).reshape(-1, d) for s in ik_sets]
    n = len(sets)
    choice = np.full(n, -1, dtype=np.intp)
    out = np.full((n, d), np.nan)
    feasible = np.zeros(n, dtype=np.intp)
    sizes = np.array([s.shape[0] for s in sets], dtype=np.intp)
    if n == 0 or sizes.sum() == 0:
        return ReassignmentResult(choice, out, feasible, time.perf_counter() - t0)
    allq = np.vstack(sets)
    owner = np.repeat(np.arange(n, dtype=np.intp), sizes)
    local = np.concatenate([np.arange(s, dtype=np.intp) for s in sizes])
    valid = np.asarray(checker.is_valid_batch(allq), dtype=bool)  # line 5, one batch
    feasible = np.bincount(owner[valid], minlength=n).astype(np.intp)
    if valid.any():
        idx = np.flatnonzero(valid)
        phi = similarity(allq[idx], centers, counts, q0, np.asarray(weights, dtype=np.float64), opts.b_s, opts.b_0)
        own = owner[idx]
        order = np.lexsort((phi, own))  # per point, the smallest phi first (line 8: argmin)
        first = order[np.r_[True, own[order][1:] != own[order][:-1]]]
        choice[own[first]] = local[idx[first]]
        out[own[first]] = allq[idx[first]]
    return ReassignmentResult(choice, out, feasible, time.perf_counter() - t0)
