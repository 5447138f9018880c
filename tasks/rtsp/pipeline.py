"""The whole RTSP pipeline (Algorithm 4): IK, sequencing, motion planning, time-parameterisation.

Python API::

    from tasks.rtsp import ClusterRTSP, plan
    result = plan("C", ClusterRTSP(method="cluster-rtsp", solver="2opt"), robot="kr6", n_points=300)
    print(result.execution_time_s, result.breakdown_s)
    result.save_json("plan.json")

:func:`plan` takes a cell (a generated cell name ``A``..``D``, ``pipe``, or a scenario folder, or
a loaded ``Cell``); :func:`plan_task` the parts (arm model, collision checker, points, normals).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.assignment import arm_joint_weights as joint_weights
from tasks.rtsp.options import ClusterRTSP
from tasks.rtsp.plan import RTSPPlan
from tasks.rtsp.result import RTSPResult
from tasks.rtsp.stages import IK_CHUNK, ProgressCallback, new_plan, plan_motions, seed_ompl_once, sequence, solve_ik

__all__ = [
    "GENERATED_CELLS",
    "IK_CHUNK",
    "ClusterRTSP",
    "ProgressCallback",
    "joint_weights",
    "load_task_cell",
    "plan",
    "plan_stages",
    "plan_task",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]


def plan_stages(
    model: Any,
    checker: Any,
    points: FloatArray,
    normals: FloatArray,
    options: ClusterRTSP | None = None,
    *,
    home: FloatArray | None = None,
    yaw_step: float = math.pi / 6,
    standoff: float = 1e-6,
    ik: Callable[..., list[FloatArray]] | None = None,
    progress: ProgressCallback | None = None,
) -> RTSPPlan:
    """The staged plan (:class:`~tasks.rtsp.plan.RTSPPlan`) of :func:`plan_task`: IK, the sequencing
    stages of the method, then (``plan_motion``) every motion, each stage kept."""
    opts = options if options is not None else ClusterRTSP()
    staged = new_plan(model, points, normals, opts, home=home)
    solve_ik(staged, model, checker, yaw_step=yaw_step, standoff=standoff, ik=ik, progress=progress)
    if opts.plan_motion:
        seed_ompl_once(opts.seed)  # before sequencing: "alternating" plans calibration moves
    sequence(staged, model=model, checker=checker)
    if opts.plan_motion:
        plan_motions(staged, model, checker, progress)
    return staged


def plan_task(
    model: Any,
    checker: Any,
    points: FloatArray,
    normals: FloatArray,
    options: ClusterRTSP | None = None,
    *,
    home: FloatArray | None = None,
    yaw_step: float = math.pi / 6,
    standoff: float = 1e-6,
    ik: Callable[..., list[FloatArray]] | None = None,
    progress: ProgressCallback | None = None,
) -> RTSPResult:
    """Plan the RTSP of ``points``/``normals`` (N,3) for arm ``model`` in the world of ``checker``.

    Raises :class:`InvalidInputError` for malformed points, a home configuration in collision or
    out of limits, or when no task point is reachable.  Unreachable points are reported in the
    result and left out; failed segments make the status ``"partial"``.  ``ik`` replaces
    ``robots.arm.ik.solve_task_points`` (same signature), e.g. with a cached or synthetic solver.
    ``progress`` (see :data:`ProgressCallback`) is told how far IK and motion planning are.
    The stages themselves: :func:`plan_stages`.
    """
    t_start = time.perf_counter()
    staged = plan_stages(
        model,
        checker,
        points,
        normals,
        options,
        home=home,
        yaw_step=yaw_step,
        standoff=standoff,
        ik=ik,
        progress=progress,
    )
    return staged.to_result(time.perf_counter() - t_start)


GENERATED_CELLS: tuple[str, ...] = ("A", "B", "C", "D", "PIPE")
"""Cell names whose task points are generated at the requested count (the others are read)."""


def load_task_cell(
    cell: Any,
    *,
    robot: str | None = None,
    n_points: int | None = None,
    seed: int = 0,
    home_fallback: bool = False,
) -> tuple[Any, FloatArray, FloatArray]:
    """The cell and its task points for a plan of ``n_points``: a generated cell (A-D, pipe) is
    generated at that size; a scenario folder (or a loaded ``Cell``) with more points gives the
    subset of :func:`tasks.rtsp.points.even_subset` (spread evenly over the surfaces, no seed: the
    thesis's pipe-cell sets of 425, 645, 948 points were "equally distributed across the outer
    surfaces"); ``home_fallback`` as in ``load_cell`` (the cell records ``home_substituted``)."""
    from robots.arm.cells import load_cell
    from tasks.rtsp.points import even_subset

    if n_points is not None and n_points < 1:
        raise InvalidInputError(f"n_points must be >= 1, got {n_points}")
    if isinstance(cell, str):
        generated = cell.upper() in GENERATED_CELLS
        c = load_cell(cell, robot=robot, points=n_points if generated else None, seed=seed, home_fallback=home_fallback)
    else:
        c = cell
    pts = np.asarray(c.points, dtype=np.float64)
    nrm = np.asarray(c.normals, dtype=np.float64)
    if n_points is not None and pts.shape[0] > n_points:
        keep = even_subset(pts, n_points)
        pts, nrm = pts[keep], nrm[keep]
    return c, pts, nrm


def plan(
    cell: Any,
    options: ClusterRTSP | None = None,
    *,
    robot: str | None = None,
    n_points: int | None = None,
    points: FloatArray | None = None,
    normals: FloatArray | None = None,
    progress: ProgressCallback | None = None,
    home_fallback: bool = False,
) -> RTSPResult:
    """Plan an RTSP on ``cell``: a generated cell name (``A``..``D``, ``pipe``), a scenario folder,
    or a loaded ``Cell``.  ``robot`` picks the arm of a generated cell; ``n_points`` asks a
    generated cell for that many points (a scenario's points: the even subset of
    :func:`load_task_cell`); ``points``/``normals`` replace the cell's task points; ``progress``
    as in :func:`plan_task`; ``home_fallback``: a home in collision is replaced by the nearest
    free configuration instead of an error (recorded: ``extra["home_substituted"]``)."""
    opts = options if options is not None else ClusterRTSP()
    c, pts, nrm = load_task_cell(
        cell,
        robot=robot,
        n_points=None if points is not None else n_points,
        seed=opts.seed,
        home_fallback=home_fallback,
    )
    if points is not None:
        pts = np.asarray(points, dtype=np.float64)
        nrm = np.asarray(normals, dtype=np.float64)
    result = plan_task(
        c.arm,
        c.checker,
        pts,
        nrm,
        opts,
        home=np.asarray(c.home, dtype=np.float64),
        yaw_step=float(c.yaw_step),
        standoff=float(c.standoff),
        progress=progress,
    )
    result.extra["home_substituted"] = bool(getattr(c, "home_substituted", False))
    return result
