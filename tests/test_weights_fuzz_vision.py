"""Property-based fuzz of the vision weights loader (issue 16: the vision half of the weights
fuzz): whatever the files, loading ends in a one-line :class:`BtAssemblyError` or in a valid
detector, whose boxes on an image are finite, with scores in [0, 1] and known classes.

Inputs: random bytes, truncations and flipped bytes of the shipped ``.pt`` and ``.json``;
mutated metadata (values of other types, huge numbers, ``NaN`` and ``Infinity`` in the raw
JSON text, unicode, deep nesting, a model yaml with its values, keys, module names or numbers
changed, code among them); tensors replaced by NaN, inf, huge values, other shapes, dtypes,
layouts and strides, or by non-tensors; non-regular paths (``/dev/zero``, a FIFO, a directory,
a socket, symlink loops, ``/proc`` files). No input may run code: a marker file that the
injected code would create must never appear.

Cost: building the network takes about 0.1 s and a detector about 0.15-0.4 s (one thread), so
the full loader runs on every input whose files could load, but a detector is built once per
distinct outcome-determining input: for mutated metadata (with the shipped tensors), the
metadata reader decides every refusal, and an accepted metadata file's detector depends only on
the class count, the image size and the model-yaml numbers; tensor mutations are judged on the
parsed tensors with the loader's own checks (:func:`check_tensor`, :func:`check_fit`), and those
accepted are saved and loaded whole. Memory: every reader is bounded (``bt_assembly.files``),
and each property asserts the process's peak resident size grew by less than
:data:`MAX_PEAK_GROWTH` over the whole run.

The default run tries a few hundred inputs; ``test_ten_thousand_vision_weights_inputs``
(``make fuzz``) ten thousand. Every run is derandomized.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import re
import resource
import socket
import warnings
from datetime import timedelta
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from bt_assembly.errors import BtAssemblyError
from bt_assembly.vision.weights_file import (
    DEFAULT_WEIGHTS,
    build_network,
    check_fit,
    check_model_yaml,
    check_tensor,
    metadata_path,
    read_metadata,
)
from bt_assembly.vision.yolo import YoloObbDetector

#: A hundred or two examples per property by default; the slow test runs ten thousand. The deadline
#: bounds the time of one input (a detector build on a loaded 2-core machine included).
FAST = settings(max_examples=60, deadline=timedelta(seconds=10), derandomize=True,
                database=None, suppress_health_check=[
                    HealthCheck.too_slow, HealthCheck.data_too_large,
                    HealthCheck.function_scoped_fixture])  # memory_bound: once per property
#: The most the process's peak resident memory may grow over one property's run.
MAX_PEAK_GROWTH = 1024 * 1024 * 1024

SHIPPED_PT = DEFAULT_WEIGHTS.read_bytes()
SHIPPED_JSON = metadata_path(DEFAULT_WEIGHTS).read_text()
SHIPPED_META = json.loads(SHIPPED_JSON)
SHIPPED_CFG = yaml.safe_load(SHIPPED_META["model_yaml"])
IMAGE = np.random.default_rng(7).integers(0, 256, (96, 128, 3), dtype=np.uint8)


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


SHIPPED_PT_DIGEST = _digest(SHIPPED_PT)


@cache
def shipped_state() -> dict:
    """The shipped tensors as stored (float16 and int64), straight from ``torch.load``."""
    import torch

    return torch.load(io.BytesIO(SHIPPED_PT), weights_only=True)


@cache
def expected_state() -> dict:
    """The state dict of the shipped architecture's network, for :func:`check_fit`."""
    return build_network(SHIPPED_META["model_yaml"], SHIPPED_META["names"]).state_dict()


