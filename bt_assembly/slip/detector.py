r"""What every window-based slip detector shares: streaming over the 20 Hz load-cell stream,
input validation, and a weights-file header that cannot execute code.

A detector classifies one window of ``window_size`` force samples (N). :class:`WindowDetector`
implements :class:`bt_assembly.protocols.StreamingSlipDetector` once (what the slip guard
calls): ``update(force_n)`` pushes the sample into a preallocated ring buffer and, once a full
window is there, returns ``predict_proba`` of that window; ``flag`` is the protocol's. Its
subclasses are also :class:`bt_assembly.protocols.TrainableSlipDetector`\ s: they implement
``fit``, ``predict_proba``, ``save`` and ``load``.

Weights files are JSON (numbers and strings only) with a ``format`` field naming the detector
kind and version; :func:`read_weights` refuses anything else with a one-line reason, so a pickle
or a file of the wrong detector is never loaded.

A weights file is untrusted input: every detector's loader reads it through
:func:`read_weights_bytes` (a regular file of bounded size, never ``/dev/zero`` or a FIFO) and
checks every value before it allocates or computes with it (:func:`check_integer`,
:func:`check_number`, :func:`check_array`, :func:`check_archive`): sizes within the stated
maxima (:data:`MAX_WINDOW_SIZE`, ...), numbers finite and within :data:`MAX_WEIGHT_MAGNITUDE`,
scales at least :data:`MIN_INPUT_SCALE`, probabilities and thresholds in range. These bounds
also make the outputs provable: a loaded detector returns finite probabilities in [0, 1] for
every window of forces within +/- :data:`MAX_FORCE_N` (the slip guard's largest
``max_force_n``), in float32 as in float64.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError, one_line
from ..files import (
    MAX_JSON_WEIGHTS_BYTES,
    FileRefused,
    check_zip_archive,
    parse_strict_json,
    read_bounded,
)
from ..protocols import StreamingSlipDetector
from ..vocabulary.params import Param
from .grasp_normalized import GraspNormalizer
from .windows import FEATURE_KINDS, StreamingWindow

#: The tree-file parameters every trained detector plugin takes.
TRAINED_DETECTOR_PARAMS = (
    Param("weights", "str", "Weights file to load; 'shipped' (default): the project's Model-1 "
          "weights; null: untrained.", default="shipped", blackboard=False),
    Param("threshold", "float", "Probability at which a window is flagged; absent: the "
          "weights file's own (calibrated) threshold, 0.5 untrained.", default=None,
          minimum=0.01, maximum=0.99, blackboard=False),
)

#: The flag threshold of an untrained detector given none.
DEFAULT_THRESHOLD = 0.5


#: The ``weights`` value that names a detector's shipped default weights.
SHIPPED = "shipped"

#: The largest window (samples) a detector takes, from a weights file or a constructor: 50 s
#: at 20 Hz (the paper's window is 20). Checked before the ring buffer is allocated.
MAX_WINDOW_SIZE = 1000
#: The largest magnitude of any learned number in a weights file (network weights and biases,
#: SVM coefficients, intercepts and calibration, input means). The shipped ones are under 10;
#: with this bound and :data:`MIN_INPUT_SCALE` no detector's arithmetic can overflow (float32
#: included) on forces within :data:`MAX_FORCE_N`.
MAX_WEIGHT_MAGNITUDE = 1e4
#: The smallest input scale (standard deviation that divides a feature) a weights file may
#: hold; training replaces a smaller one by 1, as it does a zero one.
MIN_INPUT_SCALE = 1e-6
#: The largest input scale a weights file may hold.
MAX_INPUT_SCALE = 1e6
#: The force magnitude (N) up to which a loaded detector's outputs are guaranteed finite
#: probabilities: the slip guard's largest ``max_force_n``.
MAX_FORCE_N = 1e4
#: The most members (files) in a weights archive (a torch file or an .npz), and the largest
#: central directory read: a zip's directory is parsed before any limit on its content applies.
MAX_ARCHIVE_MEMBERS = 256
MAX_ARCHIVE_DIRECTORY_BYTES = 256 * 1024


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
    """A weights file is missing, corrupt, of another detector, or not in a safe format.

    The message is one line and starts with the file's path.
    """

    def __init__(self, message: str):
        super().__init__(one_line(message))


def read_weights_bytes(path: str | Path, limit: int) -> bytes:
    """The bytes of the weights file ``path``: a regular file of at most ``limit`` bytes.

    Raises:
        WeightsError: missing, unreadable, not a regular file (a directory, ``/dev/zero``, a
            FIFO: refused without blocking) or larger than ``limit``.
    """
    try:
        return read_bounded(path, limit, "weights file")
    except FileRefused as error:
        raise WeightsError(f"{path}: cannot read weights: {error.reason}") from None


def parse_json(raw: bytes | str) -> Any:
    """JSON weights text as Python values, strictly (:func:`bt_assembly.files.parse_strict_json`).

    Raises:
        ValueError: not UTF-8 JSON, nested too deeply, an integer of too many digits, or a
            number that is not finite (``NaN``, ``Infinity``, ``1e400``).
    """
    return parse_strict_json(raw)


def check_integer(value: Any, name: str, low: int, high: int) -> int:
    """``value`` if it is an integer (not a bool) in [low, high], else a ValueError naming it."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {_shown(value)}")
    if not low <= value <= high:
        raise ValueError(f"{name} must be in [{low}, {high}], got {_shown(value)}")
    return int(value)


