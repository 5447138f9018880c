"""Posture recovery: the moves of one tour, and what to do when a move cannot be planned.

A move fails when the chosen IK solution of the next point lies in another free component of
the C-space than the arm (measured on cell D: 2 of 3 failed moves still failed with 3 x 60 s of
RRT-Connect), so planning longer does not help.  :func:`plan_tour_motions` then re-chooses:

1. the other IK solutions of that point, nearest first in the Eq. 6.1 metric from the arm's
   configuration, one per *posture* (solutions that differ by the flange joint alone - the
   tool's free rotation about its axis - are one posture: a move reaches all of them or none),
   at most ``postures`` of them, each planned with the recovery planner;
2. the first one reached becomes the point's configuration, and the rest of the tour is
   re-planned from it with the method's own stages (the same rule for every method):
   clustered methods re-assign the rest by Algorithm 5 with the reached configuration as q_0
   and re-solve its open tour from there (to the cluster's exit point when it is left, as
   :func:`tasks.rtsp.stages.plan_cluster_tour` does); RoboTSP keeps its task-space order and
   re-runs its layered-graph assignment from the reached configuration;
3. when no posture is reached the point is *deferred*, not dropped: the arm goes on from where
   it is, and after the tour's last point every deferred point is tried again from the arm's
   configuration there (a move that cannot be found from one configuration may be found from
   another: on cell D, session 8, the points of one pocket failed from one side of a pillar and
   were reached by the other methods from the other), every posture nearest first, the nearest
   with the full planner.  Only a point no posture is reached of, from both configurations, is
   reported unreached (with the rows tried).

Every target the full planner found no path to is remembered for the rest of the tour: a later
target joined to one of them by a free straight move may lie in the same unreachable component,
so it gets only the recovery planner's short attempt.  A planner failure is not a proof
(a hard move may fail where a path exists), so the inference only shortens a budget and never
removes a candidate (session 8: skipping every posture joined to one failed target left 26 points
of cell D unreached that the other methods reached), and a remembered target is forgotten as soon
as a configuration the arm reached is joined to it by a free straight move (then it is reachable).
The record names the points the inference came from (``via``).

Every recovery is a :class:`PostureRecovery` record kept in the plan and the result.  The same
function plans the serial pipeline's moves (:mod:`tasks.rtsp.motion_stages`) and the partial
planner's sub-tasks (:mod:`tasks.rtsp.subtasks`), so both plans stay equal.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.result import SegmentResult

__all__ = [
    "POSTURE_TOLERANCE",
    "PostureRecovery",
    "TourContext",
    "TourMotions",
    "plan_tour_motions",
    "posture_candidates",
    "recovery_planner",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

POSTURE_TOLERANCE = 1e-3
"""Two IK solutions are one posture when every joint but the last differs by less than this (rad)."""


@dataclass(frozen=True)
class PostureRecovery:
    """One failed move and its recovery: ``point`` the requested-point index the move went to,
    ``failed_row`` its IK row then; ``row`` the row reached instead (-1: none reached - the point
    is left unreached); ``tried`` the rows planned, in order; ``postures`` how many distinct
    postures the point has; ``rechosen`` the requested-point indices of the rest of the tour whose
    IK row changed in the re-plan; ``planning_time_s`` the wall time of the failed move and of the
    recovery (the accepted move's own time is in its segment); ``via`` the points whose
    unreached configurations a free straight move joins to this point's (its target then had
    the short attempt); ``deferred`` the point was tried again after the tour's last point,
    from the arm's configuration there (``tried`` then holds both rounds' rows, ``row`` the
    outcome of the second)."""

    point: int
    failed_row: int
    row: int
    tried: tuple[int, ...]
    postures: int
    rechosen: tuple[int, ...] = ()
    planning_time_s: float = 0.0
    via: tuple[int, ...] = ()
    deferred: bool = False

    @property
    def recovered(self) -> bool:
        """Another IK solution of the point was reached."""
        return self.row >= 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "point": self.point,
            "failed_row": self.failed_row,
            "row": self.row,
            "tried": list(self.tried),
            "postures": self.postures,
            "rechosen": list(self.rechosen),
            "planning_time_s": self.planning_time_s,
            "via": list(self.via),
            "deferred": self.deferred,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PostureRecovery:
        """The record of :meth:`to_dict`."""
        return cls(
            int(data["point"]),
            int(data["failed_row"]),
            int(data["row"]),
            tuple(int(r) for r in data["tried"]),
            int(data["postures"]),
            tuple(int(p) for p in data.get("rechosen", ())),
            float(data.get("planning_time_s", 0.0)),
            tuple(int(p) for p in data.get("via", ())),
            bool(data.get("deferred", False)),
        )


@dataclass(frozen=True)
class TourContext:
    """What re-planning the rest of a tour needs (plain data: it goes to worker processes).

    ``points`` (m,) the requested-point indices of the tour's points (local index = position
    here), ``sets`` their IK sets; ``method`` the plan's method; ``exit_local`` the local index of
    the cluster's exit point (-1: free end); ``weights`` Eq. 6.1's w_j, the scaled
    ``velocity_limits`` / ``acceleration_limits``; ``home`` (d,); ``options`` the plan's
    :class:`~tasks.rtsp.options.ClusterRTSP`."""

    points: IntArray
    sets: tuple[FloatArray, ...]
    method: str
    exit_local: int
    weights: FloatArray
    velocity_limits: FloatArray
    acceleration_limits: FloatArray
    home: FloatArray
    options: Any = field(repr=False)


@dataclass(frozen=True)
class TourMotions:
    """The planned moves of a tour: ``order`` the local indices visited, in order (a point no
    posture reached is not in it), ``rows`` the IK row of each, ``configurations`` (m, d);
    ``segments`` one move per visited point (then the move home when asked); ``recoveries``."""

    order: IntArray
    rows: IntArray
    configurations: FloatArray
    segments: tuple[SegmentResult, ...]
    recoveries: tuple[PostureRecovery, ...]
    unreached: IntArray


def recovery_planner(planner: Any, options: Any) -> Any:
    """The segment planner of the recovery's candidate moves: the plan's planner with one retreat
    attempt of ``recovery_time_limit`` (a move into the arm's own free component is found fast:
    the budget goes to the postures, not to one of them)."""
    from tasks.rtsp.motion import SegmentPlanner

    motion = replace(planner.options, attempts=1, time_limit=float(options.recovery_time_limit))
    return SegmentPlanner(planner.model, planner.checker, motion)


def _ok(segment: SegmentResult) -> bool:
    return segment.status != "failed" and segment.verified


def posture_candidates(
    solutions: FloatArray, current: FloatArray, weights: FloatArray, exclude: int, limit: int
) -> tuple[list[int], int]:
    """Rows of ``solutions`` (S, d) to try, nearest first in Eq. 6.1's metric from ``current``,
    one per posture (the posture of ``exclude`` - the row that failed - left out), at most
    ``limit``; and the number of distinct postures."""
    q = np.asarray(solutions, dtype=np.float64)
    d = np.sum(np.asarray(weights) * (q - np.asarray(current)) ** 2, axis=1)
    arm = q[:, :-1]
    chosen: list[int] = []
    postures: list[FloatArray] = [arm[exclude]] if 0 <= exclude < q.shape[0] else []
    count = 1 if postures else 0
    for r in np.argsort(d, kind="stable"):
        if any(np.max(np.abs(arm[r] - p)) < POSTURE_TOLERANCE for p in postures):
            continue
        postures.append(arm[r])
        count += 1
        if len(chosen) < limit:
            chosen.append(int(r))
    return chosen, count


class _Unreached:
    """Targets of this tour the full planner found no path to, and the point of each."""

    def __init__(self, checker: Any, resolution: float) -> None:
        self.checker = checker
        self.resolution = resolution
        self.configurations: list[FloatArray] = []
        self.points: list[int] = []

    def add(self, q: FloatArray, point: int) -> None:
        self.configurations.append(np.asarray(q, dtype=np.float64))
        self.points.append(point)

    def _free(self, q: FloatArray) -> NDArray[np.bool_]:
        from ompl_ext.validity import check_edges

        ends = np.vstack(self.configurations)
        q = np.asarray(q, dtype=np.float64)
        return np.asarray(
            check_edges(self.checker, np.repeat(q[None, :], ends.shape[0], 0), ends, self.resolution), dtype=bool
        )

    def joined(self, q: FloatArray) -> int:
        """The point of an unreached configuration a free straight move joins to ``q``, else -1."""
        if not self.configurations:
            return -1
        hits = np.flatnonzero(self._free(q))
        return self.points[int(hits[0])] if hits.size else -1

    def forget_joined(self, reached: FloatArray) -> None:
        """Forget the configurations a free straight move joins to ``reached`` (a configuration
        the arm reached): they are in the arm's free component, so they were no evidence."""
        if not self.configurations:
            return
        keep = ~self._free(reached)
        self.configurations = [c for c, k in zip(self.configurations, keep, strict=True) if k]
        self.points = [p for p, k in zip(self.points, keep, strict=True) if k]


