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

Streaming (``update``, one call per 20 Hz sample in the slip guard) does not call torch: a
torch call per sample costs 0.2 ms (one thread, alone) to 0.6 ms (in the task benchmark), most
of it framework overhead rather than the network's arithmetic. The torch model stays the
source of truth (training, ``predict_proba``, weights files); after training and after
loading, :meth:`NeuralDetector.prepare_stream` copies its weights once into a numpy evaluation
of the same network (float64, preallocated buffers, no array allocated per sample), which
``update`` runs on the ring buffer's current window. Because every window is re-scaled on its
own (``"window"`` scaling centres it on its mean, so all of the network's inputs change with
each new sample), no recurrent state can be carried from one sample to the next: each sample
re-runs the recurrent steps over the whole window (20 for the forces, 19 for the gradients),
as the torch model does. What is exact and is exploited:

- the input projection and both biases fold into the recurrent matrix: the input is a scalar,
  so ``W_ih x_t + b_ih + W_hh h + b_hh = [W_hh | W_ih | b_ih + b_hh] @ [h; x_t; 1]``, one
  matrix-vector product per step;
- LSTM gates: ``sigmoid(a) = (1 + tanh(a / 2)) / 2``, so the halves are folded into the input,
  forget and output rows and one ``tanh`` evaluates all four gates; the remaining factors of 2
  fold into the cell update and into the columns that read ``h`` (scalings by powers of two,
  exact in floating point); the two products ``i * g`` and ``f * c`` are one multiply of
  adjacent buffers;
- CNN: each convolution is one product with a shifted copy of its (zero-padded) input, the
  biases fold in as a row of ones, and ``max_t relu(y_t) = relu(max_t y_t)``.

The numpy path evaluates the same function as the float32 torch network, in float64: it agrees
with the torch model run in float64 to about 1e-15 and with the float32 model to the latter's
rounding (at most 1.3e-6 in probability over 12,200 rig windows, on every shipped network).
``stream_backend = "torch"`` restores the old per-sample torch call (for comparison;
``bench/bench_slip_stream.py`` times both).

