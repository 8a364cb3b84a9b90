"""The project's error types.

Every problem caused by user input (a tree file, a plugin, a command-line argument) is raised
as a :class:`BtAssemblyError` subclass. The command line prints these as one line each and exits
non-zero without a traceback; anything else escaping is a bug in bt-assembly.
"""

from __future__ import annotations

import difflib
import os
import sys
import traceback
from collections.abc import Iterable
from dataclasses import dataclass

#: Set to 1 (or ``bt-assembly --traceback``) to see the full traceback of every contained
#: fault: a behaviour's exception, a plugin that fails to start or to register, a user error.
DEBUG_ENV = "BT_ASSEMBLY_DEBUG"


def debugging() -> bool:
    """Whether :data:`DEBUG_ENV` asks for tracebacks."""
    return os.environ.get(DEBUG_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def print_traceback(error: BaseException, where: str) -> None:
    """When :func:`debugging`, the full traceback of ``error`` on stderr, headed by
    ``where`` (what contained it); else nothing."""
    if debugging():
        print(f"--- {where}: traceback ({DEBUG_ENV}) ---", file=sys.stderr)
        traceback.print_exception(error, file=sys.stderr)


class BtAssemblyError(Exception):
    """Base class of every error caused by user input."""

    exit_code = 2


@dataclass(frozen=True, order=True)
class Diagnostic:
    """One problem found in a tree file, at a 1-based line and column."""

    file: str
    line: int
    column: int
    message: str

    def __str__(self) -> str:
        # one line per problem, whatever the file's name and the names in the file contain
        return one_line(f"{self.file}:{self.line}:{self.column}: {self.message}")


class TreeError(BtAssemblyError):
    """A tree file is invalid. Carries every problem found, not just the first.

    Args:
        diagnostics: the problems, each with its file, line and column.
    """

    def __init__(self, diagnostics: Iterable[Diagnostic]):
        self.diagnostics = sorted(set(diagnostics))
        super().__init__("\n".join(str(d) for d in self.diagnostics))


class PluginError(BtAssemblyError):
    """A plugin failed to load or registered something invalid."""


class UsageError(BtAssemblyError):
    """A command-line argument or an API call's argument is invalid."""


def one_line(text: str) -> str:
    """``text`` with its line breaks escaped (``\\n``, ``\\r``), so an error message stays on one
    line whatever the user's input it quotes contains (a file name, an argument, a tree's names).
    """
    return text.replace("\r", "\\r").replace("\n", "\\n")


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """Return a `` (did you mean 'x'?)`` hint, or an empty string when nothing is close."""
    matches = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return f" (did you mean '{matches[0]}'?)" if matches else ""


def available(candidates: Iterable[str]) -> str:
    """Return ``available: a, b, c`` (or ``none are available``) for an error message."""
    names = sorted(candidates)
    return f"available: {', '.join(names)}" if names else "none are available"
