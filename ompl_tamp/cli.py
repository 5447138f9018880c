"""The ``ompl-tamp`` command: adaptive task and motion planning on OMPL.

Subcommands are modules of ``ompl_tamp.commands`` listed in :data:`COMMAND_MODULES` (the one
registration point); each defines ``register(subparsers)`` (see :mod:`ompl_tamp.arguments` for
the contract: check inputs and outputs first, raise an ``OmplTampError`` for a user mistake,
return an exit code).

Exit codes of every command: 0 done, 1 ran but incomplete (documented per command), 2 a user
mistake (one line on stderr, nothing done), 130 interrupted.
"""

from __future__ import annotations

import argparse
import faulthandler
import importlib
import io
import logging
import os
import sys
from collections.abc import Sequence
from typing import Any

from ompl_tamp import __version__
from ompl_tamp.arguments import EXIT_BAD_INPUT, EXIT_INTERRUPTED, CommandParser, add_command, is_quiet
from ompl_tamp.errors import OmplTampError

logger = logging.getLogger("ompl_tamp")

COMMAND_MODULES = ("demo", "world", "multigoal", "ik", "rtsp", "view", "drm", "tour")
"""Modules of ``ompl_tamp.commands``, in ``--help`` order: add a new subcommand here."""


def build_parser() -> argparse.ArgumentParser:
    parser = CommandParser(
        prog="ompl-tamp",
        description="OMPL-based planners for adaptive task and motion planning (Multi-T-RRT*, "
        "dynamic roadmaps, Cluster-RTSP).",
    )
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    version = add_command(subparsers, "version", help="print the version and the versions of the stack")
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


class _PipeSafeStdout(io.TextIOBase):
    """stdout that goes quiet when its reader has gone (``ompl-tamp ... | head -1``).

    The command keeps running and still writes its result files; what it prints after the
    reader closed the pipe is dropped, and nothing is reported at exit.
    """

    def __init__(self, stream: Any) -> None:
        super().__init__()
        self._stream = stream
        self._broken = False

    def _silence(self) -> None:
        self._broken = True
        # the file descriptor too, so that the interpreter's final flush finds no closed pipe
        try:
            fd = self._stream.fileno()
        except (AttributeError, OSError, ValueError):
            return
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, fd)
        os.close(devnull)

    def write(self, text: str) -> int:
        if not self._broken:
            try:
                self._stream.write(text)
            except BrokenPipeError:
                self._silence()
        return len(text)

    def flush(self) -> None:
        if not self._broken:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._silence()

    def isatty(self) -> bool:
        return bool(getattr(self._stream, "isatty", lambda: False)())

    def writable(self) -> bool:
        return True

    @property
    def encoding(self) -> str:  # type: ignore[override]
        return str(getattr(self._stream, "encoding", "utf-8"))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command with ``argv`` (default ``sys.argv[1:]``); returns the exit code (never raises
    ``SystemExit``, so it can be called in-process)."""
    original = sys.stdout
    sys.stdout = _PipeSafeStdout(original)
    try:
        return _main(argv)
    finally:
        sys.stdout.flush()
        sys.stdout = original


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a usage error already printed in one line
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    _configure_logging(args.verbose, is_quiet(args))
    try:
        code = int(args.func(args))
    except OmplTampError as exc:
        print(f"ompl-tamp {args.command}: error: {exc}", file=sys.stderr)
        code = EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        code = EXIT_INTERRUPTED
    return code


def console_entry() -> None:
    """Entry point of the installed command."""
    # a crash inside a compiled library (OMPL, pinocchio, Ruckig) still prints the Python stack
    faulthandler.enable()
    sys.exit(main())


if __name__ == "__main__":
    console_entry()
