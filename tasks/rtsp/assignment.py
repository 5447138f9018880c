"""Configuration assignment of Cluster-RTSP (thesis 6.2.2.1, Algorithm 5).

Each task point ``p_i`` has a set ``Q_i`` of collision-free IK solutions; the assignment keeps one
per point, the one most similar to the whole population ``Q`` (and close to home):

* Eq. 6.1  ``delta(q, q') = sum_j w_j (q_j - q'_j)^2`` (weighted squared joint-space distance);
* Eq. 6.2  ``phi(q) = b_s * delta_bar(q) + b_0 * delta(q, q_0)``, ``b_s + b_0 = 1``;
* Eq. 6.3  ``delta_bar(q)`` = mean dissimilarity of ``q`` to the population, replaced by
* Eq. 6.5  ``delta_w(q) = sum_c (r_c / r_n) delta(q, x_c)`` over the X-means centroids ``x_c``
  holding ``r_c`` of the ``r_n`` configurations;
* Eq. 6.4  each round removes the ``m_i = max(1, round(ln |Q_i|))`` candidates of largest ``phi``
  from every ``Q_i`` with more than one left, re-clusters and repeats until ``|Q_i| = 1``
  (Algorithm 5, lines 1-9).

Note: with a squared Euclidean ``delta``, ``delta_w`` with centroids equal to the cluster means is
exactly ``delta(q, mean(Q)) + const`` (the between-cluster spread), so ``population="exact"``
(Eq. 6.3 in closed form, no clustering) ranks the candidates like Eq. 6.5 with exact centroids and
is much faster; ``population="xmeans"`` follows the thesis literally.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.xmeans import XMeansOptions, xmeans

__all__ = [
    "AssignmentOptions",
    "AssignmentResult",
    "assign_configurations",
    "joint_weights_from_model",
    "reduction_size",
    "similarity",
    "weighted_dissimilarity",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


def _default_assignment_xmeans() -> XMeansOptions:
    return XMeansOptions(k_min=3, k_max=40, n_init=1, max_iter=50, max_samples=2000)


@dataclass(frozen=True)
class AssignmentOptions:
    """Options of :func:`assign_configurations`.

    ``b_s``/``b_0``: similarity and home biases of Eq. 6.2 (dimensionless, ``b_s + b_0 = 1``; thesis
    Table 6.3: 0.9 / 0.1); ``population``: ``"xmeans"`` (Eq. 6.5 over X-means centroids, as the
    thesis) or ``"exact"`` (Eq. 6.3 in closed form); ``xmeans``: the clustering options of each
    round (its seed is replaced by one drawn from ``seed``); ``seed``: seed of the generator.
    """

    b_s: float = 0.9
    b_0: float = 0.1
    population: str = "xmeans"
    xmeans: XMeansOptions = field(default_factory=_default_assignment_xmeans)
    seed: int = 0

    def __post_init__(self) -> None:
        if not (0.0 <= self.b_s <= 1.0 and 0.0 <= self.b_0 <= 1.0) or abs(self.b_s + self.b_0 - 1.0) > 1e-9:
            raise InvalidInputError(f"b_s and b_0 must lie in [0,1] and sum to 1, got {self.b_s}, {self.b_0}")
        if self.population not in ("xmeans", "exact"):
            raise InvalidInputError(f"population must be 'xmeans' or 'exact', got {self.population!r}")


@dataclass(frozen=True)
class AssignmentResult:
    """``configurations`` (n,d): the kept IK solution of each point; ``choice`` (n,): its row in ``Q_i``;
    ``rounds``: trimming rounds run; ``clusters_per_round``: k found by X-means in each round."""

    configurations: FloatArray
    choice: IntArray
    rounds: int
    clusters_per_round: tuple[int, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary."""
        return {"rounds": self.rounds, "clusters_per_round": list(self.clusters_per_round)}


