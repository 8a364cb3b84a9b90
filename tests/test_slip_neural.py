"""Neural detectors (LSTM, RNN, CNN): training beats chance, determinism, weights, streaming
(the numpy streaming path against the torch model, on the shipped and on random weights)."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
import torch

from bt_assembly.slip.detector import WeightsError
from bt_assembly.slip.neural import (
    ARCHITECTURES,
    SCALINGS,
    CnnDetector,
    LstmDetector,
    NeuralDetector,
    RnnDetector,
)
from bt_assembly.slip.windows import FEATURE_KINDS, sliding_windows

NEURAL = {"lstm": LstmDetector, "rnn": RnnDetector, "cnn": CnnDetector}
#: Against the float32 torch model: its 20 recurrent steps round differently on different
#: CPUs' kernels (1.2e-5 seen on an AMD EPYC with random weights); the float64 comparisons
#: at 1e-12 are the exact check of the streaming arithmetic.
FLOAT32_ATOL = 5e-5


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


def grasp_trace(n=160, seed=0):
    """A streamed grasp: noisy 2-4 N levels, a slip drop, a ramp and a constant stretch (a
    flat window for the normalized features)."""
    rng = np.random.default_rng(seed)
    force = 3 + 0.5 * np.sin(np.arange(n) / 9) + 0.02 * rng.standard_normal(n)
    force[60:] -= 0.4
    force[90:115] = 2.5  # constant: flat windows
    force[115:] += np.linspace(0, 1, n - 115)
    return force


def stream(detector, force):
    detector.reset()
    return np.array([detector.update(float(f)) for f in force])


def torch64(detector, windows):
    """The detector's torch network evaluated in float64 (the same function, less rounding)."""
    network = copy.deepcopy(detector.network).double()
    x = (detector._features(windows) - detector.mean) / detector.scale
    with torch.no_grad():
        return torch.sigmoid(network(torch.from_numpy(x))).numpy()


@pytest.mark.parametrize("variant", ["shipped", "shipped:task"])
@pytest.mark.parametrize("name", ARCHITECTURES)
def test_streaming_the_shipped_weights_matches_the_torch_model(name, variant, monkeypatch):
    detector = NEURAL[name](weights=variant)
    force = grasp_trace()
    windows = sliding_windows(force)
    batch = detector.predict_proba(windows)
    detector.stream_backend = "torch"
    via_torch = stream(detector, force)
    detector.stream_backend = "numpy"
    # the numpy path must not fall back on the torch model
    monkeypatch.setattr(detector, "predict_proba", lambda w: pytest.fail("torch was called"))
    streamed = stream(detector, force)
    assert np.isnan(streamed[:19]).all() and not np.isnan(streamed[19:]).any()
    np.testing.assert_allclose(streamed[19:], batch, rtol=0, atol=FLOAT32_ATOL)
    np.testing.assert_allclose(streamed[19:], via_torch[19:], rtol=0, atol=FLOAT32_ATOL)
    np.testing.assert_allclose(streamed[19:], torch64(detector, windows), rtol=0, atol=1e-12)


def random_detector(name, feature, scaling, seed=0):
    """A detector with random weights and biases (training would leave biases near zero)."""
    detector = NEURAL[name](feature=feature, scaling=scaling)
    torch.manual_seed(seed)
    with torch.no_grad():
        for parameter in detector.network.parameters():
            parameter.normal_(0.0, 0.3)
    detector.network.eval()
    detector.mean, detector.scale = 0.01, {"force": 0.5}.get(feature, 2.0)
    detector.trained = True
    detector.prepare_stream()
    return detector


@pytest.mark.parametrize("scaling", SCALINGS)
@pytest.mark.parametrize("feature", FEATURE_KINDS)
@pytest.mark.parametrize("name", ARCHITECTURES)
def test_streaming_matches_torch_for_every_feature_and_scaling(name, feature, scaling):
    detector = random_detector(name, feature, scaling)
    force = grasp_trace(seed=1)
    windows = sliding_windows(force)
    streamed = stream(detector, force)[19:]
    np.testing.assert_allclose(streamed, detector.predict_proba(windows), rtol=0, atol=FLOAT32_ATOL)
    np.testing.assert_allclose(streamed, torch64(detector, windows), rtol=0, atol=1e-12)


def test_streaming_follows_new_weights_after_fit_and_a_replaced_network():
    windows, labels = dataset(traces=4)
    force = grasp_trace()
    detector = RnnDetector(epochs=1, seed=1)
    detector.fit(windows, labels)
    first = stream(detector, force)[19:]
    np.testing.assert_allclose(first, detector.predict_proba(sliding_windows(force)),
                               atol=FLOAT32_ATOL)
    detector.seed = 2
    detector.fit(windows, labels)
    second = stream(detector, force)[19:]
    np.testing.assert_allclose(second, detector.predict_proba(sliding_windows(force)),
                               atol=FLOAT32_ATOL)
    assert np.abs(first - second).max() > 1e-3
    replaced = copy.deepcopy(detector.network)  # swapped in by hand: noticed without a call
    with torch.no_grad():
        replaced.head[2].bias += 1.0
    detector.network = replaced
    third = stream(detector, force)[19:]
    np.testing.assert_allclose(third, detector.predict_proba(sliding_windows(force)),
                               atol=FLOAT32_ATOL)
    assert np.abs(third - second).max() > 1e-3


def test_the_streaming_path_keeps_the_update_contract():
    detector = LstmDetector(weights="shipped")
    with pytest.raises(ValueError, match="unknown stream backend"):
        detector.stream_backend = "onnx"
    with pytest.raises(ValueError, match="not finite"):
        detector.update(math.nan)
    for f in grasp_trace()[:25]:
        detector.update(float(f))
    detector.reset()
    assert math.isnan(detector.update(3.0))
    untrained = LstmDetector()
    with pytest.raises(RuntimeError, match="not trained"):
        for _ in range(20):
            untrained.update(3.0)
