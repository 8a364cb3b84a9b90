"""From a slip dataset to trained detectors: windows, tags, splits, training, evaluation.

- :func:`windowed` turns the cases of a :class:`~bt_assembly.slip_study.datasets.RigDataset` into
  20-sample windows of the 20 Hz load-cell force and their tags (the paper's rel-motion(10),
  rel-motion(5) or incipient(2)), remembering each window's case and whether it is near slip
  (the heuristic calibrates on the windows that are not, :func:`fit_labels`).
- Two splits: :func:`split_by_case` (the paper's 70/30 by case) and :func:`split_by_condition`
  (held-out friction and force bands: the test cases' conditions were never seen in
  training, because overlapping windows of one case would leak across a random window split).
- :func:`evaluate` reports sensitivity and specificity with Wilson 95 % intervals.
- :class:`Augmentation`: the sensor augmentation rig-trained detectors are trained with
  (:data:`RIG_AUGMENTATION`), so that a noisier or differently scaled load cell is not
  mistaken for slip.
"""

from __future__ import annotations

import inspect
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError
from ..plugins import nested_params
from ..slip.windows import TAG_MIN_FLAGS, sliding_windows, tag_windows, window_counts
from .datasets import RigDataset
from .labels import REL_SPEED_THRESHOLD_M_S, incipient_labels, relative_motion_labels
from .metrics import ConfusionMatrix

TAGGINGS = tuple(TAG_MIN_FLAGS)


@dataclass
class Windowed:
    """Windows of a set of cases.

    Attributes:
        windows: force windows, shape (n, 20), in N.
        tags: 0/1 slip tags, shape (n,).
        case_index: the dataset row each window comes from, shape (n,).
        near_slip: 0/1, shape (n,): 1 when a relative-motion slip sample lies in the window
            or within one window of it (:func:`record_near_slip`); 0 marks the clean no-slip
            stretches the heuristic calibrates on. None when not computed.
    """

    windows: np.ndarray
    tags: np.ndarray
    case_index: np.ndarray
    near_slip: np.ndarray | None = None

    def subset(self, keep: np.ndarray) -> Windowed:
        """The windows selected by ``keep`` (a boolean mask or indices)."""
        return Windowed(self.windows[keep], self.tags[keep], self.case_index[keep],
                        None if self.near_slip is None else self.near_slip[keep])


@dataclass(frozen=True)
class Augmentation:
    """Training-time sensor augmentation of force windows: a random gain and extra noise.

    Each window's variation about its own mean is scaled by a gain drawn log-uniformly in
    ``[1, gain]``, then white noise is added whose std is drawn per window uniformly in
    ``[0, noise_n]`` N. The window's mean (the grip force) is kept.

    Why: the rig's load cell is one sensor with one noise floor (0.005-0.02 N) and one path
    from friction to the normal force (the rig's lever). Trained on it as is, a detector
    learns "more fluctuation than the rig's noise = slip" and flags a stable grasp read by a
    noisier cell: the experimental set's 0.025-0.04 N cell (``bench/slip_domain_gap.py``
    measured the gap). With the augmentation, noise and the size of the fluctuation alone
    are no longer evidence; what is left is the shape of a slip. It costs sensitivity at
    the rig's smallest forces, where a slip moves the force by less than the added noise.

    Attributes:
        noise_n: bound of the extra noise's std, in N (0: none).
        gain: bound of the gain on the window's variation (1: none).
    """

    noise_n: float = 0.0
    gain: float = 1.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.noise_n) and self.noise_n >= 0):
            raise ValueError(f"augmentation noise_n must be >= 0, got {self.noise_n}")
        if not (np.isfinite(self.gain) and self.gain >= 1):
            raise ValueError(f"augmentation gain must be >= 1, got {self.gain}")

    @property
    def active(self) -> bool:
        """Whether this changes any window."""
        return self.noise_n > 0 or self.gain > 1

    def apply(self, windows: np.ndarray, seed: int) -> np.ndarray:
        """Augmented copies of ``windows`` (shape (n, w)), drawn from ``seed``; ``windows``
        themselves (as floats) when :attr:`active` is false."""
        out = np.asarray(windows, dtype=float)
        if not self.active:
            return out
        rng = np.random.default_rng(seed)
        if self.gain > 1:
            mean = out.mean(axis=1, keepdims=True)
            gains = np.exp(rng.uniform(0, np.log(self.gain), size=(len(out), 1)))
            out = mean + (out - mean) * gains
        if self.noise_n > 0:
            out = out + rng.normal(size=out.shape) * rng.uniform(0, self.noise_n,
                                                                 size=(len(out), 1))
        return out

    def as_dict(self) -> dict[str, float]:
        """The bounds as a JSON-ready mapping (metadata and reports)."""
        return {"noise_n": self.noise_n, "gain": self.gain}


