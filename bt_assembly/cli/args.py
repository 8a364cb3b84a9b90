"""What every ``bt-assembly`` command shares: the parser class, the argument types, the
registry of the chosen plugins, and the output helpers.

Each argument type rejects what its option cannot mean with argparse's one-line error, and the
output helpers turn a failure to write the user's file into a
:class:`~bt_assembly.errors.UsageError` naming it, so a command's errors read the same whichever
group it belongs to.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any, NoReturn

from ..errors import BtAssemblyError, TreeError, one_line
from ..plugins import Registry, load_registry
from ..records import writing


def chosen_registry(args: argparse.Namespace) -> Registry:
    """The registry of the plugins ``--plugins`` chose (default: every installed one)."""
    return load_registry(args.plugins, source="--plugins")


def print_error(error: BtAssemblyError, who: str) -> None:
    """Print ``error`` to stderr, a line per problem: a tree's diagnostics (each names its file,
    line and column), else ``WHO: MESSAGE``."""
    if isinstance(error, TreeError):
        for diagnostic in error.diagnostics:
            print(diagnostic, file=sys.stderr)
    else:
        print(one_line(f"{who}: {error}"), file=sys.stderr)


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to the user's output file ``path`` (UsageError when it cannot)."""
    with writing(path):
        Path(path).write_text(text, encoding="utf-8")


def display_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--verbose", action="store_true",
                        help="draw the tree on every tick, not only when a status changed")
    parser.add_argument("--quiet", action="store_true", help="print events and the outcome only")
    parser.add_argument("--ascii", action="store_true", help="ascii symbols instead of unicode")


# -- argument types: each rejects what its options cannot mean, with argparse's one-line error --


def non_negative_int(text: str) -> int:
    """An integer >= 0 (seeds, counts, ``--workers``' 0 = every core)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value


def port_number(text: str) -> int:
    """A TCP port, 0-65535 (0: a free one, chosen when the server binds)."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 0-65535 (0: a free one), got {text!r}")
    return port


def positive_int(text: str) -> int:
    """An integer >= 1 (sizes, episodes, epochs)."""
    value = non_negative_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError("expected a positive integer, got 0")
    return value


def _finite_float(text: str) -> float:
    """A finite number: argparse's ``float`` would also take nan, inf and 1e309."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (a speed-up, a distance, a time budget)."""
    value = _finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def fraction(text: str) -> float:
    """A share strictly between 0 and 1 (``--val-fraction``: both parts must keep images)."""
    value = _finite_float(text)
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"expected a number between 0 and 1 (exclusive), "
                                         f"got {text!r}")
    return value


def probability(text: str) -> float:
    """A number from 0 to 1 (``--confidence``)."""
    value = _finite_float(text)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"expected a number from 0 to 1, got {text!r}")
    return value


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser with its error kept on one line, and ``--`` refused as an option's value.

    Subparsers are of the same class (``add_subparsers`` makes them of its parser's class), the
    ``vision`` ones included.
    """

    def error(self, message: str) -> NoReturn:
        # argparse quotes argv words as given ("unrecognized arguments: ...", types' messages)
        super().error(one_line(message))

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> Any:
        # CPython < 3.11.8 (gh-109475) drops the explicit value "--" of "--seed=--" and keeps an
        # unconverted [] ("--plugins=--" then crashed); refused on every version alike
        if action.option_strings and "--" in arg_strings:
            raise argparse.ArgumentError(action, "expected a value, got '--'")
        return super()._get_values(action, arg_strings)
