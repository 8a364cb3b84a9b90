"""Classical detectors (linear SVM, random forest): beat chance, determinism, safe weights,
the forest's numpy traversal against scikit-learn, streaming."""

from __future__ import annotations

import json
import math
import pickle

import numpy as np
import pytest

from bt_assembly.slip import classical
from bt_assembly.slip.classical import RandomForestDetector, SvmDetector
from bt_assembly.slip.detector import WeightsError
from bt_assembly.slip.heuristic import GradientHeuristic
from bt_assembly.slip.windows import FEATURE_KINDS, features, sliding_windows

DETECTORS = (SvmDetector, RandomForestDetector)


def dataset(traces=30, seed=0):
    """Grasps at 2-4 N; half of them drop 0.3 N at sample 50 (a slip). A window is slip when
    it holds the drop (ends at sample 50 to 68)."""
    rng = np.random.default_rng(seed)
    windows, labels = [], []
    ends = np.arange(19, 100)
    for k in range(traces):
        force = 3 + rng.uniform(-1, 1) + 0.01 * rng.standard_normal(100)
        slipping = k % 2 == 1
        if slipping:
            force[50:] -= 0.3
        windows.append(sliding_windows(force))
        labels.append((ends >= 50) & (ends <= 68) & slipping)
    return np.concatenate(windows), np.concatenate(labels).astype(int)


@pytest.fixture(scope="module")
def fitted():
    """One fitted detector of each kind (gradient input), shared by the read-only tests."""
    windows, labels = dataset(traces=12)
    detectors = {}
    for cls in DETECTORS:
        detectors[cls] = cls(feature="gradient", seed=1)
        detectors[cls].fit(windows, labels)
    return detectors


@pytest.mark.parametrize("feature", FEATURE_KINDS)
@pytest.mark.parametrize("cls", DETECTORS)
def test_each_detector_beats_chance_on_each_feature(cls, feature):
    windows, labels = dataset()
    detector = cls(feature=feature)
    detector.fit(windows, labels)
    test_windows, test_labels = dataset(seed=1)
    flags = detector.predict(test_windows)
    sensitivity = flags[test_labels == 1].mean()
    specificity = 1 - flags[test_labels == 0].mean()
    assert sensitivity + specificity > 1.5, (sensitivity, specificity)  # chance is 1.0
    probabilities = detector.predict_proba(test_windows)
    assert probabilities.shape == (len(test_windows),)
    assert ((probabilities >= 0) & (probabilities <= 1)).all()


@pytest.mark.parametrize("cls", DETECTORS)
def test_training_is_deterministic_for_a_seed(cls):
    windows, labels = dataset(traces=8)
    first, second = cls(seed=3), cls(seed=3)
    first.fit(windows, labels)
    second.fit(windows, labels)
    np.testing.assert_array_equal(first.predict_proba(windows), second.predict_proba(windows))


def test_the_forest_depends_on_its_seed():
    windows, labels = dataset(traces=8)
    first, second = RandomForestDetector(seed=0), RandomForestDetector(seed=1)
    first.fit(windows, labels)
    second.fit(windows, labels)
    assert not np.array_equal(first.predict_proba(windows), second.predict_proba(windows))


