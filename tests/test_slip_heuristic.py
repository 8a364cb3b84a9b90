"""The gradient heuristic: fit, batch vs streaming, weights files that cannot run code."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from bt_assembly import load_registry, load_tree_text
from bt_assembly.slip.detector import WeightsError
from bt_assembly.slip.heuristic import GradientHeuristic
from bt_assembly.slip.windows import sliding_windows


def trace(seed=0):
    """Stable grasp with 0.01 N noise, then a 0.5 N drop over 3 samples (a slip signature)."""
    rng = np.random.default_rng(seed)
    force = 4.0 + 0.01 * rng.standard_normal(120)
    force[80:83] -= [0.15, 0.3, 0.5]
    force[83:] -= 0.5
    return force


def test_fit_sets_three_times_the_largest_stable_gradient_and_detects_the_drop():
    force = trace()
    windows = sliding_windows(force)
    labels = np.zeros(len(windows), dtype=int)
    labels[61:] = 1  # windows ending at sample 80 or later contain the drop
    detector = GradientHeuristic()
    detector.fit(windows, labels)
    stable_gradient = np.abs(np.diff(force[:80])).max() * 20
    assert detector.threshold_n_s == pytest.approx(3 * stable_gradient, rel=1e-6)
    flags = detector.predict(windows)
    assert not flags[:61].any()
    assert flags[61:81].all()  # every window that holds the drop


def test_streaming_matches_batch_and_starts_with_nan():
    force = trace(1)
    detector = GradientHeuristic(threshold_n_s=2.0)
    streamed = [detector.update(f) for f in force]
    assert all(math.isnan(p) for p in streamed[:19])
    batch = detector.predict_proba(sliding_windows(force))
    np.testing.assert_allclose(streamed[19:], batch)
    detector.reset()
    assert math.isnan(detector.update(4.0))


def test_save_load_round_trip_gives_identical_predictions(tmp_path):
    detector = GradientHeuristic(threshold_n_s=1.7, factor=2.5)
    path = tmp_path / "heuristic.json"
    detector.save(path)
    loaded = GradientHeuristic.load(path)
    windows = sliding_windows(trace(2))
    np.testing.assert_array_equal(loaded.predict_proba(windows), detector.predict_proba(windows))
    assert GradientHeuristic(weights=str(path)).threshold_n_s == 1.7


class Evil:
    def __reduce__(self):
        return (exec, ("raise SystemExit('pwned')",))


def test_a_pickle_in_place_of_weights_is_refused(tmp_path):
    path = tmp_path / "weights.json"
    path.write_bytes(pickle.dumps(Evil()))
    with pytest.raises(WeightsError, match="pickles and other formats are refused"):
        GradientHeuristic.load(path)


def test_wrong_or_corrupt_weights_are_clear_errors(tmp_path):
    other = tmp_path / "other.json"
    other.write_text('{"format": "bt-assembly-slip-lstm/1"}')
    with pytest.raises(WeightsError, match="expected 'bt-assembly-slip-heuristic/1'"):
        GradientHeuristic.load(other)
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "bt-assembly-slip-heuristic/1", "window_size": 20}')
    with pytest.raises(WeightsError, match="malformed"):
        GradientHeuristic.load(broken)
    with pytest.raises(WeightsError, match="cannot read"):
        GradientHeuristic.load(tmp_path / "missing.json")


def test_sensor_faults_are_errors_not_no_slip():
    detector = GradientHeuristic(threshold_n_s=1.0)
    with pytest.raises(ValueError, match="not finite"):
        detector.update(float("nan"))
    with pytest.raises(ValueError, match="NaN or infinite"):
        detector.predict_proba(np.full((1, 20), np.inf))


def test_the_plugin_is_chosen_from_a_tree_file(tmp_path):
    registry = load_registry("builtin")
    assert "heuristic" in registry.names("slip_detectors")
    spec = load_tree_text("version: 1\nplugins: {slip_detector: {name: heuristic, params: "
                          "{factor: 3.0}}}\nroot: success\n", registry, file="t.yaml")
    assert spec.plugins["slip_detector"][0].params == {"weights": "shipped", "factor": 3.0}
