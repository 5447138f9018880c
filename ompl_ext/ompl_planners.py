"""OMPL's own geometric planners by name (those the 2.0.1 Python bindings expose)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ompl import base as ob
from ompl import geometric as og

from robots.errors import UnknownNameError

__all__ = ["OMPL_GEOMETRIC_PLANNERS", "make_ompl_planner", "solve_simplified"]

OMPL_GEOMETRIC_PLANNERS: dict[str, Callable[[ob.SpaceInformation], ob.Planner]] = {
    name: getattr(og, name)
    for name in (
        "RRT",
        "RRTConnect",
        "RRTstar",
        "InformedRRTstar",
        "SORRTstar",
        "AORRTC",
        "BITstar",
        "PRM",
        "PRMstar",
        "FMT",
        "BFMT",
        "KPIECE1",
        "BKPIECE1",
        "LBKPIECE1",
    )
    if hasattr(og, name)
}


def make_ompl_planner(name: str, si: ob.SpaceInformation) -> ob.Planner:
    """Allocate one of OMPL's geometric planners by (case-insensitive) class name."""
    lookup = {key.lower(): key for key in OMPL_GEOMETRIC_PLANNERS}
    key = lookup.get(name.lower())
    if key is None:
        raise UnknownNameError("OMPL planner", name, sorted(OMPL_GEOMETRIC_PLANNERS))
    return OMPL_GEOMETRIC_PLANNERS[key](si)


def solve_simplified(planner: ob.Planner, si: ob.SpaceInformation, start: Any, goal: Any, budget: float) -> Any:
    """One start-goal query of ``planner`` (allocated on ``si``; a PRM keeps its roadmap) within
    ``budget`` seconds, the time left simplified by OMPL's ``PathSimplifier``; the path as an
    (N, d) float64 array whose ends are exactly ``start`` and ``goal``, or None when no exact
    solution was found."""
    import time

    from ompl_ext.spaces import array_to_state, path_to_array

    pdef = ob.ProblemDefinition(si)
    sa, sb = array_to_state(si, start), array_to_state(si, goal)
    pdef.setStartAndGoalStates(sa, sb)
    planner.setProblemDefinition(pdef)
    t0 = time.perf_counter()
    planner.solve(budget)
    out = None
    if pdef.hasExactSolution():
        path = pdef.getSolutionPath()
        left = budget - (time.perf_counter() - t0)
        if left > 0:
            og.PathSimplifier(si).simplify(path, left)
        out = path_to_array(path, si)
        out[0], out[-1] = start, goal
    del pdef, sa, sb
    return out
