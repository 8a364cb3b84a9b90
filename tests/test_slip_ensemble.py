"""The ``ensemble`` slip detector: combining members' probabilities while streaming and on
windows, its members validated in the tree file like any plugin choice, built by the runner,
and refused where an ensemble makes no sense (training, weights files, nesting)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly import load_tree_text
from bt_assembly.errors import TreeError, UsageError
from bt_assembly.runner import Runner
from bt_assembly.slip.ensemble import EnsembleDetector
from bt_assembly.slip.neural import LstmDetector

from conftest import BelowDetector, Recorder


def stream(detector, readings):
    detector.reset()
    return [detector.update(r) for r in readings]


def test_streaming_mean_and_max_wait_for_every_members_window():
    low = BelowDetector(window_size=2, limit=1.0)
    high = BelowDetector(window_size=4, limit=2.0)
    readings = [3.0, 3.0, 3.0, 3.0, 1.5, 0.5]
    mean = stream(EnsembleDetector([low, high]), readings)
    assert all(math.isnan(p) for p in mean[:3])  # the 4-sample member is not full yet
    assert mean[3:] == [0.0, 0.5, 1.0]
    peak = stream(EnsembleDetector([low, high], combine="max"), readings)
    assert peak[3:] == [0.0, 1.0, 1.0]


def test_windows_are_combined_like_the_stream():
    low, high = BelowDetector(window_size=3, limit=1.0), BelowDetector(window_size=3, limit=2.0)
    windows = np.array([[3.0, 3.0, 3.0], [3.0, 3.0, 1.5], [3.0, 3.0, 0.5]])
    ensemble = EnsembleDetector([low, high], threshold=0.4)
    assert ensemble.predict_proba(windows).tolist() == [0.0, 0.5, 1.0]
    assert ensemble.predict(windows).tolist() == [False, True, True]


def test_the_shipped_guard_pair_streams_their_mean():
    force = LstmDetector(weights="shipped:task")
    gradient = LstmDetector(weights="shipped:task_gradient")
    rng = np.random.default_rng(0)
    readings = 5.0 + 0.05 * rng.standard_normal(40)
    readings[25:] += np.linspace(0.0, 1.0, 15) * np.sin(np.arange(15))  # a slip's ripple
    combined = stream(EnsembleDetector([force, gradient]), readings)
    expected = (np.array(stream(force, readings)) + np.array(stream(gradient, readings))) / 2
    assert np.allclose(combined, expected, equal_nan=True)
    assert not math.isnan(combined[-1])


@pytest.mark.parametrize("members, combine, message", [
    ([], "mean", "at least one member"),
    ([object()], "mean", "lacks reset, update, predict_proba"),
    ([BelowDetector()], "median", "combine must be one of mean, max"),
])
def test_bad_construction_is_a_clear_error(members, combine, message):
    with pytest.raises(ValueError, match=message):
        EnsembleDetector(members, combine=combine)


def test_an_ensemble_streams_and_is_not_a_trainable_detector(tmp_path):
    from bt_assembly.protocols import StreamingSlipDetector
    from bt_assembly.slip_study.training import train_detector

    ensemble = EnsembleDetector([BelowDetector()])
    assert isinstance(ensemble, StreamingSlipDetector)
    assert not any(hasattr(ensemble, name) for name in ("fit", "save", "load"))
    with pytest.raises(UsageError, match="train each of its members"):
        train_detector(EnsembleDetector, "ensemble", data=tmp_path, out=tmp_path / "w.pt")


def guard_tree(detector: str) -> str:
    """A lone guard with ``detector`` (YAML lines), on 3 N for ten periods, then 0.9 N."""
    return f"""
version: 1
scene: {{name: scripted_cell, params: {{readings: {[3.0] * 10 + [0.9] * 30}}}}}
plugins:
  slip_detector:
{detector}
blackboard: {{grasp_settled: true}}
root:
  slip_guard: {{settle_ticks: 0, stuck_samples: 0, step_fraction: 0}}
"""


def test_members_are_validated_with_file_and_line(cell_registry):
    text = guard_tree("""    name: ensemble
    params:
      members:
        - {name: belw}
        - {name: lstm, params: {treshold: 0.3}}
        - ensemble
      combine: mean""")
    with pytest.raises(TreeError) as caught:
        load_tree_text(text, cell_registry, file="ens.yaml")
    message = str(caught.value)
    assert "ens.yaml:9:" in message and "unknown slip detector 'belw'" in message
    assert "did you mean 'below'" in message
    assert "ens.yaml:10:" in message and "unknown parameter 'treshold'" in message
    assert "ens.yaml:11:" in message and "a 'ensemble' cannot be a member" in message


def test_an_empty_member_list_is_a_load_error(cell_registry):
    text = guard_tree("    name: ensemble\n    params: {members: []}")
    with pytest.raises(TreeError, match="needs at least one member"):
        load_tree_text(text, cell_registry, file="ens.yaml")


def test_the_runner_builds_the_members_and_the_guard_uses_them(cell_registry):
    # the load cell reads 3 N for ten periods, then 0.9 N; one member flags under 1 N, the
    # other never (under 0.5 N): the mean is 0.5, flagged at a threshold of 0.5, so the vote
    # declares on its seventh flag
    text = guard_tree("""    name: ensemble
    params:
      members:
        - {name: below, params: {}}
        - {name: below, params: {limit: 0.5}}""")
    spec = load_tree_text(text, cell_registry, file="ens.yaml")
    members = spec.plugins["slip_detector"][0].params["members"]
    assert [m["name"] for m in members] == ["below", "below"]
    recorder = Recorder()
    result = Runner(spec, cell_registry, observers=[recorder]).run(60)
    assert result.outcome == "FAILURE"
    (slip,) = [e for r in recorder.records if r.get("type") == "tick" for e in r["events"]]
    assert slip["kind"] == "slip" and slip["time_s"] == pytest.approx((10 + 6) * 0.05)
