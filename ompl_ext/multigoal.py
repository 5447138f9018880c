"""Multi-goal (all-pairs) planning problems in OMPL terms, and the result view.

Convention (how landmarks travel through an ``ob.ProblemDefinition``):

* the landmarks ``l_0 .. l_{m-1}`` are the problem's **start states, in order**;
* OMPL requires a goal, so :func:`make_multigoal_problem` also sets a ``GoalState`` at the
  last landmark.  A multi-goal planner ignores a goal that equals one of the starts, and
  appends it as one more landmark otherwise; a plain single-query problem (one start and a
  ``GoalState``) is therefore the two-landmark problem ``[start, goal]``;
* the solution path a multi-goal planner adds to the problem is the best path from ``l_0``
  to the goal landmark (what ``SimpleSetup`` and ``Benchmark`` report); all other pairs are
  read from the planner's :class:`MultiGoalResult`.

OMPL silently drops start states that are out of bounds or in collision; the landmarks given
to :func:`make_multigoal_problem` are remembered per problem (:func:`declared_landmarks`), so
the planner can name the offending landmark in its message.

:class:`MultiGoalResult` is the output: the symmetric cost matrix (``inf`` where no path is
known), the path table for every ordered pair and conversions to ``og.PathGeometric`` and
to the JSON of the ``ompl-tamp multigoal`` contract.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ompl import base as ob
from ompl import geometric as og

from ompl_ext.spaces import array_to_path, array_to_state, ensure_setup, space_dimension
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

logger = logging.getLogger(__name__)

__all__ = [
    "DiscProblem",
    "MultiGoalProblemDefinition",
    "MultiGoalResult",
    "declared_landmarks",
    "make_disc_problem",
    "make_multigoal_problem",
]


class MultiGoalProblemDefinition(ob.ProblemDefinition):
    """An ``ob.ProblemDefinition`` that remembers the landmarks it was declared with.

    The landmarks live on the owning problem rather than in a module-level registry, so they
    are released with it (a registry keeps every problem alive until exit, where nanobind
    reports them as leaked).  OMPL holds the problem by ``shared_ptr``, which keeps this Python
    side alive: ``planner.getProblemDefinition()`` returns this same object.
    """

    def __init__(self, si: ob.SpaceInformation, landmarks: FloatArray) -> None:
        super().__init__(si)
        self.declared_landmarks = np.array(landmarks, dtype=np.float64)


def make_multigoal_problem(
    si: ob.SpaceInformation, landmarks: ArrayLike, objective: ob.OptimizationObjective | None = None
) -> ob.ProblemDefinition:
    """A ``ProblemDefinition`` whose start states are ``landmarks`` (m, d), in order.

    The goal is a ``GoalState`` at the last landmark (OMPL requires one).  ``objective`` is
    set as the optimization objective when given.  OMPL copies the states and holds the goal
    and the objective by ``shared_ptr``, so nothing else needs to be kept alive.
    """
    ensure_setup(si)
    dim = space_dimension(si)
    arr = np.asarray(landmarks, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InvalidInputError(f"landmarks: expected an array of shape (m, {dim}), got shape {arr.shape}")
    if len(arr) == 0:
        raise InvalidInputError("landmarks: expected at least one landmark")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError("landmarks: expected finite coordinates")
    pdef = MultiGoalProblemDefinition(si, arr)
    for row in arr:
        pdef.addStartState(array_to_state(si, row))
    goal = ob.GoalState(si)
    goal.setState(array_to_state(si, arr[-1]))
    pdef.setGoal(goal)
    if objective is not None:
        pdef.setOptimizationObjective(objective)
    return pdef


def declared_landmarks(pdef: ob.ProblemDefinition | None) -> FloatArray | None:
    """The landmarks given to :func:`make_multigoal_problem` for ``pdef`` (None for other problems)."""
    if pdef is None:
        return None
    if not isinstance(pdef, MultiGoalProblemDefinition):
        return None
    return pdef.declared_landmarks.copy()


@dataclass(frozen=True)
class MultiGoalResult:
    """All-pairs result: ``cost_matrix[i, j]`` (inf where no path is known, 0 on the diagonal)
    and ``paths[(i, j)]`` (N, d) from landmark i to landmark j for every connected ordered pair."""

    landmarks: FloatArray
    cost_matrix: FloatArray
    paths: dict[tuple[int, int], FloatArray] = field(default_factory=dict)
    status: str = "UNKNOWN"
    nodes: int = 0
    iterations: int = 0
    time_s: float = 0.0
    tree_costs: FloatArray | None = None
    """Costs of the same pairs before shortcutting (tree paths), inf where unconnected."""
    direct_connected: NDArray[np.bool_] | None = None
    """(m, m) bool: True where the pair's two trees share a direct tree-to-tree connection
    (Algorithm 1 lines 22-23); a pair can also be connected through a chain of trees."""

    @property
    def landmark_count(self) -> int:
        return len(self.landmarks)

    @property
    def pairs(self) -> list[tuple[int, int]]:
        """Unordered pairs (i < j)."""
        m = self.landmark_count
        return [(i, j) for i in range(m) for j in range(i + 1, m)]

    @property
    def pairs_connected(self) -> int:
        """Number of unordered pairs with a path."""
        return sum(1 for i, j in self.pairs if math.isfinite(self.cost_matrix[i, j]))

    @property
    def all_connected(self) -> bool:
        return self.pairs_connected == len(self.pairs)

    def pair_costs(self) -> FloatArray:
        """Cost of each unordered pair in :attr:`pairs` order (inf where unconnected)."""
        return np.array([self.cost_matrix[i, j] for i, j in self.pairs], dtype=np.float64)

    def mean_pair_cost(self) -> float | None:
        """Mean cost over the connected unordered pairs (None when none is connected)."""
        costs = self.pair_costs()
        finite = costs[np.isfinite(costs)]
        return float(np.mean(finite)) if finite.size else None

    def path(self, i: int, j: int) -> FloatArray | None:
        """States (N, d) of the best path from landmark i to landmark j, or None."""
        return self.paths.get((i, j))

    def geometric_path(self, si: ob.SpaceInformation, i: int, j: int) -> og.PathGeometric | None:
        """The best path from landmark i to landmark j as an ``og.PathGeometric``, or None."""
        states = self.path(i, j)
        return None if states is None else array_to_path(si, states)

    def to_json(self) -> dict[str, Any]:
        """The JSON form of the ``ompl-tamp multigoal`` contract (``null`` where no path)."""
        matrix = [[None if not math.isfinite(c) else float(c) for c in row] for row in self.cost_matrix]
        paths = [
            {"from": i, "to": j, "cost": float(self.cost_matrix[i, j]), "states": states.tolist()}
            for (i, j), states in sorted(self.paths.items())
        ]
        return {
            "status": self.status,
            "landmarks": self.landmarks.tolist(),
            "cost_matrix": matrix,
            "paths": paths,
            "nodes": int(self.nodes),
            "iterations": int(self.iterations),
            "time_s": float(self.time_s),
        }


@dataclass
class DiscProblem:
    """Everything needed to plan all pairs for the 2-D disc robot in a world (kept together so
    that Python owns every OMPL object as long as the problem is used)."""

    world: Any
    checker: Any
    si: ob.SpaceInformation
    objective: Any
    pdef: ob.ProblemDefinition
    cost_map: Any
    resolution: float
    """Edge-checking spacing (world units)."""
    space: Any = None
    setup: Any = None
    """The :class:`ompl_ext.world_setup.WorldSetup` the problem is built on (its ``SimpleSetup``
    serves per-pair OMPL planners on the same space information, validity and objective)."""


def make_disc_problem(
    world: Any,
    resolution: float | None = None,
    cost: str = "auto",
    cost_weight: float | None = None,
    length_weight: float | None = None,
    landmarks: ArrayLike | None = None,
) -> DiscProblem:
    """The thesis 4.5.1 setup for a 2-D world and the multi-goal problem over its landmarks.

    Built on :func:`ompl_ext.world_setup.setup_for_world` (disc robot validity, Eq. 4.1 over
    the inverse clearance, or the elevation for a world with a height map).  ``resolution``
    (world units), when given, is both the edge-checking and the cost-sampling spacing;
    otherwise ``setup_for_world``'s defaults apply.  Weights default to the thesis': w_c = 0.99,
    w_l = 0.01 for clearance, w_c = 0.01, w_l = 0.99 for elevation (4.4 simulation 2).
    """
    from ompl_ext.world_setup import setup_for_world

    elevation = cost == "elevation" or (cost == "auto" and getattr(world, "height_map", None) is not None)
    w_c = cost_weight if cost_weight is not None else (0.01 if elevation else 0.99)
    w_l = length_weight if length_weight is not None else 1.0 - w_c
    ws = setup_for_world(
        world, cost=cost, cost_weight=w_c, length_weight=w_l, edge_resolution=resolution, cost_resolution=resolution
    )
    marks = np.asarray(world.landmarks if landmarks is None else landmarks, dtype=np.float64)
    pdef = make_multigoal_problem(ws.si, marks, ws.objective)
    return DiscProblem(world, ws.checker, ws.si, ws.objective, pdef, ws.cost_map, ws.edge_resolution, ws.space, ws)
