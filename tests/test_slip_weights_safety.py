"""Slip-detector weights are untrusted input, and a detector's output is checked like a sensor's.

Every detector kind refuses, with a one-line :class:`WeightsError` naming the file, weights
that would blind the slip guard (NaN or infinite numbers, zero or negative scales, a NaN or
negative heuristic threshold, out-of-range indices), sizes that would allocate without bound
(a ``window_size`` of 10^8, arrays whose headers claim more than they hold, compression bombs),
files that are not weights (``/etc/passwd``, another detector's) and paths that are not
regular files (``/dev/zero``, a FIFO, a directory), without reading them. The slip guard
fails safe (a ``detector_fault`` event, FAILURE) on a detector output that is not a
probability, and ``bt-assembly validate`` loads every chosen detector's weights.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from bt_assembly import hookimpl, load_registry, load_tree_text
from bt_assembly.errors import PluginError
from bt_assembly.runner import Runner
from bt_assembly.slip import classical, neural
from bt_assembly.slip import detector as base
from bt_assembly.slip.classical import RandomForestDetector, SvmDetector
from bt_assembly.slip.detector import WeightsError, WindowDetector, shipped_weights_dir
from bt_assembly.slip.ensemble import EnsembleDetector
from bt_assembly.slip.heuristic import GradientHeuristic
from bt_assembly.slip.neural import CnnDetector, LstmDetector, RnnDetector

from conftest import CellPlugin, Recorder, cli, deadline

torch = pytest.importorskip("torch")

SHIPPED = shipped_weights_dir()
#: Every detector kind with a weights file: its class and its shipped file.
KINDS = {
    "heuristic": (GradientHeuristic, SHIPPED / "heuristic.json"),
    "svm": (SvmDetector, SHIPPED / "svm.json"),
    "random_forest": (RandomForestDetector, SHIPPED / "random_forest.npz"),
    "lstm": (LstmDetector, SHIPPED / "lstm.pt"),
    "rnn": (RnnDetector, SHIPPED / "rnn.pt"),
    "cnn": (CnnDetector, SHIPPED / "cnn.pt"),
}
NAMES = sorted(KINDS)


@pytest.fixture(autouse=True)
def no_hang():
    """Fail a test that blocks (a FIFO read) instead of hanging the suite."""
    with deadline(60):
        yield


def refused(cls, path, *match: str) -> str:
    """Load ``path`` both ways a detector can (``load`` and the plugin's ``weights``
    parameter); both must raise one WeightsError line naming the file and every ``match``."""
    messages = []
    for load in (cls.load, lambda p: cls(weights=str(p))):
        with pytest.raises(WeightsError) as caught:
            load(path)
        message = str(caught.value)
        assert "\n" not in message and str(path) in message, message
        for text in match:
            assert text in message, message
        messages.append(message)
    return messages[0]


# -- writers of mutated files ------------------------------------------------------------


def json_file(tmp_path, name, **changes):
    payload = json.loads(KINDS[name][1].read_text())
    payload.update(changes)
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(payload, allow_nan=True))
    return path


def forest_arrays():
    with np.load(KINDS["random_forest"][1], allow_pickle=False) as npz:
        return {key: npz[key] for key in npz.files}


def forest_file(tmp_path, arrays=None, **header_changes):
    arrays = dict(arrays or forest_arrays())
    header = json.loads(str(arrays["header"]))
    header.update(header_changes)
    arrays["header"] = np.array(json.dumps(header, allow_nan=True))
    path = tmp_path / f"forest{len(list(tmp_path.glob('forest*.npz')))}.npz"
    with path.open("wb") as file:
        np.savez(file, **arrays)
    return path


def neural_payload(name):
    return torch.load(KINDS[name][1], weights_only=True)


def neural_file(tmp_path, name, payload):
    path = tmp_path / f"{name}.pt"
    torch.save(payload, path)
    return path


# -- item 2: values that would blind the guard are refused at load -----------------------


@pytest.mark.parametrize(("changes", "match"), [
    ({"stable_gradient_n_s": float("nan")}, "not a bt-assembly weights file"),  # not JSON
    ({"stable_gradient_n_s": -6.6}, "stable_gradient_n_s must be in (0"),
    ({"stable_gradient_n_s": 0.0}, "stable_gradient_n_s must be in (0"),
    ({"stable_gradient_n_s": 1e300}, "stable_gradient_n_s must be in (0"),
    ({"stable_gradient_n_s": "186"}, "stable_gradient_n_s must be a number"),
    ({"factor": -3.0}, "unknown field 'factor'"),  # /2: the factor is the tree's
    ({"threshold_n_s": 6.6}, "unknown field 'threshold_n_s'"),
    ({"threshold": 1.5}, "threshold must be in (0, 1)"),
    ({"window_size": 20.5}, "window_size must be an integer"),
    ({"window_size": True}, "window_size must be an integer"),
    ({"window_size": 1}, "window_size must be in [2, 1000]"),
])
def test_heuristic_weights_that_would_never_flag_are_refused(tmp_path, changes, match):
    refused(GradientHeuristic, json_file(tmp_path, "heuristic", **changes), match)


@pytest.mark.parametrize(("key", "value", "match"), [
    ("coef", [float("nan")] * 20, "not a bt-assembly weights file"),
    ("scale", [0.0] * 20, "scale holds 0, under the least allowed"),
    ("scale", [-1.5] * 20, "scale holds -1.5"),
    ("mean", [1e300] * 20, "mean holds 1e+300, beyond the limit"),
    ("coef", [1] * 19 + ["x"], "coef must hold numbers only"),
    ("coef", {"0": 1.0}, "coef must be a list of numbers"),
    ("intercept", 1e30, "intercept must be in"),
    ("calibration", {"a": 1e30, "b": 0.0}, "calibration a must be in"),
    ("calibration", [1, 2], "calibration must be a mapping"),
    ("c", -1.0, "c must be in (0"),
    ("feature", ["force"], "feature must be a string"),
])
def test_svm_weights_out_of_range_are_refused(tmp_path, key, value, match):
    refused(SvmDetector, json_file(tmp_path, "svm", **{key: value}), match)


def test_forest_weights_out_of_range_are_refused(tmp_path):
    def mutated(key, change):
        arrays = forest_arrays()
        arrays[key] = change(arrays[key].copy())
        return forest_file(tmp_path, arrays)

    def set_first_internal(array, value):
        array[0] = value
        return array

    cases = [
        (mutated("threshold", lambda a: set_first_internal(a, np.nan)), "non-finite split"),
        (mutated("value", lambda a: a * 1.5), "class probabilities must be in [0, 1]"),
        (mutated("value", lambda a: set_first_internal(a, np.nan)), "class probabilities"),
        (mutated("feature", lambda a: set_first_internal(a, 20)), "split features must be in"),
        # a node index far outside the arrays: refused, never an IndexError at predict
        (mutated("children_left", lambda a: set_first_internal(a, 10 ** 9)), "indices outside"),
        (mutated("children_right", lambda a: set_first_internal(a, -7)), "indices outside"),
        (mutated("children_left", lambda a: a.astype(np.uint64) * 0 + 2 ** 63), "outside"),
        (mutated("threshold", lambda a: a.astype(np.int64)), "must be float arrays"),
        (mutated("node_offsets", lambda a: a[:1]), "node_offsets must hold"),
        (forest_file(tmp_path, threshold=float("nan")), "not a safe bt-assembly"),
        (forest_file(tmp_path, threshold=0.0), "threshold must be in (0, 1)"),
        (forest_file(tmp_path, max_depth=10 ** 400), "an integer of more than 18 digits"),
        (forest_file(tmp_path, max_depth=129), "max_depth must be in [1, 128]"),
        (forest_file(tmp_path, seed="x"), "seed must be an integer"),
    ]
    for path, match in cases:
        refused(RandomForestDetector, path, match)


def test_a_forest_deeper_than_the_limit_is_refused(tmp_path):
    """A chain of 200 nodes: the depth loop stops at the limit instead of running on."""
    n = 2 * 200 + 1
    left = np.full(n, -1, dtype=np.int64)
    right = np.full(n, -1, dtype=np.int64)
    for level in range(200):  # node 2k splits into 2k + 1 (leaf) and 2k + 2
        left[2 * level], right[2 * level] = 2 * level + 1, 2 * level + 2
    arrays = {"header": forest_arrays()["header"], "children_left": left,
              "children_right": right, "feature": np.zeros(n, dtype=np.int64),
              "threshold": np.zeros(n), "value": np.full((n, 2), 0.5),
              "node_offsets": np.array([0, n], dtype=np.int64)}
    refused(RandomForestDetector, forest_file(tmp_path, arrays), "deeper than the limit of 128")


@pytest.mark.filterwarnings("ignore:Validating sparse tensor invariants")
@pytest.mark.parametrize("name", ["lstm", "rnn", "cnn"])
def test_neural_weights_that_would_give_nan_are_refused(tmp_path, name):
    def with_tensor(change):
        payload = neural_payload(name)
        key = next(iter(payload["state_dict"]))
        payload["state_dict"][key] = change(payload["state_dict"][key])
        return payload

    def nan_at_first(tensor):
        tensor = tensor.clone()
        tensor.view(-1)[0] = float("nan")
        return tensor

    cases = [
        (with_tensor(nan_at_first), "holds NaN or infinite values"),
        (with_tensor(lambda t: t * float("inf")), "holds NaN or infinite values"),
        (with_tensor(lambda t: t + 1e30), "beyond the limit of 10000"),
        (with_tensor(lambda t: t[:-1]), "has shape"),  # another hidden size
        (with_tensor(lambda t: t.to(torch.int64)), "must be a dense floating-point tensor"),
        (with_tensor(lambda t: t.to_sparse()), "must be a dense floating-point tensor"),
        (with_tensor(lambda t: [1.0, 2.0]), "must be a dense floating-point tensor, got list"),
        ({**neural_payload(name), "scale": 0.0}, "scale must be in [1e-06"),
        ({**neural_payload(name), "scale": float("nan")}, "scale must be finite"),
        ({**neural_payload(name), "mean": float("inf")}, "mean must be finite"),
        ({**neural_payload(name), "threshold": -6.6}, "threshold must be in (0, 1)"),
        ({**neural_payload(name), "window_size": 10 ** 8}, "window_size must be in [2, 1000]"),
        ({**neural_payload(name), "scaling": "none"}, "unknown scaling"),
        ({**neural_payload(name), "feature": 3}, "unknown feature"),
        ({**neural_payload(name), "state_dict": []}, "state_dict must be a mapping"),
        ({key: value for key, value in neural_payload(name).items() if key != "mean"},
         "missing 'mean'"),
    ]
    payload = neural_payload(name)
    payload["state_dict"]["extra.weight"] = torch.zeros(3)
    cases.append((payload, "unexpected ['extra.weight']"))
    payload = neural_payload(name)
    payload["state_dict"].pop(next(iter(payload["state_dict"])))
    cases.append((payload, "missing ["))
    cls = KINDS[name][0]
    for payload, match in cases:
        refused(cls, neural_file(tmp_path, name, payload), match)


def test_an_unknown_architecture_is_a_weights_error_not_a_value_error(tmp_path):
    path = neural_file(tmp_path, "lstm", {**neural_payload("lstm"), "architecture": "gru"})
    with pytest.raises(WeightsError, match="unknown architecture 'gru'"):
        neural.NeuralDetector.load(path)


def test_a_heuristic_file_with_its_own_window_streams_with_that_window(tmp_path):
    """The ``weights`` parameter used to take the file's window size but keep a buffer of 20."""
    path = json_file(tmp_path, "heuristic", window_size=30)
    detector = GradientHeuristic(weights=str(path))
    outputs = [detector.update(1.0 + 0.01 * k) for k in range(31)]
    assert detector.window_size == 30
    assert np.isnan(outputs[:29]).all() and 0.0 <= outputs[29] <= 1.0