def weighted_dissimilarity(q: FloatArray, others: FloatArray, weights: FloatArray) -> FloatArray:
    """Eq. 6.1 between each row of ``q`` (n,d) and each row of ``others`` (m,d): shape (n,m)."""
    a = np.atleast_2d(np.asarray(q, dtype=np.float64)) * np.sqrt(weights)
    b = np.atleast_2d(np.asarray(others, dtype=np.float64)) * np.sqrt(weights)
    out = (a * a).sum(1)[:, None] + (b * b).sum(1)[None, :] - 2.0 * a @ b.T
    res: FloatArray = np.maximum(out, 0.0)
    return res


def similarity(
    q: FloatArray,
    centers: FloatArray,
    counts: NDArray[Any],
    home: FloatArray,
    weights: FloatArray,
    b_s: float,
    b_0: float,
) -> FloatArray:
    """Eq. 6.2 with Eq. 6.5: ``b_s * sum_c (r_c/r_n) delta(q, x_c) + b_0 * delta(q, q_0)`` per row of q."""
    r = np.asarray(counts, dtype=np.float64)
    delta_w = weighted_dissimilarity(q, centers, weights) @ (r / r.sum())  # Eq. 6.5
    delta_home = weighted_dissimilarity(q, home[None, :], weights)[:, 0]
    out: FloatArray = b_s * delta_w + b_0 * delta_home  # Eq. 6.2
    return out


def reduction_size(count: int | IntArray) -> IntArray:
    """Eq. 6.4: ``m_i = max(1, round(ln |Q_i|))`` (round half up)."""
    c = np.asarray(count, dtype=np.float64)
    m = np.maximum(1, np.floor(np.log(np.maximum(c, 1.0)) + 0.5)).astype(np.intp)
    return m


def joint_weights_from_model(
    fk_batch: Any,
    lower: FloatArray,
    upper: FloatArray,
    *,
    samples: int = 256,
    seed: int = 0,
    floor_ratio: float = 0.05,
) -> FloatArray:
    """Joint weights ``w_j`` of Eq. 6.1: the largest displacement per radian of the tool point when
    joint ``j`` alone moves (the radius of the tool point about axis ``j``), maximised over random
    configurations within the limits.  Weights below ``floor_ratio * max`` are raised to it, so the
    wrist roll (tool point on its axis) keeps a positive weight.  ``fk_batch(Q) -> (N,4,4)``.
    """
    lo = np.maximum(np.asarray(lower, dtype=np.float64), -math.pi)
    hi = np.minimum(np.asarray(upper, dtype=np.float64), math.pi)
    d = lo.size
    rng = np.random.default_rng(seed)
    q = rng.uniform(lo, hi, size=(samples, d))
    h = 1e-4
    base = np.asarray(fk_batch(q))[:, :3, 3]
    w = np.empty(d)
    for j in range(d):
        qj = q.copy()
        qj[:, j] += h
        disp = np.linalg.norm(np.asarray(fk_batch(qj))[:, :3, 3] - base, axis=1) / h
        w[j] = float(disp.max())
    top = float(w.max())
    if not math.isfinite(top) or top <= 0.0:
        return np.ones(d)
    result: FloatArray = np.maximum(w, floor_ratio * top)
    return result


