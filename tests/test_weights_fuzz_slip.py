"""Property-based fuzz of the slip-detector weights loaders (issue 16: the slip half of the
weights fuzz): whatever the file, loading ends in a one-line :class:`BtAssemblyError` or in a
valid detector whose streaming ``update`` and batch ``predict_proba`` give finite
probabilities in [0, 1] (NaN only while its first window fills).

Every detector kind with a weights file (``heuristic``, ``svm``, ``random_forest``, ``lstm``,
``rnn``, ``cnn``) gets: random bytes (bare, or behind the magic of a zip, JSON or a pickle);
truncations and flipped bytes of its shipped file; mutated valid files (a JSON value replaced
by NaN, infinities, huge or negative numbers, other types; a tensor replaced by NaN, inf, huge
values, another shape or dtype, or a non-tensor; a header value changed; a forest array's
element, dtype or length changed); and non-regular paths (``/dev/zero``, a FIFO, a directory,
a missing file, a symlink to a device). Each input is loaded both ways a detector is (its
``load`` and its plugin's ``weights`` parameter).

Bounds: hypothesis's deadline bounds the time of one input, and each property asserts that
the process's peak resident memory grew by less than :data:`MAX_PEAK_GROWTH` over its run.
The default run tries a few hundred inputs; ``test_ten_thousand_slip_weights_inputs``
(``make fuzz``) ten thousand. Every run is derandomized.
"""

from __future__ import annotations

import io
import json
import math
import os
import resource
import tempfile
from collections import Counter
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from bt_assembly.errors import BtAssemblyError
from bt_assembly.slip.classical import RandomForestDetector, SvmDetector
from bt_assembly.slip.detector import MAX_FORCE_N, shipped_weights_dir
from bt_assembly.slip.heuristic import GradientHeuristic
from bt_assembly.slip.neural import CnnDetector, LstmDetector, RnnDetector

torch = pytest.importorskip("torch")

SHIPPED = shipped_weights_dir()
#: Every detector kind with a weights file: its class, its shipped file and its file kind.
KINDS = {
    "heuristic": (GradientHeuristic, SHIPPED / "heuristic.json", "json"),
    "svm": (SvmDetector, SHIPPED / "svm.json", "json"),
    "random_forest": (RandomForestDetector, SHIPPED / "random_forest.npz", "npz"),
    "lstm": (LstmDetector, SHIPPED / "lstm.pt", "torch"),
    "rnn": (RnnDetector, SHIPPED / "rnn.pt", "torch"),
    "cnn": (CnnDetector, SHIPPED / "cnn.pt", "torch"),
}
NAMES = sorted(KINDS)
SHIPPED_BYTES = {name: path.read_bytes() for name, (_, path, _) in KINDS.items()}

#: Sixty inputs per detector kind by default (360 in all); the slow test runs
#: ten thousand. The deadline bounds one input's time on a loaded 2-core machine.
FAST = settings(max_examples=60, deadline=timedelta(seconds=10), derandomize=True,
                database=None, suppress_health_check=[
                    HealthCheck.too_slow, HealthCheck.data_too_large,
                    HealthCheck.function_scoped_fixture])
#: Inputs per kind in the long run: six kinds, ten thousand inputs or more.
LONG_EXAMPLES = 1700
#: The most the process's peak resident memory may grow over one property's run.
MAX_PEAK_GROWTH = 1024 * 1024 * 1024

#: Forces a loaded detector must take: a grasp's noise and a slip's fall, a window at the
#: guard's largest reading, and one that swings between its extremes.
FORCES = 2.0 + 0.05 * np.sin(np.arange(60)) - np.where(np.arange(60) > 40, 1.5, 0.0)
EXTREMES = (MAX_FORCE_N, -MAX_FORCE_N)


