"""Property-based fuzz of the ``bt-assembly`` command line: whatever the argv, the CLI ends in a
clean usage error or a valid command, never an uncaught exception or a traceback.

Two families of properties, both drawn from the parser itself (introspected: every subcommand,
every action with its option strings, nargs, choices and type), so a command or an option added
later is fuzzed without touching this file:

(a) the parser alone: ``make_parser().parse_args(argv)`` gives a Namespace that honours the
    actions (a subcommand path, its ``func``, types, choices, required values), or SystemExit(2)
    with the usage and one ``PROG: error: ...`` line (SystemExit(0) for ``--help``/``--version``);
(b) ``main(argv)`` end to end, in a scratch folder that holds tree files (valid, mutated YAML,
    garbage bytes), mutated run logs, garbage weights, a folder, and names that do not exist or
    are too long. The cheap commands (CHEAP) run for real; for the others the function where
    real work starts (a run, a campaign, a dataset, training, rendering, a world) is replaced by
    a recorder that stops the command there (WORKERS), so only what the command checks before
    the work runs. Whatever would start a process is refused (PROCESS_GUARDS): a path into work
    that no recorder stops fails the example instead of running. A command this file does not
    classify is run only with argv that the parser rejects: such argv cannot start anything.

Argv are strings that a shell can pass: no NUL, but undecodable bytes as the surrogate escapes
``os.fsdecode`` gives. stdout is strict UTF-8 (a UTF-8 terminal or pipe outside the C locales),
stderr backslash-escapes, as Python sets them up. Every example runs under a time limit and an
address-space limit, and every run is derandomized, so CI sees the same inputs each time.

Bugs found and not yet fixed are listed in KNOWN_BUGS with a signature: an example that fails
only by a known bug is counted (KNOWN_HITS), not failed, and each bug has a strict ``xfail``
regression at the end with its minimal input. An XPASS there means fixed: drop the marker and
the KNOWN_BUGS entry. The generators do not steer around known bugs.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import json
import math
import os
import re
import resource
import shutil
import sys
import traceback
import types
from collections import Counter, defaultdict
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_loader_fuzz import (
    FAST,
    LIBRARY,
    PATHOLOGICAL,
    TEXT_SEEDS,
    TooSlow,
    mutate,
    mutate_text,
    mutated_data_text,
    mutated_text,
    time_limit,
)

from bt_assembly import cli, load_registry, load_tree
from bt_assembly.cli import args as cli_args
from bt_assembly.cli import scene_commands
from bt_assembly.resources import builtin_trees, resolve_tree
from bt_assembly.runner import Runner

REGISTRY = load_registry("builtin")
#: A hang guard per example (generous: the machine may be shared), not a performance assertion.
EXAMPLE_SECONDS = 10
#: Address space an example may add to the process's (RLIMIT_AS): past it, MemoryError.
MEMORY_HEADROOM = 2 * 1024**3

# -- the parser, introspected ----------------------------------------------------------------------

PARSER = cli.make_parser()


def subparsers_of(parser: argparse.ArgumentParser) -> argparse._SubParsersAction | None:
    return next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)


def command_tree(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()
                 ) -> dict[tuple[str, ...], argparse.ArgumentParser]:
    """Every leaf command, as its words (``("scene", "render")``) -> its parser."""
    sub = subparsers_of(parser)
    if sub is None:
        return {path: parser}
    found: dict[tuple[str, ...], argparse.ArgumentParser] = {}
    for name, child in sub.choices.items():
        found.update(command_tree(child, (*path, name)))
    return found


LEAVES = command_tree(PARSER)
COMMANDS = sorted(LEAVES)


def parsers_along(path: tuple[str, ...]) -> list[argparse.ArgumentParser]:
    """The root parser and the parser of each word of ``path``."""
    chain, parser = [PARSER], PARSER
    for word in path:
        parser = subparsers_of(parser).choices[word]
        chain.append(parser)
    return chain


def parsed_path(namespace: argparse.Namespace) -> tuple[str, ...]:
    """The command words a Namespace was parsed for (from the subparsers' dests)."""
    path: tuple[str, ...] = ()
    parser = PARSER
    while (sub := subparsers_of(parser)) is not None:
        word = getattr(namespace, sub.dest)
        path += (word,)
        parser = sub.choices[word]
    return path


def arguments(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """A parser's own actions, subcommands, help and version aside."""
    return [a for a in parser._actions if not isinstance(
        a, argparse._SubParsersAction | argparse._HelpAction | argparse._VersionAction)]


def _exiting(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    return [a for a in parser._actions
            if isinstance(a, argparse._HelpAction | argparse._VersionAction)]


def _all_actions() -> Iterator[argparse.Action]:
    for path in COMMANDS:
        for parser in parsers_along(path):
            yield from parser._actions


#: What a parsed value of an option of this type must satisfy (by the type function's name).
TYPE_INVARIANTS: dict[str, Callable[[Any], bool]] = {
    "non_negative_int": lambda v: type(v) is int and v >= 0,
    "positive_int": lambda v: type(v) is int and v >= 1,
    "positive_float": lambda v: type(v) is float and math.isfinite(v) and v > 0,
    "fraction": lambda v: type(v) is float and 0 < v < 1,
    "probability": lambda v: type(v) is float and 0 <= v <= 1,
    "port_number": lambda v: type(v) is int and 0 <= v <= 65535,
}

# -- strategies: words ----------------------------------------------------------------------------

#: Every word the parser gives meaning to, and names the commands look up.
WORDS = sorted({
    *(word for path in COMMANDS for word in path),
    *(s for a in _all_actions() for s in a.option_strings),
    *(str(c) for a in _all_actions() if a.choices and not isinstance(
        a, argparse._SubParsersAction) for c in a.choices),
    *REGISTRY.plugins, "builtin", "all", "builtin,nosuch", "core,observers", ",", " builtin ",
    *builtin_trees(), "builtin:demo", "builtin:nosuch", "builtin:",
    *(name for kind in ("scenes", "slip_detectors") for name in REGISTRY.names(kind)),
    "overview", "wrist", "127.0.0.1:6379", "auto",
    "*/push=failure,success", "*/push=running*2,failure", "*=success", "x=", "=y", "=", "a=b=c",
    "*/psh=failure", "*/push=nope",
})
SPECIAL = [
    "", " ", "-", "--", "---", "-=", "--=", "=x", "-h", "--help", "--version", "-hx", "@args",
    "%s", "%(prog)s", "%", "{}", "\t", "\n", "x\ny", "a\rb", "x\n", "\u2028", "\x85", "\ufeff",
    "é", "日本語", "🤖", "\u202e", "\x1b[31m", "\udcff", "\udc80abc", "a" * 300, "b" * 5000,
    "c" * 100_000, "-1", "--1", "-x", "--nosuch", "--nosuch=1", "-vvv", "--plugin",
]
ODD_NUMBERS = [
    "0", "-0", "+0", "00", "007", "+1", "1_000", "1__0", "_1", "0x10", "0o7", "0b1", "1e3",
    "1E-3", ".5", "5.", "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "infinity", "1e309",
    "-1e309", "1e-400", "0e0", "0.0", "-0.0", "1" * 4300, "1" * 4301, "9" * 400, "9" * 400 + ".0",
    "\u0663", "\uff11\uff12", "\u00b2", " 3 ", "\t3\n", "3\n", "\n-1", "", " ", "--1", "+-1",
    "1,000", "1.5", "-1", "-5", "2**63", str(2**63), str(-(2**63)), str(2**64 + 1), "1j", "0.1e1",
]
SMALL_NUMBERS = st.integers(1, 20).map(str)
NUMBERS = st.one_of(
    st.integers(0, 20).map(str), st.sampled_from(ODD_NUMBERS), st.integers().map(str),
    st.integers(-(10**40), 10**40).map(str), st.floats().map(repr),
)
#: Text a shell can pass: no NUL (argv cannot hold one), undecodable bytes as surrogates.
TEXT = st.text(st.characters(exclude_characters="\x00"), max_size=16)
RAW_BYTES = st.binary(max_size=12).filter(lambda b: b"\x00" not in b).map(os.fsdecode)
JUNK = st.one_of(
    st.sampled_from(SPECIAL), st.sampled_from(WORDS), TEXT, RAW_BYTES, NUMBERS,
    TEXT.map("--{}".format), TEXT.map("-{}".format),
    st.tuples(st.sampled_from(WORDS), TEXT).map("=".join),
    st.integers(200, 20_000).map(lambda n: "x" * n),
)


def sandboxed(word: str) -> bool:
    """A word that, read as a path, stays in the scratch folder (we run as whoever we are)."""
    return ".." not in word and re.search(r"(^|=)[/~]", word) is None


JUNK_SAFE = JUNK.filter(sandboxed)

# -- strategies: files ----------------------------------------------------------------------------

#: Names in the scratch folder -> what is written there when an argv mentions them.
FILES = {
    "tree.yaml": "tree", "other.yaml": "tree", "\udcff.yaml": "tree", "sub dir/tree.yaml": "tree",
    "run.jsonl": "log", "bad.jsonl": "bytes", "garbage.bin": "bytes", "weights.pt": "bytes",
    "empty.yaml": "empty", "adir": "dir",
}
NOT_FILES = [
    "missing.yaml", "missing", "missing/x.json", "adir/missing/x.png", "tree.yaml/x", "adir/",
    "a" * 300, "a" * 300 + ".yaml", "x" * 5000 + ".jsonl", "", ".", "./tree.yaml",
    "sub dir", "demo", "builtin:demo", "builtin:nosuch", "nosuchtree", "builtin:",
]
PATHS = st.one_of(st.sampled_from(sorted(FILES)), st.sampled_from(NOT_FILES), JUNK_SAFE)
SMALL_PATHOLOGICAL = sorted(name for name, (text, _) in PATHOLOGICAL.items()
                            if len(text) < 100_000)


def tree_bytes(data: st.DataObject) -> bytes:
    """A tree file: valid, mutated (as data or as text), pathological or garbage."""
    source = data.draw(st.sampled_from(["seed", "text", "data", "pathological", "bytes"]),
                       label="tree source")
    if source == "seed":
        text = data.draw(st.sampled_from(TEXT_SEEDS), label="tree seed")
    elif source == "text":
        text = mutated_text(data)
    elif source == "data":
        text = mutated_data_text(data)
    elif source == "pathological":
        text = PATHOLOGICAL[data.draw(st.sampled_from(SMALL_PATHOLOGICAL), label="which")][0]
    else:
        return data.draw(st.binary(max_size=2048), label="tree bytes")
    return text.encode("utf-8", "surrogatepass")


def _records_text(records: Any) -> str:
    if isinstance(records, list):
        return "".join(json.dumps(r) + "\n" for r in records)
    return json.dumps(records) + "\n"


PATHOLOGICAL_LOGS = {
    "header-only": '{"type": "header", "format": "bt-assembly-runlog/1"}\n',
    "huge-int": '{"type": "header", "format": "bt-assembly-runlog/1", "seed": ' + "1" * 5000
                + "}\n",
    "deep-array": "[" * 100_000 + "]" * 100_000 + "\n",
    "nan": "NaN\n",
    "bom": '\ufeff{"type": "header", "format": "bt-assembly-runlog/1"}\n',
    "crlf-and-separators": '{"type": "header",\r"format": "bt-assembly-runlog/1"}\u2028\x85\n',
    "one-long-line": '{"type": "header", "format": "' + "f" * 1_000_000 + '"}\n',
}


@dataclass
class LogSeeds:
    """Run logs to mutate: a real run of ``demo`` and the same with world telemetry (plottable)."""

    records: list[list[dict[str, Any]]]
    texts: list[str]


def log_bytes(data: st.DataObject, seeds: LogSeeds) -> bytes:
    """A run log: a real one, mutated as records or as text, pathological, or garbage."""
    source = data.draw(st.sampled_from(["seed", "data", "text", "pathological", "bytes"]),
                       label="log source")
    if source == "seed":
        text = data.draw(st.sampled_from(seeds.texts), label="log seed")
    elif source == "data":
        doc: Any = copy.deepcopy(data.draw(st.sampled_from(seeds.records), label="log seed"))
        if chance(data, 50):  # one record only: mutations then reach the ticks' fields
            index = data.draw(st.integers(0, len(doc) - 1), label="record")
            for _ in range(data.draw(st.integers(1, 3), label="mutations")):
                doc[index] = mutate(doc[index], data)
        else:
            for _ in range(data.draw(st.integers(1, 3), label="mutations")):
                doc = mutate(doc, data)
        text = _records_text(doc)
    elif source == "text":
        text = data.draw(st.sampled_from(seeds.texts), label="log seed")
        for _ in range(data.draw(st.integers(1, 4), label="edits")):
            text = mutate_text(text, data)
    elif source == "pathological":
        text = PATHOLOGICAL_LOGS[data.draw(st.sampled_from(sorted(PATHOLOGICAL_LOGS)))]
    else:
        return data.draw(st.binary(max_size=2048), label="log bytes")
    return text.encode("utf-8", "surrogatepass")


def populate(data: st.DataObject, folder: Path, argv: list[str], seeds: LogSeeds) -> None:
    """Empty the scratch folder, then write the files the argv mentions."""
    for child in folder.iterdir():
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()
    (folder / "lib.yaml").write_text(LIBRARY, encoding="utf-8")  # what mutated includes name
    for name, kind in FILES.items():
        if not any(name in word for word in argv):
            continue
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if kind == "dir":
            path.mkdir()
        elif kind == "tree":
            path.write_bytes(tree_bytes(data))
        elif kind == "log":
            path.write_bytes(log_bytes(data, seeds))
        elif kind == "bytes":
            path.write_bytes(data.draw(st.binary(max_size=2048), label=f"bytes of {name}"))
        else:
            path.write_bytes(b"")


# -- strategies: argv -----------------------------------------------------------------------------


def noise(files: bool) -> int:
    """How often (%) a word is junk: less end to end, where a valid command must get through."""
    return 10 if files else 20


def chance(data: st.DataObject, percent: int) -> bool:
    """True with about ``percent`` % probability; shrinks to False."""
    return data.draw(st.integers(0, 99)) >= 100 - percent


def value_for(data: st.DataObject, action: argparse.Action, files: bool,
              overrides: dict[str, st.SearchStrategy[str]]) -> str:
    """A value for ``action``: mostly a plausible one (a choice, a number, a word or a path)."""
    junk = JUNK_SAFE if files else JUNK
    if action.dest in overrides:
        valid = overrides[action.dest]
    elif action.choices is not None:
        valid = st.sampled_from(sorted(str(c) for c in action.choices))
    elif action.type not in (None, str):
        valid = st.one_of(SMALL_NUMBERS, NUMBERS) if files else NUMBERS
    else:
        valid = PATHS if files else st.sampled_from(WORDS)
    return data.draw(junk if chance(data, noise(files)) else valid, label=action.dest)


def spellings(action: argparse.Action) -> list[str]:
    """The option's strings, then some of its abbreviations (unique or ambiguous)."""
    spelled = list(action.option_strings)
    for option in action.option_strings:
        if option.startswith("--"):
            spelled.extend(option[:k] for k in range(3, len(option)))
    return spelled


def _count(nargs: Any, data: st.DataObject) -> int:
    if nargs is None:
        return 1
    if isinstance(nargs, int):
        return nargs
    low = {"?": 0, "*": 0, "+": 1}.get(nargs, 1)
    return data.draw(st.integers(low, low + 2), label="values")


def words_for(data: st.DataObject, action: argparse.Action, files: bool,
              overrides: dict[str, st.SearchStrategy[str]]) -> list[str]:
    """The words of one use of ``action`` (a positional's values, an option and its values)."""
    if not action.option_strings:
        return [value_for(data, action, files, overrides)
                for _ in range(_count(action.nargs, data))]
    option = data.draw(st.sampled_from(spellings(action)), label="option")
    if action.nargs == 0:
        if chance(data, 5):
            return [f"{option}={data.draw(JUNK_SAFE if files else JUNK)}"]
        return [option]
    forms = ["separate", "separate", "joined", "missing"] + ["separate"] * 2 * files
    form = data.draw(st.sampled_from(forms), label="form")
    if form == "missing":
        return [option]
    values = [value_for(data, action, files, overrides) for _ in range(_count(action.nargs, data))]
    if form == "joined" and values:
        return [f"{option}={values[0]}", *values[1:]]
    return [option, *values]


def uses(data: st.DataObject, action: argparse.Action) -> int:
    """How many times the argv uses ``action``: required ones nearly always, others sometimes."""
    if isinstance(action, argparse._HelpAction | argparse._VersionAction):
        return int(chance(data, 2))
    if action.required or (not action.option_strings and action.nargs not in ("?", "*")):
        return 0 if chance(data, 8) else 1
    if not chance(data, 35):
        return 0
    repeatable = isinstance(action, argparse._AppendAction)
    return data.draw(st.integers(1, 3 if repeatable else 2), label="uses")


def corrupt(data: st.DataObject, words: list[str], files: bool) -> list[str]:
    """Now and then, break the command words (a typo, a missing or an extra word)."""
    if not words or not chance(data, noise(files) // 2):
        return words
    words = list(words)
    index = data.draw(st.integers(0, len(words) - 1), label="word")
    kind = data.draw(st.sampled_from(["replace", "drop", "upper", "prefix", "repeat"]))
    if kind == "replace":
        words[index] = data.draw(JUNK_SAFE if files else JUNK)
    elif kind == "drop":
        del words[index]
    elif kind == "upper":
        words[index] = words[index].upper()
    elif kind == "prefix":
        words[index] = words[index][:max(1, len(words[index]) // 2)]
    else:
        words.insert(index, words[index])
    return words


def draw_argv(data: st.DataObject, path: tuple[str, ...], *, files: bool,
              overrides: dict[str, st.SearchStrategy[str]] | None = None) -> list[str]:
    """An argv for the command ``path``, drawn from its parsers' actions."""
    overrides = overrides or {}
    chain = parsers_along(path)
    argv: list[str] = []
    late: list[list[str]] = []  # root options after the command: the root does not see them
    for action in [*arguments(chain[0]), *_exiting(chain[0])]:
        for _ in range(uses(data, action)):
            chunk = words_for(data, action, files, overrides)
            if chance(data, 5):
                late.append(chunk)
            else:
                argv.extend(chunk)
    words = corrupt(data, list(path), files)
    for depth, word in enumerate(words):
        argv.append(word)
        if depth + 1 < len(chain) - 1:  # an intermediate parser's own options
            for action in arguments(chain[depth + 1]):
                if chance(data, 5):
                    argv.extend(words_for(data, action, files, overrides))
    chunks = list(late)
    for action in [*arguments(chain[-1]), *_exiting(chain[-1])]:
        for _ in range(uses(data, action)):
            chunks.append(words_for(data, action, files, overrides))
    if chance(data, noise(files)):
        for _ in range(data.draw(st.integers(1, 2), label="junk words")):
            chunks.append([data.draw(JUNK_SAFE if files else JUNK, label="junk")])
    for chunk in data.draw(st.permutations(chunks), label="order"):
        argv.extend(chunk)
    return argv


# -- outcomes -------------------------------------------------------------------------------------


class WorkStarted(BaseException):
    """Raised where a command would start real work (BaseException: no handler eats it)."""


class UnstoppedWork(BaseException):
    """Raised where a process would start that no recorder stopped (see PROCESS_GUARDS)."""


@dataclass
class Outcome:
    """How one argv ended: ``namespace`` (parser only), ``exit`` (SystemExit), ``return`` (main's
    exit status), ``work`` (it reached a worker, which did nothing) or ``exception``."""

    argv: list[str]
    kind: str
    code: Any = None
    namespace: argparse.Namespace | None = None
    stdout: str = ""
    stderr: str = ""
    error: BaseException | None = None
    path: tuple[str, ...] | None = None

    def describe(self) -> str:
        text = f"argv={self.argv!r}\nkind={self.kind} code={self.code!r}\nstderr={self.stderr!r}"
        if self.error is not None:
            text += "\n" + "".join(traceback.format_exception(self.error))
        return text


def _vm_size() -> int:
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 0


@contextlib.contextmanager
def bounded(seconds: float = EXAMPLE_SECONDS) -> Iterator[None]:
    """A time limit (TooSlow) and an address-space limit (MemoryError) for one example."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = _vm_size() + MEMORY_HEADROOM
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        with time_limit(seconds):
            yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@contextlib.contextmanager
def captured(outcome: Outcome) -> Iterator[None]:
    """stdout as a strict UTF-8 stream, stderr backslash-escaping, stdin at end of input."""
    out = io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors="strict", write_through=True)
    err = io.TextIOWrapper(io.BytesIO(), encoding="utf-8", errors="backslashreplace",
                           write_through=True)
    stdin, sys.stdin = sys.stdin, io.StringIO("")
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            yield
    finally:
        sys.stdin = stdin
        outcome.stdout = out.buffer.getvalue().decode("utf-8", "replace")
        outcome.stderr = err.buffer.getvalue().decode("utf-8", "replace")


def attempt(argv: list[str], call: Callable[[list[str]], Any], kind: str) -> Outcome:
    """Call ``call(argv)`` captured and bounded; how it ended (a hang fails the example)."""
    outcome = Outcome(list(argv), kind)
    try:
        with captured(outcome), bounded():
            try:
                result = call(argv)
                if kind == "namespace":
                    outcome.namespace, outcome.path = result, parsed_path(result)
                else:
                    outcome.code = result
            except SystemExit as stop:
                outcome.kind, outcome.code = "exit", stop.code
            except WorkStarted as work:
                outcome.kind, outcome.code = "work", str(work)
            except Exception as error:  # MemoryError included: the address space is bounded
                outcome.kind, outcome.error = "exception", error
    except (TooSlow, UnstoppedWork) as stopped:
        raise AssertionError(f"{stopped}: argv={argv!r}") from None
    return outcome


def parse(argv: list[str]) -> Outcome:
    """``parse_args`` of a parser built the way main() builds it."""
    return attempt(argv, lambda words: cli.make_parser().parse_args(words), "namespace")


def run_main(argv: list[str]) -> Outcome:
    """``main(argv)``: its exit status, SystemExit, a worker reached, or an exception.
    ``--traceback`` is dropped: it asks for the multi-line tracebacks this property forbids
    (tests/test_cli.py checks what it prints)."""
    return attempt(without_traceback(argv), cli.main, "return")


def without_traceback(argv: list[str]) -> list[str]:
    """``argv`` without the global ``--traceback`` (or an abbreviation, ``--t``): only before
    the command, where global options go; after it, ``--t`` is the command's own (``slip
    transfer --t`` abbreviates its ``--tree``)."""
    options = {s: a.nargs != 0 for a in cli.make_parser()._actions for s in a.option_strings
               if s.startswith("--")}
    kept: list[str] = []
    words = iter(argv)
    for word in words:
        if not word.startswith("-") or word == "--":  # the command: the rest is its own
            return [*kept, word, *words]
        name = word.split("=", 1)[0]
        named = [o for o in options if o.startswith(name)] if len(name) > 2 else []
        if named == ["--traceback"] and "=" not in word:  # "--traceback=1" is a usage error
            continue
        kept.append(word)
        if len(named) == 1 and options[named[0]] and "=" not in word:
            value = next(words, None)  # the option's value, even one like "run" or "-x"
            if value is not None:
                kept.append(value)
    return kept


# -- what a clean ending is -----------------------------------------------------------------------

ERROR_LINE = re.compile(r"bt-assembly[^\n:]*: error: ")


def check_usage_error(stderr: str) -> None:
    """argparse's ending: the usage, then exactly one ``PROG: error: MESSAGE`` line."""
    assert stderr.endswith("\n"), "usage error not ended by a newline"
    lines = stderr[:-1].split("\n")
    assert lines[0].startswith("usage: "), "usage error without the usage"
    assert ERROR_LINE.match(lines[-1]), f"last line is not the error: {lines[-1]!r}"
    assert all(line.startswith(" ") for line in lines[1:-1]), "more than one error line"
    assert "\r" not in lines[-1], "carriage return in the error line"


def check_error_lines(stderr: str) -> None:
    """main()'s ending: a line per problem (``WHO: WHAT``); from main's handler, just one."""
    assert stderr.strip(), "non-zero exit status without a message"
    assert stderr.endswith("\n")
    lines = stderr[:-1].split("\n")
    for line in lines:
        assert ": " in line and "\r" not in line, f"not a one-line message: {line!r}"
    if lines[0].startswith("bt-assembly: error: "):
        assert len(lines) == 1, "bt-assembly: error: spans several lines"


def check_namespace(namespace: argparse.Namespace, path: tuple[str, ...]) -> None:
    """A Namespace honours the actions of the parsers along its command."""
    assert path in LEAVES, path
    assert callable(namespace.func) and namespace.func is LEAVES[path].get_default("func")
    for parser in parsers_along(path):
        for action in arguments(parser):
            assert hasattr(namespace, action.dest), action.dest
            value = getattr(namespace, action.dest)
            if action.required:
                assert value is not None, action.dest
            if value is action.default or (value == action.default and not action.required):
                continue
            if isinstance(action, argparse._StoreTrueAction | argparse._StoreFalseAction):
                assert type(value) is bool, (action.dest, value)
                continue
            many = isinstance(action, argparse._AppendAction) or action.nargs in ("*", "+")
            values = value if many else [value]
            if action.nargs == "+":
                assert values, action.dest
            invariant = TYPE_INVARIANTS.get(getattr(action.type, "__name__", ""))
            for item in values:
                if action.choices is not None:
                    assert item in action.choices, (action.dest, item)
                if invariant is not None:
                    assert invariant(item), (action.dest, item)
                if action.type in (None, str):
                    assert isinstance(item, str), (action.dest, item)


def check_clean(outcome: Outcome) -> None:
    """The property: a usage error, a one-line error, a valid command, or a recorded start."""
    assert "Traceback (most recent call last)" not in outcome.stderr, "a traceback on stderr"
    if outcome.kind == "exception":
        raise AssertionError(f"uncaught {type(outcome.error).__name__}: {outcome.error}")
    if outcome.kind == "exit":
        if outcome.code == 0:  # --help, --version
            assert outcome.stdout.strip() and not outcome.stderr
        else:
            assert outcome.code == 2, f"SystemExit({outcome.code!r})"
            check_usage_error(outcome.stderr)
    elif outcome.kind == "namespace":
        check_namespace(outcome.namespace, outcome.path)
    elif outcome.kind == "return":
        assert type(outcome.code) is int and 0 <= outcome.code <= 255, repr(outcome.code)
        if outcome.code != 0:
            check_error_lines(outcome.stderr)
    else:
        assert outcome.kind == "work", outcome.kind


# -- known bugs: each has a strict-xfail regression below ------------------------------------------


def _frames(outcome: Outcome) -> list[tuple[str, str]]:
    """(file name, function) of the bt_assembly frames the exception went through, outermost
    first: what a signature below can match a bug by."""
    if outcome.error is None:
        return []
    return [(Path(f.filename).name, f.name) for f in traceback.extract_tb(
        outcome.error.__traceback__) if f"{os.sep}bt_assembly{os.sep}" in f.filename]


def _raised_in(outcome: Outcome, *places: tuple[str, str]) -> bool:
    """Whether the exception was raised in one of ``places`` (file name, function)."""
    frames = _frames(outcome)
    return bool(frames) and frames[-1] in places


#: name -> signature (does this failing outcome show the bug?), e.g. ``lambda o: isinstance(
#: o.error, KeyError) and _raised_in(o, ("cli.py", "cmd_replay"))``; regressions at the end.
#: None now: the eight bugs found so far are fixed, their regressions pass.
KNOWN_BUGS: dict[str, Callable[[Outcome], bool]] = {}
KNOWN_HITS: Counter[str] = Counter()


@contextlib.contextmanager
def known_bugs_tolerated(outcome: Outcome) -> Iterator[None]:
    """Count, instead of raising, an assertion failure that ``outcome`` shows a known bug for."""
    try:
        yield
    except AssertionError as failure:
        for name, signature in KNOWN_BUGS.items():
            if signature(outcome):
                KNOWN_HITS[name] += 1
                return
        raise AssertionError(f"{failure}\n{outcome.describe()}") from outcome.error


def check(outcome: Outcome) -> None:
    """check_clean, except that an outcome showing a known bug is counted instead."""
    with known_bugs_tolerated(outcome):
        check_clean(outcome)


# -- the scratch folder and the recorders ----------------------------------------------------------


class Coverage:
    """What each command got to: ``parsed``, ``rejected`` (an argv drawn for it was a usage
    error), ``ran`` (main() got past the parser into the command)."""

    def __init__(self) -> None:
        self.seen: dict[tuple[str, ...], set[str]] = defaultdict(set)
        self.kinds: Counter[str] = Counter()

    def missing(self, what: str, commands) -> list[tuple[str, ...]]:
        return [path for path in commands if what not in self.seen[path]]


def note(coverage: Coverage, outcome: Outcome, family: str, drawn_for: tuple[str, ...]) -> None:
    """Record how an argv drawn for the command ``drawn_for`` ended."""
    coverage.kinds[f"{family}:{outcome.kind}"] += 1
    if outcome.kind == "namespace":
        coverage.seen[outcome.path].add("parsed")
    elif outcome.kind == "exit" and outcome.code == 2:
        coverage.seen[drawn_for].add("rejected")
    elif outcome.path is not None and outcome.kind in ("return", "work", "exception"):
        coverage.seen[outcome.path].add("ran")


#: Commands that main() may run for real: quick, and writing at most their --out file.
CHEAP = {("validate",), ("nodes",), ("schema",), ("plugins",), ("replay",), ("scene", "list"),
         ("trees",), ("draw",)}
#: Where real work starts, per command: replaced by a recorder raising WorkStarted.
WORKERS: dict[tuple[str, ...], list[str]] = {
    ("run",): ["bt_assembly.runner.Runner.run"],
    ("eval",): ["bt_assembly.campaign.run_campaign",  # --faults: after the matrix was loaded
                "bt_assembly.fault_campaign.run_campaign"],
    ("plot",): ["matplotlib.pyplot.subplots"],  # after the log was read and checked
    ("view",): ["bt_assembly.viewer.server.ViewerServer.serve"],  # after the log was read
    ("scene", "render"): ["bt_assembly.cli.scene_commands._world"],
    ("scene", "record"): ["bt_assembly.sim.world.AssemblyWorld",
                          "bt_assembly.sim.scripted.run_scripted_assembly"],
    ("scene", "calibrate-grip"): ["bt_assembly.sim.calibration.calibrate_grip"],
    ("slip", "generate"): ["bt_assembly.slip_study.datasets.generate_rig_dataset",
                           "bt_assembly.slip_study.experimental.generate_experimental_dataset",
                           "bt_assembly.slip_study.task_data.generate_task_dataset",
                           "bt_assembly.slip_study.domains.domain_set.generate_domain_set"],
    ("slip", "train"): ["bt_assembly.slip_study.training.train_detector"],
    ("slip", "envelope"): ["bt_assembly.slip_study.zoo.load_domain"],
    ("slip", "report"): ["bt_assembly.slip_study.report.build_report"],
    ("slip", "transfer"): ["bt_assembly.slip_study.transfer_report.build_transfer_report"],
    ("slip", "train-zoo"): ["bt_assembly.slip_study.zoo_training.train_zoo_detector"],
    ("vision", "generate"): ["bt_assembly.vision.dataset.generate"],
    ("vision", "train"): ["bt_assembly.vision.training.train"],
    ("vision", "eval"): ["bt_assembly.vision.evaluate.evaluate"],
    ("vision", "draw"): ["bt_assembly.vision.dataset.draw_labels"],
}
CLASSIFIED = CHEAP | set(WORKERS)
WORK_CALLS: Counter[str] = Counter()
#: What starts processes: reaching one means a path into real work that WORKERS misses (an
#: option added to a command, say), and fails the example instead of running it.
PROCESS_GUARDS = ["subprocess.Popen.__init__", "multiprocessing.process.BaseProcess.start",
                  "concurrent.futures.ProcessPoolExecutor.__init__"]
#: Modules too heavy to import for a recorder (torch): stubbed when not imported yet.
STUB_IF_ABSENT = {"bt_assembly.slip_study.report"}


def recorder(target: str) -> Callable[..., Any]:
    def record(*args: Any, **kwargs: Any) -> Any:
        WORK_CALLS[target] += 1
        raise WorkStarted(target)

    return record


def guard(target: str) -> Callable[..., Any]:
    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise UnstoppedWork(f"{target} was called: real work that no entry of WORKERS stops")

    return refuse


def _world(args: argparse.Namespace, name: str) -> Any:
    # the lookup: an unknown scene is a usage error
    cli_args.chosen_registry(args).get("scenes", name)
    WORK_CALLS["bt_assembly.cli.scene_commands._world"] += 1
    raise WorkStarted("bt_assembly.cli.scene_commands._world")  # building the world is the work


@dataclass
class Env:
    """The scratch folder (the working directory while this module runs) and the log seeds."""

    folder: Path
    seeds: LogSeeds


class _Collect:
    def __init__(self) -> None:
        self.records: list[dict[str, Any]] = []

    def on_start(self, header: dict[str, Any]) -> None:
        self.records.append(header)

    on_tick = on_end = on_start


def make_log_seeds() -> LogSeeds:
    """A real run log of ``demo`` (no scene: no physics), and a copy with world telemetry, a
    slip and a regrip, as a run of the assembly scene logs them (what ``plot`` draws)."""
    collect = _Collect()
    Runner(load_tree(resolve_tree("demo"), REGISTRY), REGISTRY, seed=1,
           observers=[collect]).run(500)
    demo = json.loads(json.dumps(collect.records))
    plottable = copy.deepcopy(demo)
    ticks = [r for r in plottable if r["type"] == "tick"]
    for i, record in enumerate(ticks):
        record["world"] = {"time_s": record["time_s"], "load_cell_n": 2.0 + i % 3,
                           "tcp_m": [0.3, 0.01 * i, 0.2], "gripper_opening_m": 0.02,
                           "heavy_displacement_m": 0.001 * i}
    marks = {2: {"slip_guard_active": True, "grasp_settled": True}, 4: {"slip_flag": True,
             "slip_probability": 0.9}, 7: {"grasp_settled": False, "slip_flag": False}, 9: {
             "grasp_settled": True}}
    for index, changes in marks.items():
        ticks[index % len(ticks)].setdefault("blackboard", {}).update(changes)
    declared = ticks[5 % len(ticks)]
    declared["events"].append({"kind": "slip", "time_s": declared["time_s"], "node": "guard",
                               "message": "slip declared"})
    records = [demo, plottable]
    return LogSeeds(records, [_records_text(r) for r in records])


@pytest.fixture(scope="module")
def env(tmp_path_factory) -> Iterator[Env]:
    """The scratch folder as the working directory, every worker replaced by a recorder, and
    whatever starts a process by a guard."""
    seeds = make_log_seeds()
    folder = tmp_path_factory.mktemp("cli_fuzz")
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(folder)
        for targets in WORKERS.values():
            for target in targets:
                module = target.rsplit(".", 1)[0]
                if module in STUB_IF_ABSENT and module not in sys.modules:
                    stub = types.ModuleType(module)
                    setattr(stub, target.rsplit(".", 1)[1], recorder(target))
                    patch.setitem(sys.modules, module, stub)
                elif target == "bt_assembly.cli.scene_commands._world":
                    patch.setattr(scene_commands, "_world", _world)
                else:
                    patch.setattr(target, recorder(target))
        for target in PROCESS_GUARDS:
            patch.setattr(target, guard(target))
        yield Env(folder, seeds)


def run_command(argv: list[str]) -> Outcome:
    """main(argv), unless the argv parses to a command that is not classified (it could start
    work: only the parser's outcome is kept). A rejected argv must end main the same way."""
    parsed = parse(argv)
    if parsed.kind != "namespace":
        outcome = run_main(argv)
        if parsed.kind == "exit":
            assert (outcome.kind, outcome.code, outcome.stderr) == (
                "exit", parsed.code, parsed.stderr), outcome.describe()
        return outcome
    if parsed.path not in CLASSIFIED:
        return parsed
    outcome = run_main(argv)
    outcome.path = parsed.path
    return outcome


# -- one example of each family --------------------------------------------------------------------


def parser_example(data: st.DataObject, coverage: Coverage,
                   commands: list[tuple[str, ...]] = COMMANDS) -> None:
    path = data.draw(st.sampled_from(commands), label="command")
    outcome = parse(draw_argv(data, path, files=False))
    note(coverage, outcome, "parser", path)
    check(outcome)


TYPED = sorted(((path, a.dest) for path in COMMANDS for parser in parsers_along(path)
                for a in arguments(parser) if a.option_strings and a.type not in (None, str)),
               key=repr)


def minimal_argv(path: tuple[str, ...]) -> list[str]:
    """Words that satisfy the command's required arguments."""
    argv = list(path)
    for action in arguments(LEAVES[path]):
        if action.required or (not action.option_strings and action.nargs not in ("?", "*")):
            value = sorted(map(str, action.choices))[0] if action.choices else "x"
            argv.extend([action.option_strings[0], value] if action.option_strings else [value])
    return argv


def typed_example(data: st.DataObject, coverage: Coverage) -> None:
    """A typed option's text: parsed iff its type function accepts it, to what it returns."""
    path, dest = data.draw(st.sampled_from(TYPED), label="option")
    action = next(a for p in parsers_along(path) for a in arguments(p) if a.dest == dest)
    text = data.draw(st.one_of(NUMBERS, JUNK), label="text")
    option = action.option_strings[-1]
    joined = text.startswith("-") or chance(data, 50)  # "--seed -x": -x is read as an option
    words = [f"{option}={text}"] if joined else [option, text]
    root = parsers_along(path)[0]
    argv = [*words, *minimal_argv(path)] if any(a is action for a in root._actions) else [
        *minimal_argv(path), *words]
    outcome = parse(argv)
    note(coverage, outcome, "typed", path)
    with known_bugs_tolerated(outcome):
        check_clean(outcome)
        try:
            expected = action.type(text)
        except (argparse.ArgumentTypeError, TypeError, ValueError):
            assert outcome.kind == "exit", f"parsed, but {action.type.__name__} rejects it"
            assert f"argument {'/'.join(action.option_strings)}: " in outcome.stderr
            return
        assert outcome.kind == "namespace", "rejected, but the type function accepts it"
        value = getattr(outcome.namespace, dest)
        assert value == expected or (value != value and expected != expected), (value, expected)


def main_example(data: st.DataObject, env: Env, coverage: Coverage,
                 commands: list[tuple[str, ...]] = COMMANDS,
                 overrides: dict[str, st.SearchStrategy[str]] | None = None) -> None:
    path = data.draw(st.sampled_from(commands), label="command")
    argv = draw_argv(data, path, files=True, overrides=overrides)
    populate(data, env.folder, argv, env.seeds)
    outcome = run_command(argv)
    note(coverage, outcome, "main", path)
    check(outcome)


def _takes(metavars: set[str]) -> list[tuple[str, ...]]:
    """Commands whose positional argument is one of ``metavars``."""
    return [path for path in COMMANDS if any(
        not a.option_strings and a.metavar in metavars for a in arguments(LEAVES[path]))]


TREE_COMMANDS = _takes({"TREE", "FILE"})
LOG_COMMANDS = _takes({"LOG"})
TREE_FILES = st.sampled_from(["tree.yaml", "other.yaml", "\udcff.yaml", "sub dir/tree.yaml"])
POSITIONAL_TREES = {a.dest: st.one_of(TREE_FILES, PATHS) for path in TREE_COMMANDS
                    for a in arguments(LEAVES[path]) if not a.option_strings}
POSITIONAL_LOGS = {a.dest: st.sampled_from(["run.jsonl"]) for path in LOG_COMMANDS
                   for a in arguments(LEAVES[path]) if not a.option_strings}


def tree_example(data: st.DataObject, env: Env, coverage: Coverage) -> None:
    main_example(data, env, coverage, TREE_COMMANDS, POSITIONAL_TREES)


def log_example(data: st.DataObject, env: Env, coverage: Coverage) -> None:
    main_example(data, env, coverage, LOG_COMMANDS, POSITIONAL_LOGS)


# -- sanity of the set-up --------------------------------------------------------------------------


def test_introspection_finds_every_command():
    assert len(COMMANDS) >= 10 and ("scene", "render") in LEAVES and ("vision", "eval") in LEAVES
    assert TREE_COMMANDS and LOG_COMMANDS and TYPED
    for path in COMMANDS:
        assert callable(LEAVES[path].get_default("func")), path


def test_every_command_is_cheap_or_has_its_workers_replaced():
    # a command not listed in CHEAP or WORKERS is fuzzed end to end only with argv its parser
    # rejects (it could start real work): a new command fails here until it is classified
    assert sorted(set(COMMANDS) - CLASSIFIED) == []
    assert CHEAP.isdisjoint(WORKERS) and set(COMMANDS) >= CLASSIFIED


def test_seeds_run_cleanly(env):
    # the unmutated inputs reach their command's work (or succeed): the fuzz starts from valid
    folder = env.folder
    (folder / "lib.yaml").write_text(LIBRARY, encoding="utf-8")
    for number, text in enumerate(env.seeds.texts):
        (folder / f"seed{number}.jsonl").write_text(text, encoding="utf-8")
    assert run_main(["replay", "seed0.jsonl"]).code == 0
    assert run_main(["plot", "seed0.jsonl", "--out", "x.png"]).code == 2  # no telemetry
    plotted = run_main(["plot", "seed1.jsonl", "--out", "x.png"])
    assert (plotted.kind, plotted.code) == ("work", "matplotlib.pyplot.subplots"), \
        plotted.describe()
    assert run_main(["run", "demo"]).kind == "work"
    assert run_main(["eval", "demo", "--episodes", "2"]).kind == "work"
    for number, text in enumerate(TEXT_SEEDS):
        (folder / f"tree{number}.yaml").write_text(text, encoding="utf-8")
        assert run_main(["validate", f"tree{number}.yaml"]).code == 0
    assert WORK_CALLS["matplotlib.pyplot.subplots"] >= 1


def test_a_process_start_fails_the_example(env):
    # the net under WORKERS: work that no recorder stops is refused and reported, not run
    import subprocess

    with pytest.raises(AssertionError, match="no entry of WORKERS stops: argv=\\['x'\\]"):
        attempt(["x"], lambda argv: subprocess.Popen(["true"]), "return")


# -- (a) the parser --------------------------------------------------------------------------------


COMMAND_IDS = [" ".join(path) for path in COMMANDS]


@pytest.mark.parametrize("path", COMMANDS, ids=COMMAND_IDS)
def test_parser_ends_in_a_namespace_or_a_usage_error(path):
    coverage = Coverage()

    @settings(FAST, max_examples=12)
    @given(data=st.data())
    def prop(data):
        parser_example(data, coverage, [path])

    prop()
    # the command was parsed at least once, and some argv for it rejected
    assert sorted(coverage.seen[path]) == ["parsed", "rejected"]


def test_typed_options_parse_to_what_their_type_gives():
    coverage = Coverage()

    @settings(FAST, max_examples=100)
    @given(data=st.data())
    def prop(data):
        typed_example(data, coverage)

    prop()


# -- (b) main() end to end ------------------------------------------------------------------------


@pytest.mark.parametrize("path", COMMANDS, ids=COMMAND_IDS)
def test_main_ends_cleanly(path, env):
    coverage = Coverage()

    @settings(FAST, max_examples=10)
    @given(data=st.data())
    def prop(data):
        main_example(data, env, coverage, [path])

    prop()
    if path in CLASSIFIED:  # it got past its parser into main() at least once
        assert "ran" in coverage.seen[path]


@pytest.mark.parametrize("family, examples", [("trees", 80), ("logs", 60)])
def test_file_commands_end_cleanly(env, family, examples):
    """Tree-file commands (validate, run, eval) and run-log commands (replay, plot) on
    generated files."""
    example, commands = {"trees": (tree_example, TREE_COMMANDS),
                         "logs": (log_example, LOG_COMMANDS)}[family]
    coverage = Coverage()

    @settings(FAST, max_examples=examples)
    @given(data=st.data())
    def prop(data):
        example(data, env, coverage)

    prop()
    assert coverage.missing("ran", commands) == [], dict(coverage.seen)


# -- the long run ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_ten_thousand_cli_inputs(env):
    coverage = Coverage()
    families = {"parser": lambda d: parser_example(d, coverage),
                "typed": lambda d: typed_example(d, coverage),
                "main": lambda d: main_example(d, env, coverage),
                "trees": lambda d: tree_example(d, env, coverage),
                "logs": lambda d: log_example(d, env, coverage)}
    drawn: Counter[str] = Counter()

    @settings(FAST, max_examples=10_000)
    @given(data=st.data())
    def prop(data):
        family = data.draw(st.sampled_from(sorted(families)), label="family")
        drawn[family] += 1
        families[family](data)

    prop()
    print(f"\nexamples by family: {dict(drawn)} ({sum(drawn.values())} in all)")
    print(f"outcomes: {dict(coverage.kinds)}")
    print(f"workers reached: {dict(WORK_CALLS)}")
    print(f"known bugs hit: {dict(KNOWN_HITS)}")
    assert sum(drawn.values()) >= 10_000
    assert coverage.missing("parsed", COMMANDS) == []
    assert coverage.missing("rejected", COMMANDS) == []
    # the mixed draw reaches most commands' work by chance; one it missed (slip train, whose
    # argv is runnable in about 7 % of draws, after the commands moved into cli/) gets a
    # focused run of its own, which must reach it: every command's path into work is fuzzed
    for path in coverage.missing("ran", sorted(CLASSIFIED)):
        focused(env, coverage, path)
    assert coverage.missing("ran", sorted(CLASSIFIED)) == []


def focused(env: Env, coverage: Coverage, path: tuple[str, ...], examples: int = 300) -> None:
    """Up to ``examples`` end-to-end draws for the command ``path`` alone."""

    @settings(FAST, max_examples=examples)
    @given(data=st.data())
    def prop(data):
        main_example(data, env, coverage, [path])

    prop()
    print(f"focused on {' '.join(path)}: ran {'ran' in coverage.seen[path]}")


# -- regressions -----------------------------------------------------------------------------------
# Bugs this fuzz found, with their minimal inputs, fixed: each case must end cleanly. A bug found
# and not fixed yet gets a strict xfail here and a signature in KNOWN_BUGS, until it is fixed.

RUNLOG_HEADER = '{"type": "header", "format": "bt-assembly-runlog/1"}'


def write_log(folder: Path, lines: list[str], name: str = "case.jsonl") -> str:
    (folder / name).write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    return name


def check_error(outcome: Outcome, *expected: str) -> None:
    """A clean ending with a non-zero exit status, its message holding each of ``expected``."""
    check_clean(outcome)
    assert outcome.kind in ("exit", "return") and outcome.code not in (0, None), \
        outcome.describe()
    for text in expected:
        assert text in outcome.stderr, (text, outcome.stderr)


# CPython < 3.11.8 (gh-109475) parsed an option's explicit value "--" to [] (or [[]] for
# append), never converted; the parser now refuses it on every version
@pytest.mark.parametrize(("argv", "option"), [
    (["--plugins=--", "nodes"], "--plugins"),  # was AttributeError: 'list' ... no 'strip'
    (["run", "demo", "--seed=--"], "--seed"),  # was Namespace(seed=[]), then a TypeError
    (["run", "demo", "--substitute=--"], "--substitute"),  # was Namespace(substitute=[[]])
    (["run", "demo", "--se=--"], "--seed"),  # an abbreviation: named in full
])
def test_double_dash_as_an_option_value_is_a_usage_error(argv, option, env):
    message = f"argument {option}: expected a value, got '--'"
    check_error(parse(argv), message)
    check_error(run_main(argv), message)


# argv words were echoed raw into error messages (argparse's "unrecognized arguments" and type
# errors, UsageError texts, diagnostics' file names): a line break split the one-line error
@pytest.mark.parametrize("argv", [
    ["nodes", "x\ny"],
    ["plugins", "\rZ"],
    ["vision", "train", "--data", "d", "--out", "o", "--hours", "\n-1"],
    ["--plugins", "a\nb", "nodes"],
    ["replay", "a\nb.jsonl"],
    ["validate", "a\nb.yaml"],
], ids=["argparse-extras", "argparse-cr", "type-error", "usage-error", "run-log", "diagnostic"])
def test_line_breaks_in_argv_keep_errors_on_one_line(argv, env):
    broken = next(word for word in argv if "\n" in word or "\r" in word)
    check_error(run_main(argv), broken.replace("\n", "\\n").replace("\r", "\\r"))


# resources.resolve_tree: Path.exists() raised OSError(ENAMETOOLONG) for a name longer than the
# file system allows
@pytest.mark.parametrize("name", ["a" * 256, "a" * 256 + ".yaml"], ids=["name", "file"])
@pytest.mark.parametrize("command", ["validate", "run", "eval"])
def test_a_too_long_tree_name_is_a_usage_error(command, name, env):
    check_error(run_main([command, name]), name)


# cli.cmd_schema: an unwritable --out escaped as OSError
@pytest.mark.parametrize("out", ["missing/schema.json", ".", "a" * 256],
                         ids=["missing-folder", "a-folder", "too-long"])
def test_an_unwritable_schema_out_is_a_usage_error(out, env):
    check_error(run_main(["schema", "--out", out]), f"bt-assembly: error: {out}: cannot write: ")


def test_an_unwritable_run_log_fails_before_the_run(env):
    # JsonlLog opened the file in on_start, inside the run: the runner detached the observer and
    # the run went on without its log
    (env.folder / "adir").mkdir(exist_ok=True)
    before = WORK_CALLS["bt_assembly.runner.Runner.run"]
    check_error(run_main(["run", "demo", "--log", "adir"]), "adir: cannot write run log: ")
    assert WORK_CALLS["bt_assembly.runner.Runner.run"] == before


# runlog.read_log caught only JSONDecodeError: non-UTF-8 bytes (UnicodeDecodeError), an integer
# of over 4300 digits (ValueError) and deep nesting (RecursionError) escaped
@pytest.mark.parametrize(("command", "content", "line"), [
    ("replay", b"\xff\n", 1),
    ("plot", RUNLOG_HEADER.encode() + b"\n\n" + b"\xff\n", 3),
    ("replay", RUNLOG_HEADER[:-1].encode() + b', "seed": ' + b"1" * 5000 + b"}\n", 1),
    ("replay", b"[" * 100_000 + b"\n", 1),
    ("plot", b"[" * 100_000 + b"\n", 1),
    ("replay", b"\n" + b'{"type": "tick"}\n', 2),  # the header check skipped a blank line 1
], ids=["not-utf8", "not-utf8-line-3", "huge-int", "deep", "plot-deep", "no-header"])
def test_an_undecodable_run_log_is_a_usage_error(command, content, line, env):
    (env.folder / "case.jsonl").write_bytes(content)
    argv = [command, "case.jsonl", *(["--out", "x.png"] if command == "plot" else [])]
    check_error(run_main(argv), f"bt-assembly: error: case.jsonl:{line}: ")


# cli.cmd_replay and ConsolePrinter indexed the records without checking them: KeyError,
# TypeError, ValueError
@pytest.mark.parametrize(("lines", "at"), [
    ([RUNLOG_HEADER], 1),
    (["HEADER", '{"type": "tick"}'], 2),
    (["HEADER", '{"type": "tick", "tick": 0, "time_s": 0, "status": "RUNNING", '
                '"changed": ["x"]}'], 2),
    (["HEADER", '{"type": ["tick"]}'], 2),
    (["HEADER", '{"type": "end", "outcome": "SUCCESS", "ticks": 1, "time_s": "x"}'], 2),
    (["HEADER", '{"type": "end", "outcome": ["SUCCESS"], "ticks": 1, "time_s": 0}'], 2),
], ids=["no-skeleton", "tick-without-fields", "changed-is-a-list", "type-unhashable",
        "time-is-text", "outcome-unhashable"])
def test_replay_of_malformed_records_is_a_usage_error(lines, at, env):
    header = json.dumps(env.seeds.records[0][0])  # a real header: the first record is fine
    log = write_log(env.folder, [header if line == "HEADER" else line for line in lines])
    check_error(run_main(["replay", log]), f"{log}:{at}: malformed run-log record (")


def _deepen(header: dict[str, Any]) -> None:
    header["skeleton"][-1]["depth"] = 10**9


def _text_period(header: dict[str, Any]) -> None:
    header["tree"]["tick_period_s"] = "x" * 100_000


@pytest.mark.parametrize("change", [_deepen, _text_period], ids=["depth", "tick-period-text"])
def test_replay_refuses_a_header_that_takes_memory_without_bound(change, env):
    # the printer indents a node by its depth (4 GB of spaces here) and repeats a tick period
    # that is text 1000 times (100 MB here): refused before printing
    header = copy.deepcopy(env.seeds.records[0][0])
    change(header)
    log = write_log(env.folder, [json.dumps(header)])
    check_error(run_main(["replay", log]), f"{log}:1: malformed run-log record (ValueError: ")


# runplot.read_series indexed the tick records' world and blackboard without checking them:
# KeyError, TypeError, OverflowError, AttributeError (only ValueError became a usage error)
@pytest.mark.parametrize("tick", [
    {"world": {"x": 1}},
    {"world": {"time_s": 0, "tcp_m": 1}},
    {"world": {"time_s": 10**400, "tcp_m": [0, 0, 0]}},
    {"world": {"time_s": "NaN", "tcp_m": [0, 0, 0]}},
    {"world": {"time_s": 0, "tcp_m": [0, 0, 0]}, "blackboard": []},
    {"world": {"time_s": 0, "tcp_m": [0, 0, 0]}, "events": [1]},
], ids=["no-time", "tcp-not-a-list", "huge-time", "nan-time", "blackboard-list",
        "event-not-a-dict"])
def test_plot_of_malformed_records_is_a_usage_error(tick, env):
    log = write_log(env.folder, [RUNLOG_HEADER, json.dumps({"type": "tick", **tick})])
    check_error(run_main(["plot", log, "--out", "x.png"]), f"{log}:2: malformed run-log record (")


# paths from argv were printed to stdout; with undecodable bytes in them (surrogate escapes) a
# strict UTF-8 stdout (a UTF-8 locale other than C.UTF-8) raised UnicodeEncodeError, after the
# work was done: main() makes such a stream backslash-escape them, as stderr does
@pytest.mark.parametrize(("argv", "printed"), [
    (["schema", "--out", "\udcff.json"], "wrote \\udcff.json"),
    (["validate", "\udcfe.yaml"], "\\udcfe.yaml: ok"),
], ids=["schema-out", "validate-ok-line"])
def test_undecodable_bytes_in_a_path_are_printed(argv, printed, env):
    (env.folder / "\udcfe.yaml").write_text("version: 1\nroot: success\n", encoding="utf-8")
    outcome = run_main(argv)
    check_clean(outcome)
    assert outcome.code == 0 and printed in outcome.stdout, outcome.describe()


# -- validation gaps ------------------------------------------------------------------------------


def test_every_typed_option_has_an_invariant():
    # a float option typed plain float takes nan, inf and negative values: each typed option has
    # a type function that says what it accepts, with its invariant in TYPE_INVARIANTS
    untyped = sorted({(path, dest, getattr(action.type, "__name__", repr(action.type)))
                      for path, dest in TYPED for action in arguments(LEAVES[path])
                      if action.dest == dest and action.type.__name__ not in TYPE_INVARIANTS})
    assert untyped == []


@pytest.mark.parametrize(("argv", "option", "values"), [
    (["scene", "record", "--out", "x.gif"], "--speed", ["nan", "inf", "-inf", "1e309", "0", "-4"]),
    (["eval", "demo"], "--push-target-m", ["nan", "inf", "0", "-0.04"]),
    (["vision", "generate", "--out", "d"], "--val-fraction", ["nan", "0", "1", "-0.1", "1.5"]),
    (["vision", "eval"], "--confidence", ["nan", "inf", "-0.1", "1.01"]),
    (["vision", "train", "--data", "d", "--out", "o"], "--hours", ["nan", "inf", "0", "-1"]),
])
def test_float_options_take_finite_values_in_range_only(argv, option, values, env):
    for value in values:
        check_error(parse([*argv, f"{option}={value}"]), f"argument {option}: expected a ",
                    repr(value))


@pytest.mark.parametrize(("argv", "option", "value", "parsed"), [
    (["scene", "record", "--out", "x.gif"], "--speed", "0.5", 0.5),
    (["eval", "demo"], "--push-target-m", "1e-3", 0.001),
    (["vision", "generate", "--out", "d"], "--val-fraction", "0.25", 0.25),
    (["vision", "eval"], "--confidence", "0", 0.0),
    (["vision", "eval"], "--confidence", "1", 1.0),
    (["vision", "train", "--data", "d", "--out", "o"], "--hours", " 2 ", 2.0),
])
def test_float_options_take_values_in_range(argv, option, value, parsed):
    namespace = cli.make_parser().parse_args([*argv, option, value])
    assert getattr(namespace, option.lstrip("-").replace("-", "_")) == parsed
