"""Hostile run logs (issue 16): ``replay`` reads regular files only, bounded line by line, bounds
what it prints, and says what is missing from a log that is empty, a header alone or cut off.

- ``replay /dev/zero`` read without bound, a FIFO hung it.
- A 698 KB crafted log printed 8 GB: every drawing repeats every node indented by its depth
  (nodes x depth per tick); the drawing is now at most MAX_REPLAY_DRAWN_NODES nodes of a tree
  no deeper than the loader's, a record prints at most MAX_REPLAY_RECORD_CHARS and a replay
  MAX_REPLAY_CHARS, and a visible note says what was left out.
- An empty log, a header alone and a log without its end record exited 0 in silence.
"""

from __future__ import annotations

import io
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from bt_assembly import runlog
from bt_assembly.cli import main
from bt_assembly.console import ConsolePrinter
from bt_assembly.errors import UsageError
from bt_assembly.files import MAX_RUN_LOG_BYTES
from bt_assembly.runlog import (
    MAX_REPLAY_CHARS,
    MAX_REPLAY_DRAWN_NODES,
    MAX_REPLAY_RECORD_CHARS,
    MAX_REPLAY_TEXT_CHARS,
    replay_log,
)
from bt_assembly.runner import EXIT_CODES
from bt_assembly.tree import loader

from conftest import deadline