# -- the sandbox and the judges --------------------------------------------------------------


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory):
    """A folder for the weights files, the marker that injected code would create, and the
    peak-memory baseline; torch on one thread (two cores are shared by the suite)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    shipped_state(), expected_state(), YoloObbDetector()  # warm: not counted as growth
    folder = tmp_path_factory.mktemp("vision_fuzz")
    yield folder
    torch.set_num_threads(threads)


def no_code_ran(sandbox: Path) -> None:
    assert not (sandbox / "marker").exists(), "an input ran code"


@pytest.fixture
def memory_bound():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    yield
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - before
    assert grown < MAX_PEAK_GROWTH, f"peak memory grew by {grown / 2**20:.0f} MiB"


def clear(path: Path) -> None:
    """Remove whatever a previous input left at ``path`` (file, link, FIFO, socket, folder)."""
    if path.is_dir() and not path.is_symlink():
        path.rmdir()
    elif os.path.lexists(path):
        path.unlink()


def write_pair(sandbox: Path, pt: bytes | None, meta_text: str | bytes | None) -> Path:
    """``w.pt`` and ``w.json`` in the sandbox (the shipped ones where None)."""
    path = sandbox / "w.pt"
    for target in (path, metadata_path(path)):
        clear(target)
    path.write_bytes(SHIPPED_PT if pt is None else pt)
    meta = SHIPPED_JSON if meta_text is None else meta_text
    metadata_path(path).write_bytes(meta.encode("utf-8", "surrogatepass")
                                    if isinstance(meta, str) else meta)
    return path


def refusal(error: BaseException) -> str:
    """The message of an expected refusal: a BtAssemblyError, on one line (its kind recorded
    for ``--hypothesis-show-statistics``)."""
    message = str(error)
    assert message and "\n" not in message and "\r" not in message, repr(message)
    reason = re.sub(r"'[^']*'", "'...'", message.rsplit("': ", 1)[-1].removeprefix(
        "fuzz weights: "))
    event("refused: " + " ".join(reason.split()[:6]))
    return message


def assert_valid_detector(detector: YoloObbDetector) -> None:
    """A detector's boxes on an image are finite, scores in [0, 1], classes among its names
    (or the frame is refused in one line: a network whose output is not finite)."""
    try:
        boxes = detector.boxes(IMAGE)
    except BtAssemblyError as error:
        refusal(error)
        return
    assert boxes.ndim == 2 and boxes.shape[1] == 7 and np.isfinite(boxes).all()
    assert ((boxes[:, 5] >= 0) & (boxes[:, 5] <= 1)).all()
    assert set(boxes[:, 6].astype(int)) <= set(range(len(detector.names)))


_DETECTORS: dict[tuple, str | None] = {}


def judge_detector(path: Path, key: tuple) -> str | None:
    """Build the detector from ``path`` once per ``key`` (what decides its outcome); the
    refusal message (without the path) or None for a valid detector."""
    if key not in _DETECTORS:
        try:
            detector = YoloObbDetector(weights=str(path))
        except BtAssemblyError as error:
            _DETECTORS[key] = refusal(error).replace(str(path), "PATH")
        else:
            assert_valid_detector(detector)
            _DETECTORS[key] = None
    event("accepted" if _DETECTORS[key] is None else "refused by the detector")
    return _DETECTORS[key]


def judge_files(path: Path, pt_digest: str | None) -> str | None:
    """The whole loader on a weights file: its refusal, or None for a valid detector (built
    once per distinct tensors file and metadata numbers)."""
    from bt_assembly.vision.weights_file import load_weights

    try:
        _, meta = load_weights(path)
    except BtAssemblyError as error:
        return refusal(error)
    return judge_detector(path, (pt_digest, *metadata_numbers(meta)))


def metadata_numbers(meta: dict) -> tuple:
    """What of an accepted metadata file reaches the detector besides the class names: the
    class count, the image size and the model yaml's numbers."""
    settings_ = check_model_yaml(meta["model_yaml"], len(meta["names"]))
    return len(meta["names"]), meta["imgsz"], tuple(sorted(settings_.items()))


def judge_metadata(sandbox: Path, recipe: tuple) -> str | None:
    """A metadata file (made from a recipe of :func:`metadata_file_recipes`) beside the shipped
    tensors: the metadata reader's refusal, or the detector's outcome (cached by the numbers it
    depends on)."""
    path = write_pair(sandbox, None, metadata_text(recipe))
    try:
        meta = read_metadata(path)
    except BtAssemblyError as error:
        return refusal(error)
    return judge_detector(path, (SHIPPED_PT_DIGEST, *metadata_numbers(meta)))


