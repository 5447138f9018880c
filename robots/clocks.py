"""The clocks a time budget or a measured duration can be counted in, by name.

``"wall"`` is ``time.perf_counter``; ``"cpu"`` is ``time.process_time``, this process's CPU time over
all its threads.  On a shared machine a wall-clock budget buys whatever share of the cores the
other jobs leave, so what fails within it depends on the load; a CPU budget does not.  Every
option that takes a clock name (``MultiTrrtOptions.repair_clock``, ``MotionOptions.clock``,
``DynamicOptions.clock``, ``PickPlaceOptions.clock``) and the benchmark scripts resolve it here.
"""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["CLOCKS", "clock_function"]

CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.process_time}
"""Clock name -> function returning seconds (only differences are meaningful)."""


def clock_function(name: str) -> Callable[[], float]:
    """The function of the clock ``name`` (a key of :data:`CLOCKS`; the options check the name)."""
    return CLOCKS[name]
