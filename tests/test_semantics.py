"""Composite and decorator semantics, tested with scripted leaves (no world involved)."""

from __future__ import annotations

import textwrap
import types

import pytest

from bt_assembly import hookimpl
from bt_assembly.errors import TreeError
from bt_assembly.testing import recorded_cell_registry, slip_events
from bt_assembly.testing import run_tree as run_harness
from bt_assembly.tree.loader import load_tree_text

from conftest import BelowDetector


def tree(root: str, blackboard: str = "{}") -> str:
    return textwrap.dedent(f"""\
        version: 1
        blackboard: {blackboard}
        root: {root}
        """)


def statuses(records, path):
    """The status of ``path`` after each tick."""
    current, out = "INVALID", []
    for record in records:
        if record.get("type") == "tick":
            current = record["changed"].get(path, current)
            out.append(current)
    return out


def test_sequence_with_memory_resumes_running_child(run_tree):
    result, records = run_tree(tree(
        "{sequence: {memory: true, children: ["
        "{scripted: {name: a, script: success}},"
        "{scripted: {name: b, script: 'running*2,success'}}]}}"))
    assert result.outcome == "SUCCESS"
    assert result.ticks == 3
    # with memory, a is not re-ticked while b runs: it succeeded once and stays SUCCESS
    assert statuses(records, "sequence/a") == ["SUCCESS"] * 3


def test_sequence_fails_at_first_failure_and_skips_the_rest(run_tree):
    result, records = run_tree(tree(
        "{sequence: {memory: false, children: [failure, {scripted: {name: later, "
        "script: success}}]}}"))
    assert result.outcome == "FAILURE"
    assert statuses(records, "sequence/later") == ["INVALID"]


def test_selector_falls_back_to_second_child(run_tree):
    result, _ = run_tree(tree("{selector: {memory: true, children: [failure, success]}}"))
    assert result.outcome == "SUCCESS"


def test_selector_without_memory_preempts_running_lower_priority(run_tree):
    # the first child fails twice, then succeeds: a reactive selector goes back to it and
    # stops the still-running second child
    result, records = run_tree(tree(
        "{selector: {memory: false, children: ["
        "{scripted: {name: high, script: 'failure*2,success'}},"
        "{scripted: {name: low, script: running}}]}}"))
    assert result.outcome == "SUCCESS"
    assert result.ticks == 3
    assert statuses(records, "selector/low") == ["RUNNING", "RUNNING", "INVALID"]


@pytest.mark.parametrize(
    ("policy", "extra", "scripts", "outcome", "ticks"),
    [
        ("success_on_all", "", ["success", "running,success"], "SUCCESS", 2),
        ("success_on_one", "", ["running", "running,success"], "SUCCESS", 2),
        ("success_on_all", "", ["running", "failure"], "FAILURE", 1),
        ("success_on_selected", "selected: [b],", ["running", "running,success"], "SUCCESS", 2),
        ("success_on_selected", "selected: [0],", ["running*3,success", "success"], "SUCCESS", 4),
    ],
)
def test_parallel_policies(run_tree, policy, extra, scripts, outcome, ticks):
    children = ", ".join(f"{{scripted: {{name: {n}, script: '{s}'}}}}"
                         for n, s in zip("ab", scripts, strict=True))
    root = f"{{parallel: {{policy: {policy}, {extra} children: [{children}]}}}}"
    result, _ = run_tree(tree(root))
    assert (result.outcome, result.ticks) == (outcome, ticks)


def test_retry_reruns_a_failing_child_until_the_limit(run_tree):
    ok, _ = run_tree(tree("{retry: {num_failures: 3, child: {scripted: "
                          "{script: 'failure,failure,success'}}}}"))
    assert (ok.outcome, ok.ticks) == ("SUCCESS", 3)
    exhausted, _ = run_tree(tree("{retry: {num_failures: 2, child: failure}}"))
    assert (exhausted.outcome, exhausted.ticks) == ("FAILURE", 2)