Size: one detector class for the three networks (one ``fit``, ``save`` and ``load``), the
incremental streaming form of each network, and the weights reader that checks every tensor
before it is used; they change together.
"""

from __future__ import annotations

import math
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ..files import MAX_TENSOR_WEIGHTS_BYTES
from .detector import (
    DEFAULT_THRESHOLD,
    MAX_INPUT_SCALE,
    MAX_WEIGHT_MAGNITUDE,
    MIN_INPUT_SCALE,
    TRAINED_DETECTOR_PARAMS,
    WeightsError,
    WindowDetector,
    check_archive,
    check_feature,
    check_header,
    check_integer,
    check_number,
    check_windows,
    error_reason,
    read_weights_bytes,
    resolve_weights,
)
from .grasp_normalized import NORMALIZATION_FIELDS, SCALES, GraspNormalizer
from .windows import FEATURE_KINDS, FLAT_RANGE_N, SAMPLE_RATE_HZ, feature_length, features

ARCHITECTURES = ("lstm", "rnn", "cnn")
#: Input scalings (see the module docstring).
SCALINGS = ("window", "dataset")
#: How ``update`` evaluates a window: ``numpy`` (the fast path) or ``torch`` (a model call).
STREAM_BACKENDS = ("numpy", "torch")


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
        threshold: flag probability (None: the weights file's, else 0.5).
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
                 window_size: int = 20, threshold: float | None = None, epochs: int = 20,
                 batch_size: int = 256, learning_rate: float = 2e-3, seed: int = 0,
                 scaling: str = "window", weights: str | None = None):
        if architecture not in ARCHITECTURES:
            raise ValueError(f"unknown architecture {architecture!r}; known: "
                             f"{', '.join(ARCHITECTURES)}")
        check_feature(feature)
        if scaling not in SCALINGS:
            raise ValueError(f"unknown scaling {scaling!r}; known: {', '.join(SCALINGS)}")
        super().__init__(window_size,
                         DEFAULT_THRESHOLD if threshold is None else threshold)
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
        self._backend = "numpy"
        self._fast: _Stream | None = None
        self._fast_network: nn.Module | None = None
        weights = resolve_weights(weights, architecture, ".pt")
        if weights is not None:
            payload = _read(weights, self.FORMAT)
            if payload["architecture"] != architecture:
                raise WeightsError(f"{weights}: weights do not match a {architecture} detector "
                                   f"(they are a {payload['architecture']}'s)")
            self._restore(payload)
            if threshold is not None:  # else the file's own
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
        self.scale = float(raw.std())
        if not self.scale >= MIN_INPUT_SCALE:  # constant inputs: a weights file may not hold it
            self.scale = 1.0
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
        self.prepare_stream()

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:
        if not self.trained:
            raise RuntimeError(f"the {self.architecture} detector is not trained (no weights)")
        with torch.no_grad():
            return torch.sigmoid(self.network(self._inputs(windows))).numpy().astype(float)

    # -- streaming -----------------------------------------------------------------------

    @property
    def stream_backend(self) -> str:
        """How :meth:`update` evaluates each window: ``"numpy"`` (default) or ``"torch"``.

        ``numpy`` runs the fast path of :meth:`prepare_stream`; ``torch`` calls
        :meth:`predict_proba` on every sample (the path before the fast one, kept to compare
        against and to time).
        """
        return self._backend

    @stream_backend.setter
    def stream_backend(self, backend: str) -> None:
        if backend not in STREAM_BACKENDS:
            raise ValueError(f"unknown stream backend {backend!r}; known: "
                             f"{', '.join(STREAM_BACKENDS)}")
        self._backend = backend

    def prepare_stream(self) -> None:
        """Copy the network's weights and input statistics into the numpy streaming path.

        Runs after :meth:`fit` and after loading weights; call it again after changing
        ``network``'s parameters, ``mean``, ``scale``, ``feature`` or ``scaling`` by hand
        (:meth:`update` notices a replaced ``network`` object by itself, not edits in place).
        """
        if not self.trained:
            self._fast = None
            return
        prepare = _Inputs(self.feature, self.window_size, self.scaling, self.mean, self.scale)
        state = {k: v.detach().to(torch.float64).numpy().copy()
                 for k, v in self.network.state_dict().items()}
        stream = {"lstm": _LstmStream, "rnn": _RnnStream, "cnn": _CnnStream}[self.architecture]
        self._fast = stream(state, prepare)
        self._fast_network = self.network

    def update(self, force_n: float) -> float:
        """Push one 20 Hz sample; the slip probability of the latest window (NaN until full).

        The same contract as :meth:`WindowDetector.update`, evaluated by the numpy path of
        :meth:`prepare_stream` (see the module docstring) unless :attr:`stream_backend` is
        ``"torch"`` or the detector is untrained (which raises, as ``predict_proba`` does).
        Not re-entrant: one detector's buffers serve one stream.

        Raises:
            ValueError: for a NaN or infinite sample (a sensor fault, never "no slip").
        """
        if self._backend != "numpy" or not self.trained:
            return super().update(force_n)
        if not self._push(force_n):
            return math.nan
        if self._fast is None or self._fast_network is not self.network:
            self.prepare_stream()
        return self._fast(self._stream.current)

    # -- weights -------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        if not self.trained:
            raise RuntimeError("cannot save an untrained detector")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload: dict[str, Any] = {
            **self.header(), "architecture": self.architecture, "feature": self.feature,
            "scaling": self.scaling, "mean": self.mean, "scale": self.scale,
            **({"grasp_normalization": self.grasp_normalizer.as_dict()}
               if self.grasp_normalizer is not None else {}),
            "state_dict": {k: v.detach().clone() for k, v in self.network.state_dict().items()},
        }
        temporary = path.with_name(path.name + ".tmp")
        torch.save(payload, temporary)
        temporary.replace(path)

    @classmethod
    def load(cls, path: str | Path) -> NeuralDetector:
        """Read weights written by :meth:`save` (checked by :func:`_read`)."""
        payload = _read(path, cls.FORMAT)
        detector = NeuralDetector(architecture=payload["architecture"],
                                  feature=payload["feature"],
                                  window_size=payload["window_size"])
        detector._restore(payload)
        return detector

    def _restore(self, payload: dict[str, Any]) -> None:
        """Take the values of a weights file checked by :func:`_read`."""
        self.architecture = payload["architecture"]
        self.feature = payload["feature"]
        self.scaling = payload["scaling"]
        self.window_size = payload["window_size"]
        self.threshold = payload["threshold"]
        self.mean, self.scale = payload["mean"], payload["scale"]
        self.network = _network(self.architecture)
        self.network.load_state_dict(payload["state_dict"])
        self.network.eval()
        self.trained = True
        self.__init_stream()
        normalization = payload.get("grasp_normalization")
        self.grasp_normalizer = GraspNormalizer(**normalization) if normalization else None
        self.prepare_stream()

    def __init_stream(self) -> None:
        WindowDetector.__init__(self, self.window_size, self.threshold)


class _Inputs:
    """The network input of one window, as ``NeuralDetector._inputs`` computes it, in float64.

    Writes the feature (:func:`bt_assembly.slip.windows.features`, the same operations in the
    same order), the window centring (``"window"`` scaling) and the training-set scaling into
    a caller's buffer of :attr:`length` floats, allocating no array.
    """

    def __init__(self, feature: str, window_size: int, scaling: str, mean: float,
                 scale: float):
        self.args = (feature, window_size, scaling, mean, scale)
        self.feature = feature
        self.length = feature_length(feature, window_size)
        self.centre = scaling == "window"
        self.mean, self.scale = float(mean), float(scale)
        self._normalized = np.zeros(window_size)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), self.args)

    def __call__(self, window: np.ndarray, out: np.ndarray) -> None:
        """Fill ``out`` (shape (length,)) with the scaled feature of ``window`` (oldest first)."""
        feature, source = self.feature, window
        if feature in ("normalized_force", "normalized_gradient"):
            source = self._normalized
            low = window.min()
            span = window.max() - low
            if span < FLAT_RANGE_N:
                source.fill(0.0)
            else:
                np.subtract(window, low, out=source)
                np.divide(source, span, out=source)
        if feature in ("gradient", "normalized_gradient"):
            np.subtract(source[1:], source[:-1], out=out)
            np.multiply(out, SAMPLE_RATE_HZ, out=out)
            source = out
        if self.centre:
            np.subtract(source, source.mean(), out=out)
            np.subtract(out, self.mean, out=out)
        else:
            np.subtract(source, self.mean, out=out)
        np.divide(out, self.scale, out=out)


class _Stream:
    """The numpy evaluation of one network on one window (subclasses: one per architecture).

    Built once from the network's float64 state dict by :meth:`NeuralDetector.prepare_stream`;
    every buffer (and every view into one) is made in the constructor, so a call allocates
    no array. Pickling rebuilds from the weights, since views would not survive it.
    """

    def __init__(self, state: dict[str, np.ndarray], inputs: _Inputs):
        self.args = (state, inputs)
        self.inputs = inputs
        dense_w, dense_b = state["head.0.weight"], state["head.0.bias"]
        self._out_w = state["head.2.weight"][0].copy()
        self._out_b = float(state["head.2.bias"][0])
        self._dense = np.zeros(len(dense_b))
        self._head_input = dense_w.shape[1]
        self._dense_w, self._dense_b = dense_w, dense_b

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), self.args)

    def __call__(self, window: np.ndarray) -> float:  # pragma: no cover - abstract
        """The slip probability of ``window`` (shape (window_size,), oldest first)."""
        raise NotImplementedError

    def _head_matrix(self, h_scale: float, width: int) -> np.ndarray:
        """``[dense_w * h_scale | 0 ... | dense_b]``, of ``width`` columns: the dense layer on
        an augmented input ``[features (scaled by 1 / h_scale); ...; 1]``."""
        matrix = np.zeros((len(self._dense_b), width))
        matrix[:, :self._head_input] = self._dense_w * h_scale
        matrix[:, -1] = self._dense_b
        return matrix

    def _output(self, head: np.ndarray, augmented: np.ndarray) -> float:
        """The sigmoid output of the head (dense, ReLU, one unit) on ``augmented``."""
        dense = self._dense
        np.dot(head, augmented, out=dense)
        np.maximum(dense, 0.0, out=dense)
        logit = float(np.dot(self._out_w, dense)) + self._out_b
        if logit >= 0.0:
            return 1.0 / (1.0 + math.exp(-logit))
        exp = math.exp(logit)  # no overflow for very negative logits
        return exp / (1.0 + exp)


class _RnnStream(_Stream):
    """Basic (tanh) RNN: ``h <- tanh([W_hh | W_ih | b] @ [h; x_t; 1])`` over the window."""

    def __init__(self, state: dict[str, np.ndarray], inputs: _Inputs):
        super().__init__(state, inputs)
        w_hh = state["recurrent.weight_hh_l0"]
        hidden = w_hh.shape[0]
        self._hidden = hidden
        self._matrix = np.concatenate(
            [w_hh, state["recurrent.weight_ih_l0"],
             (state["recurrent.bias_ih_l0"] + state["recurrent.bias_hh_l0"])[:, None]], axis=1)
        self._head = self._head_matrix(1.0, hidden + 2)
        self._v = np.zeros(hidden + 2)  # [h; x_t; 1]
        self._v[-1] = 1.0
        self._h = self._v[:hidden]
        self._pre = np.zeros(hidden)
        self._x = np.zeros(inputs.length)

    def __call__(self, window: np.ndarray) -> float:
        self.inputs(window, self._x)
        v, h, pre, matrix, at = self._v, self._h, self._pre, self._matrix, self._hidden
        dot, tanh = np.dot, np.tanh
        h.fill(0.0)
        for x_t in self._x.tolist():
            v[at] = x_t
            dot(matrix, v, pre)
            tanh(pre, h)
        return self._output(self._head, v)


class _LstmStream(_Stream):
    """LSTM with the gates computed by one ``tanh`` (see the module docstring).

    Gate rows are reordered from torch's (input, forget, cell, output) to (output, input,
    forget, cell) and the sigmoid rows halved, so after ``t = tanh(M @ [h2; x_t; 1])`` the
    slice ``u = 1 + t[:3H]`` holds twice the output, input and forget gates. The buffer
    ``[o, i, f, g, c]`` makes ``[i, f] * [g, c]`` one multiply, and ``c = (2ig + 2fc) / 2``.
    The kept hidden state is ``h2 = 2h = u_o * tanh(c)``; the recurrent and the dense weights
    that read it are halved.
    """

    def __init__(self, state: dict[str, np.ndarray], inputs: _Inputs):
        super().__init__(state, inputs)
        w_hh = state["recurrent.weight_hh_l0"]
        hidden = w_hh.shape[1]
        self._hidden = hidden
        order = np.r_[3 * hidden:4 * hidden, 0:3 * hidden]  # (i, f, g, o) -> (o, i, f, g)
        bias = state["recurrent.bias_ih_l0"] + state["recurrent.bias_hh_l0"]
        matrix = np.concatenate([0.5 * w_hh, state["recurrent.weight_ih_l0"], bias[:, None]],
                                axis=1)[order]
        matrix[:3 * hidden] *= 0.5  # sigmoid(a) = (1 + tanh(a / 2)) / 2
        self._matrix = np.ascontiguousarray(matrix)
        self._head = self._head_matrix(0.5, hidden + 2)
        self._v = np.zeros(hidden + 2)  # [h2; x_t; 1]
        self._v[-1] = 1.0
        self._h2 = self._v[:hidden]
        buffer = np.zeros(5 * hidden)  # [o, i, f, g, c]
        self._gates = buffer[:4 * hidden]
        self._sigmoids = buffer[:3 * hidden]
        self._o = buffer[:hidden]
        self._if = buffer[hidden:3 * hidden]
        self._gc = buffer[3 * hidden:]
        self._c = buffer[4 * hidden:]
        products = np.zeros(2 * hidden)
        self._products = products
        self._ig, self._fc = products[:hidden], products[hidden:]
        self._tanh_c = np.zeros(hidden)
        self._x = np.zeros(inputs.length)

    def __call__(self, window: np.ndarray) -> float:
        self.inputs(window, self._x)
        v, h2, c, at = self._v, self._h2, self._c, self._hidden
        matrix, gates, sigmoids, o = self._matrix, self._gates, self._sigmoids, self._o
        if_, gc, products, ig, fc = self._if, self._gc, self._products, self._ig, self._fc
        tanh_c = self._tanh_c
        dot, tanh, add, multiply = np.dot, np.tanh, np.add, np.multiply
        h2.fill(0.0)
        c.fill(0.0)
        for x_t in self._x.tolist():
            v[at] = x_t
            dot(matrix, v, gates)
            tanh(gates, gates)
            add(sigmoids, 1.0, sigmoids)  # twice (o, i, f)
            multiply(if_, gc, products)  # (2 i g, 2 f c)
            add(ig, fc, c)
            multiply(c, 0.5, c)
            tanh(c, tanh_c)
            multiply(o, tanh_c, h2)  # 2 h
        return self._output(self._head, v)


class _CnnStream(_Stream):
    """Two 1-D convolutions (kernel 3, zero padding 1) as products with shifted copies.

    ``Z`` holds the input shifted by one sample to the right, unshifted, shifted to the left,
    and a row of ones; ``W1 @ Z`` is the first convolution plus bias, written straight into the
    middle block of ``X``, whose other blocks get its shifted copies (and a row of ones), so
    ``W2 @ X`` is the second one. The untouched edge entries stay zero: the padding.
    """

    def __init__(self, state: dict[str, np.ndarray], inputs: _Inputs):
        super().__init__(state, inputs)
        w1, w2 = state["features.0.weight"], state["features.2.weight"]  # (out, in, 3)
        c1, c2, n = w1.shape[0], w2.shape[0], inputs.length
        self._w1 = np.concatenate([w1[:, 0, :], state["features.0.bias"][:, None]], axis=1)
        self._w2 = np.concatenate([w2[:, :, 0], w2[:, :, 1], w2[:, :, 2],
                                   state["features.2.bias"][:, None]], axis=1)
        self._head = self._head_matrix(1.0, c2 + 1)
        z = np.zeros((4, n))
        z[3] = 1.0
        self._z, self._x = z, z[1]
        self._z_moves = ((z[0, 1:], z[1, :-1]), (z[2, :-1], z[1, 1:]))
        x = np.zeros((3 * c1 + 1, n))
        x[-1] = 1.0
        self._xs, self._conv1 = x, x[c1:2 * c1]
        self._x_moves = ((x[:c1, 1:], x[c1:2 * c1, :-1]), (x[2 * c1:3 * c1, :-1],
                                                           x[c1:2 * c1, 1:]))
        self._conv2 = np.zeros((c2, n))
        pooled = np.zeros(c2 + 1)  # [max_t relu(conv2); 1]
        pooled[-1] = 1.0
        self._pooled, self._pooled_c = pooled, pooled[:c2]

    def __call__(self, window: np.ndarray) -> float:
        self.inputs(window, self._x)
        copyto, dot, maximum = np.copyto, np.dot, np.maximum
        for to, source in self._z_moves:
            copyto(to, source)
        conv1 = self._conv1
        dot(self._w1, self._z, conv1)
        maximum(conv1, 0.0, out=conv1)
        for to, source in self._x_moves:
            copyto(to, source)
        conv2, pooled = self._conv2, self._pooled_c
        dot(self._w2, self._xs, conv2)
        maximum.reduce(conv2, axis=1, out=pooled)
        maximum(pooled, 0.0, out=pooled)
        return self._output(self._head, self._pooled)


#: The tensor dtypes a weights file may hold (the network's are float32).
_FLOAT_DTYPES = (torch.float16, torch.bfloat16, torch.float32, torch.float64)


def _read(path: str | Path, expected: str) -> dict[str, Any]:
    """The checked contents of a neural weights file: ``format``, ``architecture``,
    ``feature``, ``scaling``, ``window_size``, ``threshold``, ``mean``, ``scale`` and the
    ``state_dict``.

    The file is read whole first (a regular file of at most
    :data:`~bt_assembly.files.MAX_TENSOR_WEIGHTS_BYTES`), its zip archive checked
    (:func:`~bt_assembly.slip.detector.check_archive`) and loaded with
    ``torch.load(weights_only=True)``; then every value is checked: a known architecture,
    feature and scaling, the header in range, ``mean`` within :data:`MAX_WEIGHT_MAGNITUDE` and
    ``scale`` in [:data:`MIN_INPUT_SCALE`, :data:`MAX_INPUT_SCALE`], and exactly the
    architecture's tensors (the fixed layer sizes of the module docstring), each a dense
    floating-point tensor of the expected shape, finite and within
    :data:`MAX_WEIGHT_MAGNITUDE`.

    Raises:
        WeightsError: one line naming ``path`` and the first problem.
    """
    data = read_weights_bytes(path, MAX_TENSOR_WEIGHTS_BYTES)
    if data[:4] != b"PK\x03\x04":
        raise WeightsError(f"{path}: not a safe bt-assembly weights file (not a torch zip "
                           f"archive; pickles and other formats are refused)")
    try:
        check_archive(data, MAX_TENSOR_WEIGHTS_BYTES)
        payload = torch.load(BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises many kinds of error on garbage
        raise WeightsError(f"{path}: not a safe bt-assembly weights file "
                           f"({error_reason(error)})") from None
    if not isinstance(payload, dict) or payload.get("format") != expected:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise WeightsError(f"{path}: weights of format {str(found)[:40]!r}, expected "
                           f"{expected!r}")
    try:
        return _checked(payload)
    except KeyError as error:
        raise WeightsError(f"{path}: weights do not match a "
                           f"{str(payload.get('architecture'))[:20]} detector: missing {error}"
                           ) from None
    except (TypeError, ValueError) as error:
        raise WeightsError(f"{path}: weights do not match a "
                           f"{str(payload.get('architecture'))[:20]} detector: {error}"
                           ) from None


def _checked_normalization(value: Any, window_size: int) -> dict[str, Any]:
    """The ``grasp_normalization`` of a weights file, checked: exactly the
    :class:`~bt_assembly.slip.grasp_normalized.GraspNormalizer` fields, ``calibration`` an
    integer in [3, ``window_size``], a known ``scale``, ``level_fraction`` in [0, 1] and
    ``floor_n`` in [1e-6, 1e3] N."""
    if not isinstance(value, dict) or set(value) != set(NORMALIZATION_FIELDS):
        raise ValueError(f"grasp_normalization must hold exactly "
                         f"{', '.join(NORMALIZATION_FIELDS)}")
    scale = value["scale"]
    if not isinstance(scale, str) or scale not in SCALES:
        raise ValueError(f"unknown grasp_normalization scale {str(scale)[:40]!r}; known: "
                         f"{', '.join(SCALES)}")
    return {"calibration": check_integer(value["calibration"], "calibration", 3, window_size),
            "scale": scale,
            "level_fraction": check_number(value["level_fraction"], "level_fraction", 0.0, 1.0),
            "floor_n": check_number(value["floor_n"], "floor_n", 1e-6, 1e3)}


def _checked(payload: dict[str, Any]) -> dict[str, Any]:
    """The values of a loaded weights payload, checked as :func:`_read` says (KeyError,
    TypeError or ValueError naming the first problem)."""
    names = {"architecture": ARCHITECTURES, "feature": FEATURE_KINDS, "scaling": SCALINGS}
    values: dict[str, Any] = {}
    for name, known in names.items():
        value = payload.get(name, "dataset") if name == "scaling" else payload[name]
        if not isinstance(value, str) or value not in known:
            raise ValueError(f"unknown {name} {str(value)[:40]!r}; known: {', '.join(known)}")
        values[name] = value
    values["window_size"], values["threshold"] = check_header(payload)
    if feature_length(values["feature"], values["window_size"]) < 1:
        raise ValueError(f"a window of {values['window_size']} has no {values['feature']}")
    values["mean"] = check_number(payload["mean"], "mean", -MAX_WEIGHT_MAGNITUDE,
                                  MAX_WEIGHT_MAGNITUDE)
    values["scale"] = check_number(payload["scale"], "scale", MIN_INPUT_SCALE, MAX_INPUT_SCALE)
    if payload.get("grasp_normalization") is not None:
        values["grasp_normalization"] = _checked_normalization(payload["grasp_normalization"],
                                                               values["window_size"])
    state = payload["state_dict"]
    if not isinstance(state, dict):
        raise ValueError(f"state_dict must be a mapping of tensors, got {type(state).__name__}")
    expected = _network(values["architecture"]).state_dict()
    unexpected = [str(k)[:40] for k in state if k not in expected]
    missing = [k for k in expected if k not in state]
    if unexpected or missing:
        raise ValueError(f"state_dict: missing {missing or 'none'}, unexpected "
                         f"{unexpected[:3] or 'none'}")
    for key, reference in expected.items():
        tensor = state[key]
        if not isinstance(tensor, torch.Tensor) or tensor.layout != torch.strided \
                or tensor.dtype not in _FLOAT_DTYPES or tensor.device.type != "cpu":
            shown = f"a {tensor.dtype} {tensor.layout} tensor" \
                if isinstance(tensor, torch.Tensor) else type(tensor).__name__
            raise ValueError(f"{key} must be a dense floating-point tensor, got {shown}")
        if tensor.shape != reference.shape:
            raise ValueError(f"{key} has shape {tuple(tensor.shape)}, expected "
                             f"{tuple(reference.shape)}")
        if not bool(torch.isfinite(tensor).all()):
            raise ValueError(f"{key} holds NaN or infinite values")
        largest = float(tensor.abs().max()) if tensor.numel() else 0.0
        if largest > MAX_WEIGHT_MAGNITUDE:
            raise ValueError(f"{key} holds {largest:g}, beyond the limit of "
                             f"{MAX_WEIGHT_MAGNITUDE:g}")
    values["state_dict"] = {key: state[key] for key in expected}
    return values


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
