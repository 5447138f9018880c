"""``ompl-tamp view``: watch a saved arm plan in 3-D (meshcat).

Examples::

    ompl-tamp rtsp C --robot ur5 --points 60 --json plan.json
    ompl-tamp view plan.json --html plan.html      # one file, opens offline in any browser
    ompl-tamp view plan.json --serve               # live viewer on http://127.0.0.1:7000/static/

The page shows the robot (from its pinocchio model and URDF meshes), the cell's obstacles, the
task points coloured by cluster (grey: not visited), the tool path and the motion, played at real
time; "Open Controls > Animations > default" has play, pause and the time slider (s).  The cell
and robot are reloaded from the JSON's ``cell`` key (``--cell``/``--robot``/``--points``/
``--seed`` name them for a JSON without one).

Exit codes: 0 written (or served until Ctrl-C), 2 bad input (unreadable JSON, unknown cell,
a reloaded cell that does not match the result).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from ompl_tamp.arguments import add_command

if TYPE_CHECKING:
    from ompl_tamp.viewer import ViewerOptions

__all__ = ["add_viewer_arguments", "register", "run", "viewer_options"]


def add_viewer_arguments(p: argparse.ArgumentParser) -> None:
    """The drawing options shared by ``view`` and ``rtsp --html``."""
    p.add_argument("--fps", type=float, default=25.0, help="animation keys per second (playback is real time)")
    p.add_argument("--max-frames", type=int, default=6000, help="upper bound of animation keys (page size)")
    p.add_argument(
        "--geometry", choices=("visual", "collision"), default="visual", help="the URDF's visual or collision geometry"
    )


def viewer_options(args: argparse.Namespace) -> ViewerOptions:
    """:class:`~ompl_tamp.viewer.ViewerOptions` of the parsed arguments."""
    from ompl_tamp.viewer import ViewerOptions

    return ViewerOptions(fps=args.fps, max_frames=args.max_frames, geometry=args.geometry)


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``view`` sub-command to the ``ompl-tamp`` parser."""
    p = add_command(
        subparsers,
        "view",
        help="3-D viewer of a saved arm plan (meshcat HTML or live server)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("result", type=Path, help="JSON written by 'ompl-tamp rtsp --json'")
    p.add_argument("--html", type=Path, default=None, help="write a self-contained HTML page")
    p.add_argument("--serve", action="store_true", help="start a live meshcat viewer on 127.0.0.1 (Ctrl-C stops it)")
    p.add_argument("--cell", default=None, help="cell to reload (for a JSON without a 'cell_spec' key)")
    p.add_argument("--robot", default=None, help="robot of --cell")
    p.add_argument("--points", type=int, default=None, help="task points of --cell")
    p.add_argument("--seed", type=int, default=0, help="seed of --cell")
    add_viewer_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ompl-tamp view``; returns the exit code (errors reach the CLI's handler)."""
    from ompl_tamp.errors import InvalidInputError
    from ompl_tamp.viewer import cell_spec, scene_from_json, serve, write_html

    if args.html is None and not args.serve:
        raise InvalidInputError("say what to do: --html OUT.html and/or --serve")
    options = viewer_options(args)
    override = None if args.cell is None else cell_spec(args.cell, args.robot, args.points, args.seed)
    scene = scene_from_json(args.result, period=1.0 / args.fps, cell_override=override)
    if args.html is not None:
        write_html(scene, args.html, options)
        print(f"viewer page written to {args.html} ({args.html.stat().st_size / 1e6:.1f} MB, opens offline)")
    if args.serve:
        import signal
        import threading

        stop = threading.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):  # either ends the server (a background job ignores SIGINT)
            signal.signal(sig, lambda *_: stop.set())
        ready = lambda url: print(f"viewer at {url} (Ctrl-C stops it)", flush=True)  # noqa: E731
        serve(scene, options, ready=ready, stop=stop.is_set)
        print("viewer stopped")
    return 0