# -- tensors files: random bytes, truncations, flipped bytes ----------------------------------


def tensors_file_recipes():
    """How to make a tensors file: random bytes (maybe behind the zip magic), the shipped file
    truncated, or with bytes flipped. Recipes, not the bytes: hypothesis keeps what it draws
    (about a megabyte an input for a 2 MB file), so the bytes are made in the test."""
    position = st.integers(0, len(SHIPPED_PT) - 1)
    return st.one_of(
        st.tuples(st.just("random"), st.binary(max_size=4096)),
        st.tuples(st.just("zip_like"), st.binary(max_size=4096)),
        st.tuples(st.just("truncated"), position),
        st.tuples(st.just("flipped"), st.lists(st.tuples(position, st.integers(1, 255)),
                                               min_size=1, max_size=3)))


def tensors_file(recipe) -> bytes:
    kind, detail = recipe
    if kind == "random":
        return detail
    if kind == "zip_like":
        return b"PK\x03\x04" + detail
    if kind == "truncated":
        return SHIPPED_PT[:detail]
    data = bytearray(SHIPPED_PT)
    for where, mask in detail:
        data[where] ^= mask
    return bytes(data)


def check_tensors_file(sandbox: Path, recipe) -> None:
    data = tensors_file(recipe)
    path = write_pair(sandbox, data, None)
    judge_files(path, _digest(data))


# -- metadata files: raw bytes and text, truncations, mutated values ---------------------------

json_scalars = (st.none() | st.booleans() | st.integers(-(10**40), 10**40)
                | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=40))
json_values = st.recursive(json_scalars, lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(st.text(max_size=8), inner, max_size=4),
                           max_leaves=16)
#: Strings that ultralytics' parse_model would evaluate or look up, and code.
def code_strings(sandbox: Path):
    marker = sandbox / "marker"
    return st.sampled_from([
        f"__import__('os').system('touch {marker}') or __import__('torch').nn.SiLU()",
        f"exec(\"open('{marker}', 'w')\")", "nn.SiLU()", "torch.nn.ReLU()", "torch_safe_load",
        "nn.Module", "torchvision.ops.nms", "eval", "globals", "Conv", "C2f", "OBB", "Concat",
        "nn.Upsample", "nc", "anchors", "d", "ch", "None", "True", "'nearest'",
    ])


def model_yaml_keys():
    return st.sampled_from(["activation", "scales", "scale", "end2end", "reg_max", "kpt_shape",
                            "channels", "inplace", "nc", "depth_multiple", "width_multiple",
                            "max_channels", "backbone", "head"]) | st.text(max_size=8)


@st.composite
def mutated_model_yaml(draw, sandbox: Path):
    """The shipped model yaml, one part changed, dumped back (or replaced by random text)."""
    cfg = yaml.safe_load(SHIPPED_META["model_yaml"])
    values = json_values | code_strings(sandbox)
    kind = draw(st.sampled_from(["leaf", "leaf", "leaf", "key", "drop", "number", "text"]))
    if kind == "text":
        return draw(st.text(max_size=300))
    if kind == "key":
        cfg[draw(model_yaml_keys())] = draw(values)
    elif kind == "drop":
        cfg.pop(draw(st.sampled_from(sorted(cfg))))
    elif kind == "number":
        cfg[draw(st.sampled_from(["depth_multiple", "width_multiple", "max_channels", "nc"]))] = \
            draw(st.floats(-1, 2) | st.integers(-(10**12), 10**12) | st.sampled_from(
                [0.33, 0.125, 0.25, 1024, 4, 0.0, float("nan"), float("inf")]))
    else:  # a leaf (or a subtree) of backbone/head replaced
        node = cfg[draw(st.sampled_from(["backbone", "head"]))]
        while True:
            index = draw(st.integers(0, len(node) - 1))
            if not isinstance(node[index], list) or not node[index] or draw(st.booleans()):
                node[index] = draw(values)
                break
            node = node[index]
    return yaml.safe_dump(cfg, allow_unicode=draw(st.booleans()))


