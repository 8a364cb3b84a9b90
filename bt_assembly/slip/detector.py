"""What every window-based slip detector shares: streaming over the 20 Hz load-cell stream,
input validation, and a weights-file header that cannot execute code.

A detector classifies one window of ``window_size`` force samples (N). :class:`WindowDetector`
implements the streaming half of the :class:`bt_assembly.protocols.SlipDetector` protocol once:
``update(force_n)`` pushes the sample into a preallocated ring buffer and, once a full window
is there, returns ``predict_proba`` of that window. Subclasses implement ``fit``,
``predict_proba``, ``save`` and ``load``.

Weights files are JSON (numbers and strings only) with a ``format`` field naming the detector
kind and version; :func:`read_weights` refuses anything else with a one-line reason, so a pickle
or a file of the wrong detector is never loaded.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError
from ..tree.params import Param
from .windows import FEATURE_KINDS, StreamingWindow

#: The tree-file parameters every trained detector plugin takes.
TRAINED_DETECTOR_PARAMS = (
    Param("weights", "str", "Weights file to load; 'shipped' (default): the project's Model-1 "
          "weights; null: untrained.", default="shipped", blackboard=False),
    Param("threshold", "float", "Probability at which a window is flagged.", default=0.5,
          minimum=0.01, maximum=0.99, blackboard=False),
)


#: The ``weights`` value that names a detector's shipped default weights.
SHIPPED = "shipped"


def shipped_weights_dir() -> Path:
    """The folder of the shipped weights (``bt_assembly/slip/weights``) and their metadata."""
    return Path(__file__).resolve().parent / "weights"


def resolve_weights(weights: str | Path | None, name: str, suffix: str) -> str | Path | None:
    """``weights`` with :data:`SHIPPED` replaced by the shipped file of detector ``name``.

    ``shipped`` names ``weights/NAME.SUFFIX`` (Model 1 on the rig set); ``shipped:VARIANT``
    names ``weights/NAME_VARIANT.SUFFIX`` (``shipped:task``: trained on the task set).

    Raises:
        WeightsError: shipped weights were asked for but none exist for ``name``.
    """
    if not (isinstance(weights, str) and (weights == SHIPPED or
                                           weights.startswith(SHIPPED + ":"))):
        return weights
    variant = weights.partition(":")[2]
    path = shipped_weights_dir() / f"{name}{'_' + variant if variant else ''}{suffix}"
    if not path.is_file():
        raise WeightsError(f"{path}: no shipped weights for the {name} detector (make "
                           f"slip-weights trains them)")
    return path


def check_feature(feature: str) -> None:
    """Raise a clear ValueError unless ``feature`` is one of the paper's four inputs."""
    if feature not in FEATURE_KINDS:
        raise ValueError(f"unknown feature {feature!r}; known: {', '.join(FEATURE_KINDS)}")


class WeightsError(UsageError):
    """A weights file is missing, corrupt, of another detector, or not in a safe format."""


def check_windows(windows: np.ndarray, window_size: int) -> np.ndarray:
    """``windows`` as a float array of shape (n, window_size), or a clear ValueError."""
    array = np.asarray(windows, dtype=float)
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != window_size:
        raise ValueError(f"expected windows of shape (n, {window_size}), got {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError("windows contain NaN or infinite force values (a sensor fault)")
    return array


class WindowDetector:
    """Base class of detectors that classify fixed-length force windows.

    Args:
        window_size: samples per window (the paper's 20).
        threshold: probability at or above which a window is flagged as slip.

    Attributes:
        FORMAT: the weights-file format tag of the subclass (``bt-assembly-slip-NAME/1``).
    """

    FORMAT = ""
    #: Whether training on rig data augments the windows
    #: (:data:`bt_assembly.slip.training.RIG_AUGMENTATION`): true for learned detectors.
    AUGMENTED_TRAINING = True

    def __init__(self, window_size: int = 20, threshold: float = 0.5):
        if window_size < 2:
            raise ValueError(f"window_size must be at least 2, got {window_size}")
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"threshold must be in (0, 1), got {threshold}")
        self.window_size = int(window_size)
        self.threshold = float(threshold)
        self._stream = StreamingWindow(self.window_size)
        self._single = np.zeros((1, self.window_size))

    def reset(self) -> None:
        """Forget the streaming history (a new grasp)."""
        self._stream.reset()

    def update(self, force_n: float) -> float:
        """Push one 20 Hz sample; the slip probability of the latest window (NaN until full).

        Raises:
            ValueError: for a NaN or infinite sample (a sensor fault, never "no slip").
        """
        if not math.isfinite(force_n):
            raise ValueError(f"load-cell sample is not finite: {force_n!r}")
        self._stream.push(force_n)
        if not self._stream.ready:
            return math.nan
        self._single[0, :] = self._stream.current
        return float(self.predict_proba(self._single)[0])

    def predict(self, windows: np.ndarray) -> np.ndarray:
        """0/1 flags: probability at or above :attr:`threshold`."""
        return self.predict_proba(windows) >= self.threshold

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def header(self) -> dict[str, Any]:
        return {"format": self.FORMAT, "window_size": self.window_size,
                "threshold": self.threshold}


def write_weights(path: str | Path, payload: dict[str, Any]) -> None:
    """Write a JSON weights file (atomically: a crash leaves the old file or none)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(payload, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    temporary.replace(path)


def read_weights(path: str | Path, expected_format: str) -> dict[str, Any]:
    """Read a JSON weights file written by :func:`write_weights` for ``expected_format``.

    Raises:
        WeightsError: missing, not JSON (a pickle, for one), or another detector's format.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise WeightsError(f"{path}: cannot read weights: {error.strerror or error}") from None
    try:
        payload = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise WeightsError(f"{path}: not a bt-assembly weights file (expected JSON of format "
                           f"{expected_format}; pickles and other formats are refused)") from None
    if not isinstance(payload, dict) or payload.get("format") != expected_format:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise WeightsError(f"{path}: weights of format {found!r}, expected {expected_format!r}")
    return payload
