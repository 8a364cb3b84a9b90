"""The shipped slip-detector weights: every detector loads them with no arguments, each has its
metadata, and a corrupted, mismatched or missing file is a one-line error."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from bt_assembly import load_registry, load_tree_text
from bt_assembly.runner import Runner
from bt_assembly.slip.classical import RandomForestDetector, SvmDetector
from bt_assembly.slip.detector import WeightsError, shipped_weights_dir
from bt_assembly.slip.heuristic import GradientHeuristic
from bt_assembly.slip.neural import CnnDetector, LstmDetector, RnnDetector

DETECTORS = {"heuristic": GradientHeuristic, "svm": SvmDetector,
             "random_forest": RandomForestDetector, "rnn": RnnDetector, "cnn": CnnDetector,
             "lstm": LstmDetector}
WINDOW = np.concatenate([np.full(10, 5.0), np.full(10, 5.4)])[None, :]


@pytest.mark.parametrize("variant", ["shipped", "shipped:task"])
@pytest.mark.parametrize("name", sorted(DETECTORS))
def test_every_detector_loads_its_shipped_weights(name, variant):
    detector = DETECTORS[name](weights=variant)
    probability = detector.predict_proba(WINDOW)
    assert probability.shape == (1,) and 0.0 <= probability[0] <= 1.0
    stem = name if variant == "shipped" else f"{name}_task"
    meta = json.loads((shipped_weights_dir() / f"{stem}.meta.json").read_text())
    assert meta["detector"] == name and meta["command"].startswith("bt-assembly slip train")
    # Model 1 on the rig; the task variants mark short slips too (rel-motion(5), README)
    tagging = "rel_motion_10" if variant == "shipped" else "rel_motion_5"
    assert meta["feature"] == "force" and meta["tagging"] == tagging
    assert any(key.startswith("held-out") for key in meta["metrics"])


def test_the_lstm_plugin_loads_the_shipped_weights_with_no_arguments():
    registry = load_registry("builtin")
    spec = load_tree_text("version: 1\nplugins: {slip_detector: lstm}\nroot: success\n",
                          registry, file="t.yaml")
    runner = Runner(spec, registry)
    runner.start()
    detector = runner.context.services["slip_detector"]
    assert detector.trained and detector.architecture == "lstm"
    stream = [detector.update(f) for f in WINDOW[0]]
    assert np.isnan(stream[0]) and stream[-1] == pytest.approx(
        detector.predict_proba(WINDOW)[0], abs=1e-6)


def test_a_corrupted_weights_file_is_a_one_line_error(tmp_path):
    broken = tmp_path / "lstm.pt"
    data = (shipped_weights_dir() / "lstm.pt").read_bytes()
    broken.write_bytes(data[: len(data) // 2])
    with pytest.raises(WeightsError) as caught:
        LstmDetector(weights=str(broken))
    assert str(broken) in str(caught.value) and "\n" not in str(caught.value)


def test_weights_of_another_architecture_are_refused(tmp_path):
    other = tmp_path / "cnn_as_lstm.pt"
    shutil.copy(shipped_weights_dir() / "cnn.pt", other)
    with pytest.raises(WeightsError, match="do not match"):
        LstmDetector(weights=str(other))


def test_a_missing_shipped_variant_names_the_command_that_makes_it():
    with pytest.raises(WeightsError, match="make slip-weights"):
        LstmDetector(weights="shipped:nonexistent")