def bounded_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """``bt-assembly ARGS`` limited to 1 GiB of memory and 120 s (stdout as bytes)."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))

    env = {**os.environ, "BT_ASSEMBLY_PLUGINS": "builtin", "PYTHONIOENCODING": "utf-8"}
    return subprocess.run([sys.executable, "-m", "bt_assembly", *args], capture_output=True,
                          env=env, cwd=cwd, timeout=120, preexec_fn=limit)


def header(nodes: int, depth: int, name_chars: int = 2) -> dict:
    """A header of ``nodes`` nodes, each one deeper than the last up to ``depth``."""
    skeleton = [{"path": f"n{i}", "name": f"n{i}".ljust(name_chars, "x"),
                 "depth": min(i, depth),
                 "shape": "sequence_with_memory" if i < depth else "behaviour"}
                for i in range(nodes)]
    return {"type": "header", "format": runlog.FORMAT, "version": "0", "seed": 0,
            "substitutions": [], "tree": {"name": "t", "file": "t.yaml", "tick_period_s": 0.05},
            "skeleton": skeleton}


def tick(number: int, **fields) -> dict:
    return {"type": "tick", "tick": number, "time_s": number * 0.05, "status": "RUNNING",
            "changed": {"n0": "RUNNING" if number % 2 else "SUCCESS"}, **fields}


END = {"type": "end", "outcome": "SUCCESS", "ticks": 1, "time_s": 0.05}


def write_log(path: Path, records: list[dict]) -> Path:
    path.write_text("".join(json.dumps(r) + "\n" for r in records), encoding="utf-8")
    return path


def replay(path: Path) -> tuple[str, int | UsageError]:
    """Replay in-process: (what it printed, its exit code or the UsageError it raised)."""
    out = io.StringIO()
    try:
        code: int | UsageError = replay_log(path, lambda s: ConsolePrinter(s), out, EXIT_CODES)
    except UsageError as error:
        code = error
    return out.getvalue(), code


def test_the_skeleton_bounds_are_the_loaders():
    assert runlog.MAX_SKELETON_DEPTH == loader.MAX_TREE_DEPTH
    assert runlog.MAX_SKELETON_NODES == loader.MAX_TREE_NODES


# -- what is read --------------------------------------------------------------------------------


@pytest.mark.parametrize("target, kind", [("/dev/zero", "a device"), ("folder", "a directory")])
def test_replay_of_a_device_or_a_folder_is_one_line_exit_2(tmp_path, target, kind):
    (tmp_path / "folder").mkdir()
    result = bounded_cli("replay", target, cwd=tmp_path)
    assert result.returncode == 2, result.stderr[-500:]
    assert result.stderr.decode() == (f"bt-assembly: error: run log '{target}': not a regular "
                                      f"file ({kind})\n")
    assert result.stdout == b""


def test_replay_of_a_fifo_exits_2_without_hanging(tmp_path, capsys):
    fifo = tmp_path / "log.jsonl"
    os.mkfifo(fifo)
    with deadline():
        assert main(["replay", str(fifo)]) == 2
    assert capsys.readouterr().err == (f"bt-assembly: error: run log '{fifo}': not a regular "
                                       "file (a FIFO)\n")


def test_a_log_over_its_size_limit_is_refused_unread(tmp_path):
    log = tmp_path / "huge.jsonl"
    with log.open("wb") as handle:  # sparse: no disk used, and no newline in a GiB
        handle.truncate(MAX_RUN_LOG_BYTES + 1)
    result = bounded_cli("replay", str(log), cwd=tmp_path)
    assert result.returncode == 2, result.stderr[-500:]
    assert result.stderr.decode() == (f"bt-assembly: error: run log '{log}': larger than "
                                      f"{MAX_RUN_LOG_BYTES} bytes ({MAX_RUN_LOG_BYTES + 1})\n")


def test_a_line_is_never_read_whole_past_its_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(runlog, "MAX_RUN_LOG_LINE_BYTES", 1000)
    reads = []
    real_lines = runlog._lines

    def lines(handle, path):
        for raw in real_lines(handle, path):
            reads.append(len(raw))
            yield raw

    monkeypatch.setattr(runlog, "_lines", lines)
    log = tmp_path / "long.jsonl"
    log.write_text(json.dumps(header(2, 1)) + "\n" + '{"type": "tick", "x": "' + "y" * 100_000
                   + '"}\n')
    with pytest.raises(UsageError, match=rf"^{log}:2: line longer than 1000 bytes$"):
        list(runlog.numbered_records(log))
    assert max(reads) <= 1001


# -- what is printed -----------------------------------------------------------------------------


def test_a_crafted_log_prints_at_most_the_bound_with_a_note(tmp_path):
    # 1000 nodes at depth 150, 400 ticks: 110 kB of log; each drawing was 1000 lines of up to
    # 600 spaces (620 kB), 250 MB in all; now 200 kB a record and 50 MB in all
    log = write_log(tmp_path / "crafted.jsonl",
                    [header(1000, 150), *(tick(i) for i in range(400)),
                     {**END, "ticks": 400, "time_s": 20.0}])
    assert log.stat().st_size < 120_000
    result = bounded_cli("replay", str(log), cwd=tmp_path)
    assert result.returncode == 0, result.stderr[-500:]
    out = result.stdout.decode()
    assert MAX_REPLAY_CHARS <= len(out) <= MAX_REPLAY_CHARS + 100_000
    assert "more characters of this record not shown)" in out
    assert "... (output stopped after 50000000 characters: " in out
    assert out.endswith("outcome: SUCCESS after 400 ticks (20.00 s simulated)\n")


def test_a_record_prints_at_most_its_bound(tmp_path):
    log = write_log(tmp_path / "one.jsonl", [header(1000, 150), tick(0), END])
    out, code = replay(log)
    assert code == 0
    drawing = out.split("--- tick 0", 1)[1].split("outcome:", 1)[0]
    assert MAX_REPLAY_RECORD_CHARS <= len(drawing) <= MAX_REPLAY_RECORD_CHARS + 200
    assert "more lines, " in drawing.splitlines()[-1]


def test_the_drawing_is_cut_to_its_node_bound_with_a_note(tmp_path):
    log = write_log(tmp_path / "wide.jsonl", [header(3000, 1), tick(0), END])
    out, _ = replay(log)
    assert f"(each tick draws the first {MAX_REPLAY_DRAWN_NODES} of the tree's 3000 nodes)" in out
    assert " n999 " in out and " n1000 " not in out


def test_long_names_and_feedback_are_clipped(tmp_path):
    long = "z" * 100_000
    log = write_log(tmp_path / "names.jsonl", [
        header(3, 2, name_chars=100_000), tick(0, feedback={"n1": long}),
        *(tick(i) for i in range(1, 20)), END])
    out, _ = replay(log)
    assert len(out) < 30 * 3 * (MAX_REPLAY_TEXT_CHARS * 2 + 100)
    assert max(len(line) for line in out.splitlines()) < 2 * MAX_REPLAY_TEXT_CHARS + 50
    assert "x" * MAX_REPLAY_TEXT_CHARS not in out and "z" * MAX_REPLAY_TEXT_CHARS not in out
    assert "xxx... [" in out and out.count("zzz...\n") == 20  # every drawing, clipped


@pytest.mark.parametrize("verbose", [False, True])
def test_a_real_log_replays_as_it_ran(tmp_path, verbose, capsys):
    log = tmp_path / "demo.jsonl"
    assert main(["run", "demo", "--log", str(log), *(["--verbose"] if verbose else [])]) == 0
    ran = capsys.readouterr().out.replace(f"run log: {log}\n", "")
    assert main(["replay", str(log), *(["--verbose"] if verbose else [])]) == 0
    assert capsys.readouterr().out == ran


# -- what is missing -----------------------------------------------------------------------------


def test_an_empty_log_says_so_and_exits_2(tmp_path, capsys):
    log = tmp_path / "empty.jsonl"
    log.write_text("\n\n")
    assert main(["replay", str(log)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (f"bt-assembly: error: {log}: empty run log: no header line, no "
                            "ticks, no end record\n")


def test_a_header_alone_says_so_and_exits_2(tmp_path, capsys):
    log = write_log(tmp_path / "header.jsonl", [header(2, 1)])
    assert main(["replay", str(log)]) == 2
    captured = capsys.readouterr()
    assert captured.out.startswith("tree 't' from t.yaml")
    assert captured.err == (f"bt-assembly: error: {log}: the run log holds a header only: no "
                            "tick and no end record (the run was cut off before its first "
                            "tick)\n")


def test_a_log_without_its_end_prints_what_it_has_then_says_so(tmp_path, capsys):
    log = write_log(tmp_path / "cut.jsonl", [header(2, 1), tick(0), tick(1), tick(2)])
    assert main(["replay", str(log)]) == 2
    captured = capsys.readouterr()
    assert captured.out.count("--- tick ") == 3
    assert captured.err == (f"bt-assembly: error: {log}: no end record after 3 tick records "
                            "(line 4): the run was cut off, its outcome is unknown\n")


def test_a_skeleton_no_tree_file_could_make_is_refused(tmp_path):
    too_deep = header(3, 2)
    too_deep["skeleton"][2]["depth"] = loader.MAX_TREE_DEPTH + 1
    too_many = header(loader.MAX_TREE_NODES + 1, 1)
    for name, record in (("deep", too_deep), ("many", too_many)):
        _, error = replay(write_log(tmp_path / f"{name}.jsonl", [record, END]))
        assert isinstance(error, UsageError)
        assert str(error).startswith(f"{tmp_path / name}.jsonl:1: malformed run-log record "
                                     "(ValueError: ")

