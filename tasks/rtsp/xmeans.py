"""X-means clustering (Pelleg & Moore 2000) with the BIC of thesis Eq. 6.6-6.9 and its readings.

k-means itself is scikit-learn's; the model selection is ours (pyclustering's X-means breaks on
numpy 2).  Under the spherical Gaussian model, for data ``Q`` of ``r_n`` points in ``d`` dimensions
partitioned into ``k`` clusters ``Q_c`` of ``r_c`` points with centroids ``x_c``:

* Eq. 6.7  ``sigma^2 = 1/(r_n - k) * sum_i ||q_i - x_(i)||^2``
* Eq. 6.8  ``l(Q_c) = -r_c/2 log(2 pi) - r_c d/2 log(sigma^2) - (r_c - k)/2 + r_c log r_c - r_c log r_n``
* Eq. 6.6  ``BIC(M) = sum_c l(Q_c) - h/2 log r_n`` with ``h = (k - 1) + d k + 1`` free parameters
  (k-1 mixing weights, d k centroid coordinates, one variance).
* Eq. 6.9  a parent cluster is replaced by its two 2-means children when ``BIC(children) >
  BIC(parent)``, both evaluated on the parent's points only.

:class:`XMeansOptions` also has the reading of the thesis author's example code (``variance``:
the sum of Euclidean distances in place of ``sigma^2``; ``split``: farthest-point children), which
with the per-cluster penalty is the default because it gives the thesis's k.

The search starts from ``k_min`` clusters and alternates improve-params (k-means from the current
centroids) and improve-structure (one split test per cluster) until no split is accepted or
``k_max`` is reached; a fresh k-means with the resulting ``k`` gives the final clustering.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from sklearn.cluster import KMeans
from threadpoolctl import ThreadpoolController

from robots.errors import InvalidInputError

__all__ = ["SPLITS", "VARIANCES", "ClusteringResult", "XMeansOptions", "bic", "kmeans", "xmeans"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


VARIANCES: tuple[str, ...] = ("eq6.7", "distance_sum")
SPLITS: tuple[str, ...] = ("2means", "farthest")


@dataclass(frozen=True)
class XMeansOptions:
    """Options of :func:`xmeans`.

    The defaults are the reading that reproduces the thesis's k (Table 6.4: 3-8): the variance and
    the split of the thesis author's example code with pyclustering's per-cluster penalty; on the
    rebuilt cells A-D it chooses k = 3-8 at every size of Table 6.4, where Eq. 6.6-6.9 as written
    (``variance="eq6.7", split="2means", penalty="total"``) always reaches ``k_max`` = 40, with
    the same execution time and less planning time (docs/rtsp.md).  With ``k_min=1`` the default
    reading can refuse the first split of well separated blobs (the distance ratio of one split of
    7 blobs in 6-D is below its threshold); the thesis starts from ``k_min=3``.

    ``k_min``/``k_max``: bounds on the number of clusters (thesis Table 6.3 uses 3 and 40);
    ``n_init``: k-means restarts of the final fit; ``max_iter``: Lloyd iterations per k-means;
    ``max_samples``: fit the structure on at most this many randomly drawn points (None: all),
    every point is then labelled by its nearest centroid; ``seed``: seed of the generator that
    drives k-means initialisation and subsampling; ``penalty``: ``"total"`` (Eq. 6.6) or
    ``"per_cluster"`` (pyclustering's variant, see :func:`bic`); ``variance``: ``"eq6.7"`` (the
    squared distances over ``r_n - k``, Eq. 6.7) or ``"distance_sum"`` (the thesis author's example
    code, Cuebong/Cluster-RTSP ``XMeans.py``: the plain sum of the Euclidean distances to the
    centroids, undivided, in the log of Eq. 6.8); ``split``: children of a parent by ``"2means"``
    (k-means++ seeding and Lloyd iterations) or ``"farthest"`` (the author's code: centres a third of
    the way from the parent's centre towards its farthest member and the opposite way, one
    assignment step, then the members' means).
    """

    k_min: int = 3
    k_max: int = 40
    n_init: int = 3
    max_iter: int = 100
    max_samples: int | None = None
    seed: int = 0
    penalty: str = "per_cluster"
    variance: str = "distance_sum"
    split: str = "farthest"

    def __post_init__(self) -> None:
        if self.penalty not in ("total", "per_cluster"):
            raise InvalidInputError(f"penalty must be 'total' or 'per_cluster', got {self.penalty!r}")
        if self.variance not in VARIANCES:
            raise InvalidInputError(f"variance must be one of {VARIANCES}, got {self.variance!r}")
        if self.split not in SPLITS:
            raise InvalidInputError(f"split must be one of {SPLITS}, got {self.split!r}")
        if self.k_min < 1:
            raise InvalidInputError(f"k_min must be >= 1, got {self.k_min}")
        if self.k_max < self.k_min:
            raise InvalidInputError(f"k_max ({self.k_max}) must be >= k_min ({self.k_min})")
        if self.n_init < 1 or self.max_iter < 1:
            raise InvalidInputError("n_init and max_iter must be >= 1")
        if self.max_samples is not None and self.max_samples < 2:
            raise InvalidInputError(f"max_samples must be >= 2 or None, got {self.max_samples}")


@dataclass(frozen=True)
class ClusteringResult:
    """A partition: ``centers`` (k,d), ``labels`` (n,) in [0,k), ``counts`` (k,), its ``bic`` (Eq. 6.6)."""

    centers: FloatArray
    labels: IntArray
    counts: IntArray
    bic: float

    @property
    def k(self) -> int:
        """Number of clusters."""
        return int(self.centers.shape[0])


def bic(
    points: FloatArray, labels: IntArray, centers: FloatArray, *, penalty: str = "total", variance: str = "eq6.7"
) -> float:
    """BIC of a spherical-Gaussian clustering (Eq. 6.6-6.8); ``-inf`` when ``r_n <= k``.

    ``k`` is the number of rows of ``centers``; empty clusters contribute no likelihood term but
    still count in ``k`` and in the parameter count, as in Pelleg & Moore.  ``penalty="total"``
    subtracts ``h/2 log r_n`` once (Eq. 6.6); ``"per_cluster"`` once per cluster, as pyclustering's
    X-means does (it sums a penalised score per cluster), a k times stronger penalty that
    selects fewer clusters.  ``variance="distance_sum"`` puts the sum of the Euclidean distances
    (not squared, not divided by ``r_n - k``) in place of Eq. 6.7's ``sigma^2``, as the thesis
    author's example code does: the log-likelihood gain of a split is then about half of Eq. 6.7's
    (the log of a ratio of distances instead of squared distances) against the same penalty and
    mixing terms, so fewer splits pass.
    """
    x = np.asarray(points, dtype=np.float64)
    c = np.asarray(centers, dtype=np.float64)
    lab = np.asarray(labels, dtype=np.intp)
    r_n, d = x.shape
    k = c.shape[0]
    if r_n <= k:
        return -math.inf
    resid = x - c[lab]
    if variance == "distance_sum":
        sigma2 = float(np.sqrt((resid * resid).sum(1)).sum())
    else:
        sigma2 = float((resid * resid).sum()) / (r_n - k)  # Eq. 6.7
    sigma2 = max(sigma2, np.finfo(np.float64).tiny)  # coincident points: a finite, very good fit
    r_c = np.bincount(lab, minlength=k).astype(np.float64)
    r_c = r_c[r_c > 0]
    ll = (  # Eq. 6.8, summed over the clusters
        -r_c / 2.0 * math.log(2.0 * math.pi)
        - r_c * d / 2.0 * math.log(sigma2)
        - (r_c - k) / 2.0
        + r_c * np.log(r_c)
        - r_c * math.log(r_n)
    ).sum()
    h = (k - 1) + d * k + 1
    times = k if penalty == "per_cluster" else 1
    return float(ll - times * h / 2.0 * math.log(r_n))  # Eq. 6.6


_CONTROLLER: ThreadpoolController | None = None


def _two_means(x: FloatArray, rng: np.random.Generator, max_iter: int) -> tuple[IntArray, FloatArray]:
    """2-means of a parent cluster (k-means++ seeding, Lloyd iterations), in numpy.

    The split test runs once per cluster per round; scikit-learn's per-call overhead (and its
    OpenMP start-up on a busy machine) would dominate on these small sets.
    """
    first = x[int(rng.integers(x.shape[0]))]
    d2 = ((x - first) ** 2).sum(1)
    total = float(d2.sum())
    second = x[int(rng.choice(x.shape[0], p=d2 / total))] if total > 0 else x[-1]
    centers = np.vstack([first, second])
    labels = np.zeros(x.shape[0], dtype=np.intp)
    for it in range(max_iter):
        dist = ((x[:, None, :] - centers[None, :, :]) ** 2).sum(-1)
        new = np.argmin(dist, axis=1).astype(np.intp)
        if it > 0 and np.array_equal(new, labels):
            break
        labels = new
        for c in range(2):
            members = x[labels == c]
            if members.shape[0]:
                centers[c] = members.mean(0)
    return labels, centers


def _farthest_split(x: FloatArray, center: FloatArray) -> tuple[IntArray, FloatArray]:
    """Children of a parent as in the thesis author's code: centres at +-1/3 of the way to the
    farthest member, one nearest-centre assignment, then each child's mean."""
    dist = np.sqrt(((x - center) ** 2).sum(1))
    far = int(np.argmax(dist))
    step = (x[far] - center) / 3.0
    seeds = np.vstack([center + step, center - step])
    labels = np.argmin(((x[:, None, :] - seeds[None, :, :]) ** 2).sum(-1), axis=1).astype(np.intp)
    centers = np.vstack([x[labels == c].mean(0) if np.any(labels == c) else seeds[c] for c in range(2)])
    return labels, centers


