"""The project's ``"alternating"`` sequencing method (not in the thesis).

Starting from RoboTSP's sequence and from Cluster-RTSP's (with the straight-move duration as
metric and the layered-graph refinement), alternate a TSP tour in joint space on the straight-move
duration with RoboTSP's exact layered-graph choice of configurations for that tour, straight moves
that collide made dearer; the sequence with the lowest estimated time (blocked moves counted at a
penalty measured by motion-planning a few of them, else ``blocked_move_penalty_s``) is kept, so it
is never worse than either start by that estimate.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from tasks.rtsp.cluster_rtsp import cluster_sequence
from tasks.rtsp.metrics import configuration_distances, time_metric_cost
from tasks.rtsp.robotsp import layered_graph_assignment, robotsp_sequence
from tasks.rtsp.tsp import solve_path

if TYPE_CHECKING:
    from tasks.rtsp.sequencing import SequencingOptions

__all__ = ["alternating_sequence"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
EdgeValid = Callable[[FloatArray, FloatArray], NDArray[np.bool_]]
DetourTime = Callable[[FloatArray, FloatArray], FloatArray]


def _calibrated_penalty(
    starts: list[tuple[IntArray, FloatArray]],
    home: FloatArray,
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray | None,
    edge_valid: Callable[[FloatArray, FloatArray], NDArray[np.bool_]] | None,
    detour_time: Callable[[FloatArray, FloatArray], FloatArray] | None,
    opts: SequencingOptions,
) -> float:
    """The extra time of a blocked straight move, measured: up to ``calibration_moves`` blocked
    moves of the start sequences are motion-planned (``detour_time``) and the median of
    ``planned duration - straight duration`` returned; ``blocked_move_penalty_s`` when nothing
    can be measured.  What a detour costs depends on the cell (median +1 s per planned segment on
    the ERICA cell, +4-6 s on cell D), so a fixed guess either over- or under-weights them."""
    fallback = opts.blocked_move_penalty_s
    if detour_time is None or edge_valid is None or opts.calibration_moves == 0:
        return fallback
    blocked_a: list[FloatArray] = []
    blocked_b: list[FloatArray] = []
    for _order, configs in starts:
        chain = np.vstack([home[None, :], configs, home[None, :]])
        ok = np.asarray(edge_valid(chain[:-1], chain[1:]), dtype=bool)
        blocked_a.extend(chain[:-1][~ok])
        blocked_b.extend(chain[1:][~ok])
    if not blocked_a:
        return fallback
    rng = np.random.default_rng(opts.seed)
    pick = rng.choice(len(blocked_a), size=min(opts.calibration_moves, len(blocked_a)), replace=False)
    a = np.asarray([blocked_a[k] for k in pick])
    b = np.asarray([blocked_b[k] for k in pick])
    planned = np.asarray(detour_time(a, b), dtype=np.float64)
    metric = "trapezoid" if acceleration_limits is not None else "max_time"
    straight = np.array(
        [
            configuration_distances(
                x, y, metric=metric, velocity_limits=velocity_limits, acceleration_limits=acceleration_limits
            )[0, 0]
            for x, y in zip(a, b, strict=True)
        ]
    )
    extra = planned - straight
    extra = extra[np.isfinite(extra)]
    if extra.size == 0:
        return fallback
    value = float(max(0.0, np.median(extra)))
    log.info("blocked-move penalty calibrated on %d planned moves: %.2f s", extra.size, value)
    return value


def _alternating_sequence(
    ik_sets: Sequence[FloatArray],
    home: FloatArray,
    start_order: IntArray,
    start_configs: FloatArray,
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray | None,
    edge_valid: Callable[[FloatArray, FloatArray], NDArray[np.bool_]] | None,
    opts: SequencingOptions,
    penalty_s: float,
) -> tuple[IntArray, FloatArray, float]:
    """Alternate tour and configuration choice from a start sequence; see the module docstring.

    ``penalty_s``: the estimated extra time (s) of a straight move that collides.  Returns (order,
    configurations in that order, estimated time + blocked-move penalties).
    """
    sets = [np.asarray(s, dtype=np.float64) for s in ik_sets]
    metric = "trapezoid" if acceleration_limits is not None else "max_time"
    per_point = np.empty((len(sets), home.size))
    per_point[start_order] = start_configs
    penalties: dict[tuple[int, int], float] = {}

    known: dict[tuple[bytes, bytes], bool] = {}  # straight-move validity, reused across rounds

    def moves_valid(starts: FloatArray, ends: FloatArray) -> NDArray[np.bool_]:
        assert edge_valid is not None
        keys = [(a.tobytes(), b.tobytes()) for a, b in zip(starts, ends, strict=True)]
        todo = [k for k, key in enumerate(keys) if key not in known and key[::-1] not in known]
        if todo:
            fresh = np.asarray(edge_valid(starts[todo], ends[todo]), dtype=bool)
            known.update((keys[k], bool(v)) for k, v in zip(todo, fresh, strict=True))
        return np.array([known.get(key, known.get(key[::-1], False)) for key in keys], dtype=bool)

    def score(order: IntArray, configs: FloatArray) -> tuple[float, list[tuple[int, int]]]:
        estimate = time_metric_cost(configs, home, velocity_limits, acceleration_limits)
        if edge_valid is None:
            return estimate, []
        chain = np.vstack([home[None, :], configs, home[None, :]])
        ids = np.concatenate(([-1], order, [-1]))
        ok = moves_valid(chain[:-1], chain[1:])
        blocked = [(int(ids[k]), int(ids[k + 1])) for k in np.flatnonzero(~ok)]
        return estimate + penalty_s * len(blocked), blocked

    best_score, _ = score(start_order, start_configs)
    best = (start_order.astype(np.intp), start_configs.copy())
    for round_index in range(opts.alternating_rounds):
        nodes = np.vstack([home[None, :], per_point])
        dist = configuration_distances(
            nodes, metric=metric, velocity_limits=velocity_limits, acceleration_limits=acceleration_limits
        )
        dist = 0.5 * (dist + dist.T)  # the trapezoid duration is symmetric up to rounding
        for (a, b), extra in penalties.items():
            dist[a + 1, b + 1] += extra
            dist[b + 1, a + 1] += extra
        order = solve_path(
            dist,
            start=0,
            end=0,
            solver=opts.solver,
            seed=opts.seed + round_index,
            lkh_max_trials=opts.alternating_lkh_trials,
            lkh_initial_period=opts.alternating_lkh_trials,
            check=False,
        )
        order = np.asarray(order[1:-1] - 1, dtype=np.intp)
        choice, _cost = layered_graph_assignment(
            [sets[i] for i in order], home, velocity_limits, metric=metric, acceleration_limits=acceleration_limits
        )
        configs = np.vstack([sets[i][c] for i, c in zip(order, choice, strict=True)])
        per_point[order] = configs
        value, blocked = score(order, configs)
        for a, b in blocked:
            if a >= 0 and b >= 0:
                penalties[(a, b)] = penalty_s
        if value < best_score - 1e-9:
            best_score, best = value, (order, configs)
        elif not blocked:
            break  # no improvement and nothing new to avoid: a fixed point
    return best[0], best[1], best_score


def alternating_sequence(
    ik_sets: Sequence[FloatArray],
    home: FloatArray,
    opts: SequencingOptions,
    *,
    points: FloatArray,
    home_point: FloatArray,
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray | None = None,
    joint_weights: FloatArray | None = None,
    edge_valid: EdgeValid | None = None,
    detour_time: DetourTime | None = None,
) -> tuple[IntArray, FloatArray, float]:
    """The ``"alternating"`` method: (order, configurations in that order, estimated time with the
    blocked-move penalties).  ``detour_time(A, B)`` (durations of planned motions, NaN when
    unplannable) calibrates the blocked-move penalty (:func:`_calibrated_penalty`)."""
    q0 = np.asarray(home, dtype=np.float64)
    vel = np.asarray(velocity_limits, dtype=np.float64)
    acc = None if acceleration_limits is None else np.asarray(acceleration_limits, dtype=np.float64)
    starts: list[tuple[IntArray, FloatArray]] = []
    if opts.alternating_start in ("robotsp", "both"):
        # RoboTSP as published (2-opt); LKH on the task-space tour took 17 s at 400 pipe points
        rs = robotsp_sequence(points, ik_sets, q0, home_point, vel, solver="2opt", seed=opts.seed)
        starts.append((np.asarray(rs.order, dtype=np.intp), rs.configurations))
    if opts.alternating_start in ("cluster-rtsp", "both"):
        clustered = cluster_sequence(
            ik_sets,
            q0,
            replace(
                opts,
                method="cluster-rtsp",
                solver="2opt",  # a start only: LKH's 40+ cluster tours cost more than they win here
                metric="trapezoid" if acc is not None else "max_time",
                refine=True,
                edge_rounds=0,
                assignment=replace(opts.assignment, population="exact"),
            ),
            velocity_limits=vel,
            acceleration_limits=acc,
            joint_weights=joint_weights,
        )
        starts.append((clustered.order, clustered.configurations))
    penalty = _calibrated_penalty(starts, q0, vel, acc, edge_valid, detour_time, opts)
    results = [
        _alternating_sequence(ik_sets, q0, order0, configs0, vel, acc, edge_valid, opts, penalty)
        for order0, configs0 in starts
    ]
    return min(results, key=lambda r: r[2])
