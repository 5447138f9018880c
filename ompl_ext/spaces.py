"""Real-vector state spaces and safe conversion between OMPL states and numpy arrays.

Binding hazards of OMPL 2.0.1 (nanobind wheels) that this module hides; each one is pinned
down by ``tests/test_ompl_hazards.py``:

* ``state[i]`` has no bounds check: an index past the dimension reads or writes foreign
  memory.  :func:`state_to_array` and :func:`fill_state` always use the space's dimension.
* ``copyFromReals`` segfaults before ``space.setup()``; :func:`make_real_vector_space` returns
  a space that is set up, and :func:`array_to_state` sets up a space that is not.
* ``si.checkMotion`` before ``si.setup()`` ignores the obstacles: :func:`ensure_setup`.
* ``ob.State(space)`` cannot be constructed: states come from ``allocState()``.
* Inside a Python planner's ``solve``, a state obtained with ``pdef.getStartState(i)`` is
  released twice later (the process aborts at the next ``clear()``); read start states with
  ``ob.PlannerInputStates`` instead: :func:`read_start_states`.
* ``getSolutions()``, ``params()`` and ``getPlannerProgressProperties()`` cannot be converted
  to Python; :mod:`ompl_ext.planner_base` keeps parameters and progress on the Python side.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ompl import base as ob
from ompl import geometric as og

from robots.errors import InvalidInputError, OmplBindingError

FloatArray = NDArray[np.float64]

__all__ = [
    "array_to_path",
    "array_to_state",
    "as_state_array",
    "ensure_setup",
    "fill_state",
    "make_real_vector_space",
    "path_to_array",
    "read_start_states",
    "space_bounds",
    "space_dimension",
    "state_to_array",
]


def as_state_array(values: ArrayLike, dimension: int, what: str = "state") -> FloatArray:
    """``values`` as a float64 array of shape (dimension,), finite, or InvalidInputError."""
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.shape != (dimension,):
        raise InvalidInputError(f"{what}: expected {dimension} coordinates, got shape {np.shape(values)}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{what}: expected finite coordinates, got {arr.tolist()}")
    return arr


def make_real_vector_space(lower: ArrayLike, upper: ArrayLike) -> ob.RealVectorStateSpace:
    """A set-up ``RealVectorStateSpace`` with per-axis bounds ``[lower[i], upper[i]]``.

    Works equally for workspace bounds (2-D robot) and joint limits (arms, rad).
    """
    low = np.asarray(lower, dtype=np.float64).reshape(-1)
    high = np.asarray(upper, dtype=np.float64).reshape(-1)
    if low.shape != high.shape or low.size == 0:
        raise InvalidInputError(
            f"bounds: expected lower and upper of one non-zero length, got {low.shape} and {high.shape}"
        )
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise InvalidInputError("bounds: expected finite numbers")
    if np.any(high <= low):
        bad = int(np.flatnonzero(high <= low)[0])
        raise InvalidInputError(f"bounds: axis {bad} has upper {high[bad]} <= lower {low[bad]}")
    space = ob.RealVectorStateSpace(int(low.size))
    bounds = ob.RealVectorBounds(int(low.size))
    for i, (lo, hi) in enumerate(zip(low, high, strict=True)):
        bounds.setLow(i, float(lo))
        bounds.setHigh(i, float(hi))
    space.setBounds(bounds)
    space.setup()
    return space


def space_dimension(space_or_si: Any) -> int:
    """Dimension of a state space or of the space of a ``SpaceInformation``."""
    if isinstance(space_or_si, ob.SpaceInformation):
        return int(space_or_si.getStateDimension())
    return int(space_or_si.getDimension())


def space_bounds(space_or_si: Any) -> tuple[FloatArray, FloatArray]:
    """(lower, upper) bounds of a real-vector space as float64 arrays."""
    space = space_or_si.getStateSpace() if isinstance(space_or_si, ob.SpaceInformation) else space_or_si
    bounds = space.getBounds()
    return np.array(bounds.low, dtype=np.float64), np.array(bounds.high, dtype=np.float64)


def ensure_setup(si: ob.SpaceInformation) -> ob.SpaceInformation:
    """Set up ``si`` if needed (``checkMotion`` before setup silently ignores obstacles)."""
    if not si.isSetup():
        si.setup()
    return si


def state_to_array(state: Any, dimension: int) -> FloatArray:
    """Copy an OMPL real-vector state into a new float64 array of shape (dimension,)."""
    if dimension <= 0:
        raise InvalidInputError(f"dimension: expected a positive integer, got {dimension}")
    if state is None:
        raise OmplBindingError("state_to_array: got None instead of an OMPL state")
    return np.array([state[i] for i in range(dimension)], dtype=np.float64)


def fill_state(state: Any, values: ArrayLike, dimension: int) -> None:
    """Write ``values`` (exactly ``dimension`` finite numbers) into an allocated state."""
    arr = as_state_array(values, dimension)
    for i in range(dimension):
        state[i] = float(arr[i])


def array_to_state(space_or_si: Any, values: ArrayLike) -> Any:
    """A newly allocated OMPL state holding ``values``; the space is set up first if needed."""
    if isinstance(space_or_si, ob.SpaceInformation):
        ensure_setup(space_or_si)
        space = space_or_si.getStateSpace()
    else:
        space = space_or_si
        space.setup()  # idempotent; allocState before setup is fine, copyFromReals is not
    dim = space_dimension(space)
    state = space.allocState()
    fill_state(state, values, dim)
    return state


def path_to_array(path: og.PathGeometric, space_or_si: Any) -> FloatArray:
    """The states of a geometric path as an (N, d) float64 array.

    ``space_or_si`` is the path's state space, its ``SpaceInformation`` or the dimension
    (``PathGeometric`` does not expose its space information in the 2.0.1 bindings).
    """
    count = int(path.getStateCount())
    dim = int(space_or_si) if isinstance(space_or_si, int) else space_dimension(space_or_si)
    out = np.empty((count, dim), dtype=np.float64)
    for k in range(count):
        state = path.getState(k)
        for i in range(dim):
            out[k, i] = state[i]
    return out


def array_to_path(si: ob.SpaceInformation, states: ArrayLike) -> og.PathGeometric:
    """An ``og.PathGeometric`` through the rows of ``states`` (N, d)."""
    ensure_setup(si)
    arr = np.asarray(states, dtype=np.float64)
    dim = int(si.getStateDimension())
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InvalidInputError(f"path states: expected an array of shape (N, {dim}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError("path states: expected finite coordinates")
    path = og.PathGeometric(si)
    space = si.getStateSpace()
    for row in arr:
        state = space.allocState()
        fill_state(state, row, dim)
        path.append(state)  # PathGeometric copies the state
    return path


def read_start_states(planner: ob.Planner) -> FloatArray:
    """All start states of the planner's problem as an (m, d) array.

    Uses ``ob.PlannerInputStates`` (safe inside ``solve``) rather than
    ``pdef.getStartState(i)`` (crashes later in 2.0.1 when called inside a Python ``solve``).
    """
    dim = int(planner.getSpaceInformation().getStateDimension())
    inputs = ob.PlannerInputStates(planner)
    rows: list[FloatArray] = []
    while True:
        state = inputs.nextStart()
        if state is None:
            break
        rows.append(state_to_array(state, dim))
    return np.array(rows, dtype=np.float64).reshape(len(rows), dim)


def goal_state_array(pdef: ob.ProblemDefinition, dimension: int) -> FloatArray | None:
    """The goal's state as an array when the goal is a single ``GoalState``, else None."""
    goal = pdef.getGoal()
    if goal is None or not hasattr(goal, "getState"):
        return None
    return state_to_array(goal.getState(), dimension)


def states_from_rows(space: Any, rows: Sequence[ArrayLike]) -> list[Any]:
    """Allocate one OMPL state per row (keep the returned list alive while OMPL uses them)."""
    dim = space_dimension(space)
    out = []
    for row in rows:
        state = space.allocState()
        fill_state(state, row, dim)
        out.append(state)
    return out
