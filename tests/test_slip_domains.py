"""The slip zoo's domains: seeded draws, sets on disk (resume, checks), labels consistent with
the mechanics, the sensor chain's two ways to 20 Hz, every parameter recorded.

Tiny sets (a few cases, short shards) and single simulated cases keep this to seconds.
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace

import numpy as np
import pytest

from bt_assembly.cli import main
from bt_assembly.slip_study.domains import DOMAINS
from bt_assembly.slip_study.domains.domain_set import (
    ARRAYS,
    FORMAT,
    MAX_SAMPLES,
    DomainSetError,
    DomainSetMismatchError,
    draw_case,
    generate_domain_set,
    load_domain_set,
)
from bt_assembly.slip_study.domains.grasp_model import DT_S, Loads, simulate_grasp
from bt_assembly.slip_study.domains.scenario import (
    QUIET_S,
    build_loads,
    run_case,
    slip_events,
)
from bt_assembly.slip_study.domains.sensor_chain import SensorChain, measure
from bt_assembly.slip_study.shard_format import MANIFEST_NAME
from bt_assembly.slip_study.traces import DISTURBANCES, SlipTrace

SEED = 11
TINY = dict(cases=5, shard_size=2)
SHARDS = ["shard_00000.npz", "shard_00001.npz", "shard_00002.npz"]


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """A tiny generated bursts set (do not modify: copy it)."""
    out = tmp_path_factory.mktemp("zoo") / "bursts"
    summary = generate_domain_set("bursts", out, SEED, workers=2, **TINY)
    assert sorted(summary.generated_shards) == SHARDS and summary.generated_cases == 5
    return out


def _arrays(directory):
    out = {}
    for path in sorted(directory.glob("shard_*.npz")):
        with np.load(path, allow_pickle=False) as npz:
            out[path.name] = {k: npz[k] for k in npz.files}
    return out


def _same(a, b):
    assert a.keys() == b.keys()
    for shard in a:
        for key in a[shard]:
            nan = a[shard][key].dtype.kind == "f"
            assert np.array_equal(a[shard][key], b[shard][key], equal_nan=nan), (shard, key)


def test_registry_names_the_four_domains():
    assert list(DOMAINS) == ["load_ramp", "bursts", "vibration", "disturbed_hold"]
    assert [d.index for d in DOMAINS.values()] == [0, 1, 2, 3]
    assert all(300 <= d.default_cases <= 500 and d.description for d in DOMAINS.values())
    with pytest.raises(ValueError, match="known: load_ramp"):
        draw_case("bogus", 0, 0)


@pytest.mark.parametrize("name", list(DOMAINS))
def test_a_case_depends_only_on_seed_and_id(name):
    a, b = draw_case(name, SEED, 4), draw_case(name, SEED, 4)
    assert a == b and a.parameters() == b.parameters()
    assert draw_case(name, SEED + 1, 4).parameters() != a.parameters()
    assert draw_case(name, SEED, 5).parameters() != a.parameters()
    first, second = run_case(a), run_case(b)
    for key, value in first.items():
        if key != "wall_s":
            assert np.array_equal(np.asarray(value), np.asarray(second[key]),
                                  equal_nan=True), key


def test_set_loads_as_slip_traces_with_every_parameter(pristine):
    traces = load_domain_set(pristine)
    manifest = json.loads((pristine / MANIFEST_NAME).read_text())
    assert manifest["format"] == FORMAT and manifest["generator"]["domain"] == "bursts"
    assert list(manifest["arrays"]) == list(ARRAYS)
    columns = manifest["case_parameters"]
    assert [t.trace_id for t in traces] == columns["case_id"] == list(range(5))
    for trace in traces:
        assert isinstance(trace, SlipTrace) and trace.domain == "bursts"
        spec = draw_case("bursts", SEED, trace.trace_id)
        assert trace.n == spec.n_samples <= MAX_SAMPLES
        for key, value in spec.parameters().items():
            assert trace.params[key] == value, key
        for key in ("mech_mass_kg", "mech_pad_shape", "mech_coupling_a", "sensor_bandwidth_hz",
                    "sensor_resample", "sensor_noise_std_n", "grip_n", "schedule",
                    "n_slip_events", "visibility_hint", "onset_s"):
            assert key in trace.params
        json.dumps(trace.params, allow_nan=False)
        assert np.isfinite(trace.force_n).all()
        assert trace.slip_speed_m_s == 1e-3 and trace.start == 0
        assert trace.params["n_slip_events"] == len(slip_events(trace.slip))


def test_resume_keeps_good_shards_and_regenerates_the_rest(pristine, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(pristine, copy)
    (copy / SHARDS[1]).unlink()
    summary = generate_domain_set("bursts", copy, SEED, workers=1, **TINY)
    assert summary.generated_shards == [SHARDS[1]]
    assert sorted(summary.kept_shards) == [SHARDS[0], SHARDS[2]]
    _same(_arrays(pristine), _arrays(copy))  # one worker or two: the same arrays


def test_other_parameters_are_refused_then_overwritten(pristine, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(pristine, copy)
    with pytest.raises(DomainSetMismatchError, match="seed 11 != 12"):
        generate_domain_set("bursts", copy, SEED + 1, workers=1, **TINY)
    with pytest.raises(DomainSetMismatchError, match="domain 'bursts' != 'vibration'"):
        generate_domain_set("vibration", copy, SEED, workers=1, **TINY)
    summary = generate_domain_set("vibration", copy, SEED, workers=1, cases=2, shard_size=2,
                                  overwrite=True)
    assert summary.generated_cases == 2
    assert [t.domain for t in load_domain_set(copy)] == ["vibration", "vibration"]


def test_a_corrupt_shard_is_named(pristine, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(pristine, copy)
    (copy / SHARDS[0]).write_bytes(b"not a zip")
    with pytest.raises(DomainSetError, match=r"shard_00000\.npz"):
        load_domain_set(copy)


@pytest.mark.parametrize("name", list(DOMAINS))
def test_every_trace_starts_with_a_quiet_settled_hold(name):
    quiet = int(QUIET_S * 20)
    for case_id in range(6):
        spec = draw_case(name, SEED, case_id)
        assert 6.0 <= spec.duration_s <= 20.0
        assert all(a["t0_s"] >= QUIET_S for a in spec.actions)
        result = run_case(spec)
        assert not (result["rel_speed_20hz_m_s"][:quiet] > 1e-3).any()
        assert not result["disturbance_20hz"][:quiet].any()
        force = result["noiseless_20hz_n"][:quiet]
        drift = abs(spec.sensor.drift_rate_n_s) * QUIET_S + 2 * spec.sensor.drift_amplitude_n
        assert np.ptp(force) <= drift + 1e-6  # settled: only the cell's drift moves it


def test_disturbed_holds_never_slip_and_mark_their_disturbances():
    kinds = set()
    for case_id in range(12):
        spec = draw_case("disturbed_hold", SEED, case_id)
        result = run_case(spec)
        assert result["n_breakaways"] == 0 and result["n_slip_events"] == 0
        assert not (result["rel_speed_20hz_m_s"] > 1e-3).any()
        codes = result["disturbance_20hz"]
        if spec.actions and result["disturbance_scale"] > 0:
            marked = {DISTURBANCES[c] for c in np.unique(codes) if c}
            assert marked == {a["disturbance"] for a in spec.actions}
            kinds |= marked
        else:
            assert not codes.any()
    assert len(kinds) >= 3


def test_load_ramps_slip_after_their_onset_only():
    slipped = 0
    for case_id in range(10):
        spec = draw_case("load_ramp", SEED, case_id)
        result = run_case(spec)
        slip = result["rel_speed_20hz_m_s"] > 1e-3
        if not slip.any():
            assert math.isnan(result["onset_s"])
            continue
        slipped += 1
        onset = round(result["onset_s"] * 20)
        assert slip[onset] and not slip[:onset].any()
        assert result["onset_s"] >= spec.actions[0]["t0_s"]
        assert result["n_breakaways"] >= 1 and result["max_slide_m"] > 0
    assert slipped >= 7


def _pull_case(**mech):
    """A pull until slip on a grasp whose mechanics are set by ``mech`` (no drift)."""
    spec = next(s for s in (draw_case("load_ramp", SEED, i) for i in range(50))
                if s.scenario["loader"] == "pull")
    mechanics = replace(spec.mechanics, **mech)
    sensor = replace(spec.sensor, crosstalk=0.0, drift_rate_n_s=0.0, drift_amplitude_n=0.0,
                     noise_std_n=0.005)
    return replace(spec, mechanics=mechanics, sensor=sensor)


PLAIN = dict(pad_shape="flat", texture_amplitude=0.0, thickness_slope=0.0,
             thickness_amplitude_m=0.0, coupling_a=0.0, coupling_b=0.0, servo_mode="position",
             instrumented="one")


def test_flat_untextured_uncoupled_pads_do_not_show_slip_in_the_normal_force():
    spec = _pull_case(**PLAIN)
    result = run_case(spec)
    assert result["n_slip_events"] >= 1 and result["max_slide_m"] > 1e-3
    record = simulate_grasp(spec.mechanics, build_loads(spec))
    assert np.ptp(record.normal_a_n) < 1e-9  # the pad's squeeze never changes
    assert np.ptp(result["noiseless_20hz_n"]) < 1e-6
    assert result["slip_signature_snr"] < 1e-3 and result["n_invisible_events"] >= 1


@pytest.mark.parametrize("mech", [dict(PLAIN, coupling_a=0.3),
                                  dict(PLAIN, pad_shape="curved", pad_radius_m=0.02,
                                       pad_tangential_stiffness_n_m=500.0),
                                  dict(PLAIN, thickness_slope=-0.05)],
                         ids=["coupling", "curved", "taper"])
def test_coupling_curvature_and_taper_make_slip_visible(mech):
    spec = _pull_case(**mech)
    result = run_case(spec)
    assert result["n_slip_events"] >= 1
    assert result["slip_signature_snr"] > 3.0


def test_the_chain_averages_or_aliases_a_30_hz_vibration():
    t = np.arange(50 * 200 + 1) * DT_S
    chain = SensorChain(gain=1.0, crosstalk=0.0, bandwidth_hz=200.0, order=1, resample="mean",
                        offset_n=0.0, drift_rate_n_s=0.0, drift_amplitude_n=0.0,
                        drift_period_s=60.0, drift_phase=0.0, noise_std_n=0.0,
                        resolution_n=0.0, noise_seed=0)
    averaged, latest = [], []
    for phase in np.linspace(0.0, np.pi, 9):  # where the 20 Hz instants fall on the wave
        vibration = np.sin(2 * np.pi * 30.0 * t + phase)
        _, mean = measure(chain, vibration, np.zeros_like(t))
        _, last = measure(replace(chain, resample="latest"), vibration, np.zeros_like(t))
        averaged.append(np.abs(mean[20:]).max())
        latest.append(np.abs(last[20:]).max())
    # a 50 ms boxcar passes |sin(1.5 pi) / (1.5 pi)| = 0.21 of 30 Hz
    assert max(averaged) == pytest.approx(abs(np.sin(1.5 * np.pi) / (1.5 * np.pi)), rel=0.05)
    # the latest sample folds 30 Hz onto 10 Hz (the 20 Hz stream's Nyquist), barely attenuated
    assert max(latest) > 0.95
    spectrum = np.abs(np.fft.rfft(last[20:] - last[20:].mean()))
    assert np.fft.rfftfreq(last[20:].size, 0.05)[spectrum.argmax()] == pytest.approx(10.0, abs=0.1)


def test_the_chain_is_seeded_and_adds_its_noise_offset_and_quantization():
    x = np.full(50 * 100 + 1, 2.0)
    chain = SensorChain(gain=1.0, crosstalk=0.0, bandwidth_hz=50.0, order=2, resample="latest",
                        offset_n=0.3, drift_rate_n_s=0.0, drift_amplitude_n=0.0,
                        drift_period_s=60.0, drift_phase=0.0, noise_std_n=0.02,
                        resolution_n=0.005, noise_seed=5)
    stream, noiseless = measure(chain, x, np.zeros_like(x))
    again, _ = measure(chain, x, np.zeros_like(x))
    assert np.array_equal(stream, again)
    assert np.allclose(noiseless, 2.3)
    assert 0.01 < np.std(stream - noiseless) < 0.03
    assert np.allclose(stream / 0.005, np.round(stream / 0.005))


def test_a_held_object_carries_its_weight_and_a_step_in_grip_moves_the_normal_force():
    spec = draw_case("disturbed_hold", SEED, 0)
    mech = spec.mechanics
    n = 3001
    weight = mech.mass_kg * 9.81 * math.cos(spec.tilt_rad)
    grip = np.where(np.arange(n) * DT_S < 1.0, spec.grip_n, 1.5 * spec.grip_n)
    loads = Loads(grip_cmd_n=grip, tangential_n=np.full(n, weight), normal_n=np.zeros(n),
                  loader_x_m=np.zeros(n))
    record = simulate_grasp(mech, loads)
    assert record.breakaways == 0
    assert record.tangential_n[500] == pytest.approx(weight, rel=1e-6)
    assert record.normal_n[999] == pytest.approx(spec.grip_n, rel=0.05)
    assert record.normal_n[-1] == pytest.approx(1.5 * spec.grip_n, rel=0.05)


def test_drawn_mechanics_cover_the_briefs_ranges():
    specs = [draw_case(name, SEED, i) for name in DOMAINS for i in range(60)]
    grips = [s.grip_n for s in specs]
    assert min(grips) >= 0.5 and max(grips) <= 10.0
    assert all(0.05 <= s.mechanics.mass_kg <= 1.0 for s in specs)
    couplings = np.array([s.mechanics.coupling_a for s in specs])
    assert np.abs(couplings).max() <= 0.4 and (couplings < 0).any() and (couplings > 0).any()
    assert 0.15 < np.mean(np.abs(couplings) < 0.02) < 0.45
    for field, values in (("pad_shape", {"flat", "curved"}), ("instrumented", {"one", "both"}),
                          ("servo_mode", {"position", "force"})):
        assert {getattr(s.mechanics, field) for s in specs} == values
    assert {s.sensor.resample for s in specs} == {"mean", "latest"}
    assert all(2.0 <= s.sensor.bandwidth_hz <= 200.0 for s in specs)
    assert all(0.005 <= s.sensor.noise_std_n <= 0.03 for s in specs)
    assert all(abs(s.sensor.crosstalk) <= 0.1 for s in specs)


def test_cli_generates_a_domain_set(tmp_path):
    out = tmp_path / "vib"
    assert main(["slip", "generate", "vibration", "--cases", "2", "--out", str(out),
                 "--workers", "1", "--seed", "3", "--quiet"]) == 0
    traces = load_domain_set(out)
    assert [t.trace_id for t in traces] == [0, 1]
    assert traces[0].params == load_domain_set(out)[0].params
    assert draw_case("vibration", 3, 1).parameters()["schedule"] == traces[1].params["schedule"]
