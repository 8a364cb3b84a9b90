"""The tick loop: outcomes, contained exceptions, observers, substitutions, run records."""

from __future__ import annotations

import textwrap

import pytest
from py_trees.common import Status

from bt_assembly import Behaviour, Param, hookimpl, load_registry, load_tree_text
from bt_assembly.errors import UsageError
from bt_assembly.runner import Runner
from bt_assembly.tree.builder import Substitution

from conftest import run_text


class Explode(Behaviour):
    """Raise in the chosen lifecycle step."""

    PARAMS = (Param("phase", "str", "Where to raise.", choices=("initialise", "update",
                                                                 "terminate")),)

    def initialise(self):
        if self.params["phase"] == "initialise":
            raise RuntimeError("boom in initialise")

    def update(self):
        if self.params["phase"] == "update":
            raise ValueError("boom in update")
        return Status.SUCCESS

    def terminate(self, new_status):
        if self.params["phase"] == "terminate":
            raise KeyError("boom in terminate")


class NoStatus(Behaviour):
    """Return something that is not a Status."""

    def update(self):
        return "yes"


class ExplodingNodes:
    @hookimpl
    def bt_assembly_register_nodes(self, register):
        register("explode", Explode)
        register("no_status", NoStatus)


@pytest.fixture(scope="module")
def nodes_registry():
    return load_registry("builtin", extra=[("test_nodes", ExplodingNodes())])


def run(registry, text, *, max=100, **options):
    return run_text(registry, textwrap.dedent(text), max_ticks=max, **options)


@pytest.mark.parametrize("phase", ["initialise", "update"])
def test_exception_in_a_behaviour_fails_that_node_and_is_recorded(nodes_registry, phase):
    result, records = run(nodes_registry, f"""\
        version: 1
        root:
          selector:
            memory: true
            children:
              - explode: {{name: bad, phase: {phase}}}
              - log: {{message: fallback ran}}
        """)
    assert result.outcome == "SUCCESS"  # the selector fell back: the runner did not crash
    assert len(result.faults) == 1
    fault = result.faults[0]
    assert fault["node"] == "selector/bad"
    assert f"boom in {phase}" in fault["message"]
    first = records[1]
    assert first["changed"]["selector/bad"] == "FAILURE"
    assert f"boom in {phase}" in first["feedback"]["selector/bad"]


def test_the_debug_switch_prints_a_contained_faults_traceback(nodes_registry, monkeypatch,
                                                              capsys):
    from bt_assembly.errors import DEBUG_ENV

    text = "version: 1\nroot: {explode: {name: bad, phase: update}}\n"
    monkeypatch.delenv(DEBUG_ENV, raising=False)
    run(nodes_registry, text)
    assert "Traceback" not in capsys.readouterr().err
    monkeypatch.setenv(DEBUG_ENV, "1")
    result, _ = run(nodes_registry, text)
    err = capsys.readouterr().err
    assert result.outcome == "FAILURE"  # still contained
    assert "--- bad: exception in update: traceback (BT_ASSEMBLY_DEBUG) ---" in err
    assert "Traceback (most recent call last)" in err and 'raise ValueError("boom in update")' \
        in err


def test_exception_in_terminate_is_recorded_and_the_status_kept(nodes_registry):
    result, _ = run(nodes_registry, "version: 1\nroot: {explode: {phase: terminate}}\n")
    assert result.outcome == "SUCCESS"
    assert "boom in terminate" in result.faults[0]["message"]


def test_update_returning_a_non_status_is_a_fault(nodes_registry):
    result, _ = run(nodes_registry, "version: 1\nroot: no_status\n")
    assert result.outcome == "FAILURE"
    assert "not a Status" in result.faults[0]["message"]


def test_tick_limit(nodes_registry):
    result, records = run(nodes_registry, "version: 1\nroot: running\n", max=7)
    assert (result.outcome, result.ticks, result.exit_code) == ("TICK_LIMIT", 7, 3)
    assert records[-1]["outcome"] == "TICK_LIMIT"


def test_a_raising_observer_is_detached_and_the_run_goes_on(nodes_registry):
    class Bad:
        def on_start(self, header):
            pass

        def on_tick(self, record):
            raise RuntimeError("observer bug")

        def on_end(self, summary):
            pass

    result, records = run(nodes_registry, "version: 1\nroot: {wait: {ticks: 3}}\n",
                          observers=[Bad()])
    assert result.outcome == "SUCCESS"
    assert len([r for r in records if r["type"] == "tick"]) == 4


