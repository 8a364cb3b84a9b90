"""Per-grasp normalization and leave-one-domain-out training on small synthetic domains."""

import math

import numpy as np
import pytest

from bt_assembly.slip.detector import WindowDetector
from bt_assembly.slip.grasp_normalized import GraspNormalizer
from bt_assembly.slip_study.traces import SlipTrace
from bt_assembly.slip_study.transfer import (
    GuardConfig,
    leave_one_domain_out,
    score_guard,
    train_guard,
    window_tags,
)


class _LargestStep(WindowDetector):
    """p = the window's largest step over 10 (a stand-in window detector)."""

    def predict_proba(self, windows):
        return np.minimum(1.0, np.abs(np.diff(windows, axis=1)).max(axis=1) / 10.0)


def _domain(name, grip_n, noise_n, n_traces=12, seed=0):
    """Holds of ``grip_n`` with a rippling slip in every other trace."""
    rng = np.random.default_rng(seed)
    traces = []
    for i in range(n_traces):
        n = 160
        force = grip_n + noise_n * rng.standard_normal(n)
        speed = np.zeros(n)
        if i % 2:
            onset = int(rng.integers(60, 100))
            speed[onset:onset + 30] = 0.02
            force[onset:onset + 30] += 0.08 * grip_n * rng.standard_normal(30)
        traces.append(SlipTrace(name, i, np.arange(n) / 20.0, force, speed))
    return traces


def test_normalizer_is_scale_free():
    rng = np.random.default_rng(0)
    quiet = rng.standard_normal(200)
    a = GraspNormalizer().normalize(2.0 + 0.01 * quiet)
    b = GraspNormalizer().normalize(8.0 + 0.04 * quiet)
    np.testing.assert_allclose(a, b, atol=1e-9)
    assert GraspNormalizer(scale="level").fit(np.full(20, 4.0)) == (4.0, 4.0)
    # a noise-free stream divides by the floor, never by zero
    assert GraspNormalizer().fit(np.full(20, 1.0))[1] == pytest.approx(0.005)


def test_streaming_normalization_equals_batch_normalization():
    force = 3.0 + 0.02 * np.random.default_rng(1).standard_normal(80)
    plain = _LargestStep()
    normalized = _LargestStep()
    normalized.grasp_normalizer = GraspNormalizer()
    streamed = [normalized.update(f) for f in force]
    assert all(math.isnan(v) for v in streamed[:19])
    batch = [plain.update(v) for v in GraspNormalizer().normalize(force)]
    np.testing.assert_allclose(streamed[19:], batch[19:])
    normalized.reset()
    assert math.isnan(normalized.update(3.0))
    with pytest.raises(ValueError, match="longer than the window"):
        _LargestStep(window_size=10).grasp_normalizer = GraspNormalizer(calibration=20)


def test_neural_weights_carry_the_normalization(tmp_path):
    from bt_assembly.slip.neural import NeuralDetector

    rng = np.random.default_rng(2)
    windows = rng.standard_normal((64, 20))
    labels = (np.abs(np.diff(windows, axis=1)).max(axis=1) > 3).astype(int)
    detector = NeuralDetector("cnn", epochs=1)
    detector.fit(windows, labels)
    detector.grasp_normalizer = GraspNormalizer(scale="level")
    detector.save(tmp_path / "w.pt")
    loaded = NeuralDetector("cnn", weights=str(tmp_path / "w.pt"))
    assert loaded.grasp_normalizer.as_dict() == detector.grasp_normalizer.as_dict()
    force = 2.0 + 0.05 * rng.standard_normal(40)
    np.testing.assert_allclose([loaded.update(f) for f in force],
                               [detector.update(f) for f in force], equal_nan=True)


def test_now_tags():
    slip = np.zeros(40, dtype=bool)
    slip[25:30] = True
    tags = window_tags(slip, "now")
    assert tags[5] == 0                      # window 5..24: no slip
    assert tags[6] == -1                     # ends at 25: one slip sample, left out
    assert tags[7] == 1                      # ends at 26: slipping now, 2 samples
    assert tags[11] == -1                    # ends at 30: the slip is over
    assert window_tags(slip, "rel_motion_5")[10] == 1


def test_leave_one_domain_out_runs_and_transfers_across_scales():
    domains = {"small": _domain("small", 1.0, 0.005), "large": _domain("large", 8.0, 0.04, seed=1)}
    config = GuardConfig("svm_norm", (("svm", "force"),), normalize="noise",
                         aggregator=("vote", {"window": 5, "threshold": 3}))
    guard = train_guard(config, {"small": domains["small"]})
    summary = score_guard(guard, domains["large"]).summary()
    assert summary["visible_events"] == 6 and summary["declared_pct"] == 100.0
    table = leave_one_domain_out(config, domains)
    assert set(table) == {"small", "large"}
    assert set(table["small"]) == {"held_out", "in_domain"}
    assert table["large"]["held_out"]["declared"] == summary["declared"]


def test_near_slip_tags_mark_a_window_around_every_slip():
    slip = np.zeros(100, dtype=bool)
    slip[60] = True
    near = window_tags(slip, "near_slip")       # windows 0..80 (ending at 19..99)
    assert near[20] == 0 and near[21] == 1      # window 21..40 lies within 20 of sample 60
    assert near[80] == 1 and near.sum() == 60


