"""Configuration sequencing: the methods and their options (one algorithm per module below).

Given the collision-free IK solutions of the reachable task points and the home configuration:

* ``"cluster-rtsp"``: configuration assignment (Algorithm 5), X-means clustering of the assigned
  configurations in joint space (Eq. 6.6-6.9), then the clustered TSP (6.2.2.3);
* ``"fixed-k"``: the same with k-means at a given k (thesis 6.3.2);
* ``"tsp"``: the same assignment, then one TSP over all configurations (k = 1);
* ``"robotsp"``: the RoboTSP baseline (task-space tour, then the layered-graph assignment);
* ``"alternating"`` (not in the thesis, :mod:`~tasks.rtsp.alternating`): RoboTSP's and
  Cluster-RTSP's sequences improved by alternating joint-space tours and layered-graph
  configuration choices, collisions of straight moves made dearer.

The first three are :mod:`~tasks.rtsp.cluster_rtsp` (every stage kept there:
:func:`~tasks.rtsp.cluster_rtsp.cluster_sequence`); :func:`sequence_configurations` dispatches.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError, UnknownNameError
from tasks.rtsp.alternating import alternating_sequence
from tasks.rtsp.assignment import AssignmentOptions
from tasks.rtsp.cluster_rtsp import cluster_sequence
from tasks.rtsp.clustered_tsp import CLUSTER_ORDERS
from tasks.rtsp.metrics import METRICS, time_metric_cost
from tasks.rtsp.result import SequenceResult
from tasks.rtsp.robotsp import robotsp_sequence
from tasks.rtsp.tsp import SOLVERS
from tasks.rtsp.xmeans import XMeansOptions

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
    ``cluster_order``: how the clustered TSP orders the clusters (``"closest-pair"``: the
    thesis's TSP over closest-pair distances; ``"tour"``: by the length of the whole tour,
    :mod:`~tasks.rtsp.clustered_tsp`, ours);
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
    cluster_order: str = "closest-pair"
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
        if self.cluster_order not in CLUSTER_ORDERS:
            raise UnknownNameError("cluster order", self.cluster_order, CLUSTER_ORDERS)
        if self.calibration_moves < 0:
            raise InvalidInputError(f"calibration_moves must be >= 0, got {self.calibration_moves}")
        if self.alternating_lkh_trials < 1:
            raise InvalidInputError(f"alternating_lkh_trials must be >= 1, got {self.alternating_lkh_trials}")
        if self.alternating_rounds < 1 or not self.blocked_move_penalty_s >= 0:
            raise InvalidInputError(
                f"alternating_rounds must be >= 1 and blocked_move_penalty_s >= 0, got "
                f"{self.alternating_rounds} and {self.blocked_move_penalty_s}"
            )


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
        order, configs, cost = alternating_sequence(
            ik_sets,
            q0,
            opts,
            points=points,
            home_point=home_point,
            velocity_limits=velocity_limits,
            acceleration_limits=acceleration_limits,
            joint_weights=joint_weights,
            edge_valid=edge_valid,
            detour_time=detour_time,
        )
        times["tsp"] = time.perf_counter() - t0
        return SequenceResult(order, configs, np.zeros(order.size, dtype=np.intp), 1, cost, times)
    seq = cluster_sequence(
        ik_sets,
        q0,
        opts,
        velocity_limits=velocity_limits,
        acceleration_limits=acceleration_limits,
        joint_weights=joint_weights,
        edge_valid=edge_valid,
    )
    return SequenceResult(
        seq.order, seq.configurations, seq.labels[seq.order], seq.clusters, seq.cost, dict(seq.breakdown_s)
    )
