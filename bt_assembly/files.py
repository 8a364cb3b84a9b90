"""Reading files the user names: regular files only, never more than a stated size.

Every file bt-assembly reads because a tree, a command line or another file names it (a tree
file, an include, a weights file, a run log, a campaign's records) may be hostile or simply
wrong: ``/dev/zero`` never ends, a FIFO blocks its reader until a writer comes, a multi-gigabyte
file exhausts memory. :func:`read_bounded` and :func:`open_bounded` open the path without
blocking (``O_NONBLOCK``, so a FIFO cannot hang the open), check on the open descriptor that it
is a regular file (so the check and the read see the same file), and read at most ``limit``
bytes; anything else is a :class:`FileRefused` with a one-line reason.

The limits are the module's constants, one per kind of file, so the README can state them and a
user can see why a file was refused.
"""

from __future__ import annotations

import io
import json
import math
import os
import stat
import zipfile
from pathlib import Path
from typing import Any

from .errors import UsageError, one_line

MIB = 1024 * 1024

#: The largest tree file or included file read (also the tree loader's own bound, in
#: characters: PyYAML composes about 100 kB/s of dense values, so this bounds the time a hostile
#: file takes to about 10 s; a 200-node tree is about 10 kB).
MAX_TREE_BYTES = 1_000_000
#: The largest JSON weights file (heuristic, SVM) or metadata file read.
MAX_JSON_WEIGHTS_BYTES = 16 * MIB
#: The largest tensor or array weights file read (neural detectors, random forest, vision).
MAX_TENSOR_WEIGHTS_BYTES = 256 * MIB
#: The largest run log ``replay`` reads.
MAX_RUN_LOG_BYTES = 1024 * MIB
#: The longest line of a run log read (its header holds the whole expanded tree: a 20,000-node
#: tree, the loader's largest, writes a header of about 8 MB), so a log of one endless line is
#: refused instead of read whole.
MAX_RUN_LOG_LINE_BYTES = 32 * MIB
#: The largest campaign records file (``episodes.jsonl``) a resumed campaign reads: an
#: episode's record is about 700 bytes, so this holds over a million episodes.
MAX_CAMPAIGN_RECORDS_BYTES = 1024 * MIB


class FileRefused(UsageError):
    """A file the user named is not a regular file, cannot be read, or is larger than its limit.

    Attributes:
        path: the file, as named.
        reason: why it was refused, one line, without the path (for callers that word their
            own message, such as a tree diagnostic).
    """

    def __init__(self, path: str | Path, reason: str, what: str = "file"):
        self.path = str(path)
        self.reason = one_line(reason)
        super().__init__(one_line(f"{what} '{path}': {reason}"))


def _open_regular(path: str | Path, what: str) -> int:
    """A read-only descriptor of ``path``, checked to be a regular file."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        descriptor = os.open(os.fspath(path), flags)
    except FileNotFoundError:
        raise FileRefused(path, "no such file", what) from None
    except (OSError, ValueError) as error:  # ValueError: an embedded NUL byte
        reason = getattr(error, "strerror", None) or str(error) or type(error).__name__
        raise FileRefused(path, f"cannot open: {reason}", what) from None
    try:
        mode = os.fstat(descriptor).st_mode
        if not stat.S_ISREG(mode):
            kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
                    else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
                    else "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
            raise FileRefused(path, f"not a regular file ({kind})", what)
        if hasattr(os, "set_blocking"):
            os.set_blocking(descriptor, True)
    except BaseException:
        os.close(descriptor)
        raise
    return descriptor


def check_regular(path: str | Path, limit: int, what: str = "file") -> int:
    """The size of ``path`` in bytes, after checking it is a regular file of at most ``limit``.

    Raises:
        FileRefused: missing, unreadable, not a regular file, or larger than ``limit``.
    """
    descriptor = _open_regular(path, what)
    try:
        size = os.fstat(descriptor).st_size
    finally:
        os.close(descriptor)
    if size > limit:
        raise FileRefused(path, f"larger than {limit} bytes ({size})", what)
    return size


def read_bounded(path: str | Path, limit: int, what: str = "file") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    The size is checked on the open file and again by reading one byte past ``limit``, so a file
    that grows while it is read is refused too.

    Raises:
        FileRefused: missing, unreadable, not a regular file, or larger than ``limit``.
    """
    descriptor = _open_regular(path, what)
    with os.fdopen(descriptor, "rb") as handle:
        try:
            size = os.fstat(handle.fileno()).st_size
            if size > limit:
                raise FileRefused(path, f"larger than {limit} bytes ({size})", what)
            data = handle.read(limit + 1)
        except OSError as error:
            raise FileRefused(path, f"cannot read: {error.strerror or error}", what) from None
    if len(data) > limit:
        raise FileRefused(path, f"larger than {limit} bytes", what)
    return data


