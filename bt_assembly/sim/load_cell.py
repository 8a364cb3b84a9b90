"""The fingertip load cell: a uni-axial button cell (Futek LLB350 class) and its signal chain.

The paper's cell was sampled at 250 Hz and the stream down-sampled to 20 Hz for slip detection.
This module turns the simulator's true normal force into both streams, with the imperfections a
detector must not be able to ignore (a clean simulated trace makes slip trivially visible):

1. **Bandwidth**: a first-order low-pass with cut-off ``bandwidth_hz``, discretized exactly for
   the raw sample period (``y += alpha * (x - y)``, ``alpha = 1 - exp(-2 pi fc / fs)``). It
   stands for the signal conditioner; the button cell itself rings in the kHz. The filter runs
   on the 250 Hz samples it is given, so force content above 125 Hz in the simulation aliases
   as it would into an unfiltered ADC; at 40 Hz the first-order roll-off already attenuates
   125 Hz to 0.30 of its amplitude. It starts settled at the first sample (no power-on
   transient).
2. **Offset**: a constant ``offset_n`` (zero drift, tare error), added after the filter.
3. **Noise**: white Gaussian noise of std ``noise_std_n`` per raw sample (electronics and ADC),
   added after the filter, so the 20 Hz stream carries it undiminished when decimated by
   ``"latest"``.
4. **Quantization**: rounding to the nearest multiple of ``resolution_n``.
5. **Clipping**: to +/- ``full_scale_n`` (the cell's rated capacity; 45 N is the 10 lb model).

Decimation 250 Hz -> 20 Hz. 250 / 20 = 12.5 is not an integer, so output ``k`` belongs to the
instant ``T_k = t_0 + k / output_rate_hz`` (``t_0``: the first sample after :meth:`LoadCell.reset`)
and is computed from raw sample indices ``n_k = floor(k * fs / fo)`` (0, 12, 25, 37, 50, ...),
integer arithmetic, so no floating-point drift. Two methods (``LoadCellConfig.decimation``):

- ``"latest"`` (default): output ``k`` is the raw sample ``n_k``, the latest one at or before
  ``T_k``; what a 20 Hz publisher that forwards the newest reading produces. The paper says only
  "down-sampled", and this is the simplest reading of it.
- ``"mean"``: output ``k`` is the mean of the raw samples ``n_{k-1} + 1 .. n_k`` (12 or 13
  samples, a boxcar anti-aliasing filter; it divides white noise by about sqrt(12.5)).

Output timestamps are the nominal instants ``T_k``, spaced exactly ``1 / output_rate_hz``.

The hot path (:meth:`LoadCell.sample`, called every 4 ms of simulated time) does scalar Python
arithmetic only: noise is drawn from the generator in blocks and consumed one value at a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

#: How many noise values are drawn from the generator at a time.
_NOISE_BLOCK = 4096


@dataclass(frozen=True)
class LoadCellConfig:
    """Settings of the load cell and its signal chain (see the module docstring for the order).

    Attributes:
        sample_rate_hz: raw sampling rate; the world calls :meth:`LoadCell.sample` at this rate.
        output_rate_hz: rate of the decimated stream that slip detectors read (the paper: 20 Hz).
        bandwidth_hz: cut-off of the first-order low-pass. 40 Hz: a typical setting of a
            strain-gauge conditioner used with 250 Hz sampling, well under the 125 Hz Nyquist
            limit and fast enough (time constant 4 ms) to keep an onset step sharp at 20 Hz.
        noise_std_n: standard deviation of the white noise added to every raw sample, in N.
            0.01 N is about 0.02 % of the 45 N capacity, typical of a 24-bit conditioner.
        resolution_n: quantization step in N (0 disables quantization).
        offset_n: constant offset added to every reading, in N (tare error).
        full_scale_n: capacity; readings are clipped to +/- this value, in N.
        decimation: ``"latest"`` or ``"mean"`` (see the module docstring).
    """

    sample_rate_hz: float = 250.0
    output_rate_hz: float = 20.0
    bandwidth_hz: float = 40.0
    noise_std_n: float = 0.01
    resolution_n: float = 0.005
    offset_n: float = 0.0
    full_scale_n: float = 45.0
    decimation: Literal["latest", "mean"] = "latest"

    def __post_init__(self) -> None:
        for name in ("sample_rate_hz", "output_rate_hz", "bandwidth_hz", "noise_std_n",
                     "resolution_n", "offset_n", "full_scale_n"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"LoadCellConfig.{name} must be a finite number, got {value!r}")
        if self.sample_rate_hz <= 0:
            raise ValueError(f"sample_rate_hz must be > 0, got {self.sample_rate_hz}")
        if not 0 < self.output_rate_hz <= self.sample_rate_hz:
            raise ValueError(
                f"output_rate_hz must be in (0, sample_rate_hz={self.sample_rate_hz}], "
                f"got {self.output_rate_hz}")
        nyquist_hz = self.sample_rate_hz / 2
        if not 0 < self.bandwidth_hz < nyquist_hz:
            raise ValueError(
                f"bandwidth_hz must be in (0, {nyquist_hz:g}) (the Nyquist limit of "
                f"{self.sample_rate_hz:g} Hz sampling), got {self.bandwidth_hz}")
        if self.noise_std_n < 0:
            raise ValueError(f"noise_std_n must be >= 0, got {self.noise_std_n}")
        if self.full_scale_n <= 0:
            raise ValueError(f"full_scale_n must be > 0, got {self.full_scale_n}")
        if not 0 <= self.resolution_n < self.full_scale_n:
            raise ValueError(
                f"resolution_n must be in [0, full_scale_n={self.full_scale_n}), "
                f"got {self.resolution_n}")
        if abs(self.offset_n) >= self.full_scale_n:
            raise ValueError(
                f"|offset_n| must be < full_scale_n={self.full_scale_n}, got {self.offset_n}")
        if self.decimation not in ("latest", "mean"):
            raise ValueError(
                f"decimation must be 'latest' or 'mean', got {self.decimation!r}")

    @property
    def time_constant_s(self) -> float:
        """The low-pass time constant ``1 / (2 pi bandwidth_hz)``, in seconds."""
        return 1.0 / (2.0 * math.pi * self.bandwidth_hz)


class LoadCell:
    """A seeded load cell: true force in at the raw rate, raw and decimated readings out.

    Call :meth:`sample` once per raw period (every ``1 / sample_rate_hz`` s of simulated time).
    After each call, :attr:`new_output` says whether that sample completed a decimated output;
    :attr:`output_n` and :attr:`output_t_s` hold the latest one.

    Attributes:
        config: the settings.
        raw_n: the latest raw reading in N (NaN before the first sample).
        output_n: the latest decimated reading in N (NaN before the first one).
        output_t_s: the nominal instant of :attr:`output_n`, in seconds (NaN before it).
        new_output: True when the latest :meth:`sample` call produced a decimated output.
        output_count: decimated outputs produced since :meth:`reset`.
    """

    def __init__(self, config: LoadCellConfig | None = None, seed: int | None = 0) -> None:
        """Create the cell.

        Args:
            config: the settings (defaults to :class:`LoadCellConfig`).
            seed: seed of the noise generator (see :meth:`reset`).
        """
        self.config = config if config is not None else LoadCellConfig()
        cfg = self.config
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * cfg.bandwidth_hz / cfg.sample_rate_hz)
        self._ratio = cfg.sample_rate_hz / cfg.output_rate_hz
        self._raw_period_s = 1.0 / cfg.sample_rate_hz
        self._out_period_s = 1.0 / cfg.output_rate_hz
        self._mean = cfg.decimation == "mean"
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Forget all state and reseed the noise generator.

        Args:
            seed: seed for :func:`numpy.random.default_rng`; the same seed and the same inputs
                give the same readings, bit for bit. None draws fresh entropy.
        """
        self._rng = np.random.default_rng(seed)
        self._noise: list[float] = []
        self._noise_i = 0
        self._state = math.nan
        self._n = 0
        self._k = 0
        self._next_emit = 0
        self._t0_s = math.nan
        self._acc = 0.0
        self._acc_count = 0
        self.raw_n = math.nan
        self.output_n = math.nan
        self.output_t_s = math.nan
        self.new_output = False
        self.output_count = 0

    def _next_noise(self) -> float:
        if self._noise_i >= len(self._noise):
            self._noise = self._rng.standard_normal(_NOISE_BLOCK).tolist()
            self._noise_i = 0
        value = self._noise[self._noise_i]
        self._noise_i += 1
        return value

    def sample(self, true_force_n: float, t_s: float) -> float:
        """Take one raw sample of ``true_force_n`` at simulated time ``t_s``.

        Args:
            true_force_n: the true force on the cell, in N (compression positive).
            t_s: the simulated time of this sample, in s; must advance by one raw period per
                call (checked to within half a period, so a world calling at the wrong rate
                fails loudly instead of silently distorting the 20 Hz stream).

        Returns:
            The raw reading in N (filtered, offset, noisy, quantized, clipped).

        Raises:
            ValueError: ``true_force_n`` is NaN or infinite (a physics divergence), or ``t_s``
                is off the raw sampling grid.
        """
        x = float(true_force_n)
        if not math.isfinite(x):
            raise ValueError(
                f"load cell got a non-finite true force ({x!r}) at t = {t_s} s: the physics "
                "diverged or the force was never set")
        cfg = self.config
        n = self._n
        if n == 0:
            self._t0_s = float(t_s)
            self._state = x
        else:
            expected_s = self._t0_s + n * self._raw_period_s
            if abs(t_s - expected_s) > 0.5 * self._raw_period_s:
                raise ValueError(
                    f"load cell sampled at t = {t_s} s, expected {expected_s:.6f} s: call "
                    f"sample() every 1/{cfg.sample_rate_hz:g} s")
            self._state += self._alpha * (x - self._state)
        y = self._state + cfg.offset_n
        if cfg.noise_std_n > 0.0:
            y += cfg.noise_std_n * self._next_noise()
        if cfg.resolution_n > 0.0:
            y = round(y / cfg.resolution_n) * cfg.resolution_n
        fs = cfg.full_scale_n
        if y > fs:
            y = fs
        elif y < -fs:
            y = -fs
        self.raw_n = y
        if self._mean:
            self._acc += y
            self._acc_count += 1
        if n == self._next_emit:
            if self._mean:
                self.output_n = self._acc / self._acc_count
                self._acc = 0.0
                self._acc_count = 0
            else:
                self.output_n = y
            self.output_t_s = self._t0_s + self._k * self._out_period_s
            self._k += 1
            # n_k = floor(k * fs / fo); the tiny margin keeps exact ratios exact in floats.
            self._next_emit = math.floor(self._k * self._ratio + 1e-9)
            self.output_count += 1
            self.new_output = True
        else:
            self.new_output = False
        self._n = n + 1
        return y