# -- item 3: non-regular files are refused without being read ----------------------------


@pytest.mark.parametrize("name", NAMES)
def test_dev_zero_a_fifo_and_a_directory_are_refused_without_reading(tmp_path, name):
    cls = KINDS[name][0]
    fifo = tmp_path / "weights.fifo"
    os.mkfifo(fifo)
    refused(cls, Path("/dev/zero"), "cannot read weights: not a regular file (a device)")
    refused(cls, fifo, "cannot read weights: not a regular file (a FIFO)")
    refused(cls, tmp_path, "cannot read weights: not a regular file (a directory)")
    refused(cls, tmp_path / "missing", "cannot read weights: no such file")
    link = tmp_path / "link"
    link.symlink_to("/dev/zero")
    refused(cls, link, "not a regular file (a device)")


@pytest.mark.parametrize("name", NAMES)
def test_a_file_over_the_size_limit_is_refused_before_it_is_read(tmp_path, name, monkeypatch):
    cls, shipped = KINDS[name]
    limit = len(shipped.read_bytes()) - 1
    module = {"heuristic": base, "svm": base, "random_forest": classical}.get(name, neural)
    constant = "MAX_JSON_WEIGHTS_BYTES" if name in ("heuristic", "svm") \
        else "MAX_TENSOR_WEIGHTS_BYTES"
    monkeypatch.setattr(module, constant, limit)
    path = tmp_path / shipped.name
    path.write_bytes(shipped.read_bytes())
    refused(cls, path, f"larger than {limit} bytes")


