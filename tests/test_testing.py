"""bt_assembly.testing, the harness a plugin's own tests use: the recorded load cell, running a
tree and reading its records, streaming a detector."""

from __future__ import annotations

import math
import types

from bt_assembly import hookimpl
from bt_assembly.slip.aggregators import VoteAggregator
from bt_assembly.testing import (
    RecordedLoadCell,
    events,
    recorded_cell_registry,
    run_tree,
    slip_events,
    stream,
)

from conftest import REPO, BelowDetector


def below_plugin():
    return types.SimpleNamespace(bt_assembly_register_slip_detectors=hookimpl(
        lambda register: register("below", BelowDetector)))


def test_a_guard_declares_on_the_recorded_stream():
    registry = recorded_cell_registry(("below_plugin", below_plugin()))
    result, records = run_tree("""\
        version: 1
        scene: {name: recorded_cell, params: {readings: [3.0, 3.0, 3.0, 3.0, 0.5, 0.5]}}
        plugins:
          slip_detector: below
          slip_aggregator: {name: vote, params: {window: 2, threshold: 2}}
        blackboard: {grasp_settled: true}
        root: {slip_guard: {settle_ticks: 0, lost_fraction: 0, step_fraction: 0}}
        """, registry)
    assert result.outcome == "FAILURE"
    (slip,) = slip_events(records)
    assert slip["data"]["cause"] == "detector" and slip["time_s"] == 0.25
    assert records[0]["type"] == "header" and records[-1]["type"] == "end"
    assert events(records, "log") == []


def test_a_tree_file_runs_too():
    result, records = run_tree(REPO / "trees" / "demo.yaml", recorded_cell_registry())
    assert result.outcome == "SUCCESS" and events(records, "log")


def test_the_recorded_cell_is_time_stamped_and_never_stuck():
    cell = RecordedLoadCell([1.0, 2.0], noise_n=0.01)
    cell.reset(0)
    samples = [cell.load_cell_sample()]
    for _ in range(3):
        cell.step(0.05)
        samples.append(cell.load_cell_sample())
    assert samples == [(0.0, 1.0), (0.05, 2.01), (0.1, 2.0), (0.15000000000000002, 2.01)]
    assert cell.load_cell_history(0.05) == samples[2:]


def test_stream_feeds_a_detector_from_a_reset():
    outputs = stream(BelowDetector(window_size=3), [2.0, 2.0, 0.5, 0.5])
    assert math.isnan(outputs[0]) and math.isnan(outputs[1]) and outputs[2:] == [1.0, 1.0]
    aggregator = VoteAggregator(window=2, threshold=2)
    assert [aggregator.update(p >= 0.5) for p in outputs[2:]] == [False, True]


class RaisingDetector(BelowDetector):
    """A detector whose update raises after its first sample."""

    def update(self, value):
        if getattr(self, "seen", False):
            raise RuntimeError("model file went away")
        self.seen = True
        return super().update(value)


def test_a_fault_names_the_node_types_plugin_and_the_plugin_that_raised():
    plugin = types.SimpleNamespace(bt_assembly_register_slip_detectors=hookimpl(
        lambda register: register("raising", RaisingDetector)))
    result, records = run_tree("""\
        version: 1
        scene: {name: recorded_cell, params: {readings: [3.0, 3.0, 3.0, 3.0]}}
        plugins: {slip_detector: raising}
        blackboard: {grasp_settled: true}
        root: {slip_guard: {settle_ticks: 0}}
        """, recorded_cell_registry(("raising_plugin", plugin)))
    assert result.outcome == "FAILURE"
    (fault,) = events(records, "fault")
    assert fault["message"] == ("exception in update: RuntimeError: model file went away "
                                "(raised in the slip_detector plugin)")
    assert fault["data"]["plugin"] == "slip_detectors"
    assert fault["data"]["raised_in"] == "slip_detector"