def test_repeat_needs_n_successes_and_fails_through(run_tree):
    result, _ = run_tree(tree("{repeat: {num_success: 3, child: success}}"))
    assert (result.outcome, result.ticks) == ("SUCCESS", 3)
    result, _ = run_tree(tree("{repeat: {num_success: 3, child: failure}}"))
    assert (result.outcome, result.ticks) == ("FAILURE", 1)


def test_timeout_counts_simulated_time(run_tree):
    # 0.2 s at 50 ms per tick: the child runs on ticks 0-3 and is cut off on tick 4
    result, records = run_tree(tree("{timeout: {seconds: 0.2, child: running}}"))
    assert (result.outcome, result.ticks) == ("FAILURE", 5)
    last = [r for r in records if r.get("type") == "tick"][-1]
    assert last["feedback"]["timeout"] == "timed out after 0.2 s"
    finished, _ = run_tree(tree("{timeout: {seconds: 1.0, child: {scripted: "
                                "{script: 'running,success'}}}}"))
    assert (finished.outcome, finished.ticks) == ("SUCCESS", 2)


@pytest.mark.parametrize(
    ("decorator", "child", "outcome"),
    [
        ("inverter", "success", "FAILURE"),
        ("inverter", "failure", "SUCCESS"),
        ("failure_is_success", "failure", "SUCCESS"),
        ("success_is_failure", "success", "FAILURE"),
        ("running_is_failure", "running", "FAILURE"),
        ("running_is_success", "running", "SUCCESS"),
    ],
)
def test_status_mapping_decorators(run_tree, decorator, child, outcome):
    result, _ = run_tree(tree(f"{{{decorator}: {{child: {child}}}}}"))
    assert result.outcome == outcome


def test_one_shot_keeps_its_first_result(run_tree):
    # repeat the one_shot: its child would fail the second time, but the shot is spent
    result, _ = run_tree(tree(
        "{repeat: {num_success: 3, child: {one_shot: {child: "
        "{scripted: {name: once, script: 'success,failure'}}}}}}"))
    assert result.outcome == "SUCCESS"


def test_eternal_guard_preempts_when_condition_fails(run_tree):
    text = tree(
        "{parallel: {policy: success_on_one, children: ["
        "{sequence: {memory: true, children: [{wait: {ticks: 2}}, "
        "{set_blackboard: {key: ok, value: false}}, running]}},"
        "{eternal_guard: {condition: {check_blackboard: {key: ok, op: truthy}}, "
        "child: {scripted: {name: work, script: running}}}}]}}",
        blackboard="{ok: true}",
    )
    result, records = run_tree(text)
    # wait succeeds on tick 2 and the sequence clears 'ok' in the same tick; the guard,
    # ticked next in that tick, preempts its running child at once
    assert result.outcome == "FAILURE"
    assert result.ticks == 3
    assert statuses(records, "parallel/eternal_guard/work")[-1] == "INVALID"


def test_wait_ticks_and_seconds(run_tree):
    result, _ = run_tree(tree("{wait: {ticks: 3}}"))
    assert result.ticks == 4  # started on tick 0, three ticks later it is over
    result, _ = run_tree(tree("{wait: {seconds: 0.5}}"))
    assert result.ticks == 11


def test_blackboard_set_check_and_references(run_tree):
    text = tree(
        "{sequence: {memory: true, children: ["
        "{set_blackboard: {key: grip, value: '{firm}'}},"
        "{check_blackboard: {key: grip, op: '>=', value: '{gentle}'}},"
        "{log: {message: 'grip {grip} N'}}]}}",
        blackboard="{firm: 14.0, gentle: 3.5}",
    )
    result, records = run_tree(text)
    assert result.outcome == "SUCCESS"
    changes = [r["blackboard"] for r in records if r.get("type") == "tick"]
    assert changes[0] == {"grip": 14.0}
    events = [e for r in records if r.get("type") == "tick" for e in r["events"]]
    assert events[0]["message"] == "grip 14.0 N"


