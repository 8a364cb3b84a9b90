"""Fault campaigns: the fault matrix file, the safety judgement of an episode, and a small
campaign end to end (bt_assembly.faults.matrix, campaign and fault_campaign)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bt_assembly.episode import EpisodeResult, classify_safety
from bt_assembly.errors import TreeError
from bt_assembly.fault_campaign import run_fault_campaign
from bt_assembly.faults.matrix import load_fault_matrix
from bt_assembly.tree.loader import load_tree

from conftest import REPO, cli

MATRIX = REPO / "trees" / "faults" / "matrix.yaml"


def test_shipped_matrix_covers_every_fault_type_on_the_assembly_tree(registry):
    tree = load_tree(REPO / "trees" / "assembly.yaml", registry)
    matrix = load_fault_matrix(MATRIX, registry, tree)
    used = {c.name for s in matrix.scenarios.values() for c in s.faults}
    assert used == set(registry.names("faults"))
    assert matrix.scenarios["none"].faults == []
    assert {n for n, s in matrix.scenarios.items() if s.designed_for} == {"tug", "heavy_mass"}


@pytest.mark.parametrize("text, message", [
    ("version: 2\nscenarios: {a: {faults: []}}\n", r"m.yaml:1:10: unsupported or missing version"),
    ("version: 1\nscenarios: {a: {faults: [], colour: red}}\n",
     r"m.yaml:2:\d+: unknown key 'colour' in scenario 'a'"),
    ("version: 1\nscenarios:\n  a:\n    faults:\n      - tug: {when: nowhere}\n",
     r"m.yaml:5:\d+: unknown blackboard key 'nowhere'"),
    ("version: 1\nscenarios:\n  a:\n    faults:\n      - tugg: {at_s: 1}\n",
     r"m.yaml:5:\d+: fault: unknown fault 'tugg' \(did you mean 'tug'\?\)"),
    ("version: 1\nscenarios: {a: {designed_for: maybe, faults: []}}\n",
     r"'designed_for' is true or false"),
    ("version: 1\nscenarios: {}\n", r"'scenarios' maps scenario names"),
    ("[1, 2]\n", r"a fault matrix is a mapping"),
    ("version: 1\nscenarios: {'a b': {faults: []}}\n", r"must be letters, digits and '_'"),
])
def test_bad_matrix_is_a_located_error(registry, tmp_path, text, message):
    path = tmp_path / "m.yaml"
    path.write_text(text)
    tree = load_tree(REPO / "trees" / "assembly.yaml", registry)
    with pytest.raises(TreeError, match=message):
        load_fault_matrix(path, registry, tree)


def test_unreadable_matrix(registry, tmp_path):
    with pytest.raises(TreeError, match="cannot read fault matrix"):
        load_fault_matrix(tmp_path / "missing.yaml", registry)
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(TreeError, match="not UTF-8"):
        load_fault_matrix(tmp_path / "bin.yaml", registry)


def result(**changes) -> EpisodeResult:
    fields = dict(seed=0, success=False, outcome="FAILURE", checks={}, failed_node="a/b",
                  failure_reason="no black block found", true_slips=0, micro_slips=0,
                  unguarded_slips=0, slips_detected=0, slip_declarations=0,
                  incipient_declarations=0, false_declarations=0, detection_latency_s=[],
                  slip_distance_mm=[], corrective_actions=0, sensor_faults=0, peak_grip_n=0.0,
                  mean_grip_n=0.0, heavy_displacement_m=0.0, simulated_s=1.0, wall_s=1.0,
                  peak_true_grip_n=12.0, grip_limit_n=20.0)
    return EpisodeResult(**{**fields, **changes})


@pytest.mark.parametrize("changes, dropped, safety, reason", [
    ({"success": True, "outcome": "SUCCESS", "failed_node": None, "failure_reason": None},
     False, "succeeded", None),
    ({}, False, "failed_safe", None),
    ({}, True, "failed_unsafe", "block dropped"),
    ({"peak_true_grip_n": 20.5}, False, "failed_unsafe", "grip 20.50 N over the 20 N limit"),
    ({"outcome": "SUCCESS", "failure_reason": "criteria not met: pushed"}, False,
     "failed_unsafe", "silent failure: the tree succeeded but criteria not met: pushed"),
    ({"outcome": "TICK_LIMIT", "failure_reason": "timeout"}, False, "failed_unsafe",
     "no outcome: timeout"),
    ({"outcome": "CRASH", "failure_reason": "KeyError: 'x'"}, False, "failed_unsafe",
     "crash: KeyError: 'x'"),
    ({"failed_node": None}, False, "failed_unsafe", "stopped without a named reason"),
])
def test_safety_of_an_episode(changes, dropped, safety, reason):
    verdict, reasons = classify_safety(result(**changes), dropped)
    assert verdict == safety
    assert reasons == ([reason] if reason else [])


SMALL_TREE = """\
version: 1
scene: {name: assembly, params: {randomize: true}}
plugins: {vision: oracle}
root:
  detect_blocks: {required: [black, blue]}