# -- item 4: sizes in a file are bounded before anything is allocated --------------------


@pytest.mark.parametrize("name", NAMES)
def test_a_window_of_ten_to_the_eight_is_refused_before_allocating(tmp_path, name):
    cls = KINDS[name][0]
    if name in ("heuristic", "svm"):
        path = json_file(tmp_path, name, window_size=10 ** 8)
    elif name == "random_forest":
        path = forest_file(tmp_path, window_size=10 ** 8)
    else:
        path = neural_file(tmp_path, name, {**neural_payload(name), "window_size": 10 ** 8})
    refused(cls, path, "window_size must be in [2, 1000], got 100000000")


def test_constructors_bound_the_sizes_they_allocate():
    with pytest.raises(ValueError, match=r"window_size must be in \[2, 1000\]"):
        GradientHeuristic(window_size=10 ** 8)
    with pytest.raises(ValueError, match="at most 1000 trees of depth 128"):
        RandomForestDetector(n_estimators=10 ** 6)


def npy_header(shape, dtype="<f8") -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, {"descr": dtype, "fortran_order": False,
                                                  "shape": shape})
    return buffer.getvalue()


def test_forest_arrays_that_claim_more_than_they_hold_are_refused(tmp_path):
    """An .npy header claiming 10^12 nodes would make numpy allocate them before reading."""
    path = forest_file(tmp_path)
    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr("huge.npy", npy_header((10 ** 12,)) + b"\0" * 64)
    refused(RandomForestDetector, path, "array 'huge' of 1000000000000 elements, beyond")
    path = tmp_path / "liar.npz"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("header.npy", npy_header((1000,)) + b"\0" * 8)
    refused(RandomForestDetector, path, "array 'header' of 1000 elements")
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("value.npy", npy_header((1000,)) + b"\0" * 8)
    refused(RandomForestDetector, path, "declares more data than it holds")
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("value.npy", npy_header((3,), "|O") + b"\0" * 8)
    refused(RandomForestDetector, path, "holds Python objects")


