"""The load-cell model: noise, rate, quantization, offset, clipping, bandwidth, decimation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly.sim.load_cell import LoadCell, LoadCellConfig, simulate_trace

CLEAN = dict(noise_std_n=0.0, resolution_n=0.0)


def test_noise_std_matches_setting():
    cfg = LoadCellConfig(noise_std_n=0.015, resolution_n=0.0)
    raw, out, _ = simulate_trace(np.full(50_000, 2.0), cfg, seed=3)
    assert np.std(raw) == pytest.approx(0.015, rel=0.03)
    assert np.mean(raw) == pytest.approx(2.0, abs=0.001)
    # "latest" decimation passes the raw noise through undiminished
    assert np.std(out) == pytest.approx(0.015, rel=0.08)


def test_mean_decimation_averages_noise():
    cfg = LoadCellConfig(noise_std_n=0.015, resolution_n=0.0, decimation="mean")
    _, out, _ = simulate_trace(np.full(50_000, 2.0), cfg, seed=3)
    assert np.std(out[1:]) == pytest.approx(0.015 / math.sqrt(12.5), rel=0.1)


def test_rates_20_outputs_per_simulated_second():
    raw, out, t = simulate_trace(np.ones(250 * 4), LoadCellConfig(), seed=0)
    assert raw.shape == (1000,)
    assert out.shape == (80,)
    np.testing.assert_allclose(np.diff(t), 0.05, atol=1e-12)
    assert t[0] == 0.0


def test_latest_decimation_takes_the_sample_at_or_before_each_instant():
    ramp = np.arange(500) * 0.01  # value = raw index / 100, so the output names its sample
    cfg = LoadCellConfig(bandwidth_hz=124.0, **CLEAN)
    cell = LoadCell(cfg, seed=0)
    picked = []
    for i, x in enumerate(ramp):
        cell._state = x  # bypass the filter: we test the index bookkeeping only
        cell.sample(x, i / 250)
        if cell.new_output:
            picked.append(round(cell.output_n * 100))
    assert picked[:6] == [0, 12, 25, 37, 50, 62]
    assert all(i / 250 <= k * 0.05 + 1e-12 < (i + 1) / 250 for k, i in enumerate(picked))


def test_quantization_step():
    cfg = LoadCellConfig(noise_std_n=0.01, resolution_n=0.005)
    raw, _, _ = simulate_trace(np.linspace(0, 1, 5000), cfg, seed=1)
    steps = raw / 0.005
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert np.min(np.diff(np.unique(raw))) == pytest.approx(0.005)


def test_offset():
    cfg = LoadCellConfig(offset_n=0.3, **CLEAN)
    raw, _, _ = simulate_trace(np.full(100, 1.0), cfg)
    np.testing.assert_allclose(raw, 1.3)


def test_clipping_at_full_scale():
    cfg = LoadCellConfig(full_scale_n=45.0, **CLEAN)
    raw, _, _ = simulate_trace(np.array([100.0] * 10 + [-100.0] * 400), cfg)
    assert raw[0] == 45.0
    assert raw[-1] == -45.0
    assert np.all(np.abs(raw) <= 45.0)


@pytest.mark.parametrize("fc_hz", [10.0, 40.0, 60.0])
def test_step_response_time_constant(fc_hz):
    cfg = LoadCellConfig(bandwidth_hz=fc_hz, **CLEAN)
    force = np.r_[np.zeros(10), np.ones(200)]
    raw, _, _ = simulate_trace(force, cfg)
    t = (np.arange(raw.size) - 9) / 250.0  # the step is seen from sample 10 on
    rising = (t > 0) & (raw < 0.99)
    tau_s = np.mean(-t[rising] / np.log(1 - raw[rising]))
    assert tau_s == pytest.approx(1 / (2 * math.pi * fc_hz), rel=0.02)
    assert cfg.time_constant_s == pytest.approx(1 / (2 * math.pi * fc_hz))


def test_deterministic_for_a_seed():
    force = np.sin(np.linspace(0, 10, 2000))
    a = simulate_trace(force, LoadCellConfig(), seed=7)
    b = simulate_trace(force, LoadCellConfig(), seed=7)
    c = simulate_trace(force, LoadCellConfig(), seed=8)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


def test_online_and_offline_agree_and_reset_repeats():
    force = np.linspace(0, 3, 300)
    raw, out, _ = simulate_trace(force, LoadCellConfig(), seed=5)
    cell = LoadCell(LoadCellConfig(), seed=1)
    for _ in range(2):
        cell.reset(5)
        online = [cell.sample(x, i / 250) for i, x in enumerate(force)]
        np.testing.assert_array_equal(online, raw)
    assert cell.output_count == out.size


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_force_raises(bad):
    cell = LoadCell(seed=0)
    cell.sample(1.0, 0.0)
    with pytest.raises(ValueError, match="non-finite true force"):
        cell.sample(bad, 0.004)
    with pytest.raises(ValueError, match="non-finite"):
        simulate_trace(np.array([1.0, bad]))


def test_wrong_sampling_rate_raises():
    cell = LoadCell(seed=0)
    cell.sample(1.0, 0.0)
    with pytest.raises(ValueError, match="every 1/250 s"):
        cell.sample(1.0, 0.001)


@pytest.mark.parametrize("kwargs, message", [
    (dict(sample_rate_hz=0), "sample_rate_hz"),
    (dict(output_rate_hz=300), "output_rate_hz"),
    (dict(bandwidth_hz=125), "Nyquist"),
    (dict(noise_std_n=-1), "noise_std_n"),
    (dict(resolution_n=-0.1), "resolution_n"),
    (dict(full_scale_n=0), "full_scale_n"),
    (dict(offset_n=50), "offset_n"),
    (dict(noise_std_n=math.nan), "finite"),
    (dict(decimation="median"), "decimation"),
])
def test_config_validation(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LoadCellConfig(**kwargs)
