"""Options of an RTSP plan (:class:`ClusterRTSP`), shared by the pipeline and its stages."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from robots.errors import InvalidInputError, UnknownNameError
from tasks.rtsp.assignment import AssignmentOptions
from tasks.rtsp.motion_options import MotionOptions
from tasks.rtsp.sequencing import MethodName, SequencingOptions
from tasks.rtsp.xmeans import XMeansOptions

__all__ = ["IK_SAMPLINGS", "ClusterRTSP"]

IK_SAMPLINGS: tuple[str, ...] = ("extended", "thesis")
"""IK sampling choices of :attr:`ClusterRTSP.ik_sampling`."""


@dataclass(frozen=True)
class ClusterRTSP:
    """Options of an RTSP plan.

    ``method``: ``"cluster-rtsp"`` | ``"robotsp"`` | ``"tsp"`` (k = 1) | ``"fixed-k"``; ``k``: clusters
    of fixed-k; ``solver``: ``"2opt"`` (thesis) | ``"lkh"`` | ``"nn"``; ``metric``: joint distance of
    the clustered TSP (``"euclidean"`` rad, thesis; ``"weighted"``; ``"max_time"`` s;
    ``"trapezoid"`` s, the exact duration of a straight move under the scaled limits); ``b_s``/``b_0``:
    Eq. 6.2 biases; ``k_min``/``k_max``: X-means bounds (Table 6.3: 3, 40); ``bic_penalty``:
    ``"per_cluster"`` (pyclustering's; default, with XMeansOptions' author-code reading it gives the
    thesis's k = 3-8) or ``"total"`` (Eq. 6.6 as written: k reaches k_max); ``population``: Eq. 6.5
    over X-means centroids (``"xmeans"``) or Eq. 6.3 in closed form (``"exact"``); ``refine``:
    re-choose the configurations for the final order by the layered-graph shortest path;
    ``edge_rounds``: collision-aware re-solves of the tour (blocked straight edges made dearer);
    ``edge_check_resolution``: sample spacing (rad) of the straight-move checks that sequencing
    uses for its estimates (``edge_rounds``, ``"alternating"``; motion planning checks at
    ``motion.resolution``) - coarser than the planner's, since a missed thin obstacle only makes an
    estimate optimistic;
    ``joint_weights``: Eq. 6.1 w_j (None: from the arm geometry); ``plan_motion``: run motion
    planning and TOPP-RA; ``motion``: their options; ``yaw_step`` (rad) / ``standoff`` (m): IK
    discretisation of the free tool rotation and stand-off (None: the cell's); ``ik_sampling``:
    ``"extended"`` (the closed form's branches plus the extra turns of joints spanning more than
    2 pi: our extension, up to 184 KR6 solutions per point) or ``"thesis"``
    (:data:`robots.arm.ik.THESIS_IK`: 8 branches per yaw sample at their principal values, up to
    96 per point, as the thesis); ``recovery_postures``: when a move cannot be planned, at most
    this many other postures of its point tried from the arm's configuration before the point is
    left unreached, the rest of the tour re-planned from the one reached
    (:mod:`tasks.rtsp.recovery`; 0: off, the failed move is kept and the plan is partial);
    ``recovery_time_limit``: the time (s) of the candidates' retreat attempt; ``cluster_order``:
    how the clustered TSP orders the clusters (``"closest-pair"``, the thesis; ``"tour"``, by
    whole-tour length, ours: :mod:`tasks.rtsp.clustered_tsp`); ``seed``.
    """

    method: MethodName = "cluster-rtsp"
    k: int = 3
    solver: str = "2opt"
    metric: str = "euclidean"
    b_s: float = 0.9
    b_0: float = 0.1
    k_min: int = 3
    k_max: int = 40
    bic_penalty: str = "per_cluster"
    population: str = "xmeans"
    refine: bool = False
    edge_rounds: int = 0
    edge_check_resolution: float = 0.05
    joint_weights: tuple[float, ...] | None = None
    plan_motion: bool = True
    motion: MotionOptions = field(default_factory=MotionOptions)
    yaw_step: float | None = None
    standoff: float | None = None
    ik_sampling: str = "extended"
    recovery_postures: int = 4
    recovery_time_limit: float = 1.0
    cluster_order: str = "closest-pair"
    seed: int = 0

    def __post_init__(self) -> None:
        # method, solver and metric are checked by SequencingOptions (sequencing_options() below)
        if self.ik_sampling not in IK_SAMPLINGS:
            raise UnknownNameError("IK sampling", self.ik_sampling, IK_SAMPLINGS)
        if self.population not in ("xmeans", "exact"):
            raise UnknownNameError("assignment population", self.population, ("xmeans", "exact"))
        if not (math.isfinite(self.edge_check_resolution) and self.edge_check_resolution > 0):
            raise InvalidInputError(f"edge_check_resolution must be > 0 rad, got {self.edge_check_resolution}")
        if self.yaw_step is not None and not 0 < self.yaw_step <= 2 * math.pi:
            raise InvalidInputError(f"yaw_step must lie in (0, 2 pi], got {self.yaw_step}")
        if self.standoff is not None and not (math.isfinite(self.standoff) and self.standoff >= 0):
            raise InvalidInputError(f"standoff must be >= 0, got {self.standoff}")
        if self.recovery_postures < 0:
            raise InvalidInputError(f"recovery_postures must be >= 0, got {self.recovery_postures}")
        if not (math.isfinite(self.recovery_time_limit) and self.recovery_time_limit > 0):
            raise InvalidInputError(f"recovery_time_limit must be > 0 s, got {self.recovery_time_limit}")
        # the nested option classes validate method, solver, metric, b_s/b_0, k bounds, k
        self.sequencing_options()

    def ik_options(self) -> Any:
        """The ``robots.arm.ik.IKOptions`` of ``ik_sampling`` (None: the solver's default)."""
        if self.ik_sampling == "thesis":
            from robots.arm.ik import THESIS_IK

            return THESIS_IK
        return None

    def sequencing_options(self) -> SequencingOptions:
        """The :class:`SequencingOptions` these options stand for."""
        return SequencingOptions(
            method=self.method,
            k=self.k,
            solver=self.solver,
            metric=self.metric,
            assignment=AssignmentOptions(b_s=self.b_s, b_0=self.b_0, population=self.population, seed=self.seed),
            clustering=XMeansOptions(k_min=self.k_min, k_max=self.k_max, seed=self.seed, penalty=self.bic_penalty),
            refine=self.refine,
            edge_rounds=self.edge_rounds,
            cluster_order=self.cluster_order,
            seed=self.seed,
        )