def _replan_rest(
    context: TourContext, reached: FloatArray, pending: list[int], rows: dict[int, int]
) -> tuple[list[int], dict[int, int]]:
    """The rest of the tour re-planned from ``reached`` by the method's own stages."""
    from tasks.rtsp.metrics import configuration_distances
    from tasks.rtsp.tsp import solve_path

    if not pending:
        return pending, rows
    opts = context.options
    sets = [context.sets[k] for k in pending]
    if context.method in ("robotsp", "alternating"):
        from tasks.rtsp.robotsp import layered_graph_assignment

        # the last layer is home (the tour's end); layered_graph_assignment returns to its start
        # configuration from there, a constant that changes no choice
        choice, _cost = layered_graph_assignment([*sets, context.home[None, :]], reached, context.velocity_limits)
        return pending, {**rows, **{k: int(c) for k, c in zip(pending, choice[:-1], strict=True)}}
    from tasks.rtsp.assignment import assign_configurations

    seq = opts.sequencing_options()
    a_opts = seq.assignment if seq.assignment.seed == seq.seed else replace(seq.assignment, seed=seq.seed)
    assigned = assign_configurations(sets, reached, context.weights, a_opts)
    new_rows = {k: int(c) for k, c in zip(pending, assigned.choice, strict=True)}
    configs = np.asarray(assigned.configurations, dtype=np.float64)
    dist = configuration_distances(
        np.vstack([reached[None, :], configs]),
        metric=opts.metric,
        weights=context.weights,
        velocity_limits=context.velocity_limits,
        acceleration_limits=context.acceleration_limits,
    )
    ends = [j + 1 for j, k in enumerate(pending) if k == context.exit_local]
    end = ends[0] if ends and len(pending) > 1 else None
    order = solve_path(dist, None, start=0, end=end, solver=opts.solver, seed=opts.seed, check=False)
    return [pending[j - 1] for j in order[1:]], {**rows, **new_rows}


