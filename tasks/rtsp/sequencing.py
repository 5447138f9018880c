"""Configuration sequencing: Cluster-RTSP (Algorithm 4, lines 5-15) and its baselines.

Given the collision-free IK solutions of the reachable task points and the home configuration:

* ``"cluster-rtsp"``: configuration assignment (Algorithm 5), X-means clustering of the assigned
  configurations in joint space (Eq. 6.6-6.9), then the clustered TSP (6.2.2.3);
* ``"fixed-k"``: the same with k-means at a given k (thesis 6.3.2);
* ``"tsp"``: the same assignment, then one TSP over all configurations (k = 1);
* ``"robotsp"``: the RoboTSP baseline (task-space tour, then the layered-graph assignment);
* ``"alternating"`` (not in the thesis): starting from RoboTSP's sequence and from Cluster-RTSP's
  (with the straight-move duration as metric and the layered-graph refinement), alternate a TSP
  tour in joint space on the straight-move duration with RoboTSP's exact layered-graph choice of
  configurations for that tour, straight moves that collide made dearer; the sequence with the
  lowest estimated time (blocked moves counted at a penalty measured by motion-planning a few of
  them, else ``blocked_move_penalty_s``) is kept, so it is never worse than either start by that
  estimate.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError, UnknownNameError
from tasks.rtsp.assignment import AssignmentOptions, assign_configurations
from tasks.rtsp.clustered_tsp import ClusteredTour, clustered_tour
from tasks.rtsp.metrics import METRICS, configuration_distances
from tasks.rtsp.result import SequenceResult
from tasks.rtsp.robotsp import layered_graph_assignment, robotsp_sequence
from tasks.rtsp.tsp import SOLVERS, path_length, solve_path
from tasks.rtsp.xmeans import XMeansOptions, kmeans, xmeans

__all__ = ["METHODS", "MethodName", "SequencingOptions", "sequence_configurations", "time_metric_cost"]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
MethodName = Literal["cluster-rtsp", "robotsp", "tsp", "fixed-k", "alternating"]
METHODS: tuple[str, ...] = ("cluster-rtsp", "robotsp", "tsp", "fixed-k", "alternating")
ALTERNATING_STARTS: tuple[str, ...] = ("robotsp", "cluster-rtsp", "both")


@dataclass(frozen=True)
class SequencingOptions:
    """Options of :func:`sequence_configurations`.

    ``method``: one of :data:`METHODS`; ``k``: clusters of ``"fixed-k"``; ``solver``: TSP solver
    (``"2opt"`` as the thesis, ``"lkh"`` LKH-3, ``"nn"`` nearest neighbour only); ``metric``: joint
    distance of the clustered TSP (``"euclidean"`` rad as the thesis, ``"weighted"`` Eq. 6.1,
    ``"max_time"`` s, ``"trapezoid"`` s: exact straight-move duration); ``assignment``: Algorithm 5
    options; ``clustering``: X-means bounds of step 3 (thesis Table 6.3: K_min 3, K_max 40);
    ``refine``: after sequencing, re-choose every point's configuration among all its IK solutions
    by the exact layered-graph shortest path for the fixed order (RoboTSP's step 2, with the
    ``"trapezoid"`` duration as weight when acceleration limits are given, else ``"max_time"``);
    ``edge_rounds``: collision-aware sequencing - after each tour its straight edges are checked
    (``edge_valid``) and the blocked ones made dearer, ``d' = (1 + edge_penalty) d + edge_penalty
    * median nearest-neighbour distance``, for up to this many re-solves; the tour cheapest under
    the final penalties is kept (0: off, the thesis);
    ``alternating_rounds``, ``blocked_move_penalty_s``: rounds of ``"alternating"`` and the
    estimated cost (s) of a straight move that collides (it will need a planned detour);
    ``calibration_moves``: blocked moves motion-planned to measure that penalty when a
    ``detour_time`` is given (0: use ``blocked_move_penalty_s`` as is);
    ``alternating_start``: its start sequences (``"robotsp"``, ``"cluster-rtsp"`` or ``"both"``,
    the best result kept); ``alternating_lkh_trials``: LKH trials and ascent period per round (a
    round only has to improve on the previous tour: LKH's default, one trial per node, took ~1 s
    per round at 400 points, 20 trials 0.1-0.3 s for the same tour length on a random 409-node
    instance);
    ``seed``: seeds every random component.
    """

    method: MethodName = "cluster-rtsp"
    k: int = 3
    solver: str = "2opt"
    metric: str = "euclidean"
    assignment: AssignmentOptions = field(default_factory=AssignmentOptions)
    clustering: XMeansOptions = field(default_factory=XMeansOptions)
    refine: bool = False
    edge_rounds: int = 0
    edge_penalty: float = 2.0
    alternating_rounds: int = 8
    blocked_move_penalty_s: float = 3.0
    alternating_start: str = "both"
    alternating_lkh_trials: int = 20
    calibration_moves: int = 8
    seed: int = 0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise UnknownNameError("RTSP method", self.method, METHODS)
        if self.solver not in SOLVERS:
            raise UnknownNameError("TSP solver", self.solver, SOLVERS)
        if self.metric not in METRICS:
            raise UnknownNameError("configuration metric", self.metric, METRICS)
        if self.k < 1:
            raise InvalidInputError(f"k must be >= 1, got {self.k}")
        if self.edge_rounds < 0 or not self.edge_penalty >= 0:
            raise InvalidInputError("edge_rounds and edge_penalty must be >= 0")
        if self.alternating_start not in ALTERNATING_STARTS:
            raise UnknownNameError("alternating start", self.alternating_start, ALTERNATING_STARTS)
        if self.calibration_moves < 0:
            raise InvalidInputError(f"calibration_moves must be >= 0, got {self.calibration_moves}")
        if self.alternating_lkh_trials < 1:
            raise InvalidInputError(f"alternating_lkh_trials must be >= 1, got {self.alternating_lkh_trials}")
        if self.alternating_rounds < 1 or not self.blocked_move_penalty_s >= 0:
            raise InvalidInputError(
                f"alternating_rounds must be >= 1 and blocked_move_penalty_s >= 0, got "
                f"{self.alternating_rounds} and {self.blocked_move_penalty_s}"
            )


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


def _collision_aware_tour(
    tour: ClusteredTour,
    dist: FloatArray,
    nodes: FloatArray,
    labels: IntArray,
    edge_valid: Callable[[FloatArray, FloatArray], NDArray[np.bool_]],
    opts: SequencingOptions,
) -> ClusteredTour:
    """Re-solve the tour with its blocked straight edges made dearer (``edge_rounds`` times)."""
    pen = dist.copy()
    off = dist + np.diag(np.full(dist.shape[0], np.inf))
    scale = float(np.median(off.min(axis=1)))
    tried = [tour]
    known: set[tuple[int, int]] = set()
    for _round in range(opts.edge_rounds):
        seq = tried[-1].order
        ok = np.asarray(edge_valid(nodes[seq[:-1]], nodes[seq[1:]]), dtype=bool)
        new = [(int(a), int(b)) for a, b, v in zip(seq[:-1], seq[1:], ok, strict=True) if not v]
        new = [e for e in new if e not in known and e[::-1] not in known]
        if not new:
            break
        for a, b in new:
            known.add((a, b))
            pen[a, b] = pen[b, a] = (1.0 + opts.edge_penalty) * dist[a, b] + opts.edge_penalty * scale
        tried.append(clustered_tour(pen, labels, home=0, solver=opts.solver, seed=opts.seed, check=False))
    best = min(tried, key=lambda t: path_length(pen, t.order))
    log.debug("collision-aware tour: %d blocked edges found in %d tours", len(known), len(tried))
    return best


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


def sequence_configurations(
    ik_sets: Sequence[FloatArray],
    home: FloatArray,
    *,
    options: SequencingOptions | None = None,
    points: FloatArray | None = None,
    home_point: FloatArray | None = None,
    velocity_limits: FloatArray | None = None,
    acceleration_limits: FloatArray | None = None,
    joint_weights: FloatArray | None = None,
    edge_valid: Callable[[FloatArray, FloatArray], NDArray[np.bool_]] | None = None,
    detour_time: Callable[[FloatArray, FloatArray], FloatArray] | None = None,
) -> SequenceResult:
    """Order the task points and choose one configuration for each.

    ``ik_sets``: one non-empty (S_i, d) array per reachable task point; ``home``: q_0 (d,).
    ``points`` (n,3) and ``home_point`` (3,) are needed by ``"robotsp"``; ``velocity_limits`` by
    ``"robotsp"`` and the ``"max_time"``/``"trapezoid"`` metrics, ``acceleration_limits`` by
    ``"trapezoid"`` (pass the scaled limits the trajectories will use); ``joint_weights`` are
    Eq. 6.1's w_j (ones if None); ``edge_valid(A, B)`` tells which straight joint moves
    ``A[k] -> B[k]`` are collision-free (used by ``edge_rounds``); ``detour_time(A, B)`` gives the
    duration (s, NaN when unplannable) of a planned motion for each blocked move ``A[k] -> B[k]``
    (used by ``"alternating"`` to calibrate its blocked-move penalty).
    """
    opts = options if options is not None else SequencingOptions()
    q0 = np.asarray(home, dtype=np.float64)
    if len(ik_sets) == 0:
        raise InvalidInputError("no reachable task point to sequence")
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    if opts.method == "robotsp":
        if points is None or home_point is None or velocity_limits is None:
            raise InvalidInputError("method 'robotsp' needs points, home_point and velocity_limits")
        rs = robotsp_sequence(points, ik_sets, q0, home_point, velocity_limits, solver=opts.solver, seed=opts.seed)
        times["tsp"] = time.perf_counter() - t0
        n = rs.order.size
        return SequenceResult(rs.order, rs.configurations, np.zeros(n, dtype=np.intp), 1, rs.cost, times)
    if opts.method == "alternating":
        if points is None or home_point is None or velocity_limits is None:
            raise InvalidInputError("method 'alternating' needs points, home_point and velocity_limits")
        vel = np.asarray(velocity_limits, dtype=np.float64)
        acc = None if acceleration_limits is None else np.asarray(acceleration_limits, dtype=np.float64)
        starts: list[tuple[IntArray, FloatArray]] = []
        if opts.alternating_start in ("robotsp", "both"):
            # RoboTSP as published (2-opt); LKH on the task-space tour took 17 s at 400 pipe points
            rs = robotsp_sequence(points, ik_sets, q0, home_point, vel, solver="2opt", seed=opts.seed)
            starts.append((np.asarray(rs.order, dtype=np.intp), rs.configurations))
        if opts.alternating_start in ("cluster-rtsp", "both"):
            clustered = sequence_configurations(
                ik_sets,
                q0,
                options=replace(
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
        order, configs, cost = min(results, key=lambda r: r[2])
        times["tsp"] = time.perf_counter() - t0
        return SequenceResult(order, configs, np.zeros(order.size, dtype=np.intp), 1, cost, times)
    assign_opts = opts.assignment
    if assign_opts.seed != opts.seed:
        assign_opts = replace(assign_opts, seed=opts.seed)
    assigned = assign_configurations(ik_sets, q0, joint_weights, assign_opts)
    times["assignment"] = time.perf_counter() - t0
    q = assigned.configurations
    t1 = time.perf_counter()
    scale = np.ones(q0.size)
    if opts.metric == "weighted" and joint_weights is not None:
        scale = np.sqrt(np.asarray(joint_weights, dtype=np.float64))
    elif opts.metric in ("max_time", "trapezoid") and velocity_limits is not None:
        scale = 1.0 / np.asarray(velocity_limits, dtype=np.float64)
    if opts.method == "tsp" or q.shape[0] < 2:
        labels = np.zeros(q.shape[0], dtype=np.intp)
    elif opts.method == "fixed-k":
        labels = kmeans(q * scale, opts.k, seed=opts.seed).labels
    else:
        labels = xmeans(q * scale, replace(opts.clustering, seed=opts.seed)).labels
    times["clustering"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    nodes = np.vstack([q0[None, :], q])
    dist = configuration_distances(
        nodes,
        metric=opts.metric,
        weights=joint_weights,
        velocity_limits=velocity_limits,
        acceleration_limits=acceleration_limits,
    )
    node_labels = np.concatenate(([-1], labels))
    tour = clustered_tour(dist, node_labels, home=0, solver=opts.solver, seed=opts.seed, check=False)
    if opts.edge_rounds > 0 and edge_valid is not None:
        tour = _collision_aware_tour(tour, dist, nodes, node_labels, edge_valid, opts)
    times["tsp"] = time.perf_counter() - t2
    order = tour.order[1:-1] - 1
    k = int(np.unique(labels).size)
    configs = q[order]
    if opts.refine and velocity_limits is not None:
        t3 = time.perf_counter()
        metric = "trapezoid" if acceleration_limits is not None else "max_time"
        choice, _cost = layered_graph_assignment(
            [np.asarray(ik_sets[i], dtype=np.float64) for i in order],
            q0,
            velocity_limits,
            metric=metric,
            acceleration_limits=acceleration_limits,
        )
        configs = np.vstack([np.asarray(ik_sets[i], dtype=np.float64)[c] for i, c in zip(order, choice, strict=True)])
        times["assignment"] += time.perf_counter() - t3
    log.info("%s: %d points, %d clusters, tour cost %.3f", opts.method, order.size, k, tour.length)
    return SequenceResult(order.astype(np.intp), configs, labels[order], k, tour.length, times)
