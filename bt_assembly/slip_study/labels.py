"""Per-sample slip labels of a 20 Hz trace (the paper's section III-B).

The paper labels slip two ways (its Fig. 5):

- **relative motion**: every sample during which the object moves relative to the gripper;
- **incipient**: "a short period when the slip initiates".

Both are computed here from the simulator's ground truth (:class:`bt_assembly.sim.rig.RigTrace`:
``rel_speed_20hz_m_s``, ``t_20hz_s``, ``slip_onset_s`` and ``events``), never from the force
the detector sees. Labels are boolean arrays aligned with the 20 Hz samples; the window tags
that the models train on are computed from them by :func:`bt_assembly.slip.windows.tag_windows`.

Choices (and why):

- **Relative-motion threshold** ``1e-3`` m/s (:data:`REL_SPEED_THRESHOLD_M_S`). MuJoCo's soft
  friction creeps while it should stick (about 0.1-0.4 mm/s on the rig at ``impratio`` 10), so
  ``speed > 0`` would label every held sample as slip. 1 mm/s sits 2.5x above the fastest creep
  measured and 5-40x below the rig's slide speeds (5-40 mm/s), and it is the threshold of the
  rig's friction switch (``RigCase.slip_speed_m_s``), so these labels equal
  ``RigTrace.slip_20hz`` for a rig trace with the default case.
- **Incipient window** ``0.25`` s after each onset (:data:`INCIPIENT_WINDOW_S`): 5 samples at
  20 Hz. In MuJoCo breakaway is near-instant (the friction switch fires within one 1 ms step
  and the stored shear is released within the contact time constant, 15-30 ms), so there is no
  physically measured "incipient phase" to copy; the window is a convention. 0.25 s covers the
  first 20 Hz sample at or after the onset, the load cell's settling (4 ms time constant) and
  the drop from ``mu_s`` to ``mu_k`` a few samples long. A window under 0.1 s (2 samples)
  would make the paper's "Incipient (2)" tag (at least 2 flags in a window of 20) unreachable;
  with 5 samples, 22 consecutive windows per onset are tagged. It is short against a rig slide
  (1-2.5 s), so incipient and relative-motion labels stay distinct.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

#: Relative speed above which a sample is labelled as relative-motion slip, in m/s.
REL_SPEED_THRESHOLD_M_S = 1e-3
#: Length of the incipient label after each slip onset, in s (5 samples at 20 Hz).
INCIPIENT_WINDOW_S = 0.25
#: Tolerance on sample instants, in s: nominal 20 Hz instants such as ``3 * 0.05`` carry
#: floating-point error, and an onset exactly on an instant must label that sample.
TIME_TOLERANCE_S = 1e-9


def relative_motion_labels(rel_speed_m_s: np.ndarray | Sequence[float],
                           threshold_m_s: float = REL_SPEED_THRESHOLD_M_S,
                           min_samples: int = 1) -> np.ndarray:
    """Relative-motion slip labels: slip while the block-to-pad relative speed exceeds a threshold.

    Args:
        rel_speed_m_s: tangential relative speed at the contact at each sample, in m/s,
            shape (n,). NaN (no measurement) is labelled no slip.
        threshold_m_s: a sample is slip when its speed is strictly greater than this, in m/s
            (see the module docstring for the default of 1 mm/s).
        min_samples: debounce: runs of slip shorter than this many consecutive samples are
            cleared (1, the default, keeps every run; 2 drops isolated one-sample spikes).

    Returns:
        Boolean array of shape (n,), True where the sample is slip.

    Raises:
        ValueError: ``rel_speed_m_s`` is not 1-D, ``threshold_m_s`` is not a positive finite
            number, or ``min_samples < 1``.
    """
    speed = np.asarray(rel_speed_m_s, dtype=float)
    if speed.ndim != 1:
        raise ValueError(f"rel_speed_m_s must be 1-D, got shape {speed.shape}")
    if not (math.isfinite(threshold_m_s) and threshold_m_s > 0):
        raise ValueError(f"threshold_m_s must be a positive finite number, got {threshold_m_s}")
    if min_samples < 1:
        raise ValueError(f"min_samples must be >= 1, got {min_samples}")
    labels = speed > threshold_m_s  # NaN compares False
    if min_samples > 1:
        labels = _drop_short_runs(labels, min_samples)
    return labels


def incipient_labels(t_s: np.ndarray | Sequence[float],
                     onset_s: float | Iterable[float],
                     window_s: float = INCIPIENT_WINDOW_S) -> np.ndarray:
    """Incipient slip labels: the first ``window_s`` seconds after each slip onset.

    A sample at instant ``t`` is labelled when ``onset <= t < onset + window_s`` for some onset
    (within :data:`TIME_TOLERANCE_S`), so the first labelled sample is the first one at or after
    the onset: the first the detector could see it in. At 20 Hz and 0.25 s that is 5 samples.

    Args:
        t_s: sample instants in s, shape (n,), increasing (``RigTrace.t_20hz_s``).
        onset_s: one onset time in s (``RigTrace.slip_onset_s``) or several (the ``"slip"``
            times of ``RigTrace.events``, see :func:`slip_onsets_s`). NaN onsets, meaning the
            trace never slipped, label nothing.
        window_s: length of the label after each onset, in s (see the module docstring).

    Returns:
        Boolean array of shape (n,); all False for a trace with no slip.

    Raises:
        ValueError: ``t_s`` is not 1-D or ``window_s`` is not a positive finite number.
    """
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t_s must be 1-D, got shape {t.shape}")
    if not (math.isfinite(window_s) and window_s > 0):
        raise ValueError(f"window_s must be a positive finite number, got {window_s}")
    onsets = np.atleast_1d(np.asarray(onset_s, dtype=float)).ravel()
    labels = np.zeros(t.shape, dtype=bool)
    for onset in onsets[np.isfinite(onsets)]:
        labels |= (t >= onset - TIME_TOLERANCE_S) & (t < onset + window_s - TIME_TOLERANCE_S)
    return labels


def slip_onsets_s(events: Iterable[tuple[float, str]]) -> list[float]:
    """The onset times of a friction switch's event list (``RigTrace.events``).

    Args:
        events: ``(time_s, "slip" | "stick")`` transitions.

    Returns:
        The times of the ``"slip"`` transitions, in s, in the order given (empty: no slip).
    """
    return [float(t) for t, kind in events if kind == "slip"]


def _drop_short_runs(labels: np.ndarray, min_samples: int) -> np.ndarray:
    """Clear runs of True shorter than ``min_samples`` (runs touching either end included)."""
    padded = np.concatenate(([False], labels, [False])).astype(np.int8)
    edges = np.diff(padded)
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1)
    out = labels.copy()
    for start, end in zip(starts, ends, strict=True):
        if end - start < min_samples:
            out[start:end] = False
    return out