def open_regular(path: str | Path, limit: int, what: str = "file") -> io.BufferedReader:
    """The regular file ``path`` opened for reading in binary, for readers that stream it (a
    run log, line by line), after checking on the open descriptor that it is a regular file of
    at most ``limit`` bytes. The caller closes it, and bounds what it reads (the file may grow).

    Raises:
        FileRefused: missing, unreadable, not a regular file, or larger than ``limit``.
    """
    descriptor = _open_regular(path, what)
    handle = os.fdopen(descriptor, "rb")
    try:
        size = os.fstat(handle.fileno()).st_size
    except OSError as error:
        handle.close()
        raise FileRefused(path, f"cannot read: {error.strerror or error}", what) from None
    if size > limit:
        handle.close()
        raise FileRefused(path, f"larger than {limit} bytes ({size})", what)
    return handle


def open_bounded(path: str | Path, limit: int, what: str = "file") -> io.BytesIO:
    """The regular file ``path`` read whole (at most ``limit`` bytes) into a binary stream, for
    readers that want a file object (``torch.load``, ``numpy.load``).

    Raises:
        FileRefused: as :func:`read_bounded`.
    """
    return io.BytesIO(read_bounded(path, limit, what))


def read_text_bounded(path: str | Path, limit: int, what: str = "file") -> str:
    """The UTF-8 text of the regular file ``path`` (at most ``limit`` bytes).

    Raises:
        FileRefused: as :func:`read_bounded`, or the file is not UTF-8 text.
    """
    data = read_bounded(path, limit, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise FileRefused(path, "not UTF-8 text", what) from None


#: The most digits an integer in a JSON file bt-assembly reads may have: far beyond any size,
#: count or seed a weights or metadata file holds (JSON reads a 4,000-digit integer that no
#: float can hold).
MAX_JSON_INTEGER_DIGITS = 18


def _refuse_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number a weights file may hold")


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_JSON_INTEGER_DIGITS:
        raise ValueError(f"an integer of more than {MAX_JSON_INTEGER_DIGITS} digits")
    return int(text)


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):  # 1e400 reads as infinity
        raise ValueError(f"{text[:20]} is not a finite number")
    return value


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    result: dict[str, Any] = {}
    for key, value in pairs:
        if key in result:
            raise ValueError(f"duplicate key {json.dumps(key)[:40]}")
        result[key] = value
    return result


def parse_strict_json(raw: bytes | str, *, unique_keys: bool = False) -> Any:
    """JSON text as Python values, strictly: ``NaN``, ``Infinity``, numbers past the float
    range (``1e400``) and integers of more than :data:`MAX_JSON_INTEGER_DIGITS` digits are
    refused, and with ``unique_keys`` a key repeated in an object.

    Raises:
        ValueError: not UTF-8 JSON, nested too deeply, or one of the above.
    """
    try:
        text = raw.decode("utf-8") if isinstance(raw, bytes) else raw
        return json.loads(text, parse_constant=_refuse_constant, parse_int=_bounded_int,
                          parse_float=_finite_float,
                          object_pairs_hook=_unique_keys if unique_keys else None)
    except RecursionError:
        raise ValueError("JSON nested too deeply") from None
    except UnicodeDecodeError:
        raise ValueError("not UTF-8 text") from None


def check_zip_archive(data: bytes, limit: int, *, max_members: int,
                      max_directory_bytes: int) -> None:
    """Check a zip archive (a torch weights file, an .npz) before any reader parses it: its
    central directory at most ``max_directory_bytes`` and ``max_members`` entries (read from the
    end record, before :mod:`zipfile` parses the directory), and its members' declared
    (uncompressed) sizes at most ``limit`` bytes together, so neither a huge directory nor a
    compression bomb can exhaust memory. Readers decompress no more than a member's declared
    size.

    Raises:
        ValueError: not a zip archive, or beyond one of the limits.
    """
    end = data.rfind(b"PK\x05\x06", max(0, len(data) - 22 - 65535))
    if end < 0 or len(data) < end + 22:
        raise ValueError("not a zip archive (no end record)")
    entries = int.from_bytes(data[end + 10:end + 12], "little")
    directory = int.from_bytes(data[end + 12:end + 16], "little")
    locator = end - 20
    if locator >= 0 and data[locator:locator + 4] == b"PK\x06\x07":  # zip64: its values rule
        record = locator - 56
        if record < 0 or data[record:record + 4] != b"PK\x06\x06":
            raise ValueError("a zip64 locator without its end record")
        entries = int.from_bytes(data[record + 32:record + 40], "little")
        directory = int.from_bytes(data[record + 40:record + 48], "little")
    if entries > max_members or directory > max_directory_bytes:
        raise ValueError(f"an archive directory of {entries} entries and {directory} bytes, "
                         f"beyond the limits of {max_members} and {max_directory_bytes}")
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        members = archive.infolist()
    if len(members) > max_members:
        raise ValueError(f"an archive of {len(members)} members, beyond the limit of "
                         f"{max_members}")
    declared = sum(member.file_size for member in members)
    if declared > limit:
        raise ValueError(f"its entries hold more than {limit} bytes ({declared} bytes "
                         f"uncompressed, beyond the limit of {limit})")