@st.composite
def mutated_metadata(draw, sandbox: Path):
    """A recipe for the shipped metadata with one value changed, a key added or dropped, or its
    raw text edited (NaN, Infinity, huge numbers, deep nesting, duplicate keys, character
    edits); :func:`metadata_text` makes the text (recipes: see :func:`tensors_file_recipes`)."""
    kind = draw(st.sampled_from(["value", "key", "drop", "names", "imgsz", "model_yaml",
                                 "model_yaml", "model_yaml", "record", "token", "nesting",
                                 "edit"]))
    ascii_only = draw(st.booleans())
    if kind == "value":
        return "set", ascii_only, draw(st.sampled_from(sorted(SHIPPED_META))), draw(json_values)
    if kind == "key":
        return "set", ascii_only, draw(st.text(max_size=12)), draw(json_values)
    if kind == "drop":
        return "drop", ascii_only, draw(st.sampled_from(sorted(SHIPPED_META)))
    if kind == "names":
        return "set", ascii_only, "names", draw(st.lists(st.text(max_size=40), max_size=20)
                                                | json_values)
    if kind == "imgsz":
        return "set", ascii_only, "imgsz", draw(st.integers(-(10**30), 10**30) | st.sampled_from(
            [32, 64, 96, 320, 1280, 1312, 31, 0, -32]) | json_values)
    if kind == "model_yaml":
        return "set", ascii_only, "model_yaml", draw(mutated_model_yaml(sandbox))
    if kind == "record":
        name = draw(st.sampled_from(["training", "evaluation"]))
        key = draw(st.sampled_from(sorted(SHIPPED_META[name])) | st.text(max_size=8))
        return "record", ascii_only, name, key, draw(json_values)
    key = draw(st.sampled_from(["imgsz", "names", "training", "model_yaml"]))
    if kind == "token":
        return "raw", ascii_only, key, draw(st.sampled_from([
            "NaN", "Infinity", "-Infinity", "1e400", "-1e400", "1" + "0" * 5000, "320.0",
            "0x140", "null", "true", '"320"', "[]", "{}", '"\\ud800"']))
    if kind == "nesting":
        depth = draw(st.integers(1, 60_000))
        return "nesting", ascii_only, key, depth
    edits = draw(st.lists(st.tuples(st.floats(0, 1), st.integers(0, 8), st.text(max_size=4)),
                          min_size=1, max_size=4))
    return "edit", ascii_only, edits


def metadata_text(recipe) -> str | bytes:
    """The metadata file a recipe of :func:`metadata_file_recipes` stands for."""
    kind, *detail = recipe
    if kind in ("bytes", "text"):
        return detail[0]
    if kind == "truncated":
        return SHIPPED_JSON.encode()[:detail[0]]
    ascii_only, *detail = detail
    meta = json.loads(SHIPPED_JSON)
    if kind == "set":
        meta[detail[0]] = detail[1]
    elif kind == "drop":
        meta.pop(detail[0])
    elif kind == "record":
        meta[detail[0]][detail[1]] = detail[2]
    elif kind in ("raw", "nesting"):
        value = detail[1] if kind == "raw" else "[" * detail[1] + "]" * detail[1]
        return json.dumps({**meta, detail[0]: "@@"}).replace('"@@"', value, 1)
    else:  # character edits of the indented text, at fractions of its length
        text = json.dumps(meta, indent=1, ensure_ascii=ascii_only)
        for fraction, cut, insert in detail[0]:
            at = int(fraction * len(text))
            text = text[:at] + insert + text[at + cut:]
        return text
    return json.dumps(meta, ensure_ascii=ascii_only)


def metadata_file_recipes(sandbox: Path):
    return st.one_of(
        st.tuples(st.just("bytes"), st.binary(max_size=2048)),
        st.tuples(st.just("text"), st.text(max_size=400)),
        st.tuples(st.just("truncated"), st.integers(0, len(SHIPPED_JSON.encode()) - 1)),
        mutated_metadata(sandbox))


