"""From a slip dataset to trained detectors: windows, tags, splits, training, evaluation.

- :func:`windowed` turns the cases of a :class:`~bt_assembly.slip.datasets.RigDataset` into
  20-sample windows of the 20 Hz load-cell force and their tags (the paper's rel-motion(10),
  rel-motion(5) or incipient(2)), remembering each window's case.
- Two splits: :func:`split_by_case` (the paper's 70/30 by case) and :func:`split_by_condition`
  (held-out friction and force bands: the test cases' conditions were never seen in
  training, because overlapping windows of one case would leak across a random window split).
- :func:`evaluate` reports sensitivity and specificity with Wilson 95 % intervals.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .datasets import RigDataset
from .labels import incipient_labels, relative_motion_labels
from .metrics import ConfusionMatrix
from .windows import TAG_MIN_FLAGS, sliding_windows, tag_windows

TAGGINGS = tuple(TAG_MIN_FLAGS)


@dataclass
class Windowed:
    """Windows of a set of cases.

    Attributes:
        windows: force windows, shape (n, 20), in N.
        tags: 0/1 slip tags, shape (n,).
        case_index: the dataset row each window comes from, shape (n,).
    """

    windows: np.ndarray
    tags: np.ndarray
    case_index: np.ndarray


def windowed(dataset: RigDataset, cases: np.ndarray, tagging: str = "rel_motion_10",
             window: int = 20) -> Windowed:
    """Windows and tags of ``cases`` (dataset row indices)."""
    if tagging not in TAGGINGS:
        raise ValueError(f"unknown tagging {tagging!r}; known: {', '.join(TAGGINGS)}")
    windows, tags, owners = [], [], []
    for row in cases:
        force = np.asarray(dataset.force_20hz_n[row], dtype=float)
        if tagging == "incipient_2":
            labels = incipient_labels(dataset.t_20hz_s[row], float(dataset.onset_s[row]))
        else:
            labels = relative_motion_labels(dataset.rel_speed_20hz_m_s[row])
        w = sliding_windows(force, window, copy=True)
        windows.append(w)
        tags.append(tag_windows(labels, window, tagging).astype(np.int8))
        owners.append(np.full(len(w), row))
    return Windowed(np.concatenate(windows), np.concatenate(tags), np.concatenate(owners))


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
