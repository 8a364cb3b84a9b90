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
"""

from __future__ import annotations

import dataclasses
import enum
import json
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

from .errors import UsageError
from .tree.params import Param

FORMAT = "bt-assembly-runlog/1"
_ARRAY_LIMIT = 64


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

    Raises:
        UsageError: naming the file and line, when the file is missing or not a bt-assembly run
            log (not UTF-8, not JSON lines, no header first).
    """
    path = Path(path)
    try:
        handle = path.open("rb")  # lines decoded one by one: an undecodable one is located
    except OSError as error:
        raise UsageError(f"{path}: cannot read run log: {error.strerror or error}") from None
    first = True
    with handle:
        for number, raw in enumerate(handle, start=1):
            record = _record(raw, f"{path}:{number}")
            if record is None:
                continue
            if first and (record.get("type") != "header" or record.get("format") != FORMAT):
                raise UsageError(f"{path}:{number}: not a {FORMAT} log (no header line)")
            first = False
            yield number, record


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
