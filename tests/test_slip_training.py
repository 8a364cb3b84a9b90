"""From a (tiny) rig dataset to a trained detector, through the library and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bt_assembly.slip.heuristic import GradientHeuristic
from bt_assembly.slip_study.datasets import generate_rig_dataset, load_rig_dataset
from bt_assembly.slip_study.training import (
    NO_AUGMENTATION,
    RIG_AUGMENTATION,
    Augmentation,
    evaluate,
    split_by_case,
    split_by_condition,
    windowed,
)

from conftest import cli


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("rig")
    generate_rig_dataset(out, seed=0, workers=1, forces=4, frictions=3, duration_s=3.5,
                         shard_size=6)
    return out


def test_windows_tags_and_splits(tiny):
    dataset = load_rig_dataset(tiny)
    data = windowed(dataset, np.arange(len(dataset)), "rel_motion_10")
    per_case = dataset.force_20hz_n.shape[1] - 19
    assert data.windows.shape == (len(dataset) * per_case, 20)
    assert set(np.unique(data.tags)) <= {0, 1} and 0 < data.tags.mean() < 1
    train, test = split_by_case(len(dataset), seed=1)
    assert len(train) == round(0.7 * len(dataset)) and not set(train) & set(test)
    train, test = split_by_condition(dataset)
    held_mu = dataset.mu[test]
    held_force = dataset.normal_force_n[test]
    assert (((held_mu >= 0.45) & (held_mu <= 0.6)) | ((held_force >= 1.5)
                                                      & (held_force <= 2.5))).all()
    with pytest.raises(ValueError, match="unknown tagging"):
        windowed(dataset, train, "rel_motion_7")


def test_evaluate_reports_intervals(tiny):
    dataset = load_rig_dataset(tiny)
    data = windowed(dataset, np.arange(len(dataset)))
    detector = GradientHeuristic()
    detector.fit(data.windows, data.tags)
    result = evaluate(detector, data)
    low, high = result["specificity_ci95"]
    assert low <= result["specificity"] <= high
    assert result["windows"] == len(data.tags)


def test_cli_generate_and_train(tmp_path):
    data = tmp_path / "rig"
    result = cli("slip", "generate", "rig", "--out", str(data), "--forces", "3",
                 "--frictions", "2", "--workers", "1", "--quiet")
    assert result.returncode == 0, result.stderr
    assert "6 cases generated" in result.stdout
    other = ("slip", "generate", "rig", "--out", str(data), "--forces", "2", "--frictions", "2",
             "--workers", "1", "--quiet")
    result = cli(*other)  # another grid in the same folder: refused, with the way out
    assert result.returncode != 0 and "--overwrite" in result.stderr
    assert "Traceback" not in result.stderr
    result = cli(*other, "--overwrite")
    assert result.returncode == 0 and "4 cases generated" in result.stdout, result.stderr
    out = tmp_path / "heuristic.json"
    result = cli("slip", "train", "--detector", "heuristic", "--data", str(data), "--split",
                 "case", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "sensitivity" in result.stdout and out.exists()
    for detector in ("svm", "cnn"):  # options are passed only where the detector takes them
        result = cli("slip", "train", "--detector", detector, "--data", str(data), "--epochs",
                     "1", "--split", "case", "--out", str(tmp_path / detector))
        assert result.returncode == 0, result.stderr
    result = cli("slip", "train", "--detector", "svm", "--data", str(data), "--split", "case",
                 "--no-augment", "--out", str(tmp_path / "plain.json"))
    assert result.returncode == 0, result.stderr
    meta = json.loads((tmp_path / "plain.meta.json").read_text())
    assert meta["augmentation"] == {"noise_n": 0.0, "gain": 1.0}
    assert json.loads((tmp_path / "svm.meta.json").read_text())["augmentation"]["gain"] == 4.0
    result = cli("slip", "train", "--detector", "lstn", "--data", str(data), "--out", str(out))
    assert result.returncode == 2 and "did you mean 'lstm'" in result.stderr


def test_augmentation_keeps_the_level_and_is_seeded():
    rng = np.random.default_rng(0)
    windows = 2.0 + 0.01 * rng.normal(size=(500, 20))
    np.testing.assert_array_equal(NO_AUGMENTATION.apply(windows, 0), windows)
    gained = Augmentation(gain=4.0).apply(windows, 1)
    np.testing.assert_allclose(gained.mean(axis=1), windows.mean(axis=1))
    ratio = gained.std(axis=1) / windows.std(axis=1)
    assert ratio.min() >= 1 - 1e-9 and ratio.max() <= 4 + 1e-9 and ratio.max() > 3
    noisy = Augmentation(noise_n=0.05).apply(windows, 1)
    extra = (noisy - windows).std(axis=1)
    assert extra.max() < 0.07 and extra.mean() == pytest.approx(0.025, rel=0.15)
    np.testing.assert_array_equal(RIG_AUGMENTATION.apply(windows, 3),
                                  RIG_AUGMENTATION.apply(windows, 3))
    assert not np.array_equal(RIG_AUGMENTATION.apply(windows, 3),
                              RIG_AUGMENTATION.apply(windows, 4))
    for bad in (dict(noise_n=-0.1), dict(gain=0.5), dict(noise_n=float("nan"))):
        with pytest.raises(ValueError, match="augmentation"):
            Augmentation(**bad)


def test_rig_training_augments_learned_detectors_only(tiny, tmp_path):
    from bt_assembly.slip.classical import SvmDetector
    from bt_assembly.slip_study.training import train_detector

    svm = train_detector(SvmDetector, "svm", data=tiny, out=tmp_path / "svm.json")
    assert svm["augmentation"] == RIG_AUGMENTATION.as_dict()
    plain = train_detector(SvmDetector, "svm", data=tiny, out=tmp_path / "plain.json",
                           augmentation=NO_AUGMENTATION)
    assert plain["augmentation"] == {"noise_n": 0.0, "gain": 1.0}
    heuristic = train_detector(GradientHeuristic, "heuristic", data=tiny,
                               out=tmp_path / "h.json")
    assert heuristic["augmentation"] == NO_AUGMENTATION.as_dict()