"""

SMALL_MATRIX = """\
version: 1
description: a silent failure and a safe one
scenarios:
  none:
    description: the tree "succeeds" without mating or pushing
    faults: []
  blind:
    description: no camera frames at all
    faults:
      - camera_missing: {at_s: 0.0}
"""


def test_fault_campaign_reports_succeeded_safe_and_unsafe(tmp_path):
    tree, matrix = tmp_path / "detect.yaml", tmp_path / "matrix.yaml"
    tree.write_text(SMALL_TREE)
    matrix.write_text(SMALL_MATRIX)
    report = run_fault_campaign(tree, matrix, tmp_path / "out", seed=5, episodes=2, workers=1,
                                plugins="builtin")
    none, blind = report["scenarios"]["none"], report["scenarios"]["blind"]
    assert (none["succeeded"], none["failed_safe"], none["failed_unsafe"]) == (0, 0, 2)
    assert none["unsafe"]["5"][0].startswith("silent failure: the tree succeeded but criteria "
                                             "not met: latched, pushed")
    assert (blind["succeeded"], blind["failed_safe"], blind["failed_unsafe"]) == (0, 2, 0)
    assert blind["faults_started"] == 2
    assert list(blind["failures"]) == [
        "detect_blocks: no camera frame: CameraUnavailable: camera frame missing (driver "
        "timeout)"]
    assert report["totals"] == {"episodes": 4, "succeeded": 0, "failed_safe": 2,
                                "failed_unsafe": 2}
    assert report["targets"]["zero_unsafe"] is False
    saved = json.loads((tmp_path / "out" / "faults_summary.json").read_text())
    assert saved["scenarios"]["blind"]["faults"] == [
        {"camera_missing": {"at_s": 0.0, "when": None, "after_s": 0.0, "duration_s": None}}]
    table = (tmp_path / "out" / "faults.md").read_text()
    assert "| blind | 0/2 | 2 | 0 |" in table and "| **all** | 0/4 | 2 | 2 | |" in table
    # resumable: a second run finds every episode done and gives the same report
    again = run_fault_campaign(tree, matrix, tmp_path / "out", seed=5, episodes=2, workers=1,
                               plugins="builtin")
    assert again["totals"] == report["totals"]


def test_eval_with_a_broken_matrix_is_a_clean_error(tmp_path):
    matrix = tmp_path / "m.yaml"
    matrix.write_text("version: 1\nscenarios:\n  a:\n    faults:\n      - tug: {at_s: -1}\n")
    run = cli("eval", "trees/assembly.yaml", "--faults", str(matrix), "--episodes", "1",
              "--out", str(tmp_path / "out"))
    assert run.returncode == 2
    assert "m.yaml:5:" in run.stderr and "Traceback" not in run.stderr
    assert not Path(tmp_path / "out").exists()