def simulate_trace(
    true_force_n: np.ndarray,
    config: LoadCellConfig | None = None,
    seed: int | None = 0,
    *,
    t0_s: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pass a whole recorded true-force trace through the load cell, offline.

    Runs the same :class:`LoadCell` as the online path, so a dataset made here is bit-identical
    to what a world stepping the same forces with the same seed would have read.

    Args:
        true_force_n: true force samples at ``config.sample_rate_hz``, shape (n,), in N.
        config: the load-cell settings (defaults to :class:`LoadCellConfig`).
        seed: seed of the noise generator.
        t0_s: time of the first sample, in s.

    Returns:
        ``(raw_n, out_n, t_out_s)``: the raw readings, shape (n,); the decimated readings,
        shape (m,); and their nominal instants in s, shape (m,), with
        ``m = ceil(n * output_rate_hz / sample_rate_hz)`` outputs (the first at ``t0_s``).

    Raises:
        ValueError: the trace is not one-dimensional or holds NaN or inf.
    """
    forces = np.asarray(true_force_n, dtype=np.float64)
    if forces.ndim != 1:
        raise ValueError(f"true_force_n must be one-dimensional, got shape {forces.shape}")
    if not np.all(np.isfinite(forces)):
        bad = int(np.flatnonzero(~np.isfinite(forces))[0])
        raise ValueError(f"true_force_n holds a non-finite value at index {bad}")
    cell = LoadCell(config, seed)
    period_s = 1.0 / cell.config.sample_rate_hz
    raw = np.empty(forces.shape[0])
    out: list[float] = []
    t_out: list[float] = []
    sample = cell.sample
    for i, x in enumerate(forces.tolist()):
        raw[i] = sample(x, t0_s + i * period_s)
        if cell.new_output:
            out.append(cell.output_n)
            t_out.append(cell.output_t_s)
    return raw, np.asarray(out), np.asarray(t_out)