#: The augmentation of every detector trained on rig data (``slip train --train-on rig`` and
#: the report's rig-trained rows): gain up to x4 and noise up to 0.05 N, 2.5 x the rig cell's
#: largest noise. ``bench/slip_domain_gap.py`` compares it with none and with each half.
RIG_AUGMENTATION = Augmentation(noise_n=0.05, gain=4.0)
#: No augmentation (task-set and experimental-set training).
NO_AUGMENTATION = Augmentation()


def _check_tagging(tagging: str) -> None:
    if tagging not in TAGGINGS:
        raise ValueError(f"unknown tagging {tagging!r}; known: {', '.join(TAGGINGS)}")


def record_tags(dataset: RigDataset, row: int, tagging: str = "rel_motion_10",
                window: int = 20) -> np.ndarray:
    """The tags of one dataset row's windows (boolean, one per window, as :func:`windowed`).

    Relative-motion labels use the dataset's ``slip_speed_m_s`` when it has one (the task set's
    5 mm/s), else :data:`~bt_assembly.slip_study.labels.REL_SPEED_THRESHOLD_M_S`; incipient labels
    follow the row's ``onset_s``.
    """
    _check_tagging(tagging)
    if tagging == "incipient_2":
        labels = incipient_labels(dataset.t_20hz_s[row], float(dataset.onset_s[row]))
    else:
        threshold = getattr(dataset, "slip_speed_m_s", REL_SPEED_THRESHOLD_M_S)
        labels = relative_motion_labels(dataset.rel_speed_20hz_m_s[row], threshold)
    return tag_windows(labels, window, tagging)


def record_near_slip(dataset: RigDataset, row: int, window: int = 20) -> np.ndarray:
    """Whether each of one row's windows (as :func:`windowed`) is near slip: a relative-motion
    slip sample (the labels of :func:`record_tags`, whatever the tagging) lies in the window
    or within ``window`` samples before or after it. The others are clean no-slip stretches:
    even the samples just before an onset, whose force may already move, are a window away.
    """
    threshold = getattr(dataset, "slip_speed_m_s", REL_SPEED_THRESHOLD_M_S)
    labels = relative_motion_labels(dataset.rel_speed_20hz_m_s[row], threshold)
    if len(labels) < window:
        return np.zeros(0, dtype=bool)
    padded = np.concatenate((np.zeros(window, dtype=bool), labels, np.zeros(window, bool)))
    # window k covers samples k .. k + w - 1; with w each side: padded[k .. k + 3w - 1]
    return window_counts(padded, 3 * window)[:len(labels) - window + 1] > 0


def fit_labels(detector: Any, data: Windowed) -> np.ndarray:
    """The labels ``detector.fit`` is given for ``data``: the tags, or ``data.near_slip`` for
    a detector whose ``FIT_LABELS`` is ``"near_slip"`` (the heuristic, which calibrates on
    clean stretches)."""
    if getattr(detector, "FIT_LABELS", "tags") == "near_slip":
        if data.near_slip is None:
            raise ValueError("these windows carry no near_slip labels (training.windowed "
                             "makes them)")
        return data.near_slip
    return data.tags


def windowed(dataset: RigDataset, cases: np.ndarray, tagging: str = "rel_motion_10",
             window: int = 20) -> Windowed:
    """Windows, tags (:func:`record_tags`) and near-slip marks (:func:`record_near_slip`) of
    ``cases`` (dataset row indices)."""
    _check_tagging(tagging)
    windows, tags, owners, near = [], [], [], []
    for row in cases:
        force = np.asarray(dataset.force_20hz_n[row], dtype=float)
        w = sliding_windows(force, window, copy=True)
        windows.append(w)
        tags.append(record_tags(dataset, row, tagging, window).astype(np.int8))
        near.append(record_near_slip(dataset, row, window).astype(np.int8))
        owners.append(np.full(len(w), row))
    return Windowed(np.concatenate(windows), np.concatenate(tags), np.concatenate(owners),
                    np.concatenate(near))


