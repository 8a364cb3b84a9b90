"""The bounded reader every user-named file goes through (bt_assembly/files.py)."""

from __future__ import annotations

import os
import threading

import pytest

from bt_assembly.errors import UsageError
from bt_assembly.files import (
    FileRefused,
    check_regular,
    open_bounded,
    read_bounded,
    read_text_bounded,
)


def test_reads_a_regular_file_within_its_limit(tmp_path):
    path = tmp_path / "a.txt"
    path.write_bytes(b"hello")
    assert read_bounded(path, 5) == b"hello"
    assert open_bounded(path, 5).read() == b"hello"
    assert read_text_bounded(path, 5) == "hello"
    assert check_regular(path, 5) == 5


def test_refuses_a_file_over_its_limit(tmp_path):
    path = tmp_path / "a.txt"
    path.write_bytes(b"x" * 11)
    with pytest.raises(FileRefused, match="larger than 10 bytes"):
        read_bounded(path, 10)
    with pytest.raises(FileRefused, match="larger than 10 bytes"):
        check_regular(path, 10)


@pytest.mark.parametrize("name, kind", [("/dev/zero", "a device"), ("dir", "a directory")])
def test_refuses_what_is_not_a_regular_file(tmp_path, name, kind):
    path = tmp_path / name if name == "dir" else name
    if name == "dir":
        path.mkdir()
    with pytest.raises(FileRefused, match=kind) as error:
        read_bounded(path, 1000, "weights")
    assert isinstance(error.value, UsageError)
    assert str(error.value).startswith("weights '")


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    outcome = []
    reader = threading.Thread(target=lambda: outcome.append(_refusal(fifo)), daemon=True)
    reader.start()
    reader.join(timeout=5)
    assert outcome == ["not a regular file (a FIFO)"]


def _refusal(path) -> str:
    try:
        read_bounded(path, 1000)
    except FileRefused as error:
        return error.reason
    return "read"


def test_missing_file_and_bad_names_are_one_line_errors(tmp_path):
    with pytest.raises(FileRefused, match="no such file"):
        read_bounded(tmp_path / "missing", 10)
    with pytest.raises(FileRefused, match="cannot open"):
        read_bounded("a\0b", 10)
    with pytest.raises(FileRefused) as error:
        read_bounded(tmp_path / "two\nlines", 10)
    assert "\n" not in str(error.value)


def test_text_must_be_utf8(tmp_path):
    path = tmp_path / "bin"
    path.write_bytes(b"\xff\xfe")
    with pytest.raises(FileRefused, match="not UTF-8 text"):
        read_text_bounded(path, 10)
