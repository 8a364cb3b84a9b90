"""Campaign records are never lost (issue 16, items 5-11): a smaller count keeps every record,
an unreadable record is quarantined and its seed runs again, the folder is locked, rewrites
are atomic, the identity covers includes, plugins and weights, workers are bounded, and
every output is checked before the first episode.

The campaigns here run an idle tree (two ticks of a scene: well under a second an episode);
tests that only need the checks before the first episode never run one. Tests run as root
here, so ``chmod`` cannot make a folder unwritable: an unwritable path is one under a regular
file (``file.txt/out``), or ``/proc`` (where even root cannot create a file).
"""

from __future__ import annotations

import base64
import builtins
import copy
import dataclasses
import errno
import fcntl
import io
import json
import os
import re
import shutil
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from bt_assembly import campaign as campaign_module
from bt_assembly.campaign import (
    WORKER_MEMORY_BYTES,
    Campaign,
    local_workers,
    run_campaign,
    usable_cores,
)
from bt_assembly.campaign_records import EPISODES_FILE, REJECTED_FILE, record_problem
from bt_assembly.cli import main
from bt_assembly.errors import UsageError
from bt_assembly.fault_campaign import run_fault_campaign
from bt_assembly.records import LOCK_FILE, FolderLock, FolderLocked
from bt_assembly.slip import detector as slip_detector

from conftest import REPO, cli

SHORT_TREE = """version: 1
name: idle
scene: {name: assembly, params: {randomize: false}}
root:
  wait: {ticks: 2}
"""


@pytest.fixture
def tree(tmp_path):
    path = tmp_path / "idle.yaml"
    path.write_text(SHORT_TREE)
    return path


@pytest.fixture
def ran(monkeypatch):
    """The seeds whose episodes ran (workers=1 runs them in this process)."""
    seeds: list[int] = []
    real = campaign_module.run_episode

    def recording(tree, seed, **options):
        seeds.append(seed)
        return real(tree, seed, **options)

    monkeypatch.setattr(campaign_module, "run_episode", recording)
    return seeds


def eval_main(capsys, *args: str) -> SimpleNamespace:
    """``bt-assembly eval ARGS`` in this process (no interpreter start: the CLI tests stay
    under a second); returns ``returncode``, ``stdout``, ``stderr`` as a subprocess would."""
    capsys.readouterr()
    code = main(["eval", *args])
    captured = capsys.readouterr()
    return SimpleNamespace(returncode=code, stdout=captured.out, stderr=captured.err)


def records(out: Path) -> list[dict]:
    lines = (out / EPISODES_FILE).read_text().splitlines()
    assert json.loads(lines[0])["type"] == "campaign"
    return [json.loads(line) for line in lines[1:]]


# -- 5: a smaller count never deletes records -----------------------------------------------


def test_a_smaller_episode_count_keeps_every_record(tree, tmp_path, ran):
    out = tmp_path / "campaign"
    run_campaign(Campaign(str(tree), seed=0, episodes=6), out)
    before = (out / EPISODES_FILE).read_text().splitlines()[1:]
    summary = run_campaign(Campaign(str(tree), seed=0, episodes=3), out)
    # the three finished episodes of seeds 3-5 are still there, byte for byte
    assert (out / EPISODES_FILE).read_text().splitlines()[1:] == before
    assert summary["episodes"] == 3
    assert summary["kept_outside"] == {"records": 3, "first_seed": 3, "last_seed": 5}
    assert json.loads((out / "summary.json").read_text())["episodes"] == 3
    # and the longer campaign is still complete: nothing runs again
    assert run_campaign(Campaign(str(tree), seed=0, episodes=6), out)["episodes"] == 6
    assert ran == [0, 1, 2, 3, 4, 5]


# -- 6: an unreadable record is quarantined, its seed runs again ---------------------------


GOOD = {"seed": 11, "success": False, "outcome": "FAILURE", "checks": {"latched": False},
        "failed_node": None, "failure_reason": None, "true_slips": 0, "micro_slips": 0,
        "unguarded_slips": 0, "slips_detected": 0, "slip_declarations": 0,
        "incipient_declarations": 0, "false_declarations": 0, "detection_latency_s": [],
        "slip_distance_mm": [], "corrective_actions": 0, "sensor_faults": 0,
        "peak_grip_n": 0.0, "mean_grip_n": 0.0, "heavy_displacement_m": 0.0,
        "simulated_s": 0.1, "wall_s": 0.1}