def _try_postures(
    planner: Any,
    cand_planner: Any,
    dead: _Unreached,
    current: FloatArray,
    sols: FloatArray,
    rows: list[int],
    via: list[int],
    *,
    full_first: bool,
) -> tuple[int, SegmentResult | None, list[int], float]:
    """Plan the moves from ``current`` to ``sols[rows]`` in turn until one is reached (the first
    with ``planner`` when ``full_first``, the others with ``cand_planner``): the row reached (-1:
    none), its move, the rows tried and the time of the moves that failed.  A candidate joined to
    a remembered unreached target is still tried (its point goes to ``via``)."""
    tried: list[int] = []
    spent = 0.0
    for j, r in enumerate(rows):
        joined = dead.joined(sols[r])
        if joined >= 0:
            via.append(joined)
        tried.append(r)
        use = planner if (full_first and j == 0) else cand_planner
        attempt = use.plan(current, sols[r])
        if _ok(attempt):
            return r, attempt, tried, spent
        spent += attempt.planning_time_s + attempt.parameterisation_time_s
    return -1, None, tried, spent


def plan_tour_motions(
    planner: Any,
    start: FloatArray,
    context: TourContext,
    order: IntArray,
    rows: IntArray,
    *,
    postures: int,
    recovery: Any = None,
    home: FloatArray | None = None,
    on_segment: Callable[[SegmentResult], None] | None = None,
) -> TourMotions:
    """The moves from ``start`` through the tour's points ``order`` (local indices) at IK rows
    ``rows`` (aligned with ``order``), then home when ``home`` is given; a failed move is
    recovered as the module says (``postures``: at most that many other postures tried per
    failed move, 0: no recovery - the failed move is kept and the plan is partial; ``recovery``:
    the candidates' segment planner, default ``planner``).  A point no posture is reached of is
    tried again after the tour's last point (the module's step 3) and is in ``unreached`` only
    when that fails too."""
    if len(order) != len(rows):
        raise InvalidInputError(f"order and rows must align, got {len(order)} and {len(rows)}")
    current = np.asarray(start, dtype=np.float64)
    pending = [int(k) for k in order]
    row_of = {int(k): int(r) for k, r in zip(order, rows, strict=True)}
    visited: list[int] = []
    segments: list[SegmentResult] = []
    recoveries: list[PostureRecovery] = []
    deferred: dict[int, int] = {}  # local index -> position of its record in ``recoveries``
    cand_planner = planner if recovery is None else recovery
    dead = _Unreached(planner.checker, planner.options.resolution)

    def accept(k: int, segment: SegmentResult, target: FloatArray) -> FloatArray:
        segments.append(segment)
        visited.append(k)
        if on_segment is not None:
            on_segment(segment)
        if postures > 0:
            dead.forget_joined(target)
        return target

    while pending:
        k = pending.pop(0)
        sols = context.sets[k]
        point = int(context.points[k])
        target = sols[row_of[k]]
        via: list[int] = []
        source = dead.joined(target) if postures > 0 else -1
        if source >= 0:  # perhaps in a component known unreachable: the short attempt first
            via.append(source)
            segment = cand_planner.plan(current, target)
        else:
            segment = planner.plan(current, target)
        if not _ok(segment) and postures > 0:
            if source < 0 and segment.status == "failed":  # no path (not: a path that failed the check)
                dead.add(target, point)
            cands, count = posture_candidates(sols, current, context.weights, row_of[k], postures)
            spent = segment.planning_time_s + segment.parameterisation_time_s
            reached_row, found, tried, more = _try_postures(
                planner, cand_planner, dead, current, sols, cands, via, full_first=False
            )
            spent += more
            record = PostureRecovery(
                point, row_of[k], reached_row, tuple(tried), count, (), spent, tuple(sorted(set(via)))
            )
            if found is None:
                log.info(
                    "point %d: no move reaches any of the %d other postures tried (of %d)%s; again after the tour",
                    point,
                    len(tried),
                    count,
                    f", some join unreached points {record.via}" if record.via else "",
                )
                deferred[k] = len(recoveries)
                recoveries.append(record)
                continue  # the arm stays where it is
            segment = found
            row_of[k] = reached_row
            before = {j: row_of[j] for j in pending}
            pending, row_of = _replan_rest(context, sols[reached_row], pending, row_of)
            changed = tuple(int(context.points[j]) for j in pending if row_of[j] != before[j])
            recoveries.append(replace(record, rechosen=changed))
            log.info(
                "point %d: move recovered at IK row %d (was %d); %d later rows re-chosen",
                record.point,
                reached_row,
                record.failed_row,
                len(changed),
            )
            target = sols[reached_row]
        # without recovery a failed move is kept and the next starts at its target
        current = accept(k, segment, target)
    unreached: list[int] = []
    for k, at in deferred.items():  # step 3: again, from where the arm is after the tour
        sols = context.sets[k]
        first = recoveries[at]
        cands, _count = posture_candidates(sols, current, context.weights, -1, postures + 1)
        via = list(first.via)
        reached_row, found, tried, spent = _try_postures(
            planner, cand_planner, dead, current, sols, cands, via, full_first=True
        )
        recoveries[at] = replace(
            first,
            row=reached_row,
            tried=first.tried + tuple(tried),
            planning_time_s=first.planning_time_s + spent,
            via=tuple(sorted(set(via))),
            deferred=True,
        )
        if found is None:
            log.warning(
                "point %d: no move reaches any of its %d postures, from two arm configurations; left unreached",
                first.point,
                first.postures,
            )
            unreached.append(k)
            continue
        row_of[k] = reached_row
        log.info("point %d: reached at IK row %d after the tour", first.point, reached_row)
        current = accept(k, found, sols[reached_row])
    if home is not None:
        segments.append(planner.plan(current, np.asarray(home, dtype=np.float64)))
        if on_segment is not None:
            on_segment(segments[-1])
    idx = np.asarray(visited, dtype=np.intp)
    chosen = np.asarray([row_of[k] for k in visited], dtype=np.intp)
    configs = (
        np.vstack([context.sets[k][r] for k, r in zip(visited, chosen, strict=True)])
        if visited
        else np.zeros((0, current.size))
    )
    return TourMotions(idx, chosen, configs, tuple(segments), tuple(recoveries), np.asarray(unreached, np.intp))
