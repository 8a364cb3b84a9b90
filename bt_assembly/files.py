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
import os
import stat
from pathlib import Path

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
