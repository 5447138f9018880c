"""Re-export of the root exception hierarchy for users of the package.

The hierarchy lives in :mod:`robots.errors`, the bottom layer, so that every layer may import
it without importing upwards; ``from ompl_tamp.errors import OmplTampError`` keeps working.
"""

from __future__ import annotations

from robots.errors import (
    DynamicScenarioError,
    HomeInCollisionError,
    InvalidInputError,
    OmplBindingError,
    OmplTampError,
    RoadmapError,
    RobotModelError,
    ScenarioError,
    UnknownNameError,
    WorldFileError,
)

__all__ = [
    "DynamicScenarioError",
    "HomeInCollisionError",
    "InvalidInputError",
    "OmplBindingError",
    "OmplTampError",
    "RoadmapError",
    "RobotModelError",
    "ScenarioError",
    "UnknownNameError",
    "WorldFileError",
]