# -- the files ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sandbox():
    """A folder for the inputs, with the non-regular paths an input may name."""
    with tempfile.TemporaryDirectory(prefix="slip-fuzz-") as folder:
        root = Path(folder)
        os.mkfifo(root / "fifo")
        (root / "folder").mkdir()
        (root / "device").symlink_to("/dev/zero")
        yield root


SPECIAL_PATHS = ("/dev/zero", "fifo", "folder", "missing", "device")


def _small_forest() -> dict[str, np.ndarray]:
    """The arrays of a small fitted forest (3 trees of depth 3), whose mutations reach
    prediction more often than those of the shipped 86,000 nodes."""
    rng = np.random.default_rng(0)
    windows = 2.0 + 0.1 * rng.standard_normal((200, 20))
    labels = (windows[:, -1] < 2.0).astype(int)
    forest = RandomForestDetector(n_estimators=3, max_depth=3)
    forest.fit(windows, labels)
    path = Path(tempfile.mkdtemp(prefix="slip-fuzz-forest-")) / "forest.npz"
    forest.save(path)
    with np.load(path, allow_pickle=False) as npz:
        arrays = {key: npz[key] for key in npz.files}
    path.unlink()
    path.parent.rmdir()
    return arrays


SMALL_FOREST = _small_forest()
NEURAL_PAYLOADS = {name: torch.load(KINDS[name][1], weights_only=True)
                   for name in ("lstm", "rnn", "cnn")}
JSON_PAYLOADS = {name: json.loads(SHIPPED_BYTES[name]) for name in ("heuristic", "svm")}

#: Values a mutation puts in place of a JSON or header value.
ODD_VALUES = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 0, 0.0, -0.0, -1, -6.6, 1.5, 1e300,
                     -1e300, 5e-324, 10 ** 8, 10 ** 400, -(10 ** 400), 2 ** 63, True, False,
                     None, "", "20", "force", [], {}, [1.0] * 3, {"a": 1}]),
    st.integers(), st.floats(), st.text(max_size=8),
    st.lists(st.floats(), max_size=25))


def _json_mutation(data: st.DataObject, name: str) -> bytes:
    payload = json.loads(json.dumps(JSON_PAYLOADS[name]))
    key = data.draw(st.sampled_from(sorted(payload)), label="key")
    value = payload[key]
    if isinstance(value, list) and value and data.draw(st.booleans(), label="element"):
        value[data.draw(st.integers(0, len(value) - 1), label="index")] = \
            data.draw(ODD_VALUES, label="element value")
    elif isinstance(value, dict) and data.draw(st.booleans(), label="member"):
        value[data.draw(st.sampled_from(sorted(value)), label="member key")] = \
            data.draw(ODD_VALUES, label="member value")
    elif data.draw(st.integers(0, 9), label="remove") == 0:
        del payload[key]
    else:
        payload[key] = data.draw(ODD_VALUES, label="value")
    return json.dumps(payload, allow_nan=True).encode()


def _tensor_mutation(data: st.DataObject, tensor: torch.Tensor) -> object:
    how = data.draw(st.sampled_from(["value", "fill", "scale", "shape", "dtype", "other"]),
                    label="tensor change")
    tensor = tensor.clone()
    if how == "value":
        index = data.draw(st.integers(0, tensor.numel() - 1), label="element")
        tensor.view(-1)[index] = data.draw(st.one_of(
            st.sampled_from([math.nan, math.inf, -math.inf, 1e30, -1e30, 1e4, 1e5]),
            st.floats(allow_nan=True, allow_infinity=True, width=32)), label="tensor value")
        return tensor
    if how == "fill":
        return torch.full_like(tensor, data.draw(st.floats(width=32), label="fill"))
    if how == "scale":
        return tensor * data.draw(st.sampled_from([0.0, -1.0, 1e3, 1e6, 1e40]), label="by")
    if how == "shape":
        return data.draw(st.sampled_from([tensor[:-1], tensor.reshape(-1), tensor.unsqueeze(0),
                                          tensor.t() if tensor.dim() == 2 else tensor[:0]]),
                         label="reshaped")
    if how == "dtype":
        return tensor.to(data.draw(st.sampled_from(
            [torch.float16, torch.bfloat16, torch.float64, torch.int64, torch.bool,
             torch.complex64, torch.uint8]), label="dtype"))
    return data.draw(st.sampled_from([None, 1.0, [1.0, 2.0], "tensor", {"t": 1}]),
                     label="non-tensor")