@pytest.mark.parametrize("name", ["random_forest", "lstm"])
def test_compression_bombs_and_huge_archive_directories_are_refused(tmp_path, name,
                                                                    monkeypatch):
    cls = KINDS[name][0]
    module = classical if name == "random_forest" else neural
    monkeypatch.setattr(module, "MAX_TENSOR_WEIGHTS_BYTES", 1024 * 1024)
    bomb = tmp_path / "bomb.zip"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as archive, \
            archive.open("value.npy", "w") as member:
        for _ in range(4):
            member.write(bytes(1024 * 1024))
    assert bomb.stat().st_size < 64 * 1024
    refused(cls, bomb, "uncompressed, beyond the limit of 1048576")
    many = tmp_path / "many.zip"
    with zipfile.ZipFile(many, "w") as archive:
        for k in range(base.MAX_ARCHIVE_MEMBERS + 1):
            archive.writestr(f"m{k}", b"")
    refused(cls, many, "an archive directory of 257 entries")


# -- item 15: files that are not weights -------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_a_file_that_is_not_weights_is_a_one_line_error(tmp_path, name):
    """``/etc/passwd`` gave an IndexError for the LSTM; any non-weights file is refused."""
    cls = KINDS[name][0]
    others = {
        "empty": b"", "text": b"root:x:0:0:root:/root:/bin/bash\n",
        "yaml": (Path(__file__).parents[1] / "trees" / "demo.yaml").read_bytes(),
        "png": b"\x89PNG\r\n\x1a\n" + bytes(100), "zip": b"PK\x03\x04" + bytes(100),
        "binary": bytes(range(256)) * 4, "json list": b"[1, 2, 3]", "json deep": b"[" * 100_000,
        "json big int": b'{"format": 1' + b"0" * 5000 + b"}",
    }
    if Path("/etc/passwd").is_file():
        refused(cls, Path("/etc/passwd"))
    for label, data in others.items():
        path = tmp_path / label.replace(" ", "_")
        path.write_bytes(data)
        refused(cls, path)
    for other, (_, shipped) in KINDS.items():  # every other detector's shipped weights
        if KINDS[other][0] is not cls and not {name, other} <= {"lstm", "rnn", "cnn"}:
            refused(cls, shipped)


