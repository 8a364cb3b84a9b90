"""Neural detectors (LSTM, RNN, CNN): training beats chance, determinism, weights, streaming."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from bt_assembly.slip.detector import WeightsError
from bt_assembly.slip.neural import CnnDetector, LstmDetector, NeuralDetector, RnnDetector
from bt_assembly.slip.windows import sliding_windows


def dataset(traces=40, seed=0):
    """Grasps at 2-4 N; half of them drop 0.3 N at sample 50 (a slip). A window is slip when
    it holds the drop or comes after it."""
    rng = np.random.default_rng(seed)
    windows, labels = [], []
    for k in range(traces):
        force = 3 + rng.uniform(-1, 1) + 0.01 * rng.standard_normal(100)
        slipping = k % 2 == 1
        if slipping:
            force[50:] -= 0.3
        w = sliding_windows(force)
        ends = np.arange(19, 100)
        windows.append(w)
        labels.append((ends >= 50) & slipping)
    return np.concatenate(windows), np.concatenate(labels).astype(int)


@pytest.mark.parametrize("cls", [LstmDetector, RnnDetector, CnnDetector])
def test_each_architecture_beats_chance(cls):
    windows, labels = dataset()
    detector = cls(feature="normalized_gradient", epochs=8, learning_rate=5e-3, batch_size=64)
    detector.fit(windows, labels)
    test_windows, test_labels = dataset(seed=1)
    flags = detector.predict(test_windows)
    sensitivity = flags[test_labels == 1].mean()
    specificity = 1 - flags[test_labels == 0].mean()
    assert sensitivity + specificity > 1.3, (sensitivity, specificity)  # chance is 1.0


def test_training_is_deterministic_for_a_seed():
    windows, labels = dataset(traces=10)
    first = CnnDetector(epochs=2, seed=3)
    second = CnnDetector(epochs=2, seed=3)
    first.fit(windows, labels)
    second.fit(windows, labels)
    np.testing.assert_array_equal(first.predict_proba(windows), second.predict_proba(windows))


def test_save_load_round_trip_and_streaming_agree_with_batch(tmp_path):
    windows, labels = dataset(traces=6)
    detector = LstmDetector(epochs=1)
    detector.fit(windows, labels)
    path = tmp_path / "lstm.pt"
    detector.save(path)
    loaded = NeuralDetector.load(path)
    np.testing.assert_allclose(loaded.predict_proba(windows), detector.predict_proba(windows))
    force = windows[:, -1][:60]
    streamed = [loaded.update(float(f)) for f in force]
    assert all(math.isnan(p) for p in streamed[:19])
    np.testing.assert_allclose(streamed[19:], loaded.predict_proba(sliding_windows(force)),
                               rtol=1e-5, atol=1e-6)
    assert LstmDetector(weights=str(path)).trained


class Evil:
    def __reduce__(self):
        return (exec, ("raise SystemExit('pwned')",))


def test_a_malicious_pickle_is_refused(tmp_path):
    path = tmp_path / "evil.pt"
    path.write_bytes(pickle.dumps(Evil()))
    with pytest.raises(WeightsError, match="not a safe bt-assembly weights file"):
        NeuralDetector.load(path)


def test_mismatched_weights_are_a_clear_error(tmp_path):
    windows, labels = dataset(traces=4)
    detector = CnnDetector(epochs=1)
    detector.fit(windows, labels)
    path = tmp_path / "cnn.pt"
    detector.save(path)
    import torch

    payload = torch.load(path, weights_only=True)
    payload["architecture"] = "lstm"  # a CNN's tensors under an LSTM's name
    torch.save(payload, path)
    with pytest.raises(WeightsError, match="do not match a lstm detector"):
        NeuralDetector.load(path)


def test_untrained_and_unknown_are_errors():
    with pytest.raises(RuntimeError, match="not trained"):
        LstmDetector().predict_proba(np.zeros((1, 20)))
    with pytest.raises(ValueError, match="unknown architecture"):
        NeuralDetector("transformer")
    with pytest.raises(ValueError, match="unknown feature"):
        LstmDetector(feature="acceleration")
