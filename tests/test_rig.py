"""The slip rig: Coulomb breakaway and sliding, static/kinetic friction, labels, determinism,
and how much of the onset signature is physical."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly.sim.friction import StaticKineticFriction, pair_index
from bt_assembly.sim.load_cell import LoadCellConfig
from bt_assembly.sim.rig import (
    MAX_SLIDE_M,
    RigCase,
    _base_model,
    drive_reference_m,
    rig_scene_path,
    simulate_rig_case,
)

CLEAN_CELL = LoadCellConfig(noise_std_n=0.0, resolution_n=0.0)


def _onset_forces(trace):
    """Tangential/normal ratio before onset (max) and at the last sample before onset."""
    t, fn, ft = trace.t_250hz_s, trace.true_normal_250hz_n, trace.true_tangential_250hz_n
    pre = (t < trace.slip_onset_s) & (fn > 0)
    ratio = ft[pre] / fn[pre]
    return ratio.max(), ratio[-1]


@pytest.mark.parametrize("force_n, mu", [(0.02, 0.2), (0.1, 0.8), (1.0, 0.5), (5.0, 0.2),
                                         (5.0, 0.8)])
def test_slip_starts_at_mu_static_times_normal_force_and_not_before(force_n, mu):
    trace = simulate_rig_case(RigCase(force_n, mu), seed=0)
    assert np.isfinite(trace.slip_onset_s)
    assert trace.slip_onset_s > trace.case.hold_s
    peak, last = _onset_forces(trace)
    assert peak <= 1.02 * mu
    assert last >= 0.9 * mu
    # no relative motion while the block is held
    held = trace.t_20hz_s < trace.case.hold_s
    assert not trace.slip_20hz[held].any()
    assert np.abs(trace.rel_disp_20hz_m[held]).max() < 1e-4


@pytest.mark.parametrize("force_n, mu", [(0.1, 0.2), (1.0, 0.8), (5.0, 0.5)])
def test_sliding_follows_coulomb_with_mu_kinetic(force_n, mu):
    case = RigCase(force_n, mu)
    trace = simulate_rig_case(case, seed=0)
    t, fn, ft = trace.t_250hz_s, trace.true_normal_250hz_n, trace.true_tangential_250hz_n
    sliding = t > trace.slip_onset_s + 0.5
    ratio = ft[sliding].mean() / (case.mu_kinetic * fn[sliding].mean())
    print(f"N={force_n} mu={mu}: tangential / (mu_k N) while sliding = {ratio:.4f}")
    assert 0.9 <= ratio <= 1.05
    assert trace.slip_20hz[trace.t_20hz_s > trace.slip_onset_s + 0.5].all()


def test_static_kinetic_switch_sets_breakaway_and_sliding_force():
    equal = simulate_rig_case(RigCase(2.0, 0.6, mu_kinetic_ratio=1.0), seed=0)
    dropped = simulate_rig_case(RigCase(2.0, 0.6, mu_kinetic_ratio=0.7), seed=0)
    for trace in (equal, dropped):  # breakaway at mu_s N either way
        peak, _ = _onset_forces(trace)
        assert peak == pytest.approx(0.6, rel=0.03)

    def sliding_ratio(trace):
        t, fn, ft = trace.t_250hz_s, trace.true_normal_250hz_n, trace.true_tangential_250hz_n
        late = t > trace.slip_onset_s + 0.5
        return ft[late].mean() / fn[late].mean()

    assert sliding_ratio(equal) == pytest.approx(0.6, rel=0.02)
    assert sliding_ratio(dropped) == pytest.approx(0.42, rel=0.02)
    # halving mu_s halves the breakaway force
    half = simulate_rig_case(RigCase(2.0, 0.3), seed=0)
    assert _onset_forces(half)[0] == pytest.approx(0.3, rel=0.03)


def test_case_is_deterministic_for_a_seed():
    case = RigCase.randomized(0.8, 0.5, np.random.default_rng(11))
    a = simulate_rig_case(case, seed=4, duration_s=3.5)
    b = simulate_rig_case(case, seed=4, duration_s=3.5)
    c = simulate_rig_case(case, seed=5, duration_s=3.5)
    for name in ("true_normal_250hz_n", "raw_250hz_n", "out_20hz_n", "rel_disp_20hz_m"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.true_normal_250hz_n, c.true_normal_250hz_n)
    assert not np.array_equal(a.raw_250hz_n, c.raw_250hz_n)
    assert math.isfinite(a.slip_onset_s) and a.slip_onset_s == b.slip_onset_s


def test_streams_have_the_load_cell_rates():
    trace = simulate_rig_case(RigCase(1.0, 0.5), seed=0, duration_s=4.0)
    assert trace.t_250hz_s.size == 1000
    assert trace.out_20hz_n.size == trace.rel_speed_20hz_m_s.size == 80
    assert set(trace.parameters()) >= {"normal_force_n", "mu", "seed", "load_cell_noise_std_n"}


def test_friction_switch_finds_the_pair_and_validates():
    model = _base_model(str(rig_scene_path()))
    assert pair_index(model, "block", "pad") == 0
    with pytest.raises(ValueError, match="no <pair>"):
        pair_index(model, "pad", "floor")
    with pytest.raises(ValueError, match="mu_kinetic"):
        StaticKineticFriction(model, 0, mu_static=0.5, mu_kinetic=0.6)
    with pytest.raises(ValueError, match="hysteresis"):
        StaticKineticFriction(model, ("pad", "block"), mu_static=0.5, mu_kinetic=0.4,
                              stick_speed_m_s=2e-3)


def _signature_step(trace):
    """Slope change of the clean 20 Hz force at onset (N/s): after (0.5 s) minus before."""
    t, f, on = trace.t_20hz_s, trace.out_20hz_n, trace.slip_onset_s
    before = (t >= on - 0.25) & (t < on)
    after = (t > on) & (t <= on + 0.5)
    return np.polyfit(t[after], f[after], 1)[0] - np.polyfit(t[before], f[before], 1)[0]


def test_onset_signature_is_mostly_physical():
    """Ablation: the onset signature with each mechanism off; the artefact must not dominate."""
    cases = [RigCase(n, mu, load_cell=CLEAN_CELL) for n in (0.5, 2.0, 5.0) for mu in (0.3, 0.7)]
    medians = {}
    for variant, off in {"full": (), "no_lever": ("lever",),
                         "no_static_kinetic": ("static_kinetic",),
                         "none": ("lever", "static_kinetic")}.items():
        rel = [abs(_signature_step(simulate_rig_case(c.without(*off)))) / c.normal_force_n
               for c in cases]
        medians[variant] = float(np.median(rel))
    print("median |slope change at onset| / N (1/s):",
          {k: round(v, 4) for k, v in medians.items()})
    assert medians["none"] < 0.3 * medians["full"]


def test_drive_reference_rises_runs_and_comes_to_rest():
    v, tau = 0.02, 0.1
    assert drive_reference_m(-0.5, v, tau) == 0.0 == drive_reference_m(0.0, v, tau, 1.0)
    # without a stop the reference runs on at v once the rise is over
    far = drive_reference_m(10.0, v, tau)
    assert far == pytest.approx(v * (10.0 - tau), rel=1e-9)
    # with one it comes to rest v_stop * tau past where it was at the stop
    at_stop = drive_reference_m(1.0, v, tau, 1.0)
    assert at_stop == pytest.approx(drive_reference_m(1.0, v, tau))
    v_stop = v * (1 - math.exp(-1.0 / tau))
    assert drive_reference_m(30.0, v, tau, 1.0) == pytest.approx(at_stop + v_stop * tau)
    # continuous at the stop, and never moving back
    assert drive_reference_m(1.0 + 1e-6, v, tau, 1.0) == pytest.approx(at_stop, abs=1e-7)
    ts = np.linspace(0, 3, 301)
    assert np.all(np.diff([drive_reference_m(t, v, tau, 1.0) for t in ts]) >= 0)


def test_a_stopped_drive_lets_the_pad_stick_again():
    case = RigCase(2.0, 0.5, slide_speed_m_s=0.02, hold_s=1.0, slide_s=1.0)
    trace = simulate_rig_case(case, seed=0, duration_s=4.0)
    onset = trace.slip_onset_s
    assert 1.0 < onset < 1.5
    kinds = [kind for _, kind in trace.events]
    assert kinds[0] == "slip" and kinds[-1] == "stick"
    assert trace.events[-1][0] > case.hold_s + case.slide_s  # sticks once the drive stops
    late = trace.t_20hz_s > case.hold_s + case.slide_s + 0.5
    assert late.sum() >= 20 and not trace.slip_20hz[late].any()
    # the block travelled about v * slide_s relative to the pad, and then stayed put
    disp = trace.rel_disp_20hz_m
    assert abs(disp[late][-1]) == pytest.approx(0.02 * 1.0, rel=0.25)
    assert np.ptp(disp[late]) < 1e-3


def test_randomized_slides_stay_on_the_rail():
    rng = np.random.default_rng(3)
    for _ in range(200):
        case = RigCase.randomized(1.0, 0.5, rng)
        assert 1.0 <= case.hold_s <= 2.5 and 0.005 <= case.slide_speed_m_s <= 0.04
        assert case.slide_s is not None
        assert case.slide_s * case.slide_speed_m_s <= MAX_SLIDE_M + 1e-12
    fixed = RigCase.randomized(1.0, 0.5, rng, slide_speed_m_s=0.04)
    assert fixed.slide_s <= MAX_SLIDE_M / 0.04
    assert RigCase.randomized(1.0, 0.5, rng, slide_s=None).slide_s is None
    with pytest.raises(ValueError, match="slide_s"):
        RigCase(1.0, 0.5, slide_s=0.0)