def test_check_blackboard_fails_cleanly_on_incomparable_values(run_tree):
    result, _ = run_tree(tree("{check_blackboard: {key: a, op: '<', value: 3}}",
                                    blackboard="{a: text}"))
    assert result.outcome == "FAILURE"
    assert result.faults == []


def test_templates_take_format_specs_and_show_floats_without_binary_noise(run_tree):
    text = tree(
        "{log: {message: 'grip {grip:.1f} N, {grip} N, {firm} N, {who:>6}|'}}",
        blackboard="{grip: 5.6850000000000005, firm: 14.0, who: black}",
    )
    _, records = run_tree(text)
    events = [e for r in records if r.get("type") == "tick" for e in r["events"]]
    assert events[0]["message"] == "grip 5.7 N, 5.685 N, 14.0 N,  black|"


def test_a_list_item_may_be_a_blackboard_reference(run_tree):
    text = tree(
        "{sequence: {memory: true, children: ["
        "{set_blackboard: {key: pair, value: ['{first}', blue]}},"
        "{check_blackboard: {key: pair, op: '==', value: [red, blue]}}]}}",
        blackboard="{first: red}",
    )
    result, _ = run_tree(text)
    assert result.outcome == "SUCCESS"


def test_pre_and_post_conditions(run_tree):
    text = tree(
        "{sequence: {memory: true, children: ["
        "{log: {name: a, message: never, skip_if: 'pushed_m < 0.04'}},"
        "{log: {name: b, message: 'count {count}', on_success: 'count = count + 1; seen = true'}},"
        "{failure: {name: c, success_if: 'count == 1 and seen'}},"
        "{selector: {memory: true, children: ["
        "  {log: {name: d, message: never, skip_if: 'count == 1'}},"
        "  {log: {name: e, message: 'the selector went on'}}]}},"
        "{running: {name: f, while: 'count < 1'}}]}}",
        blackboard="{count: 0, pushed_m: 0.0}")
    result, records = run_tree(text)
    assert result.outcome == "SUCCESS" and result.ticks == 1
    messages = [e["message"] for r in records if r.get("type") == "tick" for e in r["events"]]
    assert messages == ["count 0", "the selector went on"]
    changed = records[1]["changed"]
    # a skipped node reports SUCCESS in a sequence, FAILURE in a selector; success_if ends
    # a failure node with SUCCESS without ticking it
    assert (changed["sequence/a"], changed["sequence/c"], changed["sequence/selector/d"],
            changed["sequence/f"]) == ("SUCCESS", "SUCCESS", "FAILURE", "SUCCESS")
    assert records[1]["blackboard"] == {"count": 1, "seen": True}
    assert records[1]["feedback"]["sequence/a"] == "skipped: skip_if pushed_m < 0.04"


def test_while_halts_a_running_node(run_tree):
    text = tree(
        "{parallel: {policy: success_on_all, children: ["
        "{running: {name: spin, while: 'not stop'}},"
        "{sequence: {memory: true, children: ["
        "  {wait: {ticks: 2}}, {set_blackboard: {key: stop, value: true}}, running]}}]}}",
        blackboard="{stop: false}")
    result, records = run_tree(text)
    assert result.outcome == "FAILURE" and result.ticks == 4
    assert statuses(records, "parallel/spin") == ["RUNNING"] * 3 + ["FAILURE"]
    assert records[4]["feedback"]["parallel/spin"] == "halted: while not stop is false"


def test_a_condition_that_cannot_be_evaluated_is_a_fault(run_tree):
    result, _ = run_tree(tree("{success: {failure_if: 'grip > 3'}}", blackboard="{grip: firm}"))
    assert result.outcome == "FAILURE"
    assert "'>' not supported" in result.faults[0]["message"]


