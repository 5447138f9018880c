"""A Python planner base over ``ob.Planner`` with the conveniences OMPL 2.0.1 does not bind.

What a subclass gets:

* a parameter table in the style of OMPL's ``declareParam(name, setter, getter, "lo:step:hi")``
  (not bound in 2.0.1), so the CLI and benchmarks set parameters by name as strings;
* progress properties recorded on the Python side (``addPlannerProgressProperty`` is not
  bound): :meth:`TampPlanner.record_progress` appends a row of every property;
* a seeded ``numpy.random.Generator`` (:attr:`TampPlanner.rng`), reset by the ``seed`` parameter;
* :meth:`TampPlanner.solve` that reads the start states safely, validates them and turns
  failures into the right ``PlannerStatus`` (INVALID_START, INVALID_GOAL, CRASH) instead of
  exceptions crossing into C++;
* :meth:`TampPlanner.tree_arrays`, the planner's trees as arrays for plotting and tests.  We
  never override ``getPlannerData``: ``ompl.tools.Benchmark`` calls it from C++ and a Python
  override aborts the interpreter in 2.0.1.

A subclass implements :meth:`TampPlanner.solve_starts` (and optionally ``clear_planner``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob

from ompl_ext.spaces import read_start_states, space_bounds
from ompl_ext.validity import checker_of
from robots.errors import InvalidInputError, OmplTampError, UnknownNameError

FloatArray = NDArray[np.float64]

logger = logging.getLogger(__name__)

__all__ = ["PlannerParam", "TampPlanner", "TreeArrays", "planner_status"]

_STATUS = {
    "UNKNOWN": ob.PlannerStatus.UNKNOWN,
    "INVALID_START": ob.PlannerStatus.INVALID_START,
    "INVALID_GOAL": ob.PlannerStatus.INVALID_GOAL,
    "UNRECOGNIZED_GOAL_TYPE": ob.PlannerStatus.UNRECOGNIZED_GOAL_TYPE,
    "TIMEOUT": ob.PlannerStatus.TIMEOUT,
    "APPROXIMATE_SOLUTION": ob.PlannerStatus.APPROXIMATE_SOLUTION,
    "EXACT_SOLUTION": ob.PlannerStatus.EXACT_SOLUTION,
    "CRASH": ob.PlannerStatus.CRASH,
    "ABORT": ob.PlannerStatus.ABORT,
    "INFEASIBLE": ob.PlannerStatus.INFEASIBLE,
}


def planner_status(name: str) -> ob.PlannerStatus:
    """An ``ob.PlannerStatus`` from its name (``"EXACT_SOLUTION"``, ``"TIMEOUT"``, ...)."""
    try:
        return ob.PlannerStatus(_STATUS[name])
    except KeyError:
        raise UnknownNameError("planner status", name, sorted(_STATUS)) from None


@dataclass(frozen=True)
class PlannerParam:
    """One named parameter: string setter/getter and an OMPL-style range ``"lo:step:hi"``."""

    name: str
    setter: Callable[[str], None]
    getter: Callable[[], str]
    range_suggestion: str = ""


@dataclass(frozen=True)
class TreeArrays:
    """One search tree as arrays: ``nodes`` (n, d), ``parents`` (n,) with -1 at the root,
    ``costs`` (n,) cost-to-root; ``root`` the index of the root node."""

    nodes: FloatArray
    parents: NDArray[np.intp]
    costs: FloatArray
    root: int = 0
    label: str = ""

    def edges(self) -> tuple[FloatArray, FloatArray]:
        """(parent positions, child positions) of every edge, for plotting."""
        child = np.flatnonzero(self.parents >= 0)
        return self.nodes[self.parents[child]], self.nodes[child]


def _parse_bool(text: str) -> bool:
    lowered = text.strip().lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise InvalidInputError(f"expected a boolean (true/false/1/0), got '{text}'")


@dataclass
class _ProgressLog:
    names: list[str] = field(default_factory=list)
    rows: list[dict[str, str]] = field(default_factory=list)


class TampPlanner(ob.Planner):  # nanobind's metaclass forbids abc.ABC
    """Base of ompl-tamp's Python planners (see the module docstring for the contract)."""

    def __init__(self, si: ob.SpaceInformation, name: str, seed: int = 0) -> None:
        # nanobind's metaclass rules out abc.ABC: enforce the abstract method here instead
        if type(self).solve_starts is TampPlanner.solve_starts:
            raise TypeError(f"{type(self).__name__} must implement solve_starts(starts, ptc)")
        super().__init__(si, name)
        self._params: dict[str, PlannerParam] = {}
        self._progress_fns: dict[str, Callable[[], object]] = {}
        self._progress = _ProgressLog()
        self._solve_started = 0.0
        self._seed = int(seed)
        self.rng = np.random.default_rng(self._seed)
        self.last_status_name = "UNKNOWN"
        self.last_message = ""
        self.declare_param("seed", self._set_seed_text, lambda: str(self._seed), "0:1:1000000")
        self.add_progress_property("time REAL", lambda: time.perf_counter() - self._solve_started)

    # ------------------------------------------------------------------ parameters

    def declare_param(
        self, name: str, setter: Callable[[str], None], getter: Callable[[], str], range_suggestion: str = ""
    ) -> None:
        """Declare a parameter set and read as text (like OMPL's ``declareParam``)."""
        self._params[name] = PlannerParam(name, setter, getter, range_suggestion)

    def declare_typed_param(
        self,
        name: str,
        kind: type,
        setter: Callable[[Any], None],
        getter: Callable[[], Any],
        range_suggestion: str = "",
    ) -> None:
        """Declare a float/int/bool parameter; the text is converted (and checked) by ``kind``."""

        def set_text(text: str) -> None:
            if kind is bool:
                setter(_parse_bool(text))
                return
            try:
                value = kind(float(text)) if kind is int and "." not in text else kind(text)
            except ValueError:
                raise InvalidInputError(f"parameter '{name}': expected {kind.__name__}, got '{text}'") from None
            setter(value)

        self.declare_param(name, set_text, lambda: str(getter()), range_suggestion)

    def set_param(self, name: str, value: object) -> None:
        """Set a parameter by name from any value (converted through its text form)."""
        if name not in self._params:
            raise UnknownNameError(f"parameter of {self.getName()}", name, sorted(self._params))
        text = str(value).lower() if isinstance(value, bool) else str(value)
        self._params[name].setter(text)

    def get_param(self, name: str) -> str:
        """A parameter's value as text."""
        if name not in self._params:
            raise UnknownNameError(f"parameter of {self.getName()}", name, sorted(self._params))
        return self._params[name].getter()

    def param_table(self) -> dict[str, PlannerParam]:
        """All declared parameters by name."""
        return dict(self._params)

    def params_dict(self) -> dict[str, str]:
        """Every parameter's current value as text (for logs and benchmark records)."""
        return {name: p.getter() for name, p in sorted(self._params.items())}

    def _set_seed_text(self, text: str) -> None:
        try:
            seed = int(text)
        except ValueError:
            raise InvalidInputError(f"parameter 'seed': expected an integer, got '{text}'") from None
        self._seed = seed
        self.rng = np.random.default_rng(seed)

    @property
    def seed(self) -> int:
        return self._seed

    # ------------------------------------------------------------------ progress

    def add_progress_property(self, name: str, fn: Callable[[], object]) -> None:
        """Register a progress property (OMPL's naming: ``"best cost REAL"``, ``"iterations INTEGER"``)."""
        self._progress_fns[name] = fn
        if name not in self._progress.names:
            self._progress.names.append(name)

    def record_progress(self) -> None:
        """Append one row with the current value of every progress property."""
        self._progress.rows.append({name: str(fn()) for name, fn in self._progress_fns.items()})

    @property
    def progress(self) -> list[dict[str, str]]:
        """Rows recorded by :meth:`record_progress` since the last ``clear()``."""
        return list(self._progress.rows)

    # ------------------------------------------------------------------ solve contract

    def solve(self, ptc: ob.PlannerTerminationCondition) -> ob.PlannerStatus:  # called from C++
        self._solve_started = time.perf_counter()
        try:
            if self.getProblemDefinition() is None:
                return self._finish("INVALID_START", "no problem definition set")
            starts = read_start_states(self)
            problem = self.validate_starts(starts)
            if problem is not None:
                return self._finish(problem[0], problem[1])
            status_name = self.solve_starts(starts, ptc)
            return self._finish(status_name, self.last_message)
        except OmplTampError as exc:
            logger.error("%s: %s", self.getName(), exc)
            return self._finish("INVALID_START" if isinstance(exc, InvalidInputError) else "CRASH", str(exc))
        except Exception:  # never let a Python exception cross into C++
            logger.exception("%s crashed", self.getName())
            return self._finish("CRASH", "unexpected exception (see log)")

    def _finish(self, status_name: str, message: str) -> ob.PlannerStatus:
        self.last_status_name = status_name
        self.last_message = message
        if message and status_name in ("INVALID_START", "INVALID_GOAL", "CRASH", "ABORT"):
            logger.warning("%s: %s: %s", self.getName(), status_name, message)
        return planner_status(status_name)

    def validate_starts(self, starts: FloatArray) -> tuple[str, str] | None:
        """(status, message) when the start states are unusable, else None.

        Default: at least one start, inside the bounds, valid by the space's checker.
        """
        if len(starts) == 0:
            return (
                "INVALID_START",
                "the problem has no valid start state (OMPL drops starts that are out of bounds or in collision)",
            )
        si = self.getSpaceInformation()
        low, high = space_bounds(si)
        outside = np.flatnonzero(np.any((starts < low) | (starts > high), axis=1))
        if outside.size:
            k = int(outside[0])
            return (
                "INVALID_START",
                f"start state {k} {starts[k].tolist()} is outside the bounds {low.tolist()}..{high.tolist()}",
            )
        checker = checker_of(si)
        if checker is not None:
            valid = checker.is_valid_batch(starts)
        else:
            from ompl_ext.spaces import array_to_state

            valid = np.array([bool(si.isValid(array_to_state(si, q))) for q in starts])
        invalid = np.flatnonzero(~valid)
        if invalid.size:
            k = int(invalid[0])
            return "INVALID_START", f"start state {k} {starts[k].tolist()} is in collision"
        return None

    def solve_starts(self, starts: FloatArray, ptc: ob.PlannerTerminationCondition) -> str:
        """Plan from the validated start states; return a status name (see :func:`planner_status`).

        Set ``self.last_message`` to explain a non-success status.  Check ``ptc.eval()`` often
        (it is cheap) and return ``"TIMEOUT"`` or ``"APPROXIMATE_SOLUTION"`` when it fires.
        """
        raise TypeError(f"{type(self).__name__} must implement solve_starts")  # abstract (checked in __init__)

    def clear(self) -> None:  # called from C++ (SimpleSetup.clear, Benchmark)
        super().clear()
        self._progress.rows.clear()
        self.clear_planner()

    def clear_planner(self) -> None:
        """Drop the planner's search data (trees, solutions); keep its parameters."""

    def tree_arrays(self) -> list[TreeArrays]:
        """The planner's current trees as arrays (empty when it keeps none)."""
        return []
