"""ompl-tamp: OMPL-based planners for adaptive task and motion planning.

The import packages are ``robots`` (physics, no OMPL), ``ompl_ext`` (OMPL glue),
``planners`` (the algorithms), ``tasks`` (task layers) and this one, which holds the
version, the root exception and the ``ompl-tamp`` command.
"""

from __future__ import annotations

from ompl_tamp.errors import OmplTampError

__version__ = "0.1.0"

__all__ = ["OmplTampError", "__version__"]