@pytest.mark.parametrize(("name", "key"), [("svm", "coef"),
                                         ("heuristic", "stable_gradient_n_s")])
@pytest.mark.parametrize(("number", "problem"), [("1" + "0" * 400, "more than 18 digits"),
                                                  ("1e400", "is not a finite number")])
def test_a_number_json_reads_but_a_float_cannot_hold_is_refused(tmp_path, name, key, number,
                                                                 problem):
    """The 10,000-input fuzz found a 401-digit integer in an SVM's ``coef``: JSON reads it,
    ``float()`` overflows (an OverflowError traceback); ``1e400`` reads as infinity."""
    cls, shipped = KINDS[name]
    payload = json.loads(shipped.read_text(encoding="utf-8"))
    if isinstance(payload[key], list):
        payload[key][0] = "NUMBER"
    else:
        payload[key] = "NUMBER"
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(payload).replace('"NUMBER"', number), encoding="utf-8")
    refused(cls, path, problem)


def test_the_shipped_weights_still_load_and_give_probabilities():
    windows = 5.0 + 0.2 * np.sin(np.arange(40).reshape(2, 20))
    for cls, path in KINDS.values():
        detector = cls.load(path)
        p = detector.predict_proba(windows)
        assert p.shape == (2,) and np.isfinite(p).all() and ((p >= 0) & (p <= 1)).all()


# -- the guard: a detector output that is not a probability is a fault -------------------


class Constant(WindowDetector):
    """Returns ``value`` for every full window (NaN before it fills, as the protocol says)."""

    PARAMS = None
    value = 0.0

    def __init__(self, window_size=3, threshold=0.5, **_):
        super().__init__(window_size, threshold)

    def fit(self, windows, labels):
        pass

    def predict_proba(self, windows):
        return np.full(len(windows), self.value)

    def save(self, path):
        pass

    @classmethod
    def load(cls, path):
        return cls()


def constant(value):
    return type(f"Returns{value}", (Constant,), {"value": value})


class ForeverNan(Constant):
    """A detector whose output never leaves NaN (as NaN weights give)."""

    def update(self, force_n):
        return float("nan")


class BrokenDetectors:
    @hookimpl
    def bt_assembly_register_slip_detectors(self, register):
        register("forever_nan", ForeverNan)
        register("negative", constant(-6.6))
        register("above_one", constant(1.5))
        register("infinite", constant(float("inf")))
        register("quiet", constant(0.1))


