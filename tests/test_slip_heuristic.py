"""The gradient heuristic: calibration on clean stretches (per set) or per grasp, the tree's
factor, batch vs streaming, old and new weights files, and files that cannot run code."""

from __future__ import annotations

import json
import math
import pickle
from types import SimpleNamespace

import numpy as np
import pytest

from bt_assembly import load_registry, load_tree_text
from bt_assembly.errors import TreeError
from bt_assembly.runner import Runner
from bt_assembly.slip.detector import WeightsError, shipped_weights_dir
from bt_assembly.slip.heuristic import (
    FORMAT_V1,
    MIN_STABLE_GRADIENT_N_S,
    GradientHeuristic,
)
from bt_assembly.slip.windows import sliding_windows
from bt_assembly.slip_study.training import fit_labels, record_near_slip, windowed

from conftest import Recorder


def trace(seed=0):
    """Stable grasp with 0.01 N noise, then a 0.5 N drop over 3 samples (a slip signature)."""
    rng = np.random.default_rng(seed)
    force = 4.0 + 0.01 * rng.standard_normal(120)
    force[80:83] -= [0.15, 0.3, 0.5]
    force[83:] -= 0.5
    return force


def stable_gradient(force):
    return float(np.abs(np.diff(force)).max() * 20)


def test_fit_sets_three_times_the_largest_stable_gradient_and_detects_the_drop():
    force = trace()
    windows = sliding_windows(force)
    labels = np.zeros(len(windows), dtype=int)
    labels[61:] = 1  # windows ending at sample 80 or later contain the drop
    detector = GradientHeuristic()
    detector.fit(windows, labels)
    assert detector.stable_gradient_n_s == pytest.approx(stable_gradient(force[:80]), rel=1e-6)
    assert detector.threshold_n_s == pytest.approx(3 * stable_gradient(force[:80]), rel=1e-6)
    assert detector.calibration_windows == 61
    flags = detector.predict(windows)
    assert not flags[:61].any()
    assert flags[61:81].all()  # every window that holds the drop


def one_grasp_dataset():
    """A dataset of one grasp: stable, the force already falling 0.3 N a sample in the 4
    samples before the relative motion passes 1 mm/s (a slip's start), sliding for 6 samples
    (so rel-motion(10) tags no window slip), stable again."""
    rng = np.random.default_rng(3)
    force = 3.0 + 0.005 * rng.standard_normal(160)
    force[76:86] -= 0.3 * np.arange(1, 11)
    force[86:] -= 3.0
    speed = np.zeros(160)
    speed[80:86] = 0.02
    return SimpleNamespace(force_20hz_n=[force], rel_speed_20hz_m_s=[speed],
                           t_20hz_s=[np.arange(160) / 20.0], onset_s=np.array([4.0]))


def test_record_near_slip_marks_every_window_within_one_window_of_a_slip_sample():
    near = record_near_slip(one_grasp_dataset(), 0)
    # window k covers samples k .. k+19; slip samples 80..85: near when k+39 >= 80, k-20 <= 85
    assert len(near) == 141
    assert np.flatnonzero(near).tolist() == list(range(41, 106))


def test_fit_ignores_the_windows_near_slip_that_the_rel_motion_tags_call_stable():
    dataset = one_grasp_dataset()
    data = windowed(dataset, np.array([0]), "rel_motion_10")
    assert not data.tags.any()  # 6 slip samples: every window tagged no-slip
    force = dataset.force_20hz_n[0]
    detector = GradientHeuristic()
    labels = fit_labels(detector, data)
    np.testing.assert_array_equal(labels, data.near_slip)
    detector.fit(data.windows, labels)
    expected = max(stable_gradient(force[:60]), stable_gradient(force[106:]))
    assert detector.stable_gradient_n_s == pytest.approx(expected, rel=1e-6)
    assert detector.stable_gradient_n_s < 1.0  # not the fall's 6 N/s
    assert detector.predict(data.windows)[60:80].all()  # the fall is flagged
    tagged = GradientHeuristic()
    tagged.fit(data.windows, data.tags)  # what the /1 fit did: the slip's gradient
    assert tagged.stable_gradient_n_s > 5.0


def heuristic_service(params):
    registry = load_registry("builtin")
    text = ("version: 1\nplugins: {slip_detector: {name: heuristic, params: "
            + json.dumps(params) + "}}\nroot: success\n")
    runner = Runner(load_tree_text(text, registry, file="t.yaml"), registry)
    runner.start()
    return runner.context.services["slip_detector"]


