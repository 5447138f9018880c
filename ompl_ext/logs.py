"""OMPL's console output and random seed, set from Python."""

from __future__ import annotations

from ompl import util as ou

from robots.errors import UnknownNameError

__all__ = ["seed_ompl", "set_ompl_log_level"]

_LEVELS = {
    "debug": ou.LOG_DEBUG,
    "info": ou.LOG_INFO,
    "warn": ou.LOG_WARN,
    "error": ou.LOG_ERROR,
    "none": ou.LOG_NONE,
}


def set_ompl_log_level(level: str) -> None:
    """Set OMPL's own log level: ``debug``, ``info``, ``warn``, ``error`` or ``none``."""
    try:
        ou.setLogLevel(_LEVELS[level.lower()])
    except KeyError:
        raise UnknownNameError("OMPL log level", level, sorted(_LEVELS)) from None


def seed_ompl(seed: int) -> None:
    """Seed OMPL's global RNG (affects C++ planners allocated afterwards)."""
    ou.RNG.setSeed(int(seed) if int(seed) > 0 else 1)  # OMPL rejects seed 0