def test_records_hold_changes_only_and_the_header_holds_the_tree(nodes_registry):
    _, records = run(nodes_registry, """\
        version: 1
        blackboard: {n: 0}
        root:
          sequence:
            memory: true
            children:
              - wait: {ticks: 1}
              - set_blackboard: {key: n, value: 5}
        """)
    header, first, second, end = records
    assert header["type"] == "header" and header["tree"]["root"]["type"] == "sequence"
    assert [n["path"] for n in header["skeleton"]] == ["sequence", "sequence/wait",
                                                        "sequence/set_blackboard"]
    assert header["blackboard"] == {"n": 0}
    assert first["changed"] == {"sequence": "RUNNING", "sequence/wait": "RUNNING"}
    assert first["blackboard"] == {}
    assert second["changed"] == {"sequence": "SUCCESS", "sequence/wait": "SUCCESS",
                                 "sequence/set_blackboard": "SUCCESS"}
    assert second["blackboard"] == {"n": 5}
    assert (second["tick"], second["time_s"]) == (1, 0.05)
    assert end == {"type": "end", "outcome": "SUCCESS", "ticks": 2, "time_s": 0.1, "faults": 0}


def test_same_seed_same_records(nodes_registry):
    text = "version: 1\nroot: {sequence: {memory: true, children: [{wait: {ticks: 2}}, success]}}\n"
    assert run(nodes_registry, text, seed=4)[1] == run(nodes_registry, text, seed=4)[1]


def test_substitution_replaces_a_subtree_and_scripts_the_recovery(registry):
    text = textwrap.dedent("""\
        version: 1
        root:
          selector:
            memory: true
            children:
              - sequence: {name: guarded_push, memory: true, children: [success, running]}
              - log: {name: recover, message: recovering}
        """)
    spec = load_tree_text(text, registry, file="t.yaml")
    sub = Substitution.parse("*/guarded_push=running*2,failure")
    result = Runner(spec, registry, substitutions=[sub]).run(20)
    assert result.outcome == "SUCCESS"
    assert result.ticks == 3
    assert sub.matched == ["selector/guarded_push"]


def test_substitution_matching_nothing_is_an_error(registry):
    spec = load_tree_text("version: 1\nroot: success\n", registry, file="t.yaml")
    with pytest.raises(UsageError, match="matches no node"):
        Runner(spec, registry, substitutions=[Substitution.parse("*/pushh=success")]).run(5)


@pytest.mark.parametrize("text", ["push", "=success", "a=maybe", "a=running*0"])
def test_bad_substitution_text(text):
    with pytest.raises(UsageError):
        Substitution.parse(text)


def test_duplicate_sibling_names_get_distinct_paths(registry):
    spec = load_tree_text("version: 1\nroot: {sequence: {memory: true, children: "
                          "[success, success, success]}}\n", registry, file="t.yaml")
    assert [n.path for n in spec.nodes()] == ["sequence", "sequence/success",
                                              "sequence/success#2", "sequence/success#3"]


def test_observers_chosen_in_the_tree_file_receive_every_tick(registry, tmp_path):
    log = tmp_path / "logs" / "run.jsonl"
    spec = load_tree_text(textwrap.dedent(f"""\
        version: 1
        plugins:
          observers: [{{name: jsonl, params: {{path: "{log}"}}}}]
        root: {{wait: {{ticks: 2}}}}
        """), registry, file="t.yaml")
    assert Runner(spec, registry).run(10).outcome == "SUCCESS"
    lines = log.read_text().splitlines()
    assert len(lines) == 1 + 3 + 1  # header, three ticks, end


def test_observer_parameters_are_checked_at_load_time(registry):
    from bt_assembly.errors import TreeError

    with pytest.raises(TreeError, match="missing required parameter 'path' for observers"):
        load_tree_text("version: 1\nplugins: {observers: [jsonl]}\nroot: success\n",
                       registry, file="t.yaml")


def test_a_substitute_writes_where_the_node_it_replaces_was_remapped(registry):
    text = textwrap.dedent("""\
        version: 1
        blackboard: {grasp_settled: true}
        root:
          sequence:
            memory: true
            children:
              - slip_guard: {remap: {slip_declared: black_slip}}
              - check_blackboard: {key: black_slip, op: truthy}
        """)
    spec = load_tree_text(text, registry, file="t.yaml")
    sub = Substitution("*/slip_guard", "success", {"slip_declared": True})
    assert Runner(spec, registry, substitutions=[sub]).run(5).outcome == "SUCCESS"
