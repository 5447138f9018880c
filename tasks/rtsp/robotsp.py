"""RoboTSP (Suarez-Ruiz et al. [135], thesis 2.2.3 and 6.3.3): the baseline of Cluster-RTSP.

1. A task-space tour: 2-opt over the Euclidean distances of the task points, starting and ending
   at the tool position of the home configuration.
2. For that fixed tour, the best configuration per point by a shortest path through the layered
   graph of IK solutions: layer 0 is home, layer t the IK solutions of the t-th visited point, the
   last layer home again; edges join consecutive layers only, weighted by
   ``max_j |q_j - q'_j| / v_max_j`` (the time of the slowest joint).  The graph is a DAG, so the
   shortest path is an exact dynamic programme over the layers (what Dijkstra finds on it).

The tour is a cycle: both directions are assigned and the cheaper kept.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.metrics import configuration_distances
from tasks.rtsp.tsp import euclidean_matrix, solve_path

__all__ = ["RoboTSPSequence", "layered_graph_assignment", "robotsp_sequence"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class RoboTSPSequence:
    """``order``: task-point indices (into the given sets) in visiting order; ``configurations``:
    (n,d) chosen per visited point, in order; ``choice``: row of each chosen solution in its IK set
    (in visiting order); ``cost``: layered-graph cost (s) home -> ... -> home; ``tour_length``:
    task-space tour length (m)."""

    order: IntArray
    configurations: FloatArray
    choice: IntArray
    cost: float
    tour_length: float


def layered_graph_assignment(
    layers: Sequence[FloatArray],
    home: FloatArray,
    velocity_limits: FloatArray,
    *,
    metric: str = "max_time",
    acceleration_limits: FloatArray | None = None,
) -> tuple[IntArray, float]:
    """Shortest home -> layers[0] -> ... -> layers[-1] -> home path, one node per layer.

    ``layers``: (S_t, d) arrays in visiting order (S_t >= 1).  Returns the chosen row per layer
    and the path cost, in seconds under ``max_j |dq_j| / v_max_j`` (RoboTSP's weight) or another
    :mod:`~tasks.rtsp.metrics` metric (``"trapezoid"`` needs ``acceleration_limits``).
    """
    q0 = np.asarray(home, dtype=np.float64)[None, :]
    v = np.asarray(velocity_limits, dtype=np.float64)
    cost = np.zeros(1)
    prev = q0
    back: list[IntArray] = []
    for t, layer in enumerate(layers):
        cur = np.asarray(layer, dtype=np.float64)
        if cur.ndim != 2 or cur.shape[0] == 0:
            raise InvalidInputError(f"layer {t} has no configuration")
        total = cost[:, None] + configuration_distances(
            prev, cur, metric=metric, velocity_limits=v, acceleration_limits=acceleration_limits
        )
        arg = np.argmin(total, axis=0).astype(np.intp)
        back.append(arg)
        cost = total[arg, np.arange(cur.shape[0])]
        prev = cur
    final = (
        cost
        + configuration_distances(prev, q0, metric=metric, velocity_limits=v, acceleration_limits=acceleration_limits)[
            :, 0
        ]
    )
    j = int(np.argmin(final))
    best = float(final[j])
    choice = np.empty(len(layers), dtype=np.intp)
    for t in range(len(layers) - 1, -1, -1):
        choice[t] = j
        j = int(back[t][j])
    return choice, best


def robotsp_sequence(
    points: FloatArray,
    ik_sets: Sequence[FloatArray],
    home: FloatArray,
    home_point: FloatArray,
    velocity_limits: FloatArray,
    *,
    solver: str = "2opt",
    seed: int = 0,
) -> RoboTSPSequence:
    """RoboTSP on task points ``points`` (n,3) with IK sets ``ik_sets`` (all non-empty).

    ``home`` is q_0 and ``home_point`` its tool position (3,), where the task-space tour starts.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] != len(ik_sets) or p.shape[0] == 0:
        raise InvalidInputError(f"points must be (n,3) with one IK set per point; got {p.shape}, {len(ik_sets)} sets")
    nodes = np.vstack([np.asarray(home_point, dtype=np.float64).reshape(1, -1), p])
    dist = euclidean_matrix(nodes)
    tour = solve_path(dist, start=0, end=0, solver=solver, seed=seed)
    visit = tour[1:-1] - 1
    length = float(dist[tour[:-1], tour[1:]].sum())
    best: tuple[IntArray, IntArray, float] | None = None
    for seq in (visit, visit[::-1]):
        choice, cost = layered_graph_assignment([ik_sets[i] for i in seq], home, velocity_limits)
        if best is None or cost < best[2]:
            best = (seq.copy(), choice, cost)
    assert best is not None
    order, choice, cost = best
    configs = np.vstack([np.asarray(ik_sets[i], dtype=np.float64)[c] for i, c in zip(order, choice, strict=True)])
    log.debug("robotsp: tour %.3f m, layered cost %.3f s", length, cost)
    return RoboTSPSequence(order.astype(np.intp), configs, choice, cost, length)
