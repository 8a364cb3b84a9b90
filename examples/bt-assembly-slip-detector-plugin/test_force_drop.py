"""The plugin's own tests, written with bt_assembly.testing (run them with `pytest` in this
folder once bt-assembly is installed; bt-assembly's test suite runs them too)."""

import math

import bt_assembly_force_drop

from bt_assembly.testing import recorded_cell_registry, run_tree, slip_events, stream


def test_the_probability_is_the_share_of_the_window_under_the_peak():
    detector = bt_assembly_force_drop.ForceDropDetector(drop=0.2, window_size=4)
    outputs = stream(detector, [5.0, 5.0, 5.0, 5.0, 3.0, 3.0, 3.0])
    assert all(math.isnan(p) for p in outputs[:3]) and outputs[3:] == [0.0, 0.25, 0.5, 0.75]


def test_a_tree_declares_slip_with_it():
    registry = recorded_cell_registry(("force_drop", bt_assembly_force_drop))
    result, records = run_tree("""\
        version: 1
        scene: {name: recorded_cell, params: {readings: [5, 5, 5, 5, 5, 3.5, 3.5, 3.5, 3.5]}}
        plugins:
          slip_detector: {name: force_drop, params: {drop: 0.2, window_size: 4}}
        blackboard: {grasp_settled: true}
        root: {slip_guard: {settle_ticks: 0, lost_fraction: 0, step_fraction: 0}}
        """, registry)
    assert result.outcome == "FAILURE"
    assert [e["data"]["cause"] for e in slip_events(records)] == ["detector"]