def check_number(value: Any, name: str, low: float = -math.inf, high: float = math.inf, *,
                 open_low: bool = False, open_high: bool = False) -> float:
    """``value`` as a float if it is a finite number (not a bool) in the range, else a
    ValueError naming it. ``open_low`` / ``open_high`` exclude the bounds."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a number, got {_shown(value)}")
    try:
        number = float(value)
    except OverflowError:  # an int beyond float's range
        number = math.inf
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {_shown(value)}")
    if number < low or number > high or (open_low and number == low) or \
            (open_high and number == high):
        brackets = ("(" if open_low else "[", ")" if open_high else "]")
        raise ValueError(f"{name} must be in {brackets[0]}{low:g}, {high:g}{brackets[1]}, got "
                         f"{_shown(value)}")
    return number


def check_probability_threshold(value: Any, name: str = "threshold") -> float:
    """A flag threshold: a finite number strictly between 0 and 1."""
    return check_number(value, name, 0.0, 1.0, open_low=True, open_high=True)


def check_array(array: np.ndarray, name: str, shape: tuple[int, ...] | None = None, *,
                magnitude: float = MAX_WEIGHT_MAGNITUDE, low: float | None = None) -> None:
    """Check a float array from a weights file: its shape (when given), every element finite,
    at most ``magnitude`` in absolute value and at least ``low`` (when given).

    Raises:
        ValueError: naming ``name`` and the first problem.
    """
    if shape is not None and tuple(array.shape) != tuple(shape):
        raise ValueError(f"{name} has shape {tuple(array.shape)}, expected {tuple(shape)}")
    if array.size == 0:
        return
    if not np.isfinite(array).all():
        raise ValueError(f"{name} holds NaN or infinite values")
    largest = float(np.abs(array).max())
    if largest > magnitude:
        raise ValueError(f"{name} holds {largest:g}, beyond the limit of {magnitude:g}")
    if low is not None and float(array.min()) < low:
        raise ValueError(f"{name} holds {float(array.min()):g}, under the least allowed "
                         f"{low:g}")


def check_header(payload: dict[str, Any]) -> tuple[int, float]:
    """The ``window_size`` and ``threshold`` of a weights file's header, checked.

    Raises:
        KeyError, ValueError: a field is missing, not a number or out of range.
    """
    return (check_integer(payload["window_size"], "window_size", 2, MAX_WINDOW_SIZE),
            check_probability_threshold(payload["threshold"]))


def check_archive(data: bytes, limit: int) -> None:
    """Check a zip archive (a torch weights file, an .npz) before any reader parses it
    (:func:`bt_assembly.files.check_zip_archive`): at most :data:`MAX_ARCHIVE_MEMBERS`
    entries in a directory of at most :data:`MAX_ARCHIVE_DIRECTORY_BYTES`, members of at most
    ``limit`` bytes uncompressed together.

    Raises:
        ValueError: not a zip archive, or beyond one of the limits.
    """
    check_zip_archive(data, limit, max_members=MAX_ARCHIVE_MEMBERS,
                      max_directory_bytes=MAX_ARCHIVE_DIRECTORY_BYTES)


def error_reason(error: BaseException) -> str:
    """The first line of an exception's message (or its type), at most 160 characters, for a
    one-line WeightsError about a reader's failure."""
    lines = str(error).strip().splitlines()
    return (lines[0] if lines else type(error).__name__)[:160]


