"""``bt-assembly plot|replay``: the commands that read a run log written by ``run --log``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..console import ConsolePrinter
from ..errors import UsageError
from ..runlog import replay_log
from ..runner import EXIT_CODES
from .args import display_options, port_number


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


def cmd_view(args: argparse.Namespace) -> int:
    """``view LOG``: serve the run's page on this machine until Ctrl-C."""
    from ..viewer.server import ViewerServer

    try:
        server = ViewerServer(args.log, port=args.port)
    except OSError as error:
        raise UsageError(f"view: cannot serve on 127.0.0.1:{args.port}: {error.strerror}") \
            from None
    run = server.run  # None for a campaign's folder
    if run is not None and run["problem"] is not None:
        print(f"{run['problem']} (the page shows the {len(run['ticks'])} ticks before it)",
              file=sys.stderr)
    elif run is not None and run["end"] is None:
        print(f"{args.log}: no end record: the run was cut off (the page shows what it "
              f"holds)", file=sys.stderr)
    print(f"bt-assembly viewer: {server.url} (Ctrl-C to stop)", flush=True)
    if args.open:
        import webbrowser

        webbrowser.open(server.url)
    server.serve()
    return 0


def add_parsers(sub) -> None:
    """Add ``plot``, ``view`` and ``replay`` to ``sub``, the main command's subparsers."""
    p = sub.add_parser("plot", help="draw the paper's Fig. 9 from a run log")
    p.add_argument("log", metavar="LOG", help="a run log written by 'run --log'")
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("view", help="look at a run log in a local web page (tree, timeline, "
                       "blackboard, force)")
    p.add_argument("log", metavar="LOG", help="a run log written by 'run --log'")
    p.add_argument("--port", type=port_number, default=0, metavar="N",
                   help="the port on 127.0.0.1 (default: a free one)")
    p.add_argument("--open", action="store_true", help="open the page in a browser")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("replay", help="print a run again from its JSONL log")
    p.add_argument("log", metavar="LOG", help="a run log written by 'run --log'")
    display_options(p)
    p.set_defaults(func=cmd_replay)
