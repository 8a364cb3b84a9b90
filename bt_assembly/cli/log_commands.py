"""``bt-assembly plot|replay``: the commands that read a run log written by ``run --log``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..console import ConsolePrinter
from ..errors import UsageError
from ..runlog import replay_log
from ..runner import EXIT_CODES
from .args import display_options


def cmd_plot(args: argparse.Namespace) -> int:
    from ..runplot import plot_run

    try:
        print(f"wrote {plot_run(args.log, args.out)}")
    except ValueError as error:
        raise UsageError(str(error)) from None
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    """Print a run log again, bounded (:func:`~bt_assembly.runlog.replay_log`); exit with the
    run's exit code, or 2 for a log that is empty, a header alone or without its end record."""
    def printer(stream: Any) -> ConsolePrinter:
        return ConsolePrinter(stream, verbose=args.verbose, quiet=args.quiet,
                              unicode=not args.ascii, color=sys.stdout.isatty())

    return replay_log(args.log, printer, sys.stdout, EXIT_CODES)


def add_parsers(sub) -> None:
    """Add ``plot`` and ``replay`` to ``sub``, the main command's subparsers."""
    p = sub.add_parser("plot", help="draw the paper's Fig. 9 from a run log")
    p.add_argument("log", metavar="LOG", help="a run log written by 'run --log'")
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("replay", help="print a run again from its JSONL log")
    p.add_argument("log", metavar="LOG", help="a run log written by 'run --log'")
    display_options(p)
    p.set_defaults(func=cmd_replay)