@pytest.fixture(scope="module")
def broken_registry():
    return load_registry("builtin", extra=[("cells", CellPlugin()),
                                            ("broken", BrokenDetectors())])


def guarded_task(registry, detector: str, *, ticks: int = 40):
    """A task of ``ticks`` ticks (a scripted motion) guarded by a slip guard on a steady
    load cell; returns the outcome, the events and the final blackboard value of
    ``detector_fault``."""
    text = f"""
version: 1
scene: {{name: scripted_cell, params: {{readings: [2.0]}}}}
plugins:
  slip_detector: {detector}
blackboard: {{grasp_settled: true}}
root:
  parallel:
    policy: success_on_one
    children:
      - scripted: {{script: "running*{ticks},success"}}
      - slip_guard: {{settle_ticks: 0, stuck_samples: 0}}
"""
    spec = load_tree_text(text, registry, file="guarded.yaml")
    recorder = Recorder()
    runner = Runner(spec, registry, observers=[recorder])
    result = runner.run(200)
    events = [e for r in recorder.records if r.get("type") == "tick" for e in r["events"]]
    return result.outcome, events


@pytest.mark.parametrize(("detector", "problem"), [
    ("forever_nan", "returned NaN after 3 samples (its window is 3)"),
    ("negative", "returned -6.6, not a probability in [0, 1]"),
    ("above_one", "returned 1.5, not a probability in [0, 1]"),
    ("infinite", "returned inf, not a probability in [0, 1]"),
])
def test_an_invalid_detector_output_fails_the_task_safe(broken_registry, detector, problem):
    """Before, NaN and -6.6 left the guard watching (the task SUCCEEDED with its slip
    undetected) and 1.5 was read as a slip: each is a detector fault."""
    outcome, events = guarded_task(broken_registry, detector)
    assert outcome == "FAILURE"
    (fault,) = events
    assert fault["kind"] == "detector_fault" and fault["node"].endswith("slip_guard")
    assert problem in fault["message"] and "\n" not in fault["message"]
    assert fault["message"].startswith("detector fault: slip detector ")
    assert fault["data"]["detector"] in fault["message"]
    # the fault comes when the window is full (3 samples: the first tick feeds one)
    assert fault["time_s"] == pytest.approx(2 * 0.05)


def test_the_fault_is_on_the_blackboard_and_the_guard_feedback(broken_registry):
    text = """
version: 1
scene: {name: scripted_cell, params: {readings: [2.0]}}
plugins:
  slip_detector: negative
blackboard: {grasp_settled: true}
root:
  slip_guard: {settle_ticks: 0, stuck_samples: 0}
"""
    spec = load_tree_text(text, broken_registry, file="guard.yaml")
    runner = Runner(spec, broken_registry)
    result = runner.run(20)
    assert result.outcome == "FAILURE"
    from py_trees.blackboard import Blackboard

    reason = Blackboard.get("/detector_fault")
    assert "returned -6.6, not a probability in [0, 1]" in reason
    assert Blackboard.get("/slip_declared") is False and Blackboard.get("/sensor_fault") == ""
    assert runner.tree.nodes["slip_guard"].feedback_message == reason


def test_a_valid_detector_is_left_alone(broken_registry):
    outcome, events = guarded_task(broken_registry, "quiet")
    assert outcome == "SUCCESS" and events == []


def test_an_ensemble_member_out_of_range_is_a_fault_not_averaged_away(broken_registry):
    """-6.6 beside 0.9 averages to 0.05 (a quiet reading) unless the member is checked."""
    detector = ("{name: ensemble, params: {members: [quiet, negative], combine: max}}")
    outcome, events = guarded_task(broken_registry, detector)
    assert outcome == "FAILURE"
    (fault,) = events
    assert "ensemble member 1 (Returns-6.6) returned -6.6, not a probability" \
        in fault["message"]
    ensemble = EnsembleDetector([constant(0.9)(), constant(-6.6)()])
    with pytest.raises(ValueError, match="ensemble member 1"):
        ensemble.predict_proba(np.zeros((2, 3)))
    assert ensemble.window_size == 3