# -- tensors: replaced, reshaped, recast, restrided -------------------------------------------

#: Replacement kinds; the ones a loader may accept ("scaled", "float_dtype", "offset_view")
#: are a few of many, so full detector builds stay rare.
TENSOR_KINDS = ["nan", "inf", "huge", "shape", "int_dtype", "odd_dtype", "expanded",
                "transposed", "sparse", "quantized", "meta", "not_tensor", "drop", "extra",
                "nan", "inf", "huge", "shape", "int_dtype", "odd_dtype", "expanded", "not_tensor",
                "scaled", "float_dtype", "offset_view"]


@st.composite
def tensor_replacement(draw, key: str, value):
    import torch

    kind = draw(st.sampled_from(TENSOR_KINDS))
    floating = value.is_floating_point() and value.numel() > 0
    if kind in ("nan", "inf", "huge") and floating:
        changed = value.clone().float().reshape(-1)
        where = draw(st.integers(0, changed.numel() - 1))
        changed[where] = {"nan": float("nan"), "inf": draw(st.sampled_from([1, -1])) * float(
            "inf"), "huge": draw(st.floats(65505, 3e38) | st.floats(-3e38, -65505))}[kind]
        return changed.reshape(value.shape).to(draw(st.sampled_from(
            [torch.float32, torch.float64])))
    if kind == "shape":
        shape = draw(st.lists(st.integers(0, 6), max_size=4))
        return torch.zeros(shape, dtype=value.dtype)
    if kind == "int_dtype":
        return value.to(draw(st.sampled_from([torch.int64, torch.int32, torch.int8,
                                              torch.uint8])))
    if kind == "odd_dtype":
        return value.to(draw(st.sampled_from([torch.bool, torch.complex64, torch.int16])))
    if kind == "expanded":  # a stride-0 view of one element claiming terabytes
        return torch.zeros(1, dtype=torch.float16).expand(10**6, 10**6)
    if kind == "transposed" and value.dim() >= 2 and value.shape[0] > 1 and value.shape[1] > 1:
        return value.transpose(0, 1)
    if kind == "sparse" and value.dim() >= 1:
        return value.float().to_sparse()
    if kind == "quantized":
        with warnings.catch_warnings():  # torch deprecates quantized tensors
            warnings.simplefilter("ignore")
            return torch.quantize_per_tensor(torch.zeros(4), 0.1, 0, torch.qint8)
    if kind == "meta":
        return torch.empty(value.shape, device="meta")
    if kind == "not_tensor":
        return draw(json_values | st.just(np.zeros(3)))
    if kind == "drop":
        return None
    if kind == "scaled" and floating:
        return (value.float() * draw(st.floats(-2, 2))).to(value.dtype)
    if kind == "float_dtype" and floating:
        return value.to(draw(st.sampled_from([torch.float32, torch.float64, torch.bfloat16])))
    if kind == "offset_view":
        storage = torch.zeros(value.numel() + 8, dtype=value.dtype)
        return storage[8:].view(value.shape).copy_(value)
    return value  # the kind does not apply to this tensor: unchanged


@st.composite
def mutated_state(draw):
    """The shipped tensors with one to three replaced (or dropped), maybe an extra one; and
    the names of those changed."""
    import torch

    state = dict(shipped_state())
    keys = list(dict.fromkeys(draw(st.lists(st.sampled_from(sorted(state)), min_size=1,
                                            max_size=3))))
    for key in keys:
        replacement = draw(tensor_replacement(key, state[key]))
        if replacement is None:
            del state[key]
        else:
            state[key] = replacement
    if draw(st.integers(0, 9)) == 0:
        name = draw(st.text(max_size=20))
        state[name] = torch.zeros(draw(st.lists(st.integers(0, 4), max_size=3)))
        keys.append(name)
    return state, keys


