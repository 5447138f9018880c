"""A lower bound on the execution time of any RTSP plan over given IK solutions.

Every task point is entered exactly once, and the tour ends with one move back to home; each
move starts and ends at rest (the arm stops at every task point).  A rest-to-rest move of joint
``j`` over ``|dq_j|`` under speed ``v_j`` and acceleration ``a_j`` takes at least

    T_j = 2 sqrt(|dq_j| / a_j)            if |dq_j| <= v_j^2 / a_j   (triangular profile)
    T_j = |dq_j| / v_j + v_j / a_j        otherwise                  (trapezoidal profile)

so any trajectory between two configurations, straight or planned around obstacles, lasts at
least ``T(q, q') = max_j T_j`` (the straight synchronised move can be longer: the joints bounding
speed and acceleration may differ).  Summing, over every point and home, the cheapest move into
it from any configuration of any other point bounds every sequence, every configuration choice and
every motion planner from below:

    execution >= sum_i min_{q in Q_i, q' in Q_j, j != i} T(q', q)

A tighter bound counts both moves at a point (the degree bound of the TSP, here with the
configuration choice): the tour is closed (home -> points -> home), so every node - home and each
point - has one move in and one move out, from and to two *different* nodes (with at least two
points), and both touch the node at the *same* configuration. With ``m_j(q)`` the cheapest move
between ``q`` and any configuration of node ``j``, and ``m_(1)(q) <= m_(2)(q)`` the two smallest
over the other nodes, the tour's moves sum to

    execution >= 1/2 sum_i min_{q in Q_i} (m_(1)(q) + m_(2)(q))

which is never below the entry bound (``m_(2) >= m_(1)`` at the same ``q``); ``total_s`` is the
larger of the two (both are computed, both are true bounds).

A method cannot beat a baseline by more than ``1 - bound / baseline``; the benchmark reports that
ceiling beside the measured ratios.

The minima over all configuration pairs are found with a Chebyshev kd-tree on ``q / v``: at
distance ``rho = max_j |dq_j| / v_j`` the joint ``j`` attaining it alone needs ``T_j(rho v_j)``, so
``T >= h(rho) = min_j T_j(rho v_j)``, increasing in ``rho``.  Among a configuration's k nearest
neighbours every unseen node costs at least ``h`` of the k-th distance, so capping the seen values
by it keeps both bounds true at any ``k``; ``k`` doubles until, for each node, the configurations
attaining both minima are uncapped (exact).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from robots.errors import InvalidInputError

__all__ = ["ExecutionBound", "execution_lower_bound", "joint_minimum_time"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ExecutionBound:
    """``total_s``: the bound (s), the larger of ``entry_s`` and ``degree_s``; ``per_point_s``:
    each point's cheapest entering move (s), in the order of the IK sets; ``home_s``: the cheapest
    move back to home (s); ``entry_s``: their sum (the entry bound); ``degree_s``: the degree
    bound (both moves at each node, at one configuration)."""

    total_s: float
    per_point_s: FloatArray
    home_s: float
    entry_s: float = float("nan")
    degree_s: float = float("nan")


def joint_minimum_time(dq: FloatArray, velocity_limits: FloatArray, acceleration_limits: FloatArray) -> FloatArray:
    """``max_j T_j(|dq_j|)`` (s) of rest-to-rest moves ``dq`` (..., d) under per-joint limits."""
    d = np.abs(np.asarray(dq, dtype=np.float64))
    v = np.asarray(velocity_limits, dtype=np.float64)
    a = np.asarray(acceleration_limits, dtype=np.float64)
    tri = 2.0 * np.sqrt(d / a)
    trap = d / v + v / a
    out: FloatArray = np.where(d <= v * v / a, tri, trap).max(axis=-1)
    return out


def _times_at_distances(rho: FloatArray, v: FloatArray, a: FloatArray) -> FloatArray:
    """``h(rho) = min_j T_j(rho v_j)`` of every entry of ``rho``: the least time of a move at
    Chebyshev distance ``rho`` (inf stays inf)."""
    r = np.asarray(rho, dtype=np.float64)
    d = np.where(np.isfinite(r), r, 0.0)[..., None] * v
    t: FloatArray = np.where(d <= v * v / a, 2.0 * np.sqrt(d / a), d / v + v / a).min(axis=-1)
    return np.where(np.isfinite(r), t, np.inf)


def execution_lower_bound(
    ik_sets: Sequence[FloatArray],
    home: FloatArray,
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray,
) -> ExecutionBound:
    """The bound of the module docstring for the points whose IK solutions are ``ik_sets``.

    ``velocity_limits``/``acceleration_limits`` are the limits the trajectories may use (already
    scaled, and inflated by any tolerance the trajectory check allows, to stay a true bound).
    """
    q0 = np.asarray(home, dtype=np.float64).reshape(-1)
    dof = q0.size
    v = np.asarray(velocity_limits, dtype=np.float64)
    a = np.asarray(acceleration_limits, dtype=np.float64)
    if v.shape != (dof,) or a.shape != (dof,) or np.any(v <= 0) or np.any(a <= 0):
        raise InvalidInputError(f"velocity and acceleration limits must be {dof} positive numbers")
    sets = [np.asarray(s, dtype=np.float64).reshape(-1, dof) for s in ik_sets]
    if not sets or any(s.shape[0] == 0 for s in sets):
        raise InvalidInputError("execution_lower_bound needs at least one point, each with at least one configuration")
    configs = np.vstack([q0[None, :], *sets])
    owner = np.concatenate(([-1], np.repeat(np.arange(len(sets)), [s.shape[0] for s in sets])))
    tree = cKDTree(configs / v)
    starts = np.concatenate(([0, 1], 1 + np.cumsum([s.shape[0] for s in sets])))

    single = len(sets) == 1  # home -> point -> home: both moves of a node touch the same other node

    def node_bounds(group: int, rows: FloatArray) -> tuple[float, float]:
        """(min over ``rows`` of m_(1), min over ``rows`` of m_(1) + m_(2)) for one node; with one
        other node only, m_(2) = m_(1) (both moves go to it)."""
        k = min(configs.shape[0], rows.shape[0] + 16)
        while True:
            dist, idx = tree.query(rows / v, k=k, p=np.inf)
            dist = np.atleast_2d(dist)
            idx = np.atleast_2d(idx)
            t = joint_minimum_time(configs[idx] - rows[:, None, :], v, a)
            t[owner[idx] == group] = np.inf
            order = np.argsort(t, axis=1, kind="stable")
            t_sorted = np.take_along_axis(t, order, axis=1)
            own_sorted = np.take_along_axis(owner[idx], order, axis=1)
            m1 = t_sorted[:, 0]
            if single:
                m2 = m1
            else:
                # the cheapest move to a node other than the first one's
                other = (own_sorted != own_sorted[:, :1]) & np.isfinite(t_sorted)
                m2 = np.where(other.any(axis=1), t_sorted[np.arange(rows.shape[0]), other.argmax(axis=1)], np.inf)
            # every configuration not yet seen is at least the k-th distance away, so any move to
            # it costs at least h of that distance: capping by h keeps both values lower bounds
            h = np.full(rows.shape[0], np.inf) if k >= configs.shape[0] else _times_at_distances(dist[:, -1], v, a)
            entry_low = np.minimum(m1, h)
            pair_low = entry_low + np.minimum(m2, h)
            e, p = int(np.argmin(entry_low)), int(np.argmin(pair_low))
            if k >= configs.shape[0] or (m1[e] <= h[e] and m2[p] <= h[p]):  # both minimisers exact
                return float(entry_low[e]), float(pair_low[p])
            k = min(configs.shape[0], 2 * k)

    nodes = [node_bounds(i, configs[starts[i + 1] : starts[i + 2]]) for i in range(len(sets))]
    home_entry, home_pair = node_bounds(-1, q0[None, :])
    per_point = np.array([n[0] for n in nodes], dtype=np.float64)
    home_s = home_entry
    entry = float(per_point.sum() + home_s)
    degree = 0.5 * (sum(n[1] for n in nodes) + home_pair)
    return ExecutionBound(max(entry, degree), per_point, home_s, entry, degree)
