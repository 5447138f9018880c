"""OMPL's own geometric planners by name (those the 2.0.1 Python bindings expose)."""

from __future__ import annotations

from collections.abc import Callable

from ompl import base as ob
from ompl import geometric as og

from robots.errors import UnknownNameError

__all__ = ["OMPL_GEOMETRIC_PLANNERS", "make_ompl_planner"]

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