BAD_LINES = {
    "binary": b"\x00\xff\xfe\x9c garbage \x80",
    "missing fields": b'{"seed": 11}',
    "torn": b'{"seed": 11, "succ',
    "seed as text": json.dumps({**GOOD, "seed": "11"}).encode(),
    "bool as int": json.dumps({**GOOD, "true_slips": True}).encode(),
    "unknown key": json.dumps({**GOOD, "extra": 1}).encode(),
    "list of text": json.dumps({**GOOD, "detection_latency_s": ["0.1"]}).encode(),
    "unknown outcome": json.dumps({**GOOD, "outcome": "MAYBE"}).encode(),
    "not an object": b"[11]",
    "endless integer": b"1" * 5000,
    "deep nesting": b"[" * 100_000,
}


@pytest.mark.parametrize("bad", BAD_LINES.values(), ids=BAD_LINES.keys())
def test_an_unreadable_record_is_quarantined_and_its_seed_runs_again(tree, tmp_path, ran, bad):
    out = tmp_path / "campaign"
    run_campaign(Campaign(str(tree), seed=10, episodes=2), out)
    path = out / EPISODES_FILE
    lines = path.read_bytes().split(b"\n")
    assert json.loads(lines[2])["seed"] == 11
    path.write_bytes(b"\n".join([*lines[:2], bad]))  # seed 11's record broken, no newline
    warnings: list[str] = []
    summary = run_campaign(Campaign(str(tree), seed=10, episodes=3), out, warn=warnings.append)
    assert summary["episodes"] == 3
    assert ran == [10, 11, 11, 12]  # seed 11 again, then the new seed 12
    assert sorted(e["seed"] for e in records(out)) == [10, 11, 12]
    assert all(record_problem(e) is None for e in records(out))
    (warning,) = warnings
    assert f"{path}:3: unreadable record" in warning and REJECTED_FILE in warning
    assert "\n" not in warning
    (rejected,) = [json.loads(x) for x in (out / REJECTED_FILE).read_text().splitlines()]
    assert base64.b64decode(rejected["bytes_base64"]) == bad
    assert rejected["line"] == 3 and rejected["reason"]
    # resumed again: nothing more to quarantine, nothing runs
    again: list[str] = []
    run_campaign(Campaign(str(tree), seed=10, episodes=3), out, warn=again.append)
    assert again == [] and len(ran) == 4


def test_a_second_record_of_a_seed_is_quarantined_not_counted_twice(tree, tmp_path, ran):
    out = tmp_path / "campaign"
    run_campaign(Campaign(str(tree), seed=10, episodes=2), out)
    path = out / EPISODES_FILE
    first = path.read_text().splitlines()[1]
    with path.open("a") as stream:
        stream.write(first + "\n")
    warnings: list[str] = []
    summary = run_campaign(Campaign(str(tree), seed=10, episodes=2), out, warn=warnings.append)
    assert summary["episodes"] == 2 and ran == [10, 11]
    assert "a second record of seed 10 (line 2 is kept)" in warnings[0]
    (rejected,) = (out / REJECTED_FILE).read_text().splitlines()
    assert base64.b64decode(json.loads(rejected)["bytes_base64"]).decode() == first


def test_record_problem_names_what_is_wrong():
    assert record_problem(GOOD) is None
    assert record_problem({**GOOD, "scenario": "tug", "faults_started": ["faults/0:tug"]}) \
        is None
    assert record_problem({"seed": 4247}) == "no 'success'"
    assert record_problem({**GOOD, "checks": {"latched": 1}}) == \
        "'checks' is not dict[str, bool]"
    assert record_problem({**GOOD, "seed": 3}, first_seed=10) == \
        "seed 3 is before this campaign's first seed 10"
    assert record_problem({**GOOD, "safety": "fine"}) == 'unknown safety "fine"'


