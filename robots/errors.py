"""The one root exception of ompl-tamp and its subclasses (the bottom layer: every layer imports it).

Every error raised on purpose by this project derives from :class:`OmplTampError`, so a
caller can catch the whole family with one ``except``.  Messages say what was expected and
what was found or is available.  An *expected* planning failure (no path within the time,
an unreachable task point) is never an exception: it is a status or a field of a result.
"""

from __future__ import annotations

__all__ = [
    "DynamicScenarioError",
    "HomeInCollisionError",
    "InvalidInputError",
    "OmplBindingError",
    "OmplTampError",
    "RobotModelError",
    "ScenarioError",
    "UnknownNameError",
    "WorldFileError",
]


class OmplTampError(Exception):
    """Root of every exception raised on purpose by ompl-tamp."""


class InvalidInputError(OmplTampError, ValueError):
    """An argument has the wrong shape, type, range or value (NaN, out of bounds, ...)."""


class HomeInCollisionError(InvalidInputError):
    """A home (start and end) configuration is in collision or outside the joint limits; the message
    names the geometry pairs in contact."""


class WorldFileError(OmplTampError):
    """A world description file is malformed.

    The message names the file, the field (as a dotted path such as ``obstacles[3].size``)
    and what was expected there.
    """

    def __init__(self, source: str, field: str, expected: str, found: object = None) -> None:
        self.source = source
        self.field = field
        self.expected = expected
        self.found = found
        detail = f"{source}: field '{field}': expected {expected}"
        if found is not None:
            shown = repr(found)
            if len(shown) > 80:
                shown = shown[:77] + "..."
            detail += f", found {shown}"
        super().__init__(detail)


class DynamicScenarioError(WorldFileError):
    """A dynamic-scenario file (the moving obstacle and sensing of d-Cluster-RTSP) is malformed
    or does not fit the cell; the message names the file, the field and what was expected."""


class ScenarioError(OmplTampError):
    """A scenario folder (cell description, URDF, meshes, task points) is malformed."""


class RobotModelError(OmplTampError):
    """A robot model cannot be loaded or is inconsistent (missing mesh, bad limits, ...)."""


class UnknownNameError(OmplTampError, KeyError):
    """A name (planner, robot, world kind, parameter, ...) is not one of the known ones."""

    def __init__(self, kind: str, name: str, available: list[str] | tuple[str, ...]) -> None:
        self.kind = kind
        self.name = name
        self.available = tuple(available)
        super().__init__(f"unknown {kind} '{name}'; available: {', '.join(self.available) or '(none)'}")

    def __str__(self) -> str:  # KeyError quotes its argument; keep the sentence readable
        return str(self.args[0])


class OmplBindingError(OmplTampError):
    """An OMPL binding was used in a way that would crash or silently misbehave in 2.0.1."""


class RoadmapError(OmplTampError):
    """A stored dynamic roadmap cannot be used: truncated or foreign file, or built for another robot or cell."""


__all__ += ["RoadmapError"]