def test_the_numpy_forest_matches_scikit_learn(fitted, monkeypatch):
    detector = fitted[RandomForestDetector]
    windows, _ = dataset(traces=6, seed=5)
    expected = detector.forest.predict_proba(features(windows, "gradient"))[:, 1]
    np.testing.assert_allclose(detector.predict_proba(windows), expected, rtol=0, atol=1e-12)
    monkeypatch.setattr(classical, "_CHUNK", 7)  # the chunked path of large batches
    np.testing.assert_allclose(detector.predict_proba(windows), expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize("cls", DETECTORS)
def test_save_load_round_trip_gives_identical_predictions(cls, fitted, tmp_path):
    detector = fitted[cls]
    path = tmp_path / ("weights.json" if cls is SvmDetector else "weights.npz")
    detector.save(path)
    assert not list(tmp_path.glob("*.tmp"))
    loaded = cls.load(path)
    windows, _ = dataset(traces=6, seed=2)
    np.testing.assert_array_equal(loaded.predict_proba(windows), detector.predict_proba(windows))
    assert (loaded.feature, loaded.window_size, loaded.threshold) == ("gradient", 20, 0.5)
    from_param = cls(weights=str(path), threshold=0.7)  # a tree file's params
    assert from_param.trained and from_param.feature == "gradient"
    assert from_param.threshold == 0.7
    np.testing.assert_array_equal(from_param.predict_proba(windows),
                                  detector.predict_proba(windows))


@pytest.mark.parametrize("cls", DETECTORS)
def test_a_weights_files_calibrated_threshold_holds_unless_the_tree_gives_one(cls, fitted,
                                                                             tmp_path):
    detector = fitted[cls]
    path = tmp_path / ("weights.json" if cls is SvmDetector else "weights.npz")
    detector.threshold = 0.74  # calibrated on stable stretches, as the zoo detector's
    try:
        detector.save(path)
    finally:
        detector.threshold = 0.5
    assert cls(weights=str(path)).threshold == 0.74
    assert cls(weights=str(path), threshold=0.6).threshold == 0.6
    assert cls().threshold == 0.5  # untrained, none given


def test_a_loaded_forest_matches_scikit_learn_without_it(fitted, tmp_path):
    detector = fitted[RandomForestDetector]
    path = tmp_path / "rf.npz"
    detector.save(path)
    loaded = RandomForestDetector.load(path)
    assert loaded.forest is None  # no scikit-learn object is rebuilt
    windows, _ = dataset(traces=6, seed=3)
    expected = detector.forest.predict_proba(features(windows, "gradient"))[:, 1]
    np.testing.assert_allclose(loaded.predict_proba(windows), expected, rtol=0, atol=1e-12)
    with np.load(path, allow_pickle=False) as npz:
        header = json.loads(str(npz["header"]))
        assert header["format"] == "bt-assembly-slip-rf/1"
        assert header["n_estimators"] == 50
        assert len(npz["node_offsets"]) == 51
        np.testing.assert_allclose(npz["value"].sum(axis=1), 1.0)


def test_the_svm_file_is_plain_json(fitted, tmp_path):
    path = tmp_path / "svm.json"
    fitted[SvmDetector].save(path)
    payload = json.loads(path.read_text())
    assert payload["format"] == "bt-assembly-slip-svm/1"
    assert len(payload["coef"]) == len(payload["mean"]) == len(payload["scale"]) == 19
    assert set(payload["calibration"]) == {"a", "b"}


@pytest.mark.parametrize("cls", DETECTORS)
def test_streaming_matches_batch_and_starts_with_nan(cls, fitted):
    detector = fitted[cls]
    windows, _ = dataset(traces=2, seed=4)
    force = np.concatenate([windows[0], windows[1:, -1]])[:80]
    detector.reset()
    streamed = [detector.update(float(f)) for f in force]
    assert all(math.isnan(p) for p in streamed[:19])
    np.testing.assert_allclose(streamed[19:], detector.predict_proba(sliding_windows(force)),
                               rtol=0, atol=1e-12)
    detector.reset()
    assert math.isnan(detector.update(3.0))


class Evil:
    def __reduce__(self):
        return (exec, ("raise SystemExit('pwned')",))


@pytest.mark.parametrize("cls", DETECTORS)
def test_a_malicious_pickle_is_refused(cls, tmp_path):
    path = tmp_path / "evil.bin"
    path.write_bytes(pickle.dumps(Evil()))
    with pytest.raises(WeightsError, match="pickles and other formats are refused"):
        cls.load(path)


def test_an_npz_with_pickled_objects_is_refused(tmp_path):
    path = tmp_path / "evil.npz"
    with path.open("wb") as file:
        np.savez(file, header=np.array([Evil()], dtype=object))
    with pytest.raises(WeightsError, match="not a safe bt-assembly weights file"):
        RandomForestDetector.load(path)


def test_another_detectors_file_is_refused(fitted, tmp_path):
    svm, forest = tmp_path / "svm.json", tmp_path / "rf.npz"
    fitted[SvmDetector].save(svm)
    fitted[RandomForestDetector].save(forest)
    with pytest.raises(WeightsError, match="'bt-assembly-slip-svm/1', expected "
                                           "'bt-assembly-slip-rf/1'"):
        RandomForestDetector.load(svm)
    with pytest.raises(WeightsError, match="not a bt-assembly weights file"):
        SvmDetector.load(forest)
    heuristic = tmp_path / "heuristic.json"
    GradientHeuristic(threshold_n_s=1.0).save(heuristic)
    with pytest.raises(WeightsError, match="expected 'bt-assembly-slip-svm/1'"):
        SvmDetector.load(heuristic)
    torch = pytest.importorskip("torch")
    neural = tmp_path / "lstm.pt"  # torch files are zip archives too
    torch.save({"format": "bt-assembly-slip-neural/1"}, neural)
    with pytest.raises(WeightsError, match="no header"):
        RandomForestDetector.load(neural)


def test_malformed_or_missing_weights_are_clear_errors(fitted, tmp_path):
    svm = tmp_path / "svm.json"
    fitted[SvmDetector].save(svm)
    payload = json.loads(svm.read_text())
    payload["coef"] = payload["coef"][:-1]
    svm.write_text(json.dumps(payload))
    with pytest.raises(WeightsError, match="malformed svm weights: coef has shape"):
        SvmDetector.load(svm)
    forest = tmp_path / "rf.npz"
    fitted[RandomForestDetector].save(forest)
    with np.load(forest, allow_pickle=False) as npz:
        arrays = {name: npz[name] for name in npz.files}
    arrays["children_left"][0] = 0  # a cycle: the root as its own child
    with forest.open("wb") as file:
        np.savez_compressed(file, **arrays)
    with pytest.raises(WeightsError, match="malformed random-forest weights: a child"):
        RandomForestDetector.load(forest)
    for cls in DETECTORS:
        with pytest.raises(WeightsError, match="cannot read"):
            cls.load(tmp_path / "missing")


@pytest.mark.parametrize("cls", DETECTORS)
def test_untrained_unknown_and_bad_inputs_are_errors(cls, tmp_path):
    with pytest.raises(RuntimeError, match="not trained"):
        cls().predict_proba(np.zeros((1, 20)))
    streaming = cls()
    assert all(math.isnan(streaming.update(1.0)) for _ in range(19))
    with pytest.raises(RuntimeError, match="not trained"):
        streaming.update(1.0)  # the first full window
    with pytest.raises(RuntimeError, match="cannot save an untrained detector"):
        cls().save(tmp_path / "w")
    with pytest.raises(ValueError, match="unknown feature"):
        cls(feature="acceleration")
    windows, labels = dataset(traces=2)
    with pytest.raises(ValueError, match="both slip"):
        cls().fit(windows, np.zeros_like(labels))
    with pytest.raises(ValueError, match="labels"):
        cls().fit(windows, labels[:-1])
    with pytest.raises(ValueError, match="NaN or infinite"):
        cls().fit(np.full((4, 20), np.nan), [0, 1, 0, 1])