def split_by_case(n_cases: int, seed: int, train_fraction: float = 0.7
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The paper's split: a random ``train_fraction`` of the cases for training."""
    order = np.random.default_rng(seed).permutation(n_cases)
    cut = round(train_fraction * n_cases)
    return np.sort(order[:cut]), np.sort(order[cut:])


def split_by_condition(dataset: RigDataset, *, mu_band: tuple[float, float] = (0.45, 0.6),
                       force_band_n: tuple[float, float] = (1.5, 2.5)
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Hold out every case whose friction or force lies in a band: unseen conditions."""
    held = (((dataset.mu >= mu_band[0]) & (dataset.mu <= mu_band[1]))
            | ((dataset.normal_force_n >= force_band_n[0])
               & (dataset.normal_force_n <= force_band_n[1])))
    return np.flatnonzero(~held), np.flatnonzero(held)


def evaluate(detector: Any, data: Windowed) -> dict[str, Any]:
    """Sensitivity and specificity (with Wilson 95 % intervals) of ``detector`` on ``data``."""
    flags = detector.predict(data.windows)
    matrix = ConfusionMatrix.from_predictions(flags, data.tags.astype(bool))
    return {
        "windows": len(flags),
        "sensitivity": matrix.sensitivity,
        "sensitivity_ci95": matrix.interval("sensitivity"),
        "specificity": matrix.specificity,
        "specificity_ci95": matrix.interval("specificity"),
        "confusion": matrix.as_dict(),
    }


def metadata_path(weights: str | Path) -> Path:
    """Where the metadata of a weights file goes: ``lstm.pt`` -> ``lstm.meta.json``."""
    weights = Path(weights)
    return weights.with_name(weights.stem + ".meta.json")


def train_detector(factory: Any, name: str, *, data: str | Path, out: str | Path,
                   feature: str = "force", tagging: str = "rel_motion_10",
                   split: str = "condition", epochs: int = 20, seed: int = 0,
                   experimental: str | Path | None = None,
                   train_on: str = "rig",
                   augmentation: Augmentation | None = None) -> dict[str, Any]:
    """Train one detector on a dataset, save it, and write its metadata beside it.

    The detector is built by ``factory`` with only the training options its constructor takes
    (``feature``, ``epochs``, ``seed``) and no weights, trained on the training split's
    windows, and evaluated on the held-out split (and on ``experimental``, an xarm dataset
    that is never trained on). ``train_on``: ``"rig"`` (``data`` is a rig set; ``split`` by
    condition or case) or ``"task"`` (``data`` is a task set,
    :mod:`~bt_assembly.slip_study.task_data`; a seeded 75/25 split by episode). The training
    windows are augmented with ``augmentation`` (default: :data:`RIG_AUGMENTATION` for rig
    data unless the detector's ``AUGMENTED_TRAINING`` is false, as the paper's heuristic's;
    none for a task set, whose windows come from the xArm's own load cell).

    Returns:
        The metadata written to :func:`metadata_path` (``out``): ``detector``, ``feature``,
        ``tagging``, ``split``, ``epochs``, ``seed``, ``data`` (folder, seed and fingerprint of
        each dataset), ``train_windows``, ``train_wall_s``, ``metrics`` (split name ->
        :func:`evaluate`'s result), ``augmentation`` (:meth:`Augmentation.as_dict`),
        ``command`` (the command line) and ``metadata_file``.
    """
    from .datasets import load_rig_dataset

    if nested_params(factory):
        raise UsageError(f"slip train: '{name}' combines trained detectors and is not trained "
                         f"itself; train each of its members")
    untrainable = [m for m in ("fit", "predict_proba", "save", "load")
                   if not callable(getattr(factory, m, None))]
    if untrainable:
        raise UsageError(f"slip train: '{name}' is a streaming-only slip detector (it lacks "
                         f"{', '.join(untrainable)} of a TrainableSlipDetector)")
    if train_on == "task":
        from .task_data import load_task_dataset

        dataset: Any = load_task_dataset(data)
        split = "episode"
        train_cases, test_cases = split_by_case(len(dataset), seed, train_fraction=0.75)
    else:
        dataset = load_rig_dataset(data)
        if split == "case":
            train_cases, test_cases = split_by_case(len(dataset), seed)
        else:
            train_cases, test_cases = split_by_condition(dataset)
    train = windowed(dataset, train_cases, tagging)
    if augmentation is None:
        augmentation = RIG_AUGMENTATION if train_on == "rig" and getattr(
            factory, "AUGMENTED_TRAINING", True) else NO_AUGMENTATION
    train_windows = augmentation.apply(train.windows, seed)
    wanted: dict[str, Any] = {"feature": feature, "epochs": epochs, "seed": seed,
                              "weights": None}
    accepted = inspect.signature(factory).parameters
    if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in accepted.values()):
        wanted = {k: v for k, v in wanted.items() if k in accepted}
    detector = factory(**wanted)
    started = time.perf_counter()
    detector.fit(train_windows, fit_labels(detector, train))
    wall_s = time.perf_counter() - started
    detector.save(out)
    sources = {train_on: dataset}
    metrics = {f"held-out {train_on} (split by {split})":
               evaluate(detector, windowed(dataset, test_cases, tagging))}
    if experimental is not None:
        from .experimental import load_experimental_dataset

        xarm = load_experimental_dataset(experimental)
        sources["experimental"] = xarm
        metrics["experimental"] = evaluate(detector, windowed(xarm, np.arange(len(xarm)),
                                                              tagging))
    meta = {
        "detector": name, "trained_on": train_on, "feature": feature, "tagging": tagging,
        "split": split,
        "epochs": epochs, "seed": seed,
        "data": {key: {"folder": str(ds.directory), "seed": ds.seed,
                       "fingerprint": ds.manifest.get("fingerprint")}
                 for key, ds in sources.items()},
        "train_windows": len(train.tags), "train_wall_s": round(wall_s, 2),
        "augmentation": augmentation.as_dict(),
        "metrics": metrics,
        "command": " ".join(["bt-assembly", *sys.argv[1:]]),
        "metadata_file": str(metadata_path(out)),
    }
    metadata_path(out).write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
    return meta
