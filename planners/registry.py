"""Planner names -> allocators: ours (Python, ``TampPlanner``) and OMPL's C++ geometric planners.

``allocate_planner(name, si, seed)`` returns a planner ready for ``setProblemDefinition`` /
``SimpleSetup.setPlanner`` / ``Benchmark.addPlanner``.  Keep the returned object referenced
while OMPL uses it.  OMPL's planners ignore ``seed`` (OMPL seeds its own RNG globally, see
``ompl.util.RNG.setSeed``).
"""

from __future__ import annotations

from collections.abc import Callable

from ompl import base as ob
from ompl import geometric as og

from planners.multi_trrt_star import MultiTrrtOptions, MultiTrrtStar
from robots.errors import UnknownNameError

__all__ = ["MULTIGOAL_PLANNERS", "OMPL_PLANNERS", "allocate_planner", "planner_names"]

Allocator = Callable[[ob.SpaceInformation, int], ob.Planner]


def _multi_trrt_star(si: ob.SpaceInformation, seed: int) -> ob.Planner:
    return MultiTrrtStar(si, "multi-trrt-star", seed, MultiTrrtOptions())


def _multi_trrt(si: ob.SpaceInformation, seed: int) -> ob.Planner:
    return MultiTrrtStar(si, "multi-trrt", seed, MultiTrrtOptions(rewire=False))


def _trrt_star(si: ob.SpaceInformation, seed: int) -> ob.Planner:
    return MultiTrrtStar(si, "trrt-star", seed, MultiTrrtOptions(single_tree=True))


def _ompl(cls: Callable[[ob.SpaceInformation], ob.Planner]) -> Allocator:
    def allocate(si: ob.SpaceInformation, seed: int) -> ob.Planner:
        return cls(si)

    return allocate


MULTIGOAL_PLANNERS: dict[str, Allocator] = {
    "multi-trrt-star": _multi_trrt_star,
    "multi-trrt": _multi_trrt,
}
"""Planners that plan all landmark pairs at once."""

OMPL_PLANNERS: dict[str, Allocator] = {
    "rrtstar": _ompl(og.RRTstar),
    "informed-rrtstar": _ompl(og.InformedRRTstar),
    "bitstar": _ompl(og.BITstar),
    "rrtconnect": _ompl(og.RRTConnect),
    "rrt": _ompl(og.RRT),
    "prmstar": _ompl(og.PRMstar),
    "fmt": _ompl(og.FMT),
}
"""OMPL's C++ planners (single pair), by lower-case name."""

_ALL: dict[str, Allocator] = {**MULTIGOAL_PLANNERS, "trrt-star": _trrt_star, **OMPL_PLANNERS}


def planner_names() -> list[str]:
    """Every planner name :func:`allocate_planner` knows."""
    return sorted(_ALL)


def allocate_planner(name: str, si: ob.SpaceInformation, seed: int = 0) -> ob.Planner:
    """A new planner called ``name`` on ``si`` (UnknownNameError lists the known names)."""
    try:
        allocator = _ALL[name]
    except KeyError:
        raise UnknownNameError("planner", name, planner_names()) from None
    return allocator(si, seed)
