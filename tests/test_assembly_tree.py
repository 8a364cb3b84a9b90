"""trees/assembly.yaml end to end: the README's demo command, the recovery branch by
substitution, and the variants."""

from __future__ import annotations

import json

import pytest

from bt_assembly import load_tree
from bt_assembly.episode import run_episode
from bt_assembly.resources import builtin_trees

from conftest import cli

VARIANTS = ["assembly", "assembly_oracle", "assembly_no_guard", "assembly_firm",
            *(f"assembly_{d}" for d in ("heuristic", "svm", "random_forest", "rnn", "cnn")),
            "assembly_paper"]


def test_the_demo_command_runs_the_task_to_success_and_leaves_log_and_plot(tmp_path):
    log, plot = tmp_path / "run.jsonl", tmp_path / "fig9.png"
    ran = cli("run", "assembly", "--seed", "1", "--log", str(log), "--plot", str(plot))
    assert ran.returncode == 0, ran.stdout + ran.stderr
    out = ran.stdout
    for expected in ("[detection]", "found black", "[slip]", "slip declared",
                     "corrective_action", "outcome: SUCCESS"):
        assert expected in out, expected
    assert plot.stat().st_size > 10_000
    records = [json.loads(line) for line in log.read_text().splitlines()]
    ticks = [r for r in records if r["type"] == "tick"]
    assert {"load_cell_n", "tcp_m", "heavy_displacement_m"} <= set(ticks[-1]["world"])
    assert any(r["blackboard"].get("slip_declared") for r in ticks)
    assert ticks[-1]["world"]["heavy_displacement_m"] > 0.04


def test_the_recovery_branch_by_substitution(tmp_path):
    # the guard "declares" after 1 s of pushing: release, back off, regrip and finish run
    log = tmp_path / "run.jsonl"
    ran = cli("run", "assembly_oracle", "--seed", "2", "--quiet", "--log", str(log),
              "--substitute", "*/guarded_push/slip_guard=running*20,failure")
    assert ran.returncode == 0, ran.stdout + ran.stderr
    changed = {}
    for line in log.read_text().splitlines():
        changed.update(json.loads(line).get("changed", {}))
    recovery = "assembly/push_with_recovery/corrective_action"
    for step in ("release", "back_off", "regrip", "finish_push"):
        assert changed[f"{recovery}/{step}"] == "SUCCESS", step


def test_an_episode_is_judged_from_ground_truth():
    result = run_episode(builtin_trees()["assembly_oracle"], 1)
    assert result.success, result
    assert result.true_slips == 1 and result.slips_detected == 1
    assert result.false_declarations == 0 and result.corrective_actions == 1
    assert 0 < result.detection_latency_s[0] < 1.5
    assert result.checks == {"latched": True, "pushed": True, "not_dropped": True,
                             "slips_caught": True}


@pytest.mark.parametrize("name", VARIANTS)
def test_every_variant_loads(registry, name):
    spec = load_tree(builtin_trees()[name], registry)
    assert spec.scene.name == "assembly"


def test_the_papers_configuration_is_model_1_and_the_vote_alone(registry):
    """trees/assembly_paper.yaml: the rig-trained LSTM (Model 1), 7 of 10, no step, lost-grasp
    or history check; the rest of the task (its recovery included) is assembly.yaml's."""
    paper = load_tree(builtin_trees()["assembly_paper"], registry)
    shipped = load_tree(builtin_trees()["assembly"], registry)
    (detector,) = paper.plugins["slip_detector"]
    (vote,) = paper.plugins["slip_aggregator"]
    assert (detector.name, detector.params["weights"]) == ("lstm", "shipped")
    assert (vote.name, vote.params) == ("vote", {"window": 10, "threshold": 7})
    (guard,) = [node for node in paper.root.walk() if node.type == "slip_guard"]
    assert (guard.params["step_fraction"], guard.params["lost_fraction"],
            guard.params["history_s"]) == (0.0, 0.0, 0.0)

    def shape(spec):
        return [(node.path, node.type) for node in spec.root.walk()]

    assert shape(paper) == shape(shipped)
