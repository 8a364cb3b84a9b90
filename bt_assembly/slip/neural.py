"""Neural slip detectors (the paper's basic RNN, CNN and LSTM) on windows of normal force.

All three map one window (20 samples, turned into one of the paper's four input features by
:func:`bt_assembly.slip.windows.features`) to a slip probability:

- ``lstm``: the paper's network: one LSTM layer of 50 units, a dense layer of 100 (ReLU), one
  output (sigmoid);
- ``rnn``: the same with a basic (tanh) RNN layer;
- ``cnn``: two 1-D convolutions (16 and 32 channels, kernel 3, ReLU), global max pooling, a
  dense layer of 100, one output.

Weights are Xavier-normal initialised (the paper's default), biases zero; the loss is binary
cross-entropy (the paper's cross-entropy for one sigmoid output); the optimizer Adam. Training
is seeded and deterministic on CPU (``torch.use_deterministic_algorithms``).

Input scaling (``scaling``): ``"window"`` (the default) subtracts each window's own mean from
the feature before the training set's standard deviation scales it; ``"dataset"`` subtracts
the training set's mean instead (the plain recipe). The absolute level of the force is the grip
force, not slip: a network that sees it learns which force bands slipped in training, and
fails on bands it never saw. Measured on the rig set split by condition (LSTM, force input,
rel-motion(10), 6 epochs on half the training windows): ``dataset`` 78.0 % sensitivity /
45.9 % specificity, ``window`` 93.5 % / 91.3 %. The statistics are saved with the weights.

Weights files are ``torch.save`` of plain tensors and numbers, read back with
``torch.load(weights_only=True)``, which refuses any pickled code.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from .detector import (
    TRAINED_DETECTOR_PARAMS,
    WeightsError,
    WindowDetector,
    check_feature,
    check_windows,
    resolve_weights,
)
from .windows import FEATURE_KINDS, feature_length, features

ARCHITECTURES = ("lstm", "rnn", "cnn")
#: Input scalings (see the module docstring).
SCALINGS = ("window", "dataset")


class _Recurrent(nn.Module):
    def __init__(self, cell: str, hidden: int = 50, dense: int = 100):
        super().__init__()
        layer = nn.LSTM if cell == "lstm" else nn.RNN
        self.recurrent = layer(input_size=1, hidden_size=hidden, batch_first=True)
        self.head = nn.Sequential(nn.Linear(hidden, dense), nn.ReLU(), nn.Linear(dense, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        output, _ = self.recurrent(x.unsqueeze(-1))
        return self.head(output[:, -1, :]).squeeze(-1)


class _Convolutional(nn.Module):
    def __init__(self, dense: int = 100):
        super().__init__()
        self.features = nn.Sequential(nn.Conv1d(1, 16, 3, padding=1), nn.ReLU(),
                                      nn.Conv1d(16, 32, 3, padding=1), nn.ReLU())
        self.head = nn.Sequential(nn.Linear(32, dense), nn.ReLU(), nn.Linear(dense, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        hidden = self.features(x.unsqueeze(1)).amax(dim=-1)
        return self.head(hidden).squeeze(-1)


def _network(architecture: str) -> nn.Module:
    return _Convolutional() if architecture == "cnn" else _Recurrent(architecture)


def _xavier(module: nn.Module) -> None:
    for name, parameter in module.named_parameters():
        if parameter.dim() >= 2:
            nn.init.xavier_normal_(parameter)
        elif "bias" in name:
            nn.init.zeros_(parameter)


class NeuralDetector(WindowDetector):
    """A trained RNN, CNN or LSTM slip detector.

    Args:
        architecture: ``lstm``, ``rnn`` or ``cnn``.
        feature: the input feature (``force``, ``normalized_force``, ``gradient``,
            ``normalized_gradient``).
        window_size: samples per window.
        threshold: flag probability.
        epochs: training epochs.
        batch_size: training batch size.
        learning_rate: Adam's learning rate.
        seed: training seed (initialisation and batch order).
        scaling: ``"window"`` (centre each window on its own mean) or ``"dataset"`` (on the
            training set's mean); see the module docstring.
        weights: a weights file to load instead of training.
    """

    FORMAT = "bt-assembly-slip-neural/1"
    PARAMS = TRAINED_DETECTOR_PARAMS

    def __init__(self, architecture: str = "lstm", feature: str = "force",
                 window_size: int = 20, threshold: float = 0.5, epochs: int = 20,
                 batch_size: int = 256, learning_rate: float = 2e-3, seed: int = 0,
                 scaling: str = "window", weights: str | None = None):
        if architecture not in ARCHITECTURES:
            raise ValueError(f"unknown architecture {architecture!r}; known: "
                             f"{', '.join(ARCHITECTURES)}")
        check_feature(feature)
        if scaling not in SCALINGS:
            raise ValueError(f"unknown scaling {scaling!r}; known: {', '.join(SCALINGS)}")
        super().__init__(window_size, threshold)
        self.scaling = scaling
        self.architecture = architecture
        self.feature = feature
        self.epochs = epochs
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.seed = seed
        self.mean = 0.0
        self.scale = 1.0
        self.network = _network(architecture)
        self.trained = False
        weights = resolve_weights(weights, architecture, ".pt")
        if weights is not None:
            payload = _read(weights, self.FORMAT)
            if payload.get("architecture") != architecture:
                raise WeightsError(f"{weights}: weights do not match a {architecture} detector "
                                   f"(they are a {payload.get('architecture')}'s)")
            self._restore(payload, weights)
            self.threshold = threshold

    # -- training ----------------------------------------------------------------------

    def _features(self, windows: np.ndarray) -> np.ndarray:
        x = features(check_windows(windows, self.window_size), self.feature)
        if self.scaling == "window":
            x = x - x.mean(axis=-1, keepdims=True)
        return x

    def _inputs(self, windows: np.ndarray) -> torch.Tensor:
        x = self._features(windows)
        return torch.from_numpy(((x - self.mean) / self.scale).astype(np.float32))

    def fit(self, windows: np.ndarray, labels: np.ndarray) -> None:
        """Train on windows (n, window_size) and 0/1 labels (n,), deterministically."""
        labels = np.asarray(labels, dtype=np.float32)
        raw = self._features(windows)
        if len(raw) != len(labels):
            raise ValueError(f"{len(raw)} windows but {len(labels)} labels")
        self.mean = float(raw.mean())
        self.scale = float(raw.std()) or 1.0
        torch.manual_seed(self.seed)
        generator = torch.Generator().manual_seed(self.seed)
        self.network = _network(self.architecture)
        _xavier(self.network)
        x = self._inputs(windows)
        y = torch.from_numpy(labels)
        positives = float(y.mean())
        # balance the classes: slip windows are the minority in grasp data
        weight = torch.tensor((1 - positives) / max(positives, 1e-6)) if 0 < positives < 1 \
            else torch.tensor(1.0)
        loss_fn = nn.BCEWithLogitsLoss(pos_weight=weight)
        optimizer = torch.optim.Adam(self.network.parameters(), lr=self.learning_rate)
        with _deterministic():
            self.network.train()
            for _ in range(self.epochs):
                order = torch.randperm(len(x), generator=generator)
                for start in range(0, len(x), self.batch_size):
                    batch = order[start:start + self.batch_size]
                    optimizer.zero_grad()
                    loss = loss_fn(self.network(x[batch]), y[batch])
                    loss.backward()
                    optimizer.step()
        self.network.eval()
        self.trained = True

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:
        if not self.trained:
            raise RuntimeError(f"the {self.architecture} detector is not trained (no weights)")
        with torch.no_grad():
            return torch.sigmoid(self.network(self._inputs(windows))).numpy().astype(float)

    # -- weights -------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        if not self.trained:
            raise RuntimeError("cannot save an untrained detector")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload: dict[str, Any] = {
            **self.header(), "architecture": self.architecture, "feature": self.feature,
            "scaling": self.scaling, "mean": self.mean, "scale": self.scale,
            "state_dict": {k: v.detach().clone() for k, v in self.network.state_dict().items()},
        }
        temporary = path.with_name(path.name + ".tmp")
        torch.save(payload, temporary)
        temporary.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> NeuralDetector:
        payload = _read(path, cls.FORMAT)
        detector = NeuralDetector(architecture=str(payload.get("architecture", "lstm")),
                                  feature=str(payload.get("feature", "force")),
                                  window_size=int(payload.get("window_size", 20)))
        detector._restore(payload, path)
        return detector

    def _restore(self, payload: dict[str, Any], path: str | Path) -> None:
        try:
            self.architecture = str(payload["architecture"])
            self.feature = str(payload["feature"])
            self.scaling = str(payload.get("scaling", "dataset"))
            self.window_size = int(payload["window_size"])
            self.threshold = float(payload["threshold"])
            self.mean, self.scale = float(payload["mean"]), float(payload["scale"])
            self.network = _network(self.architecture)
            self.network.load_state_dict(payload["state_dict"])
        except (KeyError, TypeError, ValueError, RuntimeError) as error:
            message = str(error).splitlines()[0]
            raise WeightsError(f"{path}: weights do not match a {payload.get('architecture')} "
                               f"detector: {message}") from None
        if self.scaling not in SCALINGS:
            raise WeightsError(f"{path}: unknown input scaling {self.scaling!r}")
        if self.feature not in FEATURE_KINDS or feature_length(self.feature,
                                                               self.window_size) < 1:
            raise WeightsError(f"{path}: unknown input feature {self.feature!r}")
        self.network.eval()
        self.trained = True
        self.__init_stream()

    def __init_stream(self) -> None:
        WindowDetector.__init__(self, self.window_size, self.threshold)


def _read(path: str | Path, expected: str) -> dict[str, Any]:
    path = Path(path)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise WeightsError(f"{path}: cannot read weights: no such file") from None
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, OSError) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise WeightsError(f"{path}: not a safe bt-assembly weights file ({reason[:160]})"
                           ) from None
    if not isinstance(payload, dict) or payload.get("format") != expected:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise WeightsError(f"{path}: weights of format {found!r}, expected {expected!r}")
    return payload


class _deterministic:
    """Deterministic torch kernels for the duration of a training run."""

    def __enter__(self) -> None:
        self._previous = torch.are_deterministic_algorithms_enabled()
        torch.use_deterministic_algorithms(True)

    def __exit__(self, *exc: object) -> None:
        torch.use_deterministic_algorithms(self._previous)


class LstmDetector(NeuralDetector):
    """The paper's LSTM slip detector: LSTM(50) -> dense(100) -> sigmoid (plugin ``lstm``)."""

    def __init__(self, **params: Any):
        super().__init__("lstm", **params)


class RnnDetector(NeuralDetector):
    """A basic-RNN slip detector: RNN(50) -> dense(100) -> sigmoid (plugin ``rnn``)."""

    def __init__(self, **params: Any):
        super().__init__("rnn", **params)


class CnnDetector(NeuralDetector):
    """A 1-D CNN slip detector (plugin ``cnn``)."""

    def __init__(self, **params: Any):
        super().__init__("cnn", **params)
