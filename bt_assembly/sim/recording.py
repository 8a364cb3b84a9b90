"""The buffers of one simulated load-cell record, shared by every recording loop.

A slip record (the rig's, :func:`bt_assembly.sim.rig.simulate_rig_case`; the experimental
xArm set's, :mod:`bt_assembly.slip_study.experimental`) samples a few channels at every raw
load-cell instant (250 Hz: raw reading, true normal force, relative displacement and speed,
...), a number of samples known before the loop, and appends to a few streams whenever the
load cell emits a 20 Hz output. :class:`Recording` holds both kinds, so a loop only says what
it samples and when.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class Recording:
    """Preallocated raw channels and appended output streams of one record (float64).

    Args:
        n_raw: raw samples in the record.
        channels: names of the channels sampled at every raw instant.
        streams: names of the streams appended at each output.

    Attributes:
        raw: channel name -> array of shape (n_raw,), filled by :meth:`sample` (unwritten
            entries are uninitialized).
    """

    def __init__(self, n_raw: int, channels: Sequence[str], streams: Sequence[str] = ()
                 ) -> None:
        self.raw: dict[str, np.ndarray] = {name: np.empty(n_raw) for name in channels}
        self._streams: dict[str, list[float]] = {name: [] for name in streams}

    def sample(self, j: int, **values: float) -> None:
        """Store raw sample ``j`` of the named channels."""
        for name, value in values.items():
            self.raw[name][j] = value

    def emit(self, **values: float) -> None:
        """Append one output to the named streams."""
        for name, value in values.items():
            self._streams[name].append(value)

    def stream(self, name: str) -> np.ndarray:
        """The outputs of stream ``name`` so far, as an array."""
        return np.asarray(self._streams[name])
