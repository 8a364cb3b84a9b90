"""Grasp envelopes: a grasp's quiet state, an envelope measured from a set, the ensemble that
lets its members judge the grasps inside it and its ``elsewhere`` members the others (streaming
and on windows), and the tree-file and command-line sides of both."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from bt_assembly import load_tree_text
from bt_assembly.cli.main import main
from bt_assembly.errors import TreeError
from bt_assembly.runner import Runner
from bt_assembly.slip.ensemble import EnsembleDetector
from bt_assembly.slip.envelope import (
    GraspEnvelope,
    common_resolution,
    measure_envelope,
    on_grid,
    quiet_state,
)
from bt_assembly.slip_study.traces import SlipTrace
from bt_assembly.slip_study.zoo import traces_envelope

from conftest import BelowDetector, Recorder

INSIDE = {"level_n": [2.0, 4.0], "noise_n": [0.0, 0.1]}


def stream(detector, readings):
    detector.reset()
    return [detector.update(r) for r in readings]


def test_quiet_state_is_the_median_and_the_noise_of_one_reading():
    rng = np.random.default_rng(0)
    level, noise = quiet_state(5.0 + 0.02 * rng.standard_normal(4000))
    assert level == pytest.approx(5.0, abs=1e-3) and noise == pytest.approx(0.02, rel=0.05)
    # a slow drift moves the level, not the noise
    assert quiet_state(np.linspace(1.0, 2.0, 20))[1] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="at least 3"):
        quiet_state([1.0, 2.0])
    with pytest.raises(ValueError, match="finite"):
        quiet_state([1.0, math.nan, 2.0])


def test_a_measured_envelope_spans_every_grasp_widened_by_the_margin():
    states = [(float(level), 0.01 * (1 + level % 3)) for level in range(1, 101)]
    envelope = measure_envelope(states)
    assert envelope.level_n == (pytest.approx(1 / 1.25), pytest.approx(100 * 1.25))
    assert envelope.noise_n == (pytest.approx(0.01 / 1.25), pytest.approx(0.03 * 1.25))
    assert all(envelope.contains(*state) for state in states)
    assert not envelope.contains(200.0, 0.02) and not envelope.contains(50.0, 0.001)
    negative = measure_envelope([(-2.0, 0.01), (-1.0, 0.02)])  # a reading below zero
    assert negative.level_n == (pytest.approx(-2.5), pytest.approx(-0.8))
    assert GraspEnvelope.from_mapping(envelope.as_dict()) == envelope
    with pytest.raises(ValueError, match="at least one grasp"):
        measure_envelope([])


@pytest.mark.parametrize("mapping, message", [
    ({"level_n": [1, 2]}, "exactly level_n, noise_n"),
    ({"level_n": [1, 2], "noise_n": [0.1]}, r"noise_n must be \[low, high\]"),
    ({"level_n": [3, 2], "noise_n": [0, 1]}, "low <= high"),
    ({"level_n": [1, 2], "noise_n": [-0.1, 1]}, "noise_n must be in"),
    ({"level_n": ["a", 2], "noise_n": [0, 1]}, "must be a number"),
    ({"level_n": [1, math.inf], "noise_n": [0, 1]}, "finite"),
    ("level", "a mapping"),
])
def test_a_malformed_envelope_is_a_clear_error(mapping, message):
    with pytest.raises(ValueError, match=message):
        GraspEnvelope.from_mapping(mapping)


def test_the_grasps_first_window_picks_the_group_that_judges_it():
    # members flag under 1 N, elsewhere members under 10 N (so always on these readings)
    detector = EnsembleDetector([BelowDetector(window_size=3, limit=1.0)], envelope=INSIDE,
                                elsewhere=[BelowDetector(window_size=3, limit=10.0)])
    out = stream(detector, [3.0, 3.01, 2.99, 3.0, 0.5, 3.0])  # a 3 N grasp, then a dip
    assert detector.judging == "members" and detector.quiet_state[0] == pytest.approx(3.0)
    assert all(math.isnan(p) for p in out[:2]) and out[2:] == [0.0, 0.0, 1.0, 0.0]
    out = stream(detector, [6.0, 6.01, 5.99, 6.0, 6.0])  # a 6 N grip: outside
    assert detector.judging == "elsewhere" and out[2:] == [1.0, 1.0, 1.0]
    detector.reset()
    assert detector.judging is None and detector.quiet_state is None
    # noisy at 3 N: outside by its noise
    out = stream(detector, [3.0, 3.5, 2.5, 3.5, 2.5])
    assert detector.judging == "elsewhere" and out[2:] == [1.0, 1.0, 1.0]


def test_without_an_envelope_the_members_judge_every_grasp():
    detector = EnsembleDetector([BelowDetector(window_size=2, limit=1.0)])
    assert stream(detector, [6.0, 0.5, 6.0])[1:] == [1.0, 0.0]
    assert detector.judging == "members"


def test_windows_are_routed_by_their_own_quiet_state():
    detector = EnsembleDetector([BelowDetector(window_size=3, limit=1.0)], envelope=INSIDE,
                                elsewhere=[BelowDetector(window_size=3, limit=10.0)])
    windows = np.array([[3.0, 3.0, 3.0], [6.0, 6.0, 6.0], [3.0, 3.0, 0.5]])
    # the third window's noise (a 2.5 N step) puts it outside: judged by the elsewhere member
    assert detector.predict_proba(windows).tolist() == [0.0, 1.0, 1.0]


@pytest.mark.parametrize("kwargs, message", [
    ({"envelope": INSIDE}, "come together"),
    ({"elsewhere": [BelowDetector()]}, "come together"),
    ({"envelope": {"level_n": [1, 2]}, "elsewhere": [BelowDetector()]}, "exactly"),
    ({"envelope": INSIDE, "elsewhere": [object()]}, "elsewhere member 0 .* lacks"),
])
def test_bad_envelope_construction_is_a_clear_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EnsembleDetector([BelowDetector()], **kwargs)


def guard_tree(detector: str, readings) -> str:
    return f"""
