"""Run logs: one JSON object per line, the tree definition first, so runs can be replayed.

Format ``bt-assembly-runlog/1``:

- line 1, ``{"type": "header", ...}``: format, bt-assembly version, tree file, seed,
  substitutions, the expanded tree definition (``tree``) and its drawing skeleton
  (``skeleton``: path, name, depth, shape of every node).
- one ``{"type": "tick", ...}`` per tick: ``tick`` (0-based), ``time_s`` (simulated time at the
  start of the tick), ``status`` (the root's), ``changed`` (path -> status of every node whose
  status changed), ``feedback`` (path -> feedback message, where it changed), ``blackboard``
  (key -> value of every key that changed), ``events`` (logs, faults, slip declarations...),
  and, for scenes that report it, ``world``: the scene's telemetry after the tick's physics
  (the assembly scene: ``time_s``, ``load_cell_n``, ``tcp_m``, ``gripper_opening_m``,
  ``heavy_displacement_m``).
- last line, ``{"type": "end", ...}``: ``outcome`` (SUCCESS, FAILURE or TICK_LIMIT), ``ticks``,
  ``time_s``, ``faults``.

Values that JSON cannot hold are written as text; large arrays as a shape/dtype summary.

A run log is untrusted input to ``replay`` and ``plot``: it is read only from a regular file of
at most :data:`~bt_assembly.files.MAX_RUN_LOG_BYTES`, a line of at most
:data:`~bt_assembly.files.MAX_RUN_LOG_LINE_BYTES` at a time, and :func:`replay_log` bounds what
it prints (:data:`MAX_REPLAY_RECORD_CHARS` per record, :data:`MAX_REPLAY_CHARS` per run, a
drawing of at most :data:`MAX_REPLAY_DRAWN_NODES` nodes with names and feedback clipped to
:data:`MAX_REPLAY_TEXT_CHARS`), saying what it left out. A log without its header, ticks or
end record is refused after what it holds was printed.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import re
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np

from .errors import UsageError
from .files import MAX_RUN_LOG_BYTES, MAX_RUN_LOG_LINE_BYTES, FileRefused, open_regular
from .vocabulary.params import Param

FORMAT = "bt-assembly-runlog/1"
#: Camera frames recorded with a run (``run --log L --frames S``) lie in the folder ``L.frames``
#: beside the log, one PNG per camera and recorded tick: :func:`frame_name`.
FRAMES_SUFFIX = ".frames"
#: The cameras ``run --frames`` records.
FRAME_CAMERAS = ("overview", "wrist")
FRAME_PATTERN = re.compile(r"^tick_(\d{6,9})_(overview|wrist)\.png$")


def frames_folder(log: str | Path) -> Path:
    """The folder of the camera frames recorded with the run log ``log``."""
    log = Path(log)
    return log.with_name(log.name + FRAMES_SUFFIX)


def frame_name(tick: int, camera: str) -> str:
    """The file name of ``camera``'s frame after tick ``tick`` (matches :data:`FRAME_PATTERN`)."""
    return f"tick_{tick:06d}_{camera}.png"
_ARRAY_LIMIT = 64

#: The most nodes ``replay`` draws of a tree per tick (the loader's largest tree has 20,000;
#: the built-in assembly tree has 18): the rest are left out, and the header says so.
MAX_REPLAY_DRAWN_NODES = 1_000
#: Node names and feedback messages are drawn clipped to this many characters, since every
#: drawing repeats them.
MAX_REPLAY_TEXT_CHARS = 200
#: The most characters one record (a tick's drawing and events) prints in ``replay``; the rest
#: is counted in a "... (N more lines ... not shown)" line.
MAX_REPLAY_RECORD_CHARS = 200_000
#: The most characters one ``replay`` prints in all (a real 10,000-tick run of the assembly
#: tree prints well under a tenth of it); past it the ticks are only counted, and the end
#: record's outcome is still printed.
MAX_REPLAY_CHARS = 50_000_000
#: The deepest and largest tree a run log's skeleton may describe: what the loader accepts
#: (:data:`bt_assembly.tree.loader.MAX_TREE_DEPTH`, ``MAX_TREE_NODES``; equal, checked in the
#: tests, but not imported: the loader imports the plugins, which import this module).
MAX_SKELETON_DEPTH = 150
MAX_SKELETON_NODES = 20_000