def test_script_assigns_in_order_and_script_condition_tests(run_tree):
    result, records = run_tree(tree(
        "{sequence: {memory: true, children: ["
        "{script: {code: 'attempts = attempts + 1; firm = attempts > 1; label = \"try \" + grip'}},"
        "{selector: {memory: true, children: ["
        "  {script_condition: {name: is_firm, code: 'firm and label == \"try gentle\"'}},"
        "  {script: {name: bump, code: 'attempts := attempts * 10'}}]}}]}}",
        blackboard="{attempts: 1, grip: gentle}"))
    assert result.outcome == "SUCCESS"
    assert records[1]["blackboard"] == {"attempts": 2, "firm": True, "label": "try gentle"}
    assert records[1]["changed"]["sequence/selector/is_firm"] == "SUCCESS"
    result, records = run_tree(tree(
        "{sequence: {memory: true, children: ["
        "{script_condition: {code: 'attempts > 1'}}, {script: {code: 'never = 1'}}]}}",
        blackboard="{attempts: 1}"))
    assert result.outcome == "FAILURE" and "never" not in records[1]["blackboard"]


def test_a_script_that_cannot_be_evaluated_is_a_fault_and_writes_nothing(run_tree):
    result, records = run_tree(tree(
        "{script: {code: 'a = 1; b = grip + 1'}}", blackboard="{grip: firm}"))
    assert result.outcome == "FAILURE"
    assert "can only concatenate" in result.faults[0]["message"] or \
        "not supported" in result.faults[0]["message"]
    assert "a" not in records[1]["blackboard"]


def test_remap_moves_a_node_types_fixed_keys():
    plugin = types.SimpleNamespace(bt_assembly_register_slip_detectors=hookimpl(
        lambda register: register("below", BelowDetector)))
    text = textwrap.dedent("""\
        version: 1
        scene: {name: recorded_cell, params: {readings: [3.0, 3.0, 3.0, 0.5, 0.5]}}
        plugins:
          slip_detector: below
          slip_aggregator: {name: vote, params: {window: 2, threshold: 2}}
        blackboard: {black_settled: true}
        root:
          selector:
            memory: true
            children:
              - slip_guard:
                  settle_ticks: 0
                  lost_fraction: 0
                  step_fraction: 0
                  remap: {grasp_settled: black_settled, slip_declared: "{black_slip}"}
              - log: {message: "declared {black_slip}"}
        """)
    result, records = run_harness(text, recorded_cell_registry(("below", plugin)))
    assert result.outcome == "SUCCESS" and slip_events(records)
    board = [r for r in records if r.get("type") == "tick"][-1]["blackboard"]
    assert board["black_slip"] is True and "slip_declared" not in board
    assert [e["message"] for r in records if r.get("type") == "tick"
            for e in r["events"] if e["kind"] == "log"] == ["declared True"]


@pytest.mark.parametrize("remap, message", [
    ("{slip_declard: x}", "'slip_guard' reads or writes no key 'slip_declard' (did you mean "
                          "'slip_declared'?)"),
    ("[x]", "'remap' of 'slip_guard' maps the keys it reads or writes"),
    ("{slip_declared: 'not a key'}", "'slip_declared' must name a blackboard key"),
])
def test_a_wrong_remap_is_a_load_error(registry, remap, message):
    text = tree(f"{{slip_guard: {{remap: {remap}}}}}", blackboard="{grasp_settled: true}")
    with pytest.raises(TreeError) as error:
        load_tree_text(text, registry)
    assert message in str(error.value)


def test_a_read_of_a_key_remapped_away_is_unknown(registry):
    text = tree("{sequence: {memory: true, children: ["
                "{slip_guard: {remap: {slip_declared: black_slip}}},"
                "{check_blackboard: {key: slip_declared}}]}}", blackboard="{grasp_settled: true}")
    with pytest.raises(TreeError) as error:
        load_tree_text(text, registry)
    assert "unknown blackboard key 'slip_declared'" in str(error.value)
