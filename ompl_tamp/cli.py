"""The ``ompl-tamp`` command: adaptive task and motion planning on OMPL.

Subcommands are modules of ``ompl_tamp.commands``; each defines ``register(subparsers)``.
"""

from __future__ import annotations

import argparse
import faulthandler
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from ompl_tamp import __version__
from ompl_tamp.errors import OmplTampError

logger = logging.getLogger("ompl_tamp")

COMMAND_MODULES = ("demo", "world", "multigoal", "ik", "rtsp", "tour")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ompl-tamp",
        description="OMPL-based planners for adaptive task and motion planning (Multi-T-RRT*, "
        "dynamic roadmaps, Cluster-RTSP).",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    version = subparsers.add_parser("version", help="print the version and the versions of the stack")
    version.set_defaults(func=_run_version)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"ompl_tamp.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"ompl_tamp.commands.{name}":
                continue  # a subcommand not installed in this build
            raise
        module.register(subparsers)
    return parser


def _run_version(args: argparse.Namespace) -> int:
    from importlib import metadata

    versions = [f"ompl-tamp {__version__}"]
    for dist in ("ompl", "coal", "pin", "numpy", "toppra", "ruckig"):
        try:
            versions.append(f"{dist} {metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{dist} (not installed)")
    print("\n".join(versions))
    return 0


def _configure_logging(verbose: int, quiet: bool) -> None:
    level = (
        logging.ERROR
        if quiet
        else (logging.DEBUG if verbose >= 2 else logging.INFO if verbose == 1 else logging.WARNING)
    )
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    from ompl_ext.logs import set_ompl_log_level

    set_ompl_log_level("debug" if verbose >= 2 else "info" if verbose == 1 else "error" if quiet else "warn")


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    _configure_logging(args.verbose, args.quiet)
    try:
        code = int(args.func(args))
    except OmplTampError as exc:
        print(f"ompl-tamp {args.command}: error: {exc}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        code = 130
    return code


def console_entry() -> None:
    """Entry point of the installed command."""
    # a crash inside a compiled library (OMPL, pinocchio, Ruckig) still prints the Python stack
    faulthandler.enable()
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # The OMPL 2.0.1 nanobind module reports (harmless) reference leaks at interpreter exit;
    # leaving through os._exit after flushing keeps the command's output clean.
    os._exit(code)


if __name__ == "__main__":
    console_entry()
