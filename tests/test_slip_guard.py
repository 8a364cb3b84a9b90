"""The slip_guard node against a scripted load cell: inactive without a settled grasp, resets
on every new grasp, declares slip through the tree's aggregator, and fails safe on a broken
sensor."""

from __future__ import annotations

import math

import pytest

from bt_assembly import load_tree_text
from bt_assembly.runner import Runner

from conftest import Recorder


def run_guard(registry, readings, *, settled=True, aggregator="", max_ticks=60, stuck=0,
              step=0.0, step_samples=1):
    """Run a lone guard on scripted readings (noise-free, so stuck detection is off unless
    ``stuck`` is given; the scripted steps are the detector's cue, so the force-step check is
    off unless ``step`` is given)."""
    text = f"""
version: 1
scene: {{name: scripted_cell, params: {{readings: {list(readings)}}}}}
plugins:
  slip_detector: below
{aggregator}
blackboard: {{grasp_settled: {str(settled).lower()}}}
root:
  slip_guard: {{settle_ticks: 0, stuck_samples: {stuck}, step_fraction: {step},
               step_samples: {step_samples}}}
"""
    spec = load_tree_text(text, registry, file="guard.yaml")
    recorder = Recorder()
    result = Runner(spec, registry, observers=[recorder]).run(max_ticks)
    events = [e for r in recorder.records if r.get("type") == "tick" for e in r["events"]]
    return result, events


def test_steady_force_never_declares_slip(cell_registry):
    result, events = run_guard(cell_registry, [2.0] * 80)
    assert result.outcome == "TICK_LIMIT"
    assert events == []


def test_vote_declares_on_the_seventh_flag(cell_registry):
    readings = [2.0] * 10 + [0.9] * 30
    result, events = run_guard(cell_registry, readings)
    assert result.outcome == "FAILURE"
    (slip,) = [e for e in events if e["kind"] == "slip"]
    # the detector flags from the first low sample (tick 10); the vote needs 7 flags
    assert slip["time_s"] == pytest.approx((10 + 6) * 0.05)


def test_cusum_from_the_tree_file_declares_sooner(cell_registry):
    readings = [2.0] * 10 + [0.9] * 30
    _, events = run_guard(cell_registry, readings, aggregator=(
        "  slip_aggregator: {name: cusum, params: {drift: 0.5, threshold: 2.0}}"))
    (slip,) = [e for e in events if e["kind"] == "slip"]
    assert slip["time_s"] == pytest.approx((10 + 3) * 0.05)


def test_losing_the_squeeze_is_a_lost_grasp_declared_at_once(cell_registry):
    readings = [2.0] * 10 + [0.3] * 30
    result, events = run_guard(cell_registry, readings)
    assert result.outcome == "FAILURE"
    (slip,) = events
    assert slip["kind"] == "slip" and slip["data"]["cause"] == "grasp_lost"
    assert slip["time_s"] == pytest.approx(10 * 0.05)
    assert "grasp lost: the load cell reads 0.30 N, under 0.3 of the 2.00 N" in slip["message"]


def test_a_breakaway_step_is_declared_at_once(cell_registry):
    readings = [2.0] * 10 + [2.5] * 30
    result, events = run_guard(cell_registry, readings, step=0.22)
    assert result.outcome == "FAILURE"
    (slip,) = events
    assert slip["kind"] == "slip" and slip["data"]["cause"] == "force_step"
    assert slip["time_s"] == pytest.approx(10 * 0.05)
    assert "went from 2.00 to 2.50 N in one sample, more than 0.22 of the 2.00 N" \
        in slip["message"]


def test_steps_within_the_fraction_are_left_to_the_detector(cell_registry):
    # 0.4 N steps on a 2 N grip are 20 %: under the 22 % the check needs
    readings = [2.0, 2.4] * 40
    result, events = run_guard(cell_registry, readings, step=0.22)
    assert result.outcome == "TICK_LIMIT"
    assert events == []
    # the same stream with the check off, and a falling step with it on
    assert run_guard(cell_registry, [2.0] * 10 + [2.5] * 30)[0].outcome == "TICK_LIMIT"
    _, events = run_guard(cell_registry, [2.0] * 10 + [1.5] * 30, step=0.22)
    assert [e["data"]["cause"] for e in events] == ["force_step"]