def _shown(value: Any) -> str:
    """``value`` for an error message: its repr, cut to 40 characters."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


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


class WindowDetector(StreamingSlipDetector):
    """Base class of detectors that classify fixed-length force windows (streaming here,
    trainable in each subclass).

    Args:
        window_size: samples per window (the paper's 20).
        threshold: probability at or above which a window is flagged as slip.

    Attributes:
        FORMAT: the weights-file format tag of the subclass (``bt-assembly-slip-NAME/1``).
    """

    FORMAT = ""
    #: Whether training on rig data augments the windows
    #: (:data:`bt_assembly.slip_study.training.RIG_AUGMENTATION`): true for learned detectors.
    AUGMENTED_TRAINING = True

    def __init__(self, window_size: int = 20, threshold: float = 0.5):
        if not 2 <= window_size <= MAX_WINDOW_SIZE:
            raise ValueError(f"window_size must be in [2, {MAX_WINDOW_SIZE}], got {window_size}")
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"threshold must be in (0, 1), got {threshold}")
        self.window_size = int(window_size)
        self.threshold = float(threshold)
        self._stream = StreamingWindow(self.window_size)
        self._single = np.zeros((1, self.window_size))
        self._normalizer: GraspNormalizer | None = None
        self._calibration: list[float] = []
        self._level, self._scale = 0.0, 1.0

    @property
    def grasp_normalizer(self) -> GraspNormalizer | None:
        """The per-grasp normalization of the stream (:mod:`.grasp_normalized`), or None.

        With one, :meth:`update` takes the raw force and feeds the windows the force in units
        of the grasp's quiet first ``calibration`` samples, which also fill the first window;
        :meth:`predict_proba` takes windows already normalized (as training saw them).
        """
        return self._normalizer

    @grasp_normalizer.setter
    def grasp_normalizer(self, normalizer: GraspNormalizer | None) -> None:
        if normalizer is not None and normalizer.calibration > self.window_size:
            raise ValueError(f"a calibration of {normalizer.calibration} samples is longer "
                             f"than the window ({self.window_size}): the first output would "
                             f"come after the window is full")
        self._normalizer = normalizer
        self.reset()

    def reset(self) -> None:
        """Forget the streaming history (a new grasp), and the grasp's calibration."""
        self._stream.reset()
        self._calibration = []
        self._level, self._scale = 0.0, 1.0

    def update(self, force_n: float) -> float:
        """Push one 20 Hz sample; the slip probability of the latest window (NaN until full).

        Raises:
            ValueError: for a NaN or infinite sample (a sensor fault, never "no slip").
        """
        if not self._push(force_n):
            return math.nan
        self._single[0, :] = self._stream.current
        return float(self.predict_proba(self._single)[0])

    def _push(self, force_n: float) -> bool:
        """Check one sample, normalize it (with a :attr:`grasp_normalizer`) and push it into
        the window; whether a full window is there.

        Raises:
            ValueError: for a NaN or infinite sample.
        """
        if not math.isfinite(force_n):
            raise ValueError(f"load-cell sample is not finite: {force_n!r}")
        normalizer = self._normalizer
        if normalizer is not None:
            if len(self._calibration) < normalizer.calibration:
                self._calibration.append(force_n)
                if len(self._calibration) < normalizer.calibration:
                    return False
                self._level, self._scale = normalizer.fit(np.asarray(self._calibration))
                for value in self._calibration[:-1]:
                    self._stream.push((value - self._level) / self._scale)
            force_n = (force_n - self._level) / self._scale
        self._stream.push(force_n)
        return self._stream.ready

    def predict(self, windows: np.ndarray) -> np.ndarray:
        """0/1 flags: probability at or above :attr:`threshold`."""
        return self.predict_proba(windows) >= self.threshold

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def header(self) -> dict[str, Any]:
        return {"format": self.FORMAT, "window_size": self.window_size,
                "threshold": self.threshold}

    @classmethod
    def check(cls, params: dict[str, Any]) -> list[str]:
        """Problems with a tree file's (already type-checked) parameters that only building
        the detector finds: its weights file missing, not a regular file, too large, of
        another detector, or with a value out of range. ``bt-assembly validate`` calls it for
        every chosen slip detector (the same contract as a fault type's ``check``).

        Returns:
            One-line problems; empty when the detector builds.
        """
        try:
            cls(**params)
        except UsageError as error:  # WeightsError included
            return [str(error)]
        except (ValueError, TypeError) as error:
            return [one_line(f"{type(error).__name__}: {error}")]
        return []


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
    return json_weights(read_weights_bytes(path, MAX_JSON_WEIGHTS_BYTES), path, expected_format)


def json_weights(raw: bytes, path: str | Path, expected_format: str) -> dict[str, Any]:
    """The JSON weights ``raw`` (read from ``path``), checked to be of ``expected_format``.

    Raises:
        WeightsError: not strict JSON, or another detector's format.
    """
    try:
        payload = parse_json(raw)
    except ValueError as error:
        reason = (str(error).splitlines() or [type(error).__name__])[0][:80]
        raise WeightsError(f"{path}: not a bt-assembly weights file (expected JSON of format "
                           f"{expected_format}; pickles and other formats are refused: "
                           f"{reason})") from None
    if not isinstance(payload, dict) or payload.get("format") != expected_format:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise WeightsError(f"{path}: weights of format {_shown(found)}, expected "
                           f"{expected_format!r}")
    return payload
