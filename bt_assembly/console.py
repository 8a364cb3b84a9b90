"""Print a run tick by tick: the tree with statuses, events and the outcome.

:class:`ConsolePrinter` is a tick observer fed by the runner during ``bt-assembly run`` and by
the log reader during ``bt-assembly replay``; both print from the same records, so a replay
shows exactly what the run showed.
"""

from __future__ import annotations

import sys
from typing import IO, Any

from .display import render


class ConsolePrinter:
    """Draws the tree after each tick in which a status changed (every tick when ``verbose``).

    Args:
        stream: where to print (default stdout).
        verbose: draw the tree on every tick, not only when something changed.
        unicode: py_trees' unicode symbols (else ascii).
        color: ANSI colors for the status symbols.
        quiet: print only events and the outcome, not the tree.
    """

    def __init__(self, stream: IO[str] | None = None, *, verbose: bool = False,
                 unicode: bool = True, color: bool = False, quiet: bool = False):
        self.stream = stream or sys.stdout
        self.verbose = verbose
        self.unicode = unicode
        self.color = color
        self.quiet = quiet
        self.skeleton: list[dict[str, Any]] = []
        self.statuses: dict[str, str] = {}
        self.feedback: dict[str, str] = {}

    def print(self, text: str = "") -> None:
        print(text, file=self.stream, flush=True)

    def on_start(self, header: dict[str, Any]) -> None:
        self.skeleton = header["skeleton"]
        self.statuses = {node["path"]: "INVALID" for node in self.skeleton}
        self.feedback = {}
        tree = header["tree"]
        self.print(f"tree '{tree['name']}' from {tree['file']} (seed {header['seed']}, "
                   f"{tree['tick_period_s'] * 1000:g} ms per tick)")
        for substitution in header.get("substitutions", []):
            writes = substitution.get("writes")
            self.print(f"  substituted {substitution['pattern']} -> {substitution['script']}"
                       + (f", writes {', '.join(writes)}" if writes else ""))

    def on_tick(self, record: dict[str, Any]) -> None:
        self.statuses.update(record["changed"])
        for path, message in record.get("feedback", {}).items():
            self.feedback[path] = message
        if not self.quiet and (record["changed"] or self.verbose):
            self.print(f"--- tick {record['tick']}  t={record['time_s']:.2f} s  "
                       f"root {record['status']}")
            self.print(render(self.skeleton, self.statuses, self.feedback,
                              unicode=self.unicode, color=self.color))
        for event in record.get("events", []):
            self.print(f"[{event['kind']}] t={event['time_s']:.2f} s {event['node']}: "
                       f"{event['message']}")

    def on_end(self, summary: dict[str, Any]) -> None:
        faults = f", {summary['faults']} fault(s)" if summary.get("faults") else ""
        self.print(f"outcome: {summary['outcome']} after {summary['ticks']} ticks "
                   f"({summary['time_s']:.2f} s simulated{faults})")