def check_state(sandbox: Path, drawn) -> None:
    """The loader's tensor checks on the changed tensors and the fit on all of them; when
    they accept, the tensors are saved and loaded whole (the detector must be valid or refused
    in one line)."""
    import torch

    state, changed = drawn
    source = "fuzz weights"
    try:
        checked = {key: (check_tensor(key, value, source) if key in changed else value)
                   for key, value in state.items()}
        check_fit(expected_state(), checked, source)
    except BtAssemblyError as error:
        refusal(error)
        return
    buffer = io.BytesIO()
    torch.save(state, buffer)
    data = buffer.getvalue()
    judge_files(write_pair(sandbox, data, None), _digest(data))


# -- non-regular paths -------------------------------------------------------------------------

NON_REGULAR = ["dev_zero", "dev_null", "fifo", "directory", "socket", "dangling", "loop",
               "proc_status", "proc_mem", "empty"]


def check_non_regular(sandbox: Path, kind: str, which: str) -> None:
    path = write_pair(sandbox, None, None)
    target = path if which == "pt" else metadata_path(path)
    clear(target)
    links = {"dev_zero": "/dev/zero", "dev_null": "/dev/null", "dangling": str(sandbox / "none"),
             "loop": str(target), "proc_status": "/proc/self/status",
             "proc_mem": "/proc/self/mem"}
    if kind in links:
        target.symlink_to(links[kind])
    elif kind == "fifo":
        os.mkfifo(target)
    elif kind == "directory":
        target.mkdir()
    elif kind == "socket":
        with socket.socket(socket.AF_UNIX) as server:
            server.bind(str(target))
    else:
        target.write_bytes(b"")
    message = judge_files(path, None)
    assert message is not None and str(path) in message, message


def named_paths(sandbox: Path):
    return st.sampled_from(["/dev/zero", "/dev/stdin", "/proc/self/mem", "/", "w\0.pt",
                            str(sandbox / ("x" * 300 + ".pt")), ""])


def check_named_path(name: str) -> None:
    try:
        YoloObbDetector(weights=name)
    except BtAssemblyError as error:
        refusal(error)
    else:
        raise AssertionError(f"{name!r} loaded")


# -- the properties ----------------------------------------------------------------------------


@settings(FAST, max_examples=80)
@given(data=st.data())
def test_random_truncated_and_flipped_tensors_files(sandbox, memory_bound, data):
    check_tensors_file(sandbox, data.draw(tensors_file_recipes()))
    no_code_ran(sandbox)


@settings(FAST, max_examples=300)
@given(data=st.data())
def test_random_truncated_and_mutated_metadata_files(sandbox, memory_bound, data):
    judge_metadata(sandbox, data.draw(metadata_file_recipes(sandbox)))
    no_code_ran(sandbox)


@settings(FAST, max_examples=200)
@given(drawn=mutated_state())
def test_mutated_tensors(sandbox, memory_bound, drawn):
    check_state(sandbox, drawn)
    no_code_ran(sandbox)


@settings(FAST, max_examples=40)
@given(kind=st.sampled_from(NON_REGULAR), which=st.sampled_from(["pt", "json"]),
       data=st.data())
def test_non_regular_paths(sandbox, memory_bound, kind, which, data):
    check_non_regular(sandbox, kind, which)
    check_named_path(data.draw(named_paths(sandbox)))


@pytest.mark.slow
@settings(FAST, max_examples=10_000)
@given(data=st.data())
def test_ten_thousand_vision_weights_inputs(sandbox, memory_bound, data):
    kind = data.draw(st.sampled_from(["tensors_file", "metadata", "metadata", "tensors",
                                      "tensors", "path"]), label="kind")
    if kind == "tensors_file":
        check_tensors_file(sandbox, data.draw(tensors_file_recipes()))
    elif kind == "metadata":
        judge_metadata(sandbox, data.draw(metadata_file_recipes(sandbox)))
    elif kind == "tensors":
        check_state(sandbox, data.draw(mutated_state()))
    else:
        check_non_regular(sandbox, data.draw(st.sampled_from(NON_REGULAR)),
                          data.draw(st.sampled_from(["pt", "json"])))
    no_code_ran(sandbox)
