"""The plugin's own tests, written with bt_assembly.testing (run them with `pytest` in this
folder once bt-assembly is installed; bt-assembly's test suite runs them too)."""

from pathlib import Path

import bt_assembly_example

from bt_assembly.testing import events, recorded_cell_registry, run_tree

HERE = Path(__file__).resolve().parent


def test_count_up_runs_until_the_target_then_succeeds():
    registry = recorded_cell_registry(("example", bt_assembly_example))
    result, records = run_tree("""\
        version: 1
        blackboard: {n: 0}
        root: {count_up: {key: n, target: 3}}
        """, registry)
    assert (result.outcome, result.ticks) == ("SUCCESS", 3)
    changed = [r["changed"].get("count_up") for r in records if r.get("type") == "tick"]
    assert changed == ["RUNNING", None, "SUCCESS"]


def test_a_counter_that_is_not_an_integer_fails():
    registry = recorded_cell_registry(("example", bt_assembly_example))
    result, _ = run_tree("""\
        version: 1
        blackboard: {n: three}
        root: {count_up: {key: n}}
        """, registry)
    assert result.outcome == "FAILURE"


def test_the_shipped_tree_counts_to_three():
    registry = recorded_cell_registry(("example", bt_assembly_example))
    result, records = run_tree(HERE / "trees" / "count.yaml", registry)
    assert result.outcome == "SUCCESS"
    assert [e["message"] for e in events(records, "log")] == ["counted to 3"]