def json_safe(value: Any) -> Any:
    """``value`` converted to something :func:`json.dumps` accepts."""
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        if value.size <= _ARRAY_LIMIT:
            return value.tolist()
        return {"ndarray": list(value.shape), "dtype": str(value.dtype)}
    if isinstance(value, enum.Enum):
        return value.name
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: json_safe(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [json_safe(v) for v in value]
    return repr(value)


class JsonlLog:
    """A tick observer that writes the run log to a file (the built-in ``jsonl`` observer).

    Args:
        path: the file to write; its folder is created.
    """

    PARAMS = (Param("path", "str", "The JSONL file to write.", blackboard=False),)

    def __init__(self, path: str):
        self.path = Path(path)
        self.file: IO[str] | None = None

    def write(self, record: dict[str, Any]) -> None:
        assert self.file is not None
        self.file.write(json.dumps(record, separators=(",", ":")) + "\n")

    def open(self) -> None:
        """Create the file (and its folder), unless open already: ``run --log`` calls this
        before the run, so that a path it cannot write fails at once, not after the run.

        Raises:
            UsageError: naming the path, when it cannot be written.
        """
        if self.file is not None:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.file = self.path.open("w", encoding="utf-8")
        except OSError as error:
            raise UsageError(f"{self.path}: cannot write run log: "
                             f"{error.strerror or error}") from None

    def on_start(self, header: dict[str, Any]) -> None:
        self.open()
        self.write(header)

    def on_tick(self, record: dict[str, Any]) -> None:
        self.write(record)

    def on_end(self, summary: dict[str, Any]) -> None:
        if self.file is not None:
            self.write(summary)
            self.file.close()
            self.file = None


#: What a reader of a malformed record raises where it takes the record for well formed (a field
#: missing, or of the wrong type or out of range): :func:`malformed_record` words it for the user.
MALFORMED = (LookupError, TypeError, ValueError, AttributeError, ArithmeticError)


def malformed_record(path: str | Path, number: int, error: BaseException) -> str:
    """The one-line message for line ``number`` of the run log ``path``, a record its reader
    could not use (``error``: one of :data:`MALFORMED`)."""
    return f"{path}:{number}: malformed run-log record ({type(error).__name__}: {error})"


def read_log(path: str | Path) -> Iterator[dict[str, Any]]:
    """The records of a run log, header first (see :func:`numbered_records`)."""
    for _, record in numbered_records(path):
        yield record


def numbered_records(path: str | Path) -> Iterator[tuple[int, dict[str, Any]]]:
    """The records of a run log with their line numbers, header first.

    The log is read from a regular file only (a device, FIFO or folder is refused without
    blocking) of at most :data:`MAX_RUN_LOG_BYTES`, a line of at most
    :data:`MAX_RUN_LOG_LINE_BYTES` at a time: no line is read whole before its length is known.

    Raises:
        UsageError: naming the file and line, when the file is missing, not a regular file,
            too large, or not a bt-assembly run log (a line too long, not UTF-8, not JSON
            lines, no header first).
    """
    path = Path(path)
    handle = open_regular(path, MAX_RUN_LOG_BYTES, "run log")
    first = True
    total = 0
    with handle:
        for number, raw in enumerate(_lines(handle, path), start=1):
            total += len(raw)
            if total > MAX_RUN_LOG_BYTES:  # it grew while read
                raise FileRefused(path, f"larger than {MAX_RUN_LOG_BYTES} bytes", "run log")
            if len(raw) > MAX_RUN_LOG_LINE_BYTES and not raw.endswith(b"\n"):
                raise UsageError(f"{path}:{number}: line longer than {MAX_RUN_LOG_LINE_BYTES} "
                                 "bytes")
            record = _record(raw, f"{path}:{number}")
            if record is None:
                continue
            if first and (record.get("type") != "header" or record.get("format") != FORMAT):
                raise UsageError(f"{path}:{number}: not a {FORMAT} log (no header line)")
            first = False
            yield number, record


def _lines(handle: IO[bytes], path: Path) -> Iterator[bytes]:
    """The lines of ``handle``, each read with at most one byte more than the longest allowed
    (a longer one is cut there, and refused by the caller)."""
    while True:
        try:
            raw = handle.readline(MAX_RUN_LOG_LINE_BYTES + 1)
        except OSError as error:
            raise FileRefused(path, f"cannot read: {error.strerror or error}", "run log") from None
        if not raw:
            return
        yield raw


def _record(raw: bytes, where: str) -> dict[str, Any] | None:
    """The record on one line of a run log (``where``: its file and line), None if blank."""
    try:
        line = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise UsageError(f"{where}: not UTF-8 text (byte {error.start + 1} of the line)") from None
    if not line.strip():
        return None
    try:
        record = json.loads(line)
    except RecursionError:
        raise UsageError(f"{where}: not a JSON line: nested too deeply") from None
    except ValueError as error:  # JSONDecodeError, or an integer too long to convert
        reason = error.msg if isinstance(error, json.JSONDecodeError) else str(error)
        raise UsageError(f"{where}: not a JSON line: {reason}") from None
    if not isinstance(record, dict) or "type" not in record:
        raise UsageError(f"{where}: not a run-log record")
    return record


# -- replay ------------------------------------------------------------------------------------


class BoundedOutput:
    """A text stream that passes at most ``record_chars`` characters per record and
    ``total_chars`` in all to ``stream``, and counts what it leaves out.

    :meth:`end_record` closes a record: it writes one ``... (N more lines, C more characters of
    this record not shown)`` line where the record was cut. A record begun with
    ``always=True`` (the header, the end) gets its own ``record_chars`` even once the total is
    spent, so the outcome is always printed.
    """

    def __init__(self, stream: IO[str], record_chars: int = MAX_REPLAY_RECORD_CHARS,
                 total_chars: int = MAX_REPLAY_CHARS):
        self.stream = stream
        self.record_chars = record_chars
        self.total_left = total_chars
        self.record_left = record_chars
        self.always = False
        self.hidden_chars = 0
        self.hidden_lines = 0
        self.ends_line = True

    @property
    def full(self) -> bool:
        """Whether the total is spent: later records (but an ``always`` one) print nothing."""
        return self.total_left <= 0

    def begin_record(self, *, always: bool = False) -> None:
        self.record_left = self.record_chars
        self.always = always
        self.hidden_chars = self.hidden_lines = 0

    def write(self, text: str) -> int:
        room = self.record_left if self.always else min(self.record_left, self.total_left)
        shown = text[:max(room, 0)]
        if shown:
            self.stream.write(shown)
            self.ends_line = shown.endswith("\n")
            self.record_left -= len(shown)
            self.total_left -= len(shown)
        if len(shown) < len(text):
            hidden = text[len(shown):]
            self.hidden_chars += len(hidden)
            self.hidden_lines += hidden.count("\n")
        return len(text)

    def flush(self) -> None:
        self.stream.flush()

    def note(self, text: str) -> None:
        """Write one line of the replay's own (outside every bound), on a line of its own."""
        self.stream.write(("" if self.ends_line else "\n") + text + "\n")
        self.ends_line = True
        self.stream.flush()

    def end_record(self) -> None:
        if self.hidden_chars:
            self.note(f"... ({self.hidden_lines} more lines, {self.hidden_chars} more "
                      f"characters of this record not shown)")
        self.begin_record()


def _clip(text: Any) -> Any:
    """``text`` cut to :data:`MAX_REPLAY_TEXT_CHARS` characters, marked with ``...``; anything
    but text as it is (the printer then finds it malformed)."""
    if isinstance(text, str) and len(text) > MAX_REPLAY_TEXT_CHARS:
        return text[:MAX_REPLAY_TEXT_CHARS - 3] + "..."
    return text


def displayable_header(header: dict[str, Any]) -> dict[str, Any]:
    """``header`` with its skeleton checked and made cheap to draw on every tick: at most
    :data:`MAX_REPLAY_DRAWN_NODES` nodes, names clipped.

    Raises:
        ValueError: a skeleton no tree file could produce (more than
            :data:`MAX_SKELETON_NODES` nodes, a depth that is no whole number from 0 to
            :data:`MAX_SKELETON_DEPTH`: the printer indents each node by its depth), or a
            tick period that is not a number (the printer repeats it).
        LookupError, TypeError: a field missing or of another type.
    """
    skeleton = header["skeleton"]
    if not isinstance(skeleton, list):
        raise TypeError(f"the skeleton is a {type(skeleton).__name__}, not a list")
    if len(skeleton) > MAX_SKELETON_NODES:
        raise ValueError(f"the skeleton has {len(skeleton)} nodes, more than a tree file may "
                         f"expand to ({MAX_SKELETON_NODES})")
    for node in skeleton:
        depth = node["depth"]
        if isinstance(depth, bool) or not isinstance(depth, int) or not (
                0 <= depth <= MAX_SKELETON_DEPTH):
            raise ValueError(f"a node's depth is no whole number from 0 to the deepest tree "
                             f"a tree file may have ({MAX_SKELETON_DEPTH})")
    if not isinstance(header["tree"]["tick_period_s"], int | float):
        raise ValueError("the tick period is not a number")
    drawn = [{**node, "name": _clip(node["name"])} for node in skeleton[:MAX_REPLAY_DRAWN_NODES]]
    return {**header, "skeleton": drawn}


def displayable_tick(record: dict[str, Any]) -> dict[str, Any]:
    """``record`` with its feedback messages clipped (every later drawing repeats them)."""
    feedback = record.get("feedback")
    if isinstance(feedback, Mapping):
        record = {**record, "feedback": {path: _clip(message)
                                         for path, message in feedback.items()}}
    return record


def replay_log(path: str | Path, make_printer: Callable[[IO[str]], Any], stream: IO[str],
               exit_codes: Mapping[str, int]) -> int:
    """Print the run log ``path`` again through the printer ``make_printer(output)`` makes
    (``on_start``, ``on_tick``, ``on_end``, as :class:`~bt_assembly.console.ConsolePrinter`),
    within the bounds of :class:`BoundedOutput` over ``stream``.

    Returns:
        The exit code of the run's outcome (``exit_codes``; 0 for one it does not know).

    Raises:
        UsageError: the log is unreadable or malformed (see :func:`numbered_records`, the
            record's line in :func:`malformed_record`), or incomplete: empty, a header alone,
            or no end record (a run cut off; what it holds is printed first).
    """
    output = BoundedOutput(stream)
    printer = make_printer(output)
    handlers = {"header": lambda header: printer.on_start(displayable_header(header)),
                "tick": lambda tick: printer.on_tick(displayable_tick(tick)),
                "end": printer.on_end}
    exit_code = 0
    seen = {"header": 0, "tick": 0, "end": 0}
    hidden = 0
    last = 0
    for number, record in numbered_records(path):
        last = number
        try:  # the records are the user's input: any field may be missing or of another type
            kind = record["type"]
            handler = handlers.get(kind)
            if handler is None:
                continue
            seen[kind] += 1
            if kind == "tick" and output.full:
                hidden += 1
                continue
            if kind == "end" and hidden:
                output.note(f"... (output stopped after {MAX_REPLAY_CHARS} characters: "
                            f"{hidden} more tick records not shown)")
                hidden = 0
            output.begin_record(always=kind != "tick")
            handler(record)
            if kind == "header" and len(record["skeleton"]) > MAX_REPLAY_DRAWN_NODES:
                output.note(f"(each tick draws the first {MAX_REPLAY_DRAWN_NODES} of the "
                            f"tree's {len(record['skeleton'])} nodes)")
            if kind == "end":
                exit_code = exit_codes.get(record["outcome"], 0)
        except MALFORMED as error:
            raise UsageError(malformed_record(path, number, error)) from None
        output.end_record()
    if hidden:
        output.note(f"... (output stopped after {MAX_REPLAY_CHARS} characters: {hidden} more "
                    "tick records not shown)")
    if not seen["header"]:
        raise UsageError(f"{path}: empty run log: no header line, no ticks, no end record")
    if not seen["end"]:
        if not seen["tick"]:
            raise UsageError(f"{path}: the run log holds a header only: no tick and no end "
                             "record (the run was cut off before its first tick)")
        raise UsageError(f"{path}: no end record after {seen['tick']} tick records (line "
                         f"{last}): the run was cut off, its outcome is unknown")
    return exit_code