def test_the_trees_factor_sets_the_threshold_of_the_shipped_calibration():
    """The factor used to be overwritten by the weights file's: no effect from a tree."""
    three = heuristic_service({})
    six = heuristic_service({"factor": 6.0})
    assert three.factor == 3.0 and six.factor == 6.0
    assert six.stable_gradient_n_s == three.stable_gradient_n_s
    assert six.threshold_n_s == pytest.approx(2 * three.threshold_n_s)
    old = heuristic_service({"weights": "shipped:task", "factor": 1.5})
    assert old.threshold_n_s == pytest.approx(1.5 * old.stable_gradient_n_s)


def test_the_shipped_calibration_is_clean_and_fires_on_a_slip():
    """The /1 calibration (186 N/s, from windows straddling onsets) never fired."""
    shipped = GradientHeuristic(weights="shipped")
    payload = json.loads((shipped_weights_dir() / "heuristic.json").read_text())
    assert payload["format"] == GradientHeuristic.FORMAT and "threshold_n_s" not in payload
    assert MIN_STABLE_GRADIENT_N_S <= shipped.stable_gradient_n_s < 10.0
    rng = np.random.default_rng(5)
    force = 4.0 + 0.01 * rng.standard_normal(80)
    force[50:53] -= [0.4, 0.8, 1.2]  # a slip: 1.2 N lost in 3 samples
    force[53:] -= 1.2
    flags = shipped.predict(sliding_windows(force))
    assert not flags[:31].any() and flags[31:51].all()
    stream = [shipped.update(f) for f in force]
    assert max(stream[50:]) >= shipped.threshold


def test_per_grasp_calibration_follows_each_grasps_first_second():
    rng = np.random.default_rng(7)
    detector = GradientHeuristic(calibration="per_grasp")
    assert detector.calibration_samples == 20 and detector.threshold_n_s is None
    for noise in (0.005, 0.03):
        detector.reset()
        force = 2.0 + noise * rng.standard_normal(100)
        force[70:] -= 0.6  # a one-sample slip step of 12 N/s
        out = [detector.update(f) for f in force]
        assert all(math.isnan(p) for p in out[:19])
        expected = 3 * max(stable_gradient(force[:20]), MIN_STABLE_GRADIENT_N_S)
        assert detector.threshold_n_s == pytest.approx(expected, rel=1e-9)
        flags = np.array(out[19:]) >= 0.5
        assert flags[51:70].all()  # the windows holding the step (samples 69 and 70)
        assert flags.sum() <= 25  # the stable windows stay under 3 x their stretch's largest
    with pytest.raises(RuntimeError, match="calibration stretch is not over"):
        GradientHeuristic(calibration="per_grasp").predict_proba(np.full((1, 20), 2.0))


def test_a_noise_free_grasp_is_floored_and_a_longer_stretch_reads_no_slip_meanwhile():
    detector = GradientHeuristic(calibration="per_grasp", calibration_s=2.0)
    out = [detector.update(2.0) for _ in range(40)]
    assert all(math.isnan(p) for p in out[:19])
    assert out[19:39] == [0.0] * 20  # a full window, still calibrating: no slip, not NaN
    assert detector.threshold_n_s == pytest.approx(3 * MIN_STABLE_GRADIENT_N_S)
    assert detector.update(2.01) < 0.5  # 0.2 N/s: under the floor's 0.3 N/s
    assert detector.update(2.06) >= 0.5  # 1 N/s
    detector.reset()
    assert detector.threshold_n_s is None and math.isnan(detector.update(2.0))


def write(path, payload):
    path.write_text(json.dumps(payload))
    return path


def test_new_weights_round_trip_and_old_ones_give_their_calibration(tmp_path):
    detector = GradientHeuristic()
    detector.fit(sliding_windows(trace(2))[:50], np.zeros(50))
    path = tmp_path / "heuristic.json"
    detector.save(path)
    saved = json.loads(path.read_text())
    assert saved["format"] == "bt-assembly-slip-heuristic/2" and "factor" not in saved
    assert saved["calibration_windows"] == 50 and "50 clean" in saved["source"]
    loaded = GradientHeuristic.load(path)
    windows = sliding_windows(trace(2))
    np.testing.assert_array_equal(loaded.predict_proba(windows), detector.predict_proba(windows))
    assert GradientHeuristic(weights=str(path), factor=2.0).threshold_n_s == \
        pytest.approx(2 * detector.stable_gradient_n_s)
    old = write(tmp_path / "old.json", {"format": FORMAT_V1, "window_size": 20,
                                        "threshold": 0.5, "factor": 2.5, "threshold_n_s": 5.0})
    assert GradientHeuristic(weights=str(old)).stable_gradient_n_s == pytest.approx(2.0)
    assert GradientHeuristic(weights=str(old)).threshold_n_s == pytest.approx(6.0)
    assert GradientHeuristic(weights=str(old), factor=2.5).threshold_n_s == pytest.approx(5.0)


