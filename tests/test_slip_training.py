"""From a (tiny) rig dataset to a trained detector, through the library and the CLI."""

from __future__ import annotations

import numpy as np
import pytest

from bt_assembly.slip.datasets import generate_rig_dataset, load_rig_dataset
from bt_assembly.slip.heuristic import GradientHeuristic
from bt_assembly.slip.training import (
    evaluate,
    split_by_case,
    split_by_condition,
    windowed,
)

from conftest import cli


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("rig")
    generate_rig_dataset(out, seed=0, workers=1, forces=4, frictions=3, duration_s=2.0,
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
    out = tmp_path / "heuristic.json"
    result = cli("slip", "train", "--detector", "heuristic", "--data", str(data), "--split",
                 "case", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "sensitivity" in result.stdout and out.exists()
    for detector in ("svm", "cnn"):  # options are passed only where the detector takes them
        result = cli("slip", "train", "--detector", detector, "--data", str(data), "--epochs",
                     "1", "--split", "case", "--out", str(tmp_path / detector))
        assert result.returncode == 0, result.stderr
    result = cli("slip", "train", "--detector", "lstn", "--data", str(data), "--out", str(out))
    assert result.returncode == 2 and "did you mean 'lstm'" in result.stderr
