"""Planner names -> allocators: ours (Python, ``TampPlanner``) and OMPL's C++ geometric planners.

``allocate_planner(name, si, seed)`` returns a planner ready for ``setProblemDefinition`` /
``SimpleSetup.setPlanner`` / ``Benchmark.addPlanner``.  Keep the returned object referenced
while OMPL uses it.  OMPL's planners ignore ``seed`` (OMPL seeds its own RNG globally, see
``ompl.util.RNG.setSeed``).

Planners that answer from an offline product (``drm``: a dynamic roadmap) need it passed as
``mapper=`` (e.g. :func:`robots.arm.roadmap_store.load_roadmap`'s result); ``drm_options=``
optionally sets its :class:`~planners.drm.DrmOptions`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ompl import base as ob
from ompl import geometric as og

from planners.drm import DRM, DrmOptions, WorkspaceMapper
from planners.multi_trrt_star import MultiTrrtOptions, MultiTrrtStar
from robots.errors import InvalidInputError, UnknownNameError

__all__ = ["MULTIGOAL_PLANNERS", "OMPL_PLANNERS", "ROADMAP_PLANNERS", "allocate_planner", "planner_names"]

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


def _drm(si: ob.SpaceInformation, seed: int, mapper: WorkspaceMapper, options: DrmOptions | None) -> ob.Planner:
    return DRM(si, mapper, options, seed=seed, name="drm")


ROADMAP_PLANNERS: dict[str, Callable[[ob.SpaceInformation, int, Any, Any], ob.Planner]] = {"drm": _drm}
"""Planners answering from an offline roadmap (``mapper=`` required)."""


def planner_names() -> list[str]:
    """Every planner name :func:`allocate_planner` knows."""
    return sorted([*_ALL, *ROADMAP_PLANNERS])


def allocate_planner(
    name: str,
    si: ob.SpaceInformation,
    seed: int = 0,
    *,
    mapper: WorkspaceMapper | None = None,
    drm_options: DrmOptions | None = None,
) -> ob.Planner:
    """A new planner called ``name`` on ``si`` (UnknownNameError lists the known names).

    ``mapper``: the dynamic roadmap of ``drm`` (required there, refused elsewhere)."""
    if name in ROADMAP_PLANNERS:
        if mapper is None:
            raise InvalidInputError(
                f"planner '{name}' answers from a dynamic roadmap: pass mapper=<Roadmap> "
                "(robots.arm.roadmap_store.load_roadmap, or build one with `ompl-tamp drm build`)"
            )
        return ROADMAP_PLANNERS[name](si, seed, mapper, drm_options)
    if mapper is not None or drm_options is not None:
        raise InvalidInputError(
            f"planner '{name}' takes no roadmap (mapper and drm_options are for {sorted(ROADMAP_PLANNERS)})"
        )
    try:
        allocator = _ALL[name]
    except KeyError:
        raise UnknownNameError("planner", name, planner_names()) from None
    return allocator(si, seed)