def _torch_mutation(data: st.DataObject, name: str) -> bytes:
    payload = dict(NEURAL_PAYLOADS[name])
    payload["state_dict"] = dict(payload["state_dict"])
    if data.draw(st.booleans(), label="tensor or header"):
        state = payload["state_dict"]
        key = data.draw(st.sampled_from(sorted(state)), label="tensor")
        if data.draw(st.integers(0, 9), label="drop") == 0:
            del state[key]
        else:
            state[key] = _tensor_mutation(data, state[key])
    else:
        key = data.draw(st.sampled_from(sorted(payload)), label="header key")
        if key == "state_dict" or data.draw(st.integers(0, 9), label="drop") == 0:
            payload[key] = data.draw(st.sampled_from([None, [], {}, "x"]), label="replaced")
        else:
            payload[key] = data.draw(st.one_of(ODD_VALUES, st.sampled_from(
                ["lstm", "rnn", "cnn", "gradient", "normalized_force", "window", "dataset"])),
                label="header value")
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    return buffer.getvalue()


def _npz_mutation(data: st.DataObject) -> bytes:
    arrays = {key: value.copy() for key, value in SMALL_FOREST.items()}
    key = data.draw(st.sampled_from(sorted(arrays)), label="array")
    array = arrays[key]
    if key == "header":
        header = json.loads(str(array))
        field = data.draw(st.sampled_from(sorted(header)), label="header field")
        header[field] = data.draw(ODD_VALUES, label="header value")
        arrays[key] = np.array(json.dumps(header, allow_nan=True))
    else:
        how = data.draw(st.sampled_from(["value", "dtype", "length", "drop"]), label="change")
        if how == "value":
            index = data.draw(st.integers(0, array.size - 1), label="element")
            value = data.draw(st.one_of(
                st.integers(-3, 3 * len(array)), st.sampled_from([-(2 ** 62), 2 ** 62]),
                st.floats(allow_nan=True, allow_infinity=True)), label="element value")
            flat = array.reshape(-1)
            if array.dtype.kind == "f":
                flat[index] = float(value)
            else:
                flat[index] = int(max(-(2 ** 62), min(2 ** 62, value))) \
                    if math.isfinite(value) else 0
        elif how == "dtype":
            arrays[key] = array.astype(data.draw(st.sampled_from(
                [np.float32, np.int32, np.uint64, np.bool_, np.complex64, np.int8]),
                label="dtype"))
        elif how == "length":
            arrays[key] = data.draw(st.sampled_from([array[:-1], array[:0], np.concatenate(
                [array, array[:1]])]), label="resized")
        else:
            del arrays[key]
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


@st.composite
def inputs(draw, name: str) -> tuple[str, bytes | str]:
    """One input for detector ``name``: ``("bytes", data)`` to write to a file, or
    ``("path", special)`` naming one of :data:`SPECIAL_PATHS`."""
    shipped = SHIPPED_BYTES[name]
    kind = draw(st.sampled_from(["random", "truncated", "flipped", "mutated", "mutated",
                                 "mutated", "special"]), label="input kind")
    event(f"{name}: {kind}")
    if kind == "special":
        return "path", draw(st.sampled_from(SPECIAL_PATHS), label="special path")
    if kind == "random":
        prefix = draw(st.sampled_from([b"", b"PK\x03\x04", b"{", b'{"format": ', b"\x80\x02",
                                       b"\x93NUMPY"]), label="prefix")
        return "bytes", prefix + draw(st.binary(max_size=512), label="random bytes")
    if kind == "truncated":
        return "bytes", shipped[:draw(st.integers(0, len(shipped) - 1), label="cut")]
    if kind == "flipped":
        data = bytearray(shipped)
        for _ in range(draw(st.integers(1, 8), label="flips")):
            index = draw(st.integers(0, len(data) - 1), label="flipped byte")
            data[index] ^= draw(st.integers(1, 255), label="mask")
        return "bytes", bytes(data)
    data = draw(st.data(), label="mutation")
    file_kind = KINDS[name][2]
    if file_kind == "json":
        return "bytes", _json_mutation(data, name)
    if file_kind == "torch":
        return "bytes", _torch_mutation(data, name)
    return "bytes", _npz_mutation(data)


