"""3-D viewer of arm plans: meshcat pages (self-contained HTML) and a live meshcat server.

It draws the results of every layer (arms and cells from ``robots``, plans from ``tasks``), so
it lives in the top layer.  ``ompl-tamp view RESULT.json --html OUT.html`` and
``ompl-tamp rtsp ... --html PLAN.html`` use it; from Python::

    from ompl_tamp.viewer import scene_from_json, write_html
    write_html(scene_from_json("plan.json"), "plan.html")
"""

from __future__ import annotations

from ompl_tamp.viewer.export import scene_html, serve, write_html
from ompl_tamp.viewer.meshcat_scene import ROBOT_NODE, ViewerOptions, draw_scene
from ompl_tamp.viewer.scene import ArmScene, cell_spec, load_cell_from_spec, scene_from_json, scene_from_rtsp

__all__ = [
    "ROBOT_NODE",
    "ArmScene",
    "ViewerOptions",
    "cell_spec",
    "draw_scene",
    "load_cell_from_spec",
    "scene_from_json",
    "scene_from_rtsp",
    "scene_html",
    "serve",
    "write_html",
]
