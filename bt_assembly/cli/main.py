"""The ``bt-assembly`` entry point: the parser assembled from the command groups, and
:func:`main`, which runs the chosen command and turns a user error into its exit code.

Every user error (invalid tree file, unknown plugin, bad argument) prints one line per problem
to stderr and exits non-zero without a traceback. Exit codes: 0 success, 1 the tree failed,
2 invalid input, 3 the tick limit was reached.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from .._version import __version__
from ..errors import DEBUG_ENV, BtAssemblyError, print_traceback
from . import (
    campaign_commands,
    log_commands,
    scene_commands,
    slip_commands,
    tree_commands,
    vision_commands,
)
from .args import ArgumentParser, print_error


def make_parser() -> argparse.ArgumentParser:
    """The whole command line: the global options, then each group's commands, in the order
    ``--help`` lists them."""
    parser = ArgumentParser(
        prog="bt-assembly",
        description="Behavior trees for autonomous robot assembly with slip-aware grasping.",
    )
    parser.add_argument("--version", action="version", version=f"bt-assembly {__version__}")
    parser.add_argument("--traceback", action="store_true",
                        help=f"print the full traceback of every contained fault (a "
                        f"behaviour's exception, a plugin that fails, a user error); the same "
                        f"as {DEBUG_ENV}=1, which campaign workers inherit")
    parser.add_argument("--plugins", metavar="NAMES", default=None,
                        help="comma-separated plugins to load ('builtin' = bt-assembly's own); "
                        "default: $BT_ASSEMBLY_PLUGINS, else all installed")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    tree_commands.add_parsers(sub)
    scene_commands.add_parsers(sub)
    slip_commands.add_parsers(sub)
    vision_commands.add_parsers(sub)
    campaign_commands.add_parsers(sub)
    log_commands.add_parsers(sub)
    return parser


def _print_anything() -> None:
    """Let stdout and stderr print any text. A strict encoder (stdout in most UTF-8 locales)
    raises UnicodeEncodeError on the surrogate escapes that undecodable bytes in a file name
    become, or on a lone surrogate from a log's JSON, after the work is done; they are written
    backslash-escaped instead, as Python's stderr writes them."""
    for stream in (sys.stdout, sys.stderr):
        if getattr(stream, "errors", None) == "strict" and hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bt-assembly`` command."""
    _print_anything()
    parser = make_parser()
    args = parser.parse_args(argv)
    previous = os.environ.get(DEBUG_ENV)
    if args.traceback:
        os.environ[DEBUG_ENV] = "1"  # in the environment: campaign workers inherit it
    try:
        return args.func(args)
    except BtAssemblyError as error:
        print_traceback(error, "bt-assembly")
        print_error(error, "bt-assembly: error")
        return error.exit_code
    except KeyboardInterrupt:
        print("bt-assembly: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (``bt-assembly nodes | head``): stop quietly, as cat does; stdout
        # goes to /dev/null so that the interpreter's final flush does not raise again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, the shell's status for a process a closed pipe stopped
    finally:
        if args.traceback:  # an in-process call (a test, a notebook) leaves it as it found it
            if previous is None:
                os.environ.pop(DEBUG_ENV, None)
            else:
                os.environ[DEBUG_ENV] = previous

