"""Event-level slip scoring (bt_assembly.slip_study.events) on hand-made traces."""

import math

import numpy as np
import pytest

from bt_assembly.slip.aggregators import VoteAggregator
from bt_assembly.slip.decision import GuardDecision
from bt_assembly.slip_study.events import (
    EARLY_S,
    GREY_S,
    poisson_upper_95,
    run_decider,
    score_trace,
    score_traces,
    slip_events,
    stable_samples,
)
from bt_assembly.slip_study.traces import SlipTrace, disturbance_code


def _trace(n=200, slip=(), disturbance=(), noise=0.01, seed=0, step_at=None, start=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 20.0
    force = 5.0 + noise * rng.standard_normal(n)
    speed = np.zeros(n)
    for a, b in slip:
        speed[a:b] = 0.02
        force[a:b] -= 0.5 * np.abs(np.sin(np.arange(b - a)))  # a ripple while sliding
    if step_at is not None:
        force[step_at:] += 1.0
    code = np.zeros(n, dtype=np.uint8)
    for a, b in disturbance:
        code[a:b] = disturbance_code("tap")
    return SlipTrace("test", seed, t, force, speed, disturbance=code, start=start)


class _Scripted:
    """A decider that declares at the given sample indices (counting from the reset)."""

    def __init__(self, up):
        self.up, self.k = set(up), 0

    def reset(self):
        self.k = 0

    def update(self, force_n):
        self.k += 1
        return self.k - 1 in self.up


def test_events_merge_close_runs_and_drop_blips():
    trace = _trace(slip=[(60, 70), (75, 80), (150, 151)])
    events = slip_events(trace)
    assert [(e.onset, e.end) for e in events] == [(60, 80)]
    assert events[0].visible


def test_flat_force_slip_is_invisible():
    trace = _trace(slip=[(60, 90)])
    flat = SlipTrace("test", 0, trace.t_s, 5.0 + 0.01 * np.random.default_rng(1)
                     .standard_normal(trace.n), trace.rel_speed_m_s)
    assert not slip_events(flat)[0].visible


def test_declared_latency_distance_and_false_declarations():
    trace = _trace(slip=[(100, 140)], disturbance=[(20, 30)])
    declared = np.zeros(trace.n, dtype=bool)
    declared[105:108] = True      # the slip, 0.25 s after its onset
    declared[25:27] = True        # during the tap: a false declaration on a disturbed grasp
    declared[180] = True          # after the slip's tail: a false one on a quiet grasp
    score = score_trace(declared, trace)
    (event,) = score.events
    assert event.declared and event.latency_s == pytest.approx(0.25)
    assert event.distance_m == pytest.approx(5 * 0.02 / 20.0)
    assert (score.false_quiet, score.false_disturbed) == (1, 1)
    summary = score.summary()
    assert summary["declared_pct"] == 100.0 and summary["within_0_5s_pct"] == 100.0


def test_early_declaration_counts_for_the_slip_not_as_false():
    trace = _trace(slip=[(100, 140)])
    declared = np.zeros(trace.n, dtype=bool)
    declared[100 - round(EARLY_S * 20) + 2] = True
    score = score_trace(declared, trace)
    assert score.events[0].declared and score.events[0].latency_s < 0
    assert score.false_quiet == 0
    # earlier still (but within GREY_S): neither the slip's nor false
    declared[:] = False
    declared[100 - round(GREY_S * 20) + 2] = True
    score = score_trace(declared, trace)
    assert not score.events[0].declared and score.false_quiet == 0


def test_missed_slip_and_stable_time():
    trace = _trace(slip=[(100, 140)], start=10)
    score = score_trace(np.zeros(trace.n, dtype=bool), trace)
    assert not score.events[0].declared and math.isnan(score.events[0].latency_s)
    stable = stable_samples(trace)
    assert not stable[:10].any() and not stable[80:160].any() and stable[160:].all()
    assert score.quiet_s == pytest.approx(np.count_nonzero(stable) / 20.0)


def test_run_decider_feeds_from_start_after_a_reset():
    trace = _trace(start=5)
    out = run_decider(_Scripted({0, 3}), trace)
    assert np.flatnonzero(out).tolist() == [5, 8]


def test_guard_decision_scores_a_force_step():
    trace = _trace(step_at=120)
    score = score_traces(lambda: GuardDecision(_Never(), VoteAggregator(), step_fraction=0.1),
                         [trace])
    assert score.false_quiet == 1 and not score.events


def test_a_noise_multiple_keeps_the_checks_above_a_low_grips_noise():
    # a 0.3 N grip read with 0.03 N of noise: 22 % of it (0.066 N) is what the noise does
    # from one sample to the next; a breakaway of half the grip stands out of it either way
    rng = np.random.default_rng(1)
    readings = 0.3 + 0.03 * rng.standard_normal(400)
    readings[300:] -= 0.15

    def declarations(**checks):
        decision = GuardDecision(_Never(), VoteAggregator(), step_fraction=0.22, **checks)
        decision.reset()
        return [k for k, r in enumerate(readings) if decision.update(float(r))], decision

    plain, _ = declarations()
    aware, decision = declarations(noise_multiple=6.0)
    assert len([k for k in plain if k < 300]) > 20  # the noise alone, 20 per 300 samples
    # the noise from 20 readings is a rough estimate (here 0.023 N), so one stray step stays
    assert len([k for k in aware if k < 300]) <= 1 and 300 in aware
    assert decision.noise_n == pytest.approx(0.03, rel=0.35)
    decision.reset()
    assert decision.noise_n is None
    for reading in readings[:20]:  # readings from before the guard started count too
        decision.observe(float(reading))
    assert decision.noise_n is not None and not decision.update(float(readings[20]))
    with pytest.raises(ValueError, match="noise_multiple"):
        GuardDecision(_Never(), VoteAggregator(), noise_multiple=-1.0)


def test_the_decision_reports_its_aggregators_evidence():
    decision = GuardDecision(_Never(), VoteAggregator(window=10, threshold=4))
    decision.reset()
    assert decision.evidence == 0.0
    decision.aggregate(1.0)  # one flag of the four the vote needs
    assert decision.evidence == pytest.approx(0.25)
    assert math.isnan(GuardDecision(_Never(), object()).evidence)  # an aggregator without


class _Never:
    threshold = 0.5

    def reset(self):
        pass

    def update(self, force_n):
        return 0.0


def test_poisson_upper_bound():
    assert poisson_upper_95(0) == pytest.approx(2.9957, abs=1e-3)
    assert poisson_upper_95(1) == pytest.approx(4.7439, rel=0.01)
    assert poisson_upper_95(10) == pytest.approx(17.0848, rel=0.01)