version: 1
scene: {{name: scripted_cell, params: {{readings: {readings}}}}}
plugins:
  slip_detector:
{detector}
blackboard: {{grasp_settled: true}}
root:
  slip_guard: {{settle_ticks: 0, stuck_samples: 0, step_fraction: 0, lost_fraction: 0}}
"""


ROUTED = """    name: ensemble
    params:
      members: [{name: below, params: {limit: 0.5}}]
      envelope: {level_n: [2.0, 4.0], noise_n: [0.0, 0.1]}
      elsewhere: [{name: below, params: {limit: 3.5}}]"""


@pytest.mark.parametrize("level, declared", [(3.0, False), (6.0, True)])
def test_a_tree_routes_its_guard_by_the_grasp(cell_registry, level, declared):
    # the cell reads LEVEL for ten periods, then 0.1 N under half of it: the member (under
    # 0.5 N) judges the 3 N grasp and never flags; the elsewhere member (under 3.5 N) judges
    # the 6 N grasp and flags its drop
    readings = [level] * 10 + [level / 2 - 0.1] * 20
    spec = load_tree_text(guard_tree(ROUTED, readings), cell_registry, file="env.yaml")
    assert [m["name"] for m in spec.plugins["slip_detector"][0].params["elsewhere"]] == \
        ["below"]
    recorder = Recorder()
    result = Runner(spec, cell_registry, observers=[recorder]).run(30)
    assert (result.outcome == "FAILURE") == declared
    (routed,) = [e for r in recorder.records if r.get("type") == "tick" for e in r["events"]
                 if e["kind"] == "grasp_envelope"]
    assert routed["data"]["judging"] == ("elsewhere" if declared else "members")
    assert routed["data"]["level_n"] == pytest.approx(level)
    assert routed["data"]["outside_because"] == \
        ("its level and noise lie outside the box" if declared else None)
    assert ("(its level and noise lie outside the box)" in routed["message"]) == declared


def test_elsewhere_members_are_validated_with_file_and_line(cell_registry):
    text = guard_tree("""    name: ensemble
    params:
      members: [below]
      envelope: {level_n: [2.0, 4.0], noise_n: [0.0, 0.1]}
      elsewhere:
        - {name: belw}
        - ensemble""", [3.0] * 5)
    with pytest.raises(TreeError) as caught:
        load_tree_text(text, cell_registry, file="env.yaml")
    message = str(caught.value)
    assert "env.yaml:11:" in message and "unknown slip detector 'belw'" in message
    assert "env.yaml:12:" in message and "a 'ensemble' cannot be a member" in message


def test_an_envelope_without_elsewhere_members_fails_to_start_naming_the_tree(cell_registry):
    text = guard_tree("""    name: ensemble
    params:
      members: [below]
      envelope: {level_n: [2.0, 4.0], noise_n: [0.0, 0.1]}""", [3.0] * 5)
    spec = load_tree_text(text, cell_registry, file="env.yaml")
    with pytest.raises(Exception, match=r"env\.yaml:6.*failed to start.*come together"):
        Runner(spec, cell_registry).run(5)


def _trace(level, noise, seed):
    rng = np.random.default_rng(seed)
    n = 40
    return SlipTrace(domain="rig", trace_id=seed, t_s=np.arange(n) / 20.0,
                     force_n=level + noise * rng.standard_normal(n),
                     rel_speed_m_s=np.zeros(n))


def test_a_sets_envelope_holds_its_own_grasps():
    traces = [_trace(level, 0.05, seed) for seed, level in enumerate(np.linspace(4, 12, 50))]
    envelope = traces_envelope(traces)
    assert all(envelope.contains(*quiet_state(t.force_n[:20])) for t in traces[1:-1])
    assert not envelope.contains(1.0, 0.05) and not envelope.contains(8.0, 0.005)


def test_the_command_prints_a_domain_sets_envelope(tmp_path, capsys):
    out = tmp_path / "vib"
    assert main(["slip", "generate", "vibration", "--cases", "3", "--out", str(out),
                 "--workers", "1", "--seed", "3", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["slip", "envelope", "vibration", str(out), "--json"]) == 0
    envelope = GraspEnvelope.from_mapping(json.loads(capsys.readouterr().out))
    assert envelope.level_n[0] < envelope.level_n[1]
    assert main(["slip", "envelope", "vibration", str(out)]) == 0
    assert "envelope: {level_n: [" in capsys.readouterr().out
    assert main(["slip", "envelope", "vibration", str(tmp_path / "none")]) != 0


def test_each_group_is_flagged_at_its_own_threshold():
    class Half(BelowDetector):
        def predict_proba(self, windows):
            return np.full(len(windows), 0.6)

    calibrated = Half(window_size=3)
    calibrated.threshold = 0.7  # as a weights file's calibrated threshold
    detector = EnsembleDetector([Half(window_size=3)], envelope=INSIDE,
                                elsewhere=[calibrated])
    assert detector.elsewhere_threshold == 0.7
    stream(detector, [3.0] * 4)
    assert detector.judging == "members" and detector.flag(0.6)
    stream(detector, [6.0] * 4)
    assert detector.judging == "elsewhere" and not detector.flag(0.6)
    windows = np.array([[3.0, 3.0, 3.0], [6.0, 6.0, 6.0]])
    assert detector.predict(windows).tolist() == [True, False]
    given = EnsembleDetector([Half(window_size=3)], envelope=INSIDE, elsewhere=[calibrated],
                             elsewhere_threshold=0.55)
    stream(given, [6.0] * 4)
    assert given.judging == "elsewhere" and given.flag(0.6)



def test_a_resolution_sends_a_grasp_off_the_cells_grid_to_the_elsewhere_members():
    envelope = {**INSIDE, "resolution_n": 0.005}
    detector = EnsembleDetector([BelowDetector(window_size=3, limit=1.0)], envelope=envelope,
                                elsewhere=[BelowDetector(window_size=3, limit=10.0)])
    stream(detector, [3.0, 3.005, 2.995, 3.0])  # the 5 mN cell's readings
    assert detector.judging == "members" and detector.outside_because is None
    stream(detector, [3.0, 3.0021, 2.9987, 3.0])  # the same grasp, read by another cell
    assert detector.judging == "elsewhere"
    assert detector.outside_because == "its readings are off the cell's 5 mN grid"
    stream(detector, [6.0, 6.005, 5.995, 6.0])  # on the grid, outside the box
    assert detector.outside_because == "its level and noise lie outside the box"
    windows = np.array([[3.0, 3.005, 3.0], [3.0, 3.0021, 3.0]])
    assert detector.predict_proba(windows).tolist() == [0.0, 1.0]
    # without a resolution the second grasp is the members'
    assert EnsembleDetector([BelowDetector(window_size=3)], envelope=INSIDE,
                            elsewhere=[BelowDetector(window_size=3)]
                            )._outside(windows).tolist() == [False, False]


def test_the_grid_and_a_sets_common_resolution():
    rng = np.random.default_rng(1)
    quantized = [np.round((5.0 + 0.01 * rng.standard_normal(20)) / 0.005) * 0.005
                 for _ in range(10)]
    assert common_resolution(quantized) == 0.005
    # as a set stored in 32-bit floats gives it (gaps of 0.0049992 N)
    assert common_resolution([w.astype(np.float32) for w in quantized]) == 0.005
    assert on_grid(quantized[0], 0.005) and not on_grid(quantized[0], 0.01)
    # a 32-bit float of a quantized reading is still on its grid
    assert on_grid(np.float32(quantized[0]), 0.005)
    assert common_resolution([5.0 + 0.01 * rng.standard_normal(20)]) is None  # unquantized
    assert common_resolution([np.full(20, 2.0)]) is None  # a repeated value tells no step
    # cells of 10 mN and 1 mN: every reading lies on the finer grid
    coarse = np.round((3.0 + 0.02 * rng.standard_normal(20)) / 0.01) * 0.01
    fine = np.round((3.0 + 0.02 * rng.standard_normal(20)) / 0.001) * 0.001
    assert common_resolution([coarse, fine]) == 0.001
    # one unquantized grasp in the set: no common step
    assert common_resolution([*quantized, 5.0 + 0.01 * rng.standard_normal(20)]) is None


@pytest.mark.parametrize("resolution, message", [
    (0.0, "resolution_n must be in"), (2.0, "resolution_n must be in"),
    ("fine", "must be a number"),
])
def test_a_bad_resolution_is_a_clear_error(resolution, message):
    with pytest.raises(ValueError, match=message):
        GraspEnvelope.from_mapping({**INSIDE, "resolution_n": resolution})
    envelope = GraspEnvelope.from_mapping({**INSIDE, "resolution_n": 0.005})
    assert GraspEnvelope.from_mapping(envelope.as_dict()) == envelope


class Fixed(BelowDetector):
    """A detector whose every window has the probability it was made with."""

    def __init__(self, probability, **kwargs):
        super().__init__(window_size=3, **kwargs)
        self.probability = probability

    def predict_proba(self, windows):
        return np.full(len(windows), self.probability)


@pytest.mark.parametrize("members, elsewhere, expected, flagged", [
    (0.2, 0.95, 0.75, True),   # the second opinion is sure: (0.95 - 0.9) / 0.1 * 0.5 + 0.5
    (0.2, 0.85, 0.85 * 0.5 / 0.9, False),  # the elsewhere members' own flag, not enough
    (0.6, 0.1, 0.6, True),     # the members flag as before
    (0.1, 0.9, 0.5, True),     # exactly the second opinion's threshold
])
def test_a_second_opinion_flags_inside_the_envelope_at_its_own_threshold(
        members, elsewhere, expected, flagged):
    detector = EnsembleDetector([Fixed(members)], envelope=INSIDE,
                                elsewhere=[Fixed(elsewhere)], elsewhere_threshold=0.5,
                                second_opinion=0.9)
    out = stream(detector, [3.0, 3.01, 2.99, 3.0])
    assert detector.judging == "members"
    assert out[2:] == [pytest.approx(expected)] * 2 and detector.flag(out[-1]) is flagged
    windows = np.array([[3.0, 3.0, 3.0], [6.0, 6.0, 6.0]])
    # on windows the same: inside, the larger of the two; outside, the elsewhere members'
    assert detector.predict_proba(windows).tolist() == [pytest.approx(expected), elsewhere]
    # outside the envelope the elsewhere members judge alone, as without a second opinion
    assert stream(detector, [6.0] * 4)[2:] == [elsewhere] * 2
    assert detector.judging == "elsewhere"


def test_without_a_second_opinion_the_members_judge_inside_alone():
    detector = EnsembleDetector([Fixed(0.2)], envelope=INSIDE, elsewhere=[Fixed(0.99)])
    assert stream(detector, [3.0] * 4)[2:] == [0.2, 0.2]


@pytest.mark.parametrize("kwargs, message", [
    ({"second_opinion": 0.9}, "needs an envelope"),
    ({"envelope": INSIDE, "elsewhere": [Fixed(0.5)], "second_opinion": 1.5}, r"in \(0, 1\)"),
])
def test_a_bad_second_opinion_is_a_clear_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EnsembleDetector([Fixed(0.5)], **kwargs)


def test_replacing_a_group_takes_effect():
    # a benchmark swaps in a detector trained without the domain it scores
    detector = EnsembleDetector([Fixed(0.2)], envelope=INSIDE, elsewhere=[Fixed(0.3)])
    detector.elsewhere = [Fixed(0.7), Fixed(0.9)]
    assert stream(detector, [6.0] * 4)[2:] == [pytest.approx(0.8)] * 2
    detector.members = [Fixed(0.4)]
    assert stream(detector, [3.0] * 4)[2:] == [0.4, 0.4]


SHIPPED_ENVELOPE = ("envelope: {level_n: [3.582, 17.1875], noise_n: [0.0084, 0.2883], "
                    "resolution_n: 0.005}")


@pytest.mark.parametrize("replacement, problem", [
    ("envelope: {level_n: [1, 2]}", "a mapping of exactly level_n, noise_n"),
    ("envelope: {level_n: [2, 1], noise_n: [0, 1]}", "low <= high"),
    ("envelope: null", "come together"),
])
def test_validate_names_a_bad_envelope_at_the_ensemble(tmp_path, capsys, replacement, problem):
    from bt_assembly.resources import resolve_tree

    text = resolve_tree("trees/assembly.yaml").read_text(encoding="utf-8")
    assert SHIPPED_ENVELOPE in text  # the shipped tree's envelope: bt-assembly slip envelope
    tree = tmp_path / "bad.yaml"
    tree.write_text(text.replace(SHIPPED_ENVELOPE, replacement), encoding="utf-8")
    assert main(["validate", str(tree)]) == 2
    err = capsys.readouterr().err
    assert f"{tree}:" in err and "slip_detector 'ensemble'" in err and problem in err
    assert "Traceback" not in err