@pytest.fixture(scope="module")
def small_zoo(tmp_path_factory):
    """Three small grasp-model domains on disk (two with slips: one is always trained on)."""
    from bt_assembly.slip_study.domains.domain_set import generate_domain_set

    root = tmp_path_factory.mktemp("zoo")
    for name in ("load_ramp", "vibration", "disturbed_hold"):
        generate_domain_set(name, root / name, 0, cases=10, workers=1)
    return root


def test_transfer_report_and_train_zoo(small_zoo, tmp_path):
    import json

    from bt_assembly.slip.neural import NeuralDetector
    from bt_assembly.slip_study.transfer_report import build_transfer_report
    from bt_assembly.slip_study.zoo_training import train_zoo_detector

    report = build_transfer_report(small_zoo, tmp_path / "out", configs=["paper_svm", "grasp_cnn"],
                                   guard="grasp_cnn", windows_per_domain=400, epochs=1)
    assert set(report["domains"]) == {"load_ramp", "vibration", "disturbed_hold"}
    assert "rig" in report["missing_domains"]
    stored = json.loads((tmp_path / "out" / "transfer.json").read_text())
    assert set(stored["configs"]["grasp_cnn"]["domains"]["load_ramp"]) == {"held_out",
                                                                          "in_domain"}
    markdown = (tmp_path / "out" / "transfer.md").read_text()
    assert "| `paper_svm` |" in markdown and "Targets missed by `grasp_cnn`" in markdown
    # no configuration: the trees are re-scored, the rows made on the same traces kept
    again = build_transfer_report(small_zoo, tmp_path / "out", configs=[],
                                  trees=["assembly_heuristic"], windows_per_domain=400)
    assert set(again["configs"]) == {"paper_svm", "grasp_cnn"}
    assert set(again["trees"]) == {"assembly_heuristic"}
    assert "kept from a run of" in (tmp_path / "out" / "transfer.md").read_text()
    # the same tree re-scored under its path replaces its row, kept under its name
    from bt_assembly.resources import resolve_tree

    path = str(resolve_tree("assembly_heuristic"))
    by_path = build_transfer_report(small_zoo, tmp_path / "out", configs=[], trees=[path],
                                    windows_per_domain=400)
    assert set(by_path["trees"]) == {path}
    other = build_transfer_report(small_zoo, tmp_path / "out", configs=[], trees=[],
                                  windows_per_domain=500)
    assert other["configs"] == {} and other["trees"] == {}  # other traces: nothing kept
    meta = train_zoo_detector("grasp_cnn", small_zoo, tmp_path / "cnn_zoo.pt",
                              windows_per_domain=400, epochs=1)
    loaded = NeuralDetector("cnn", weights=str(tmp_path / "cnn_zoo.pt"))
    assert loaded.grasp_normalizer.as_dict() == meta["grasp_normalization"]
    assert loaded.threshold == meta["threshold"]  # the calibrated one, none given
    assert set(meta["in_sample_event_scores"]) == {"load_ramp", "vibration", "disturbed_hold"}


def test_tree_guard_is_the_trees_own_guard():
    from bt_assembly.slip.aggregators import VoteAggregator
    from bt_assembly.slip_study.tree_guards import tree_guard

    paper = tree_guard("assembly_paper")
    assert paper.detector["name"] == "lstm" and paper.aggregator["params"] == {
        "window": 10, "threshold": 7}
    decider = paper.make_decider()
    assert (decider.lost_fraction, decider.step_fraction) == (0.0, 0.0)
    assert isinstance(decider.aggregator, VoteAggregator)
    shipped = tree_guard("trees/assembly.yaml").make_decider()
    assert (shipped.lost_fraction, shipped.step_fraction) == (0.3, 0.22)


def test_longer_windows_train_and_stay_blind_for_their_length():
    domains = {"small": _domain("small", 1.0, 0.005)}
    config = GuardConfig("svm_w40", (("svm", "force"),), normalize="noise", window=40)
    guard = train_guard(config, domains)
    p = guard.probabilities(domains["small"][1])
    assert np.isnan(p[:39]).all() and np.isfinite(p[39:]).all()
    assert guard.streaming().window_size == 40


def test_disturbed_share_draws_that_share_of_the_negatives_from_disturbed_windows():
    from bt_assembly.slip_study.transfer import training_windows

    traces = []
    for i in range(6):
        codes = np.zeros(200, dtype=np.uint8)
        codes[50:60] = 2  # a tap: the windows that see it hold the 5 N readings
        force = np.full(200, 3.0)
        force[50:60] = 5.0
        speed = np.zeros(200)
        speed[150:170] = 0.02
        traces.append(SlipTrace("d", i, np.arange(200) / 20.0, force, speed,
                                disturbance=codes))

    def tapped_share(config):
        x, y = training_windows(config, traces, 300, np.random.default_rng(0))
        negatives = x[y == 0]
        return len(y), float((negatives.max(axis=1) == 5.0).mean())

    drawn = GuardConfig("c", (("cnn", "force"),), disturbed_share=0.6)
    plain = GuardConfig("c", (("cnn", "force"),))
    count, share = tapped_share(drawn)
    assert count == 300 and share == pytest.approx(0.6, abs=0.02)
    assert tapped_share(plain)[1] < 0.3  # as drawn: 29 of the 131 negative windows a trace
    assert drawn.as_dict()["disturbed_share"] == 0.6
    assert "disturbed_share" not in plain.as_dict()