@pytest.mark.parametrize(("changes", "match"), [
    ({"threshold_n_s": 6.6}, "unknown field 'threshold_n_s'"),
    ({"factor": 3.0}, "unknown field 'factor'"),
    ({"stable_gradient_n_s": 0.0}, "stable_gradient_n_s must be in (0"),
    ({"stable_gradient_n_s": None}, "stable_gradient_n_s must be a number"),
    ({"calibration_windows": 0}, "calibration_windows must be in [1"),
    ({"source": ["x"]}, "source must be a string"),
])
def test_malformed_new_weights_are_one_line_errors(tmp_path, changes, match):
    payload = json.loads((shipped_weights_dir() / "heuristic.json").read_text())
    path = write(tmp_path / "h.json", {**payload, **changes})
    with pytest.raises(WeightsError, match="malformed heuristic weights") as caught:
        GradientHeuristic(weights=str(path))
    assert match in str(caught.value) and "\n" not in str(caught.value)


def test_streaming_matches_batch_and_starts_with_nan():
    force = trace(1)
    detector = GradientHeuristic(threshold_n_s=2.0)
    streamed = [detector.update(f) for f in force]
    assert all(math.isnan(p) for p in streamed[:19])
    batch = detector.predict_proba(sliding_windows(force))
    np.testing.assert_allclose(streamed[19:], batch)
    detector.reset()
    assert math.isnan(detector.update(4.0))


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
    with pytest.raises(WeightsError, match="expected 'bt-assembly-slip-heuristic/2'"):
        GradientHeuristic.load(other)
    for version in ("1", "2"):
        broken = tmp_path / f"broken{version}.json"
        broken.write_text(f'{{"format": "bt-assembly-slip-heuristic/{version}", '
                          f'"window_size": 20}}')
        with pytest.raises(WeightsError, match="malformed"):
            GradientHeuristic.load(broken)
    with pytest.raises(WeightsError, match="cannot read"):
        GradientHeuristic.load(tmp_path / "missing.json")


def test_sensor_faults_are_errors_not_no_slip():
    for detector in (GradientHeuristic(threshold_n_s=1.0),
                     GradientHeuristic(calibration="per_grasp")):
        with pytest.raises(ValueError, match="not finite"):
            detector.update(float("nan"))
    with pytest.raises(ValueError, match="NaN or infinite"):
        GradientHeuristic(threshold_n_s=1.0).predict_proba(np.full((1, 20), np.inf))


def test_the_plugin_is_chosen_from_a_tree_file():
    registry = load_registry("builtin")
    assert "heuristic" in registry.names("slip_detectors")
    spec = load_tree_text("version: 1\nplugins: {slip_detector: {name: heuristic, params: "
                          "{factor: 3.0, calibration: per_grasp}}}\nroot: success\n", registry,
                          file="t.yaml")
    assert spec.plugins["slip_detector"][0].params == {
        "weights": "shipped", "factor": 3.0, "calibration": "per_grasp", "calibration_s": 1.0}
    with pytest.raises(TreeError, match=r"'calibration' .* must be one of 'per_set'"):
        load_tree_text("version: 1\nplugins: {slip_detector: {name: heuristic, params: "
                       "{calibration: each}}}\nroot: success\n", registry, file="t.yaml")


def test_the_slip_guard_runs_a_per_grasp_heuristic_through_its_calibration(cell_registry):
    """A calibration stretch longer than the window reads 0 (not NaN, which the guard takes
    for a detector fault); the fall after it is declared by the vote."""
    readings = [2.0] * 60 + [2.0 - 0.05 * k for k in range(1, 21)]
    text = f"""
version: 1
scene: {{name: scripted_cell, params: {{readings: {readings}}}}}
plugins:
  slip_detector: {{name: heuristic, params: {{calibration: per_grasp, calibration_s: 2.0}}}}
blackboard: {{grasp_settled: true}}
root:
  slip_guard: {{settle_ticks: 0, stuck_samples: 0, step_fraction: 0.0, lost_fraction: 0.0}}
"""
    spec = load_tree_text(text, cell_registry, file="guard.yaml")
    recorder = Recorder()
    result = Runner(spec, cell_registry, observers=[recorder]).run(100)
    events = [e for r in recorder.records if r.get("type") == "tick" for e in r["events"]]
    assert result.outcome == "FAILURE"
    (slip,) = events
    assert slip["kind"] == "slip"  # 1 N/s against the floor's 0.3 N/s, 7 flags of 10
    assert slip["time_s"] == pytest.approx((60 + 6) * 0.05)