# -- the property ------------------------------------------------------------------------


def judge(name: str, case: tuple[str, bytes | str], folder: Path, use_load: bool) -> str:
    """Load the input; assert it ends in a one-line error or a detector whose outputs are
    probabilities. Returns ``"refused"`` or ``"loaded"``."""
    cls = KINDS[name][0]
    what, value = case
    if what == "path":
        path = Path(value) if value.startswith("/") else folder / value
    else:
        path = folder / f"input{KINDS[name][1].suffix}"
        path.write_bytes(value)
    try:
        detector = cls.load(path) if use_load else cls(weights=str(path))
    except BtAssemblyError as error:
        message = str(error)
        assert message and "\n" not in message, repr(message)
        return "refused"
    size = detector.window_size
    assert isinstance(size, int) and 2 <= size <= 1000
    samples = np.resize(FORCES, size + 5)
    for count, force in enumerate(samples, start=1):
        p = detector.update(float(force))
        if count < size:
            assert math.isnan(p), (count, p)
        else:
            assert 0.0 <= p <= 1.0, (count, p)
    windows = np.stack([np.resize(FORCES, size), np.full(size, EXTREMES[0]),
                        np.resize(np.array(EXTREMES), size)])
    p = np.asarray(detector.predict_proba(windows))
    assert p.shape == (3,) and np.isfinite(p).all() and ((p >= 0) & (p <= 1)).all(), p
    return "loaded"


def _peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kB on Linux


def run_property(name: str, folder: Path, max_examples: int) -> Counter[str]:
    """Run the property for detector ``name`` on ``max_examples`` inputs, check the memory
    bound, and return how many inputs were refused and how many loaded."""
    outcomes: Counter[str] = Counter()
    before = _peak_rss_bytes()

    @settings(FAST, max_examples=max_examples)
    @given(case=inputs(name), use_load=st.booleans())
    def prop(case, use_load):
        outcomes[judge(name, case, folder, use_load)] += 1

    prop()
    growth = _peak_rss_bytes() - before
    assert growth < MAX_PEAK_GROWTH, f"{name}: peak memory grew by {growth} bytes"
    print(f"{name}: {dict(outcomes)}")
    return outcomes


@pytest.mark.parametrize("name", NAMES)
def test_weights_inputs_end_in_an_error_or_a_valid_detector(name, sandbox):
    outcomes = run_property(name, sandbox, FAST.max_examples)
    # both ends are reached: the mutations are not all refused, nor all harmless
    assert outcomes["refused"] and outcomes["loaded"], outcomes


def test_the_shipped_files_pass_the_property(sandbox):
    for name in NAMES:
        for use_load in (True, False):
            assert judge(name, ("bytes", SHIPPED_BYTES[name]), sandbox, use_load) == "loaded"


def test_the_special_paths_are_refused(sandbox):
    for name in NAMES:
        for special in SPECIAL_PATHS:
            assert judge(name, ("path", special), sandbox, True) == "refused"


@pytest.mark.slow
def test_ten_thousand_slip_weights_inputs(sandbox):
    total = sum(run_property(name, sandbox, LONG_EXAMPLES).total() for name in NAMES)
    print(f"slip weights fuzz: {total} inputs")
    assert total >= 10_000
