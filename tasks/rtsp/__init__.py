"""Cluster-RTSP (thesis chapter 6): spatially-constrained robotic task sequencing.

One algorithm per module: :mod:`~tasks.rtsp.tsp` (nearest neighbour, 2-opt, LKH-3),
:mod:`~tasks.rtsp.tsplib` (TSPLIB reader), :mod:`~tasks.rtsp.xmeans` (X-means with the BIC of
Eq. 6.6-6.9), :mod:`~tasks.rtsp.assignment` (Algorithm 5), :mod:`~tasks.rtsp.clustered_tsp`
(the CTSP), :mod:`~tasks.rtsp.cluster_rtsp` (the thesis's sequencing, every stage kept),
:mod:`~tasks.rtsp.alternating` (the project's method), :mod:`~tasks.rtsp.robotsp` (the RoboTSP
baseline), :mod:`~tasks.rtsp.sequencing` (options, dispatch), :mod:`~tasks.rtsp.motion` (OMPL +
TOPP-RA per segment), :mod:`~tasks.rtsp.plan` (:class:`RTSPPlan`: every stage, JSON),
:mod:`~tasks.rtsp.stages` (the stage functions, per cluster), :mod:`~tasks.rtsp.pipeline`
(:class:`ClusterRTSP`, :func:`plan`, :func:`plan_stages`), :mod:`~tasks.rtsp.result`.
"""

from __future__ import annotations

from tasks.rtsp.pipeline import ClusterRTSP, plan, plan_stages, plan_task
from tasks.rtsp.plan import RTSPPlan
from tasks.rtsp.result import RTSPResult, SegmentResult, SequenceResult
from tasks.rtsp.sequencing import METHODS, SequencingOptions, sequence_configurations

__all__ = [
    "METHODS",
    "ClusterRTSP",
    "RTSPPlan",
    "RTSPResult",
    "SegmentResult",
    "SequenceResult",
    "SequencingOptions",
    "plan",
    "plan_stages",
    "plan_task",
    "sequence_configurations",
]
