"""Writing records that must never be lost: a folder lock, atomic rewrites, output checks.

A campaign (:mod:`bt_assembly.campaign`) runs for hours and appends one record per episode; a
second campaign started in the same folder, a kill while a file is rewritten, or an output
that turns out unwritable only at the end would lose that work. This module holds the
generic pieces:

- :class:`FolderLock`: an exclusive, non-blocking ``fcntl.flock`` on ``FOLDER/campaign.lock``,
  held while a campaign writes into the folder; a second campaign gets a one-line
  :class:`FolderLocked` at once instead of running the same seeds. The lock is the kernel's:
  it ends with the process holding it (even a SIGKILL), so a stale lock file never blocks.
- :func:`atomic_write`: a new file beside the old one, flushed and ``fsync``-ed, renamed over
  it (``os.replace``), then the folder ``fsync``-ed: a kill or a full disk at any moment
  leaves either the old file or the new one, never a truncated one.
- :func:`append_lines`: append, flush and ``fsync`` (one episode's record, a rejected line).
- :func:`check_folder_writable` and :func:`check_file_writable`: create an output folder and
  prove it writable (a probe file created and removed), or prove an output file's folder
  writable, before any work starts, so a campaign never fails at its first or last write.

Every failure is an :class:`OutputError` (a :class:`~bt_assembly.errors.UsageError`) naming
the path, one line.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import stat
import tempfile
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType

from .errors import UsageError

#: The lock file a campaign holds in its folder.
LOCK_FILE = "campaign.lock"


class OutputError(UsageError):
    """An output file or folder cannot be written (the message names it)."""


class FolderLocked(OutputError):
    """Another process holds the folder's lock (another campaign writes there)."""


def _reason(error: BaseException) -> str:
    if isinstance(error, OSError) and error.strerror:
        return error.strerror
    return str(error) or type(error).__name__


@contextlib.contextmanager
def writing(path: str | Path, what: str = "cannot write"):
    """Turn an OSError or ValueError while writing the user's output ``path`` into an
    :class:`OutputError` naming it: a missing folder, a folder, a name too long, no
    permission, a NUL or an unencodable character in the name, a format the writer does not
    know (PIL's unknown file extension)."""
    try:
        yield
    except (OSError, ValueError) as error:
        raise OutputError(f"{path}: {what}: {_reason(error)}") from None


def fsync_folder(folder: str | Path) -> None:
    """``fsync`` a folder, so a rename or a new file in it survives a power cut (a no-op
    where folders cannot be opened, as on Windows)."""
    try:
        descriptor = os.open(os.fspath(folder), os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass  # some file systems refuse fsync on a folder; the rename itself is atomic
    finally:
        os.close(descriptor)


def atomic_write(path: str | Path, data: bytes | str) -> None:
    """Replace ``path`` with ``data`` atomically: a reader (or the next run after a kill)
    sees the old content or the new, never a mix or an empty file.

    The data goes to ``.NAME.PID.tmp`` beside ``path`` (the same file system, so the rename
    is atomic), flushed and ``fsync``-ed, renamed over ``path``, and the folder ``fsync``-ed.
    On an error the temporary file is removed and ``path`` is untouched.

    Raises:
        OutputError: the file cannot be written (the old one is kept).
    """
    path = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with writing(path, "cannot write (the previous file is kept)"):
            with open(temporary, "wb") as stream:
                stream.write(payload)
                stream.flush()
                os.fsync(stream.fileno())
            os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError, ValueError):
            os.unlink(temporary)
        raise
    fsync_folder(path.parent)


def append_lines(path: str | Path, lines: Iterable[bytes | str]) -> None:
    """Append ``lines`` (each without its newline) to ``path``, flushed and ``fsync``-ed.

    Raises:
        OutputError: the file cannot be written.
    """
    data = b"".join((x.encode("utf-8") if isinstance(x, str) else x) + b"\n" for x in lines)
    with writing(path), open(path, "ab") as stream:
        stream.write(data)
        stream.flush()
        os.fsync(stream.fileno())


def _probe(folder: Path) -> None:
    """Create and remove a file in ``folder`` (OSError when it cannot be written: a read-only
    mount, no permission, not a folder). Root passes permission checks, so the probe asks the
    file system itself rather than ``os.access``."""
    try:
        descriptor, name = tempfile.mkstemp(prefix=".bt-assembly-probe-", dir=folder)
    except OSError as error:
        raise OSError(error.errno, f"cannot create a file in '{folder}' "
                      f"({_reason(error)})") from None
    os.close(descriptor)
    os.unlink(name)


def check_folder_writable(folder: str | Path) -> Path:
    """Create the output folder ``folder`` (and its parents) and prove it writable.

    Raises:
        OutputError: it cannot be created (a regular file on the way, no permission) or a
            file cannot be created in it.
    """
    path = Path(folder)
    with writing(folder, "cannot write"):
        if path.exists() and not path.is_dir():
            raise NotADirectoryError(20, "not a folder")
        path.mkdir(parents=True, exist_ok=True)
        _probe(path)
    return path


def check_file_writable(file: str | Path) -> None:
    """Prove the output file ``file`` can be written, without changing it: its folder exists
    and takes a new file, and the file, when it exists, is a regular file that opens for
    appending.

    Raises:
        OutputError: it cannot be written (the message says why).
    """
    path = Path(file)
    with writing(file, "cannot write"):
        folder = path.parent
        if not folder.is_dir():
            raise FileNotFoundError(2, f"no folder '{folder}'")
        if path.is_dir():
            raise IsADirectoryError(21, "is a folder")
        _probe(folder)
        if path.exists():
            with open(path, "ab"):
                pass


class FolderLock:
    """An exclusive lock on ``FOLDER/campaign.lock`` (``fcntl.flock``, non-blocking), held
    in a ``with`` block; the file holds the holder's process id, for the message.

    The lock belongs to the open file: it is released when the block ends, or when the
    process dies however it dies. The lock file stays in the folder (removing it would let a
    third process lock a new file while the second still holds the old one).

    Raises:
        FolderLocked: another process holds the lock.
        OutputError: the lock file cannot be created (or is not a regular file).
    """

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_FILE
        self._descriptor: int | None = None

    def __enter__(self) -> FolderLock:
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(
            os, "O_NONBLOCK", 0)
        with writing(self.path, "cannot create the lock file"):
            descriptor = os.open(self.path, flags, 0o644)
        try:
            if not stat.S_ISREG(os.fstat(descriptor).st_mode):
                raise OutputError(f"{self.path}: the lock file is not a regular file")
            try:
                fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(descriptor, 32, 0).decode("ascii", "replace").strip()
                who = f"process {holder}" if holder.isdigit() else "another process"
                raise FolderLocked(
                    f"{self.folder}: another campaign is writing in this folder ({who} holds "
                    f"{self.path}); wait for it to end or use another --out") from None
            with writing(self.path, "cannot write the lock file"):
                os.ftruncate(descriptor, 0)
                os.pwrite(descriptor, f"{os.getpid()}\n".encode("ascii"), 0)
        except BaseException:
            os.close(descriptor)
            raise
        self._descriptor = descriptor
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        if self._descriptor is not None:
            with contextlib.suppress(OSError):
                os.ftruncate(self._descriptor, 0)
            os.close(self._descriptor)  # closing the last descriptor releases the lock
            self._descriptor = None