def assign_configurations(
    ik_sets: Sequence[FloatArray],
    home: FloatArray,
    weights: FloatArray | None = None,
    options: AssignmentOptions | None = None,
) -> AssignmentResult:
    """Algorithm 5: keep one configuration per task point by recursive trimming.

    ``ik_sets``: one (S_i, d) array per task point, every S_i >= 1 (drop unreachable points
    first); ``home``: q_0 (d,); ``weights``: w_j of Eq. 6.1 (d,), ones when None.
    """
    opts = options if options is not None else AssignmentOptions()
    if len(ik_sets) == 0:
        raise InvalidInputError("no task point to assign: every point is unreachable")
    q0 = np.asarray(home, dtype=np.float64)
    d = q0.size
    sets = [np.asarray(s, dtype=np.float64).reshape(-1, d) if np.size(s) else np.zeros((0, d)) for s in ik_sets]
    sizes = np.array([s.shape[0] for s in sets], dtype=np.intp)
    if np.any(sizes == 0):
        raise InvalidInputError(f"task points {np.flatnonzero(sizes == 0).tolist()} have no IK solution")
    w = np.ones(d) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (d,) or np.any(w <= 0) or not np.all(np.isfinite(w)):
        raise InvalidInputError(f"joint weights must be {d} positive finite numbers")
    allq = np.vstack(sets)
    if not np.all(np.isfinite(allq)):
        raise InvalidInputError("IK solutions contain NaN or infinite values")
    n = sizes.size
    owner = np.repeat(np.arange(n, dtype=np.intp), sizes)
    local = np.concatenate([np.arange(s, dtype=np.intp) for s in sizes])
    alive = np.ones(allq.shape[0], dtype=bool)
    sw = np.sqrt(w)
    rng = np.random.default_rng(opts.seed)
    rounds = 0
    ks: list[int] = []
    counts = sizes.copy()
    while np.any(counts > 1):  # Algorithm 5, line 1
        idx = np.flatnonzero(alive)
        qa = allq[idx]
        if opts.population == "xmeans":  # line 2: X, R <- Xmeans(Q), clustered in the Eq. 6.1 metric
            res = xmeans(qa * sw, replace(opts.xmeans, seed=int(rng.integers(2**31 - 1))))
            centers, r = res.centers / sw, res.counts.astype(np.float64)
            ks.append(res.k)
        else:  # Eq. 6.3 exactly: mean dissimilarity = delta(q, mean) + weighted variance (constant)
            centers, r = qa.mean(0, keepdims=True), np.ones(1)
            ks.append(1)
        phi = similarity(qa, centers, r, q0, w, opts.b_s, opts.b_0)  # line 4
        own = owner[idx]
        order = np.lexsort((-phi, own))  # line 5: per point, worst (largest phi) first
        sorted_owner = own[order]
        group_start = np.searchsorted(sorted_owner, sorted_owner, side="left")
        rank = np.arange(order.size) - group_start
        m = np.minimum(reduction_size(counts), counts - 1)  # line 6, keep at least one
        drop = rank < m[sorted_owner]  # line 7
        alive[idx[order[drop]]] = False
        counts = np.bincount(owner[alive], minlength=n).astype(np.intp)
        rounds += 1
    kept = np.flatnonzero(alive)
    kept = kept[np.argsort(owner[kept])]
    log.debug("assignment: %d points, %d candidates, %d rounds", n, allq.shape[0], rounds)
    return AssignmentResult(allq[kept].copy(), local[kept].copy(), rounds, tuple(ks))


def arm_joint_weights(model: Any, *, samples: int = 200, seed: int = 0, floor_ratio: float = 0.05) -> FloatArray:
    """Eq. 6.1 weights: for each joint, the largest distance of any downstream joint origin or the
    TCP from its axis (the largest displacement per radian of a robot point, [135]), maximised over
    random configurations; raised to at least ``floor_ratio`` times the largest weight."""
    if not hasattr(model, "joint_frames_batch"):
        return joint_weights_from_model(model.fk_batch, model.lower, model.upper, samples=samples, seed=seed)
    rng = np.random.default_rng(seed)
    lo = np.maximum(model.lower, -math.pi)
    hi = np.minimum(model.upper, math.pi)
    q = rng.uniform(lo, hi, size=(samples, model.dof))
    frames = np.asarray(model.joint_frames_batch(q))  # (N, dof+1, 4, 4), last = TCP
    axes = np.einsum("nkij,kj->nki", frames[:, : model.dof, :3, :3], np.asarray(model.joint_axes))
    origins = frames[:, :, :3, 3]
    w = np.zeros(model.dof)
    for j in range(model.dof):
        lever = origins[:, j + 1 :] - origins[:, j : j + 1]
        along = np.einsum("nki,ni->nk", lever, axes[:, j])
        radial = np.linalg.norm(lever - along[..., None] * axes[:, j, None, :], axis=-1)
        w[j] = float(radial.max())
    top = float(w.max())
    out: FloatArray = np.maximum(w, floor_ratio * top) if top > 0 else np.ones(model.dof)
    return out
