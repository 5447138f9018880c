"""What every subcommand shares: the parser class, checked argument types, exit codes, progress.

A subcommand module of :mod:`ompl_tamp.commands` defines ``register(subparsers)``, which calls
:func:`add_command` and sets ``func`` to its ``run(args) -> int``.  ``run`` checks every input and
every output path first (:mod:`ompl_tamp.output`), raising an
:class:`~robots.errors.OmplTampError` subclass for a user mistake (``main`` prints it as one
line and exits with :data:`EXIT_BAD_INPUT`), then does the work, writes its files through
:mod:`ompl_tamp.output` and returns :data:`EXIT_OK` or :data:`EXIT_INCOMPLETE`.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable
from typing import Any, NoReturn

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INCOMPLETE",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "CommandParser",
    "add_command",
    "finite_float",
    "fraction",
    "nonneg_float",
    "nonneg_int",
    "positive_float",
    "positive_int",
    "progress_bar",
    "progress_enabled",
]

EXIT_OK = 0
"""The command did everything it was asked (every pair connected, every segment planned, ...)."""
EXIT_INCOMPLETE = 1
"""The command ran and wrote its results, but the plan is incomplete (documented per command)."""
EXIT_BAD_INPUT = 2
"""A user mistake (flag, file, world, scenario): one line on stderr, nothing was done."""
EXIT_INTERRUPTED = 130
"""Interrupted by Ctrl-C."""

# argparse reads "-1.38e-01" as an option (its matcher knows only "-1" and "-1.5"): accept every
# number Python's float() writes, as numpy writes them to CSV
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class CommandParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` that reads negative numbers in any float notation as values and
    reports a usage error in one line (``prog: error: ...``), exit code 2."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def add_command(subparsers: Any, name: str, **kwargs: Any) -> argparse.ArgumentParser:
    """Add subcommand ``name`` with the options every command has (``--quiet``)."""
    parser: argparse.ArgumentParser = subparsers.add_parser(name, **kwargs)
    parser.add_argument(
        "-q",
        "--quiet",
        dest="command_quiet",
        action="store_true",
        help="only errors: no progress bars, no log output",
    )
    return parser


def _number(kind: Callable[[str], Any], test: Callable[[Any], bool], expected: str) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"expected {expected}, got '{text}'") from None
        if not test(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got '{text}'")
        return value

    parse.__name__ = expected  # argparse names the type in its own messages
    return parse


finite_float = _number(float, math.isfinite, "a finite number")
positive_float = _number(float, lambda v: math.isfinite(v) and v > 0, "a number > 0")
nonneg_float = _number(float, lambda v: math.isfinite(v) and v >= 0, "a number >= 0")
fraction = _number(float, lambda v: math.isfinite(v) and 0 < v <= 1, "a number in (0, 1]")
positive_int = _number(int, lambda v: v >= 1, "an integer >= 1")
nonneg_int = _number(int, lambda v: v >= 0, "an integer >= 0")


def is_quiet(args: argparse.Namespace) -> bool:
    """``--quiet`` given before or after the subcommand."""
    return bool(getattr(args, "quiet", False) or getattr(args, "command_quiet", False))


def progress_enabled(args: argparse.Namespace) -> bool:
    """Progress bars go to stderr, and only when it is a terminal and ``--quiet`` is not given."""
    stream = sys.stderr
    return not is_quiet(args) and bool(getattr(stream, "isatty", lambda: False)())


def progress_bar(
    args: argparse.Namespace, total: int | float | None, desc: str, unit: str = "it", seconds: bool = False
) -> Any:
    """A tqdm bar on stderr (disabled per :func:`progress_enabled`); ``seconds``: the bar counts
    seconds of a time budget (no rate shown)."""
    from tqdm import tqdm

    bar_format = "{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s{postfix}" if seconds else None
    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        file=sys.stderr,
        disable=not progress_enabled(args),
        leave=False,
        bar_format=bar_format,
    )


__all__ += ["is_quiet"]