def _fit(
    x: FloatArray, k: int, init: FloatArray | None, rng: np.random.Generator, n_init: int, max_iter: int
) -> KMeans:
    seed = int(rng.integers(0, 2**31 - 1))
    global _CONTROLLER
    if _CONTROLLER is None:
        _CONTROLLER = ThreadpoolController()
    with _CONTROLLER.limit(limits=1):  # OpenMP start-up costs more than it saves on these sizes
        return _fit_kmeans(x, k, init, seed, n_init, max_iter)


def _fit_kmeans(x: FloatArray, k: int, init: FloatArray | None, seed: int, n_init: int, max_iter: int) -> KMeans:
    if init is not None:
        km = KMeans(n_clusters=k, init=init, n_init=1, max_iter=max_iter, random_state=seed)
    else:
        km = KMeans(n_clusters=k, init="k-means++", n_init=n_init, max_iter=max_iter, random_state=seed)
    return km.fit(x)


def _result(x: FloatArray, centers: FloatArray) -> ClusteringResult:
    """Label every point by its nearest centroid and drop empty clusters."""
    c = np.asarray(centers, dtype=np.float64)
    d2 = (x * x).sum(1)[:, None] - 2.0 * x @ c.T + (c * c).sum(1)[None, :]
    labels = np.argmin(d2, axis=1).astype(np.intp)
    used = np.unique(labels)
    if used.size < c.shape[0]:
        c = c[used]
        labels = np.searchsorted(used, labels).astype(np.intp)
    counts = np.bincount(labels, minlength=c.shape[0]).astype(np.intp)
    return ClusteringResult(c, labels, counts, bic(x, labels, c))