def test_a_records_file_that_is_not_a_regular_file_is_a_clean_error(tree, tmp_path):
    out = tmp_path / "campaign"
    out.mkdir()
    os.mkfifo(out / EPISODES_FILE)  # would block a plain open for ever
    with pytest.raises(UsageError, match="not a regular file"):
        run_campaign(Campaign(str(tree), seed=0, episodes=1), out)


# -- 7: one campaign at a time in a folder ---------------------------------------------------


def test_a_second_campaign_in_a_locked_folder_is_refused_at_once(tree, tmp_path, ran):
    out = tmp_path / "campaign"
    out.mkdir()
    message = f"{out}: another campaign is writing in this folder (process {os.getpid()} holds"
    # this open file holds the lock; run_campaign opens another
    with FolderLock(out), pytest.raises(FolderLocked, match=re.escape(message)):
        run_campaign(Campaign(str(tree), seed=0, episodes=1), out)
    assert ran == [] and not (out / EPISODES_FILE).exists()
    run_campaign(Campaign(str(tree), seed=0, episodes=1), out)  # released: it runs now
    assert ran == [0]


def test_two_processes_never_run_one_folder(tree, tmp_path):
    out = tmp_path / "campaign"
    out.mkdir()
    holder = os.open(out / LOCK_FILE, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(holder, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running campaign does
        run = cli("eval", str(tree), "--episodes", "1", "--workers", "1", "--out", str(out),
                  "--quiet")
    finally:
        os.close(holder)
    assert run.returncode == 2, run.stderr
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert f"{out}: another campaign is writing in this folder" in run.stderr
    assert not (out / EPISODES_FILE).exists()


def test_a_fault_campaign_locks_its_folder(tmp_path):
    from test_fault_campaign import SMALL_MATRIX, SMALL_TREE

    tree, matrix = tmp_path / "detect.yaml", tmp_path / "matrix.yaml"
    tree.write_text(SMALL_TREE)
    matrix.write_text(SMALL_MATRIX)
    out = tmp_path / "faults"
    out.mkdir()
    with FolderLock(out), pytest.raises(FolderLocked, match=re.escape(str(out))):
        run_fault_campaign(tree, matrix, out, seed=0, episodes=1, workers=1,
                           plugins="builtin")
    assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE]


# -- 8: the startup rewrite is atomic -------------------------------------------------------


def test_a_crash_during_the_rewrite_leaves_the_old_records_intact(tree, tmp_path, monkeypatch):
    out = tmp_path / "campaign"
    run_campaign(Campaign(str(tree), seed=0, episodes=2), out)
    path = out / EPISODES_FILE
    with path.open("a") as stream:
        stream.write('{"seed": 2, "succ')  # a torn line: the resume rewrites the file
    before = path.read_bytes()
    real_open = io.open

    class DiskFull:
        """A file in the campaign folder that takes half of a write, then fails (a full
        disk; a kill at that moment leaves the same bytes)."""

        def __init__(self, stream):
            self.stream = stream

        def write(self, data):
            self.stream.write(data[: len(data) // 2])
            self.stream.flush()
            raise OSError(errno.ENOSPC, "No space left on device")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.stream.close()

        def __getattr__(self, name):
            return getattr(self.stream, name)

    def failing_open(file, mode="r", *args, **kwargs):
        stream = real_open(file, mode, *args, **kwargs)
        if isinstance(file, str | os.PathLike) and "w" in mode and \
                Path(os.fsdecode(file)).parent == out:
            return DiskFull(stream)
        return stream

    # both: Path.write_text opens through io.open, the rest through the builtin
    monkeypatch.setattr(io, "open", failing_open)
    monkeypatch.setattr(builtins, "open", failing_open)
    with pytest.raises(UsageError, match=re.escape(f"{path}: cannot write (the previous file "
                                                   f"is kept): No space left on device")):
        run_campaign(Campaign(str(tree), seed=0, episodes=3), out)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(p.name for p in out.iterdir() if p.name.endswith(".tmp")) == []
    summary = run_campaign(Campaign(str(tree), seed=0, episodes=3), out, warn=lambda m: None)
    assert summary["episodes"] == 3


# -- 9: the identity covers includes, weights and plugins ------------------------------------


def test_a_changed_included_file_is_another_campaign(tmp_path):
    (tmp_path / "part.yaml").write_text("version: 1\nroot:\n  wait: {ticks: 2}\n")
    main = tmp_path / "main.yaml"
    main.write_text(SHORT_TREE.replace("  wait: {ticks: 2}", "  include: part.yaml"))
    out = tmp_path / "campaign"
    run_campaign(Campaign(str(main), seed=0, episodes=1), out)
    run_campaign(Campaign(str(main), seed=0, episodes=1), out)  # unchanged: resumes
    (tmp_path / "part.yaml").write_text("version: 1\nroot:\n  wait: {ticks: 3}\n")
    with pytest.raises(UsageError, match=r"holds another campaign \(included files, expanded "
                       r"tree differ\); use another --out or --overwrite"):
        run_campaign(Campaign(str(main), seed=0, episodes=1), out)


def test_a_folder_of_the_first_records_format_is_refused(tree, tmp_path):
    out = tmp_path / "campaign"
    out.mkdir()
    (out / EPISODES_FILE).write_text(json.dumps({"type": "campaign",
                                                 "format": "bt-assembly-campaign/1"}) + "\n")
    with pytest.raises(UsageError, match=r'another campaign \(records format '
                       r'"bt-assembly-campaign/1"; this version writes bt-assembly-campaign/2\)'):
        run_campaign(Campaign(str(tree), seed=0, episodes=1), out)


WEIGHTS_TREE = SHORT_TREE.replace("root:", "plugins:\n  slip_detector: {name: heuristic, params: "
                                  "{weights: WEIGHTS}}\nroot:")


def test_changed_weights_are_another_campaign(tmp_path):
    weights = tmp_path / "heuristic.json"
    shutil.copy(slip_detector.shipped_weights_dir() / "heuristic.json", weights)
    tree = tmp_path / "guarded.yaml"
    tree.write_text(WEIGHTS_TREE.replace("WEIGHTS", str(weights)))
    out = tmp_path / "campaign"
    run_campaign(Campaign(str(tree), seed=0, episodes=1), out)
    data = json.loads(weights.read_text())
    weights.write_text(json.dumps({**data, "stable_gradient_n_s": data["stable_gradient_n_s"] + 1}))
    with pytest.raises(UsageError, match=r"another campaign \(weights files differ\)"):
        run_campaign(Campaign(str(tree), seed=0, episodes=1), out)


def test_shipped_weights_are_resolved_for_the_identity(tmp_path, monkeypatch, registry):
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    for name in ("heuristic_task.json", "heuristic_task.meta.json", "heuristic.json"):
        shutil.copy(slip_detector.shipped_weights_dir() / name, shipped / name)
    monkeypatch.setattr(slip_detector, "shipped_weights_dir", lambda: shipped)
    tree = tmp_path / "guarded.yaml"
    tree.write_text(WEIGHTS_TREE.replace("WEIGHTS", '"shipped:task"'))
    header = Campaign(str(tree), 0, 1).header(registry)
    assert sorted(Path(p).name for p in header["weights_files"]) == [
        "heuristic_task.json", "heuristic_task.meta.json"]
    (shipped / "heuristic_task.json").write_text((shipped / "heuristic.json").read_text())
    assert Campaign(str(tree), 0, 1).header(registry)["weights_sha256"] != \
        header["weights_sha256"]


def test_the_vision_detectors_default_weights_are_in_the_identity(registry):
    header = Campaign(str(REPO / "trees" / "assembly.yaml"), 0, 1).header(registry)
    names = sorted(Path(p).name for p in header["weights_files"])
    # the guard's ensemble: its members and its elsewhere member (the zoo CNN) alike
    assert names == ["block_obb.json", "block_obb.pt", "cnn_zoo.meta.json", "cnn_zoo.pt",
                     "lstm_task.meta.json", "lstm_task.pt", "lstm_task_gradient.meta.json",
                     "lstm_task_gradient.pt"]


def test_another_plugin_version_is_another_campaign(tree, tmp_path, monkeypatch, registry):
    out = tmp_path / "campaign"
    run_campaign(Campaign(str(tree), seed=0, episodes=1), out)
    upgraded = copy.copy(registry)  # the same plugins, one of them in another version
    upgraded.plugins = {name: dataclasses.replace(info, version="9.9") if name == "scenes"
                        else info for name, info in registry.plugins.items()}
    monkeypatch.setattr(campaign_module, "process_registry", lambda plugins=None: upgraded)
    with pytest.raises(UsageError, match=r"another campaign \(plugin versions differ\)"):
        run_campaign(Campaign(str(tree), seed=0, episodes=1), out)


# -- 10: workers are bounded by the cores and the memory -------------------------------------


def test_more_workers_than_cores_is_refused():
    cores = usable_cores()
    with pytest.raises(UsageError, match=f"--workers {cores + 1}: more workers than the "
                       f"{cores} cores"):
        local_workers(cores + 1)
    assert local_workers(1) == 1


def test_workers_are_capped_by_the_available_memory(monkeypatch):
    monkeypatch.setattr(campaign_module, "usable_cores", lambda: 8)
    monkeypatch.setattr(campaign_module, "available_memory",
                        lambda: int(2.5 * WORKER_MEMORY_BYTES))
    warnings: list[str] = []
    assert local_workers(0, warnings.append) == 2
    assert local_workers(8, warnings.append) == 2
    assert local_workers(2, warnings.append) == 2
    assert len(warnings) == 2 and "running 2" in warnings[0]
    monkeypatch.setattr(campaign_module, "available_memory", lambda: None)
    assert local_workers(0) == 8
    monkeypatch.setattr(campaign_module, "available_memory", lambda: 1)
    assert local_workers(0, warnings.append) == 1  # always at least one


def test_eval_with_too_many_workers_stops_before_any_work(tree, tmp_path, capsys):
    out = tmp_path / "campaign"
    run = eval_main(capsys, str(tree), "--workers", "64000", "--out", str(out))
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "--workers 64000: more workers than" in run.stderr
    assert not out.exists()


# -- 11: outputs are checked before the first episode ----------------------------------------


def test_an_unwritable_out_folder_is_a_clean_error(tree, tmp_path, ran):
    (tmp_path / "file.txt").write_text("a regular file, so nothing can be created under it")
    with pytest.raises(UsageError, match="cannot write"):
        run_campaign(Campaign(str(tree), seed=0, episodes=1), tmp_path / "file.txt" / "out")
    assert ran == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc is Linux's")
def test_eval_into_an_existing_unwritable_folder_is_a_clean_error(tree, capsys):
    run = eval_main(capsys, str(tree), "--episodes", "1", "--workers", "1", "--out", "/proc",
                    "--quiet")
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert "/proc: cannot write: cannot create a file in '/proc'" in run.stderr


@pytest.mark.parametrize("target", ["file.txt/summary.json", "folder"])
def test_an_unwritable_json_output_stops_before_any_episode(tree, tmp_path, target, capsys):
    (tmp_path / "file.txt").write_text("a regular file")
    (tmp_path / "folder").mkdir()
    out = tmp_path / "campaign"
    run = eval_main(capsys, str(tree), "--episodes", "1", "--workers", "1", "--out", str(out),
                    "--json", str(tmp_path / target), "--quiet")
    assert run.returncode == 2
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert f"{tmp_path / target}: cannot write" in run.stderr
    assert not out.exists()  # no episode ran, no folder made


def test_eval_reports_the_records_kept_outside_its_seeds(tree, tmp_path, capsys):
    out = tmp_path / "campaign"
    run_campaign(Campaign(str(tree), seed=0, episodes=3), out)
    with (out / EPISODES_FILE).open("ab") as stream:
        stream.write(b"\xff\xfe garbage\n")
    run = eval_main(capsys, str(tree), "--episodes", "1", "--workers", "1", "--out", str(out),
                    "--quiet", "--json", str(tmp_path / "summary.json"))
    assert run.returncode == 0, run.stderr
    assert run.stderr.startswith(f"bt-assembly: warning: {out / EPISODES_FILE}:5: unreadable "
                                 f"record (not UTF-8 text), moved to ")
    assert run.stderr.count("\n") == 1
    assert "episodes.jsonl also keeps 2 records of seeds 1-2" in run.stdout
    assert len(records(out)) == 3
    assert json.loads((tmp_path / "summary.json").read_text())["episodes"] == 1