def test_a_step_spread_over_samples_needs_step_samples(cell_registry):
    # a rise of 0.15 N a sample on a 2 N grip: 7.5 % per sample, 22 % over three
    readings = [2.0] * 10 + [2.15, 2.3, 2.45, 2.6] + [2.6] * 20
    assert run_guard(cell_registry, readings, step=0.22)[0].outcome == "TICK_LIMIT"
    result, events = run_guard(cell_registry, readings, step=0.22, step_samples=4)
    assert result.outcome == "FAILURE"
    (slip,) = events
    assert slip["data"]["cause"] == "force_step"
    assert slip["time_s"] == pytest.approx(12 * 0.05)  # 2.45 N, three samples after 2.00 N
    assert "went from 2.00 to 2.45 N within 4 samples, more than 0.22" in slip["message"]
    # two readings back do not see a rise that reaches 22 % only over three
    assert run_guard(cell_registry, readings[:11] + [2.3, 2.45] + [2.45] * 20, step=0.22,
                     step_samples=2)[0].outcome == "TICK_LIMIT"


def test_step_samples_is_checked():
    from bt_assembly.slip.decision import GuardDecision

    for bad in (0, 21, 2.0, True):
        with pytest.raises(ValueError, match="step_samples must be an integer in"):
            GuardDecision(object(), object(), step_samples=bad)


def test_inactive_without_a_settled_grasp(cell_registry):
    result, events = run_guard(cell_registry, [0.1] * 80, settled=False)
    assert result.outcome == "TICK_LIMIT"
    assert events == []


@pytest.mark.parametrize("bad", [math.nan, math.inf, 1e6])
def test_invalid_reading_is_a_sensor_fault_not_no_slip(cell_registry, bad):
    result, events = run_guard(cell_registry, [2.0] * 5 + [bad] * 10)
    assert result.outcome == "FAILURE"
    assert [e["kind"] for e in events] == ["sensor_fault"]
    assert "sensor fault" in events[0]["message"]


def test_repeated_identical_readings_are_a_stuck_sensor(cell_registry):
    readings = [2.0 + 0.01 * (i % 3) for i in range(10)] + [2.5] * 30
    result, events = run_guard(cell_registry, readings, stuck=10)
    assert result.outcome == "FAILURE"
    (fault,) = events
    assert fault["kind"] == "sensor_fault" and "stuck at 2.5 N for 10 samples" in fault["message"]
    assert fault["time_s"] == pytest.approx((10 + 9) * 0.05)


def test_unknown_aggregator_is_a_load_error(cell_registry):
    from bt_assembly.errors import TreeError

    with pytest.raises(TreeError, match=r"slip_aggregator: unknown .*'votes'.*did you mean"):
        load_tree_text("version: 1\nplugins:\n  slip_aggregator: votes\nroot: success\n",
                       cell_registry, file="t.yaml")


def declared_after_a_wait(registry, history_s, settled_at_s):
    """When a guard that starts 1 s into a settled grasp declares on a stream that is slip from
    the start (a 10-sample window)."""
    text = f"""
version: 1
scene: {{name: clocked_cell, params: {{readings: {[0.9] * 80}, noise_n: 0.0}}}}
plugins:
  slip_detector: {{name: below, params: {{window_size: 10}}}}
blackboard: {{grasp_settled: true, grasp_settled_at_s: {settled_at_s}}}
root:
  sequence:
    memory: true
    children:
      - wait: {{seconds: 1.0}}
      - slip_guard: {{settle_ticks: 0, stuck_samples: 0, step_fraction: 0,
                     history_s: {history_s}}}
"""
    spec = load_tree_text(text, registry, file="history.yaml")
    recorder = Recorder()
    Runner(spec, registry, observers=[recorder]).run(80)
    (slip,) = [e for r in recorder.records if r.get("type") == "tick" for e in r["events"]
               if e["kind"] == "slip"]
    return slip["time_s"]


def test_the_first_window_is_filled_from_the_stream_since_the_grasp_settled(cell_registry):
    empty = declared_after_a_wait(cell_registry, history_s=0.0, settled_at_s=0.0)
    full = declared_after_a_wait(cell_registry, history_s=1.0, settled_at_s=0.0)
    # nine earlier samples complete the first window: the vote starts nine samples sooner
    assert empty - full == pytest.approx(9 * 0.05)
    # the grasp settled 0.2 s before the guard started: only the samples after it count
    # (0.85, 0.90 and 0.95 s)
    recent = declared_after_a_wait(cell_registry, history_s=1.0, settled_at_s=0.8)
    assert empty - recent == pytest.approx(3 * 0.05)