def _check(points: FloatArray) -> FloatArray:
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise InvalidInputError(f"points must be a non-empty (n,d) array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InvalidInputError("points contain NaN or infinite values")
    return x


def kmeans(points: FloatArray, k: int, *, seed: int = 0, n_init: int = 3, max_iter: int = 100) -> ClusteringResult:
    """Plain k-means with a fixed ``k`` (the fixed-k experiment of thesis 6.3.2); k is capped at n."""
    x = _check(points)
    if k < 1:
        raise InvalidInputError(f"k must be >= 1, got {k}")
    k = min(k, int(np.unique(x, axis=0).shape[0]))
    rng = np.random.default_rng(seed)
    if k == 1:
        return _result(x, x.mean(0, keepdims=True))
    return _result(x, _fit(x, k, None, rng, n_init, max_iter).cluster_centers_)


def xmeans(points: FloatArray, options: XMeansOptions | None = None) -> ClusteringResult:
    """Cluster ``points`` (n,d) with X-means, choosing k in [k_min, k_max] by the BIC (Eq. 6.6-6.9)."""
    opts = options if options is not None else XMeansOptions()
    x = _check(points)
    rng = np.random.default_rng(opts.seed)
    fit_x = x
    if opts.max_samples is not None and x.shape[0] > opts.max_samples:
        fit_x = x[rng.choice(x.shape[0], size=opts.max_samples, replace=False)]
    distinct = int(np.unique(fit_x, axis=0).shape[0])
    k_max = min(opts.k_max, distinct)
    k = min(opts.k_min, k_max)
    centers = fit_x.mean(0, keepdims=True) if k <= 1 else _fit(fit_x, k, None, rng, 1, opts.max_iter).cluster_centers_
    while True:
        if centers.shape[0] > 1:  # improve-params
            km = _fit(fit_x, centers.shape[0], centers, rng, 1, opts.max_iter)
            centers, labels = km.cluster_centers_, km.labels_.astype(np.intp)
        else:
            labels = np.zeros(fit_x.shape[0], dtype=np.intp)
        # improve-structure: Eq. 6.9 on each parent cluster
        gains: list[tuple[float, int, FloatArray]] = []
        for c in range(centers.shape[0]):
            members = fit_x[labels == c]
            if members.shape[0] < 3 or float(np.ptp(members, axis=0).max()) == 0.0:
                continue
            one = np.zeros(members.shape[0], dtype=np.intp)
            parent = bic(members, one, members.mean(0, keepdims=True), penalty=opts.penalty, variance=opts.variance)
            if opts.split == "farthest":
                child_labels, child_centers = _farthest_split(members, members.mean(0))
            else:
                child_labels, child_centers = _two_means(members, rng, opts.max_iter)
            if np.all(child_labels == child_labels[0]):
                continue
            children = bic(members, child_labels, child_centers, penalty=opts.penalty, variance=opts.variance)
            if children > parent:
                gains.append((children - parent, c, child_centers))
        room = k_max - centers.shape[0]
        if not gains or room <= 0:
            break
        gains.sort(key=lambda g: -g[0])
        accepted = gains[:room]
        split = {c for _, c, _ in accepted}
        kept = [centers[c][None, :] for c in range(centers.shape[0]) if c not in split]
        centers = np.vstack(kept + [cc for _, _, cc in accepted])
        log.debug("x-means: %d splits accepted, k = %d", len(accepted), centers.shape[0])
    k = centers.shape[0]
    if k == 1:
        return _result(x, x.mean(0, keepdims=True))
    # a fresh k-means with the selected k (thesis 6.2.2.2), on the fitted sample, then label all points
    final = _fit(fit_x, k, None, rng, opts.n_init, opts.max_iter)
    return _result(x, final.cluster_centers_)
