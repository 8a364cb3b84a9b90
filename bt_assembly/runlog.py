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

    def on_start(self, header: dict[str, Any]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.file = self.path.open("w", encoding="utf-8")
        self.write(header)

    def on_tick(self, record: dict[str, Any]) -> None:
        self.write(record)

    def on_end(self, summary: dict[str, Any]) -> None:
        if self.file is not None:
            self.write(summary)
            self.file.close()
            self.file = None


def read_log(path: str | Path) -> Iterator[dict[str, Any]]:
    """The records of a run log, header first.

    Raises:
        UsageError: when the file is missing or not a bt-assembly run log.
    """
    path = Path(path)
    try:
        handle = path.open(encoding="utf-8")
    except OSError as error:
        raise UsageError(f"{path}: cannot read run log: {error.strerror or error}") from None
    with handle:
        for number, line in enumerate(handle, start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as error:
                raise UsageError(f"{path}:{number}: not a JSON line: {error.msg}") from None
            if not isinstance(record, dict) or "type" not in record:
                raise UsageError(f"{path}:{number}: not a run-log record")
            if number == 1 and (record.get("type") != "header" or record.get("format") != FORMAT):
                raise UsageError(f"{path}:1: not a {FORMAT} log (no header line)")
            yield record
