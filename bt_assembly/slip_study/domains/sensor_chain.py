"""The load cell between the grasp's true reading (1 kHz) and the 20 Hz stream a guard reads.

Why its own chain (not :mod:`bt_assembly.sim.load_cell`): the zoo varies what the rig keeps
fixed, and two choices change what slip looks like at 20 Hz: the bandwidth (2-200 Hz: a slow
conditioner smears a breakaway step over several samples) and how the stream is brought to
20 Hz (averaging over the 50 ms period is a boxcar anti-aliasing filter; decimation, taking the
latest sample, folds vibration above 10 Hz into the band a detector sees).

The chain, in order (:func:`measure`):

1. input ``gain * reading + crosstalk * tangential``: the cell's calibration error and the
   share of the finger's tangential force it reads as normal (crosstalk, +/- 0-10 %; the
   finger's mechanical coupling is the grasp model's, :mod:`.grasp_model`);
2. a low-pass, first order or two first-order sections (``order`` 2, each section's cut-off
   raised so the pair is -3 dB at ``bandwidth_hz``), exact for the 1 ms step, settled on the
   first value;
3. to 20 Hz: ``"mean"`` (output ``k`` is the mean of the 50 steps ending at ``k / 20`` s) or
   ``"latest"`` (the step at ``k / 20`` s);
4. plus the constant ``offset_n`` and a slow drift ``drift_rate_n_s * t + drift_amplitude_n *
   sin(2 pi t / drift_period_s + drift_phase)`` (thermal);
5. plus white noise of std ``noise_std_n`` per 20 Hz output (seeded by ``noise_seed``; the
   std a detector meets in the stream, whatever the decimation);
6. rounded to ``resolution_n`` when it is > 0.

The noiseless output (steps 1-4) is returned too: it is what "is slip visible in this trace"
is measured against (:func:`visibility`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .grasp_model import DT_S

#: Output rate, Hz, and the internal steps per output period.
OUTPUT_RATE_HZ = 20.0
STEPS_PER_OUTPUT = 50


@dataclass(frozen=True)
class SensorChain:
    """One case's load cell and signal chain (module docstring for the order).

    Attributes:
        gain: calibration gain (1: exact).
        crosstalk: share of the finger's tangential force read as normal.
        bandwidth_hz: the low-pass's -3 dB cut-off, Hz.
        order: 1 or 2 (sections of the low-pass).
        resample: ``"mean"`` or ``"latest"``.
        offset_n: constant offset, N.
        drift_rate_n_s: linear drift, N/s.
        drift_amplitude_n: amplitude of the slow sinusoidal drift, N.
        drift_period_s: its period, s.
        drift_phase: its phase, rad.
        noise_std_n: white noise std per 20 Hz output, N.
        resolution_n: quantization step, N (0: none).
        noise_seed: the noise generator's seed.
    """

    gain: float
    crosstalk: float
    bandwidth_hz: float
    order: int
    resample: Literal["mean", "latest"]
    offset_n: float
    drift_rate_n_s: float
    drift_amplitude_n: float
    drift_period_s: float
    drift_phase: float
    noise_std_n: float
    resolution_n: float
    noise_seed: int


def draw_sensor(rng: np.random.Generator) -> SensorChain:
    """A random chain: bandwidth 2-200 Hz (log-uniform), mean or latest (half each), noise
    0.005-0.03 N, offset -0.5..0.5 N, drift up to 0.01 N/s plus a slow wander up to 0.05 N,
    crosstalk 0 in a quarter of cases and else +/- 0-10 %, quantization in half of them."""
    crosstalk = 0.0 if rng.random() < 0.25 else float(rng.uniform(-0.1, 0.1))
    return SensorChain(
        gain=float(rng.uniform(0.9, 1.1)),
        crosstalk=crosstalk,
        bandwidth_hz=float(np.exp(rng.uniform(math.log(2.0), math.log(200.0)))),
        order=int(rng.integers(1, 3)),
        resample="mean" if rng.random() < 0.5 else "latest",
        offset_n=float(rng.uniform(-0.5, 0.5)),
        drift_rate_n_s=float(rng.uniform(-0.01, 0.01)),
        drift_amplitude_n=float(rng.uniform(0.0, 0.05)),
        drift_period_s=float(rng.uniform(20.0, 120.0)),
        drift_phase=float(rng.uniform(0.0, 2.0 * math.pi)),
        noise_std_n=float(rng.uniform(0.005, 0.03)),
        resolution_n=float(rng.choice([0.0, 0.001, 0.005, 0.01])) if rng.random() < 0.5
        else 0.0,
        noise_seed=int(rng.integers(2**32)),
    )


def lowpass(x: np.ndarray, bandwidth_hz: float, order: int = 1,
            dt_s: float = DT_S) -> np.ndarray:
    """``x`` through ``order`` first-order sections, -3 dB at ``bandwidth_hz`` overall,
    started settled on ``x[0]``."""
    section_hz = bandwidth_hz if order == 1 else bandwidth_hz / math.sqrt(math.sqrt(2.0) - 1.0)
    alpha = 1.0 - math.exp(-2.0 * math.pi * section_hz * dt_s)
    values = np.asarray(x, dtype=float).tolist()
    for _ in range(order):
        y = values[0]
        out = [0.0] * len(values)
        for i, value in enumerate(values):
            y += alpha * (value - y)
            out[i] = y
        values = out
    return np.asarray(values)


def to_output_rate(x: np.ndarray, resample: str) -> np.ndarray:
    """The 20 Hz samples of a 1 kHz series of ``50 (m - 1) + 1`` steps: ``m`` outputs, at
    ``k / 20`` s; ``"mean"`` averages the 50 steps ending there (output 0 is step 0)."""
    x = np.asarray(x, dtype=float)
    if (x.shape[0] - 1) % STEPS_PER_OUTPUT:
        raise ValueError(f"{x.shape[0]} steps is not 50 (m - 1) + 1")
    if resample == "latest":
        return x[::STEPS_PER_OUTPUT].copy()
    if resample != "mean":
        raise ValueError(f"resample must be 'mean' or 'latest', got {resample!r}")
    blocks = x[1:].reshape(-1, STEPS_PER_OUTPUT).mean(axis=1)
    return np.concatenate(([x[0]], blocks))


def measure(chain: SensorChain, reading_n: np.ndarray, tangential_n: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """The 20 Hz stream of a true reading at 1 kHz.

    Args:
        chain: the load cell.
        reading_n: the instrumented finger(s)' true reading, N, at the 1 ms steps.
        tangential_n: the tangential force through the instrumented finger(s), N.

    Returns:
        ``(stream, noiseless)``: the output (steps 1-6 of the module docstring) and the same
        without noise and quantization, both in N at 20 Hz.
    """
    x = chain.gain * np.asarray(reading_n, dtype=float) + chain.crosstalk * np.asarray(
        tangential_n, dtype=float)
    filtered = lowpass(x, chain.bandwidth_hz, chain.order)
    out = to_output_rate(filtered, chain.resample)
    t = np.arange(out.shape[0]) / OUTPUT_RATE_HZ
    noiseless = (out + chain.offset_n + chain.drift_rate_n_s * t + chain.drift_amplitude_n
                 * np.sin(2.0 * math.pi * t / chain.drift_period_s + chain.drift_phase))
    noise = np.random.default_rng(chain.noise_seed).normal(0.0, chain.noise_std_n, t.shape[0])
    stream = noiseless + noise
    if chain.resolution_n > 0:
        stream = np.round(stream / chain.resolution_n) * chain.resolution_n
    return stream, noiseless


def visibility(noiseless: np.ndarray, onset_index: int, noise_std_n: float) -> float:
    """How visible an onset is in the noiseless stream: the largest change of the reading in
    the 1 s from the onset sample on against the mean of the 0.5 s before it, in noise stds.

    Args:
        noiseless: the noiseless 20 Hz stream (:func:`measure`).
        onset_index: the first 20 Hz sample labelled slip.
        noise_std_n: the stream's noise std, N.
    """
    before = noiseless[max(0, onset_index - 10):onset_index]
    after = noiseless[onset_index:onset_index + 20]
    if before.size == 0 or after.size == 0:
        return math.nan
    return float(np.abs(after - before.mean()).max() / noise_std_n)