def test_an_ensemble_that_stays_nan_is_a_fault(broken_registry):
    outcome, events = guarded_task(broken_registry,
                                   "{name: ensemble, params: {members: [quiet, forever_nan]}}")
    assert outcome == "FAILURE"
    (fault,) = events
    assert fault["kind"] == "detector_fault" and "returned NaN after 3 samples" \
        in fault["message"]


def test_weights_that_would_blind_the_guard_stop_the_run_before_it_starts(broken_registry,
                                                                          tmp_path):
    """A NaN heuristic threshold used to load, and the task then succeeded unguarded."""
    path = json_file(tmp_path, "heuristic", stable_gradient_n_s=-6.6)
    text = f"""
version: 1
scene: {{name: scripted_cell, params: {{readings: [2.0]}}}}
plugins:
  slip_detector: {{name: heuristic, params: {{weights: "{path}"}}}}
blackboard: {{grasp_settled: true}}
root:
  slip_guard: {{settle_ticks: 0, stuck_samples: 0}}
"""
    spec = load_tree_text(text, broken_registry, file="guard.yaml")
    with pytest.raises(PluginError) as caught:
        Runner(spec, broken_registry).run(20)
    assert "stable_gradient_n_s must be in (0" in str(caught.value)
    assert "\n" not in str(caught.value)


# -- validate opens the weights ----------------------------------------------------------


def test_check_reports_a_detectors_weights_problem_in_one_line():
    assert LstmDetector.check({"weights": "shipped", "threshold": 0.5}) == []
    (problem,) = LstmDetector.check({"weights": "/dev/zero", "threshold": 0.5})
    assert problem == "/dev/zero: cannot read weights: not a regular file (a device)"
    (problem,) = SvmDetector.check({"weights": "shipped:nope", "threshold": 0.5})
    assert "no shipped weights for the svm detector" in problem


def test_validate_loads_every_chosen_detectors_weights(tmp_path):
    fifo = tmp_path / "weights.fifo"
    os.mkfifo(fifo)
    weights = {"zero": ("lstm", "/dev/zero"), "passwd": ("lstm", "/etc/passwd"),
               "missing": ("random_forest", str(tmp_path / "missing.npz")),
               "fifo": ("svm", str(fifo)), "directory": ("heuristic", str(tmp_path))}
    trees = []
    for label, (name, path) in weights.items():
        tree = tmp_path / f"{label}.yaml"
        tree.write_text(f"version: 1\nplugins:\n  slip_detector: {{name: {name}, params: "
                        f"{{weights: '{path}'}}}}\nroot: {{success: {{}}}}\n")
        trees.append(str(tree))
    member = tmp_path / "member.yaml"
    member.write_text("version: 1\nplugins:\n  slip_detector:\n    name: ensemble\n"
                      "    params:\n      members:\n        - lstm\n"
                      "        - {name: cnn, params: {weights: /dev/zero}}\n"
                      "root: {success: {}}\n")
    good = tmp_path / "good.yaml"
    good.write_text("version: 1\nplugins:\n  slip_detector: {name: cnn, params: {weights: "
                    "'shipped:task'}}\nroot: {success: {}}\n")
    result = cli("validate", *trees, str(member), str(good))
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert len(lines) == len(trees) + 1, result.stderr
    for tree, line in zip(trees, lines, strict=False):
        assert line.startswith(f"{tree}:3:25: slip_detector '"), line
    assert "/dev/zero: cannot read weights: not a regular file (a device)" in lines[0]
    assert "/etc/passwd: not a safe bt-assembly weights file" in lines[1]
    assert "no such file" in lines[2] and "(a FIFO)" in lines[3] and "(a directory)" in lines[4]
    assert lines[5].startswith(f"{member}:4:11: slip_detector member 1 'cnn': /dev/zero:")
    assert f"{good}: ok" in result.stdout
