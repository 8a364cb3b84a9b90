"""The block detector's weights format: tensors and checked numbers only, so loading cannot
execute code.

ultralytics' own ``.pt`` checkpoints are pickles of whole model objects, and unpickling runs
code. A bt-assembly weights file is instead two files side by side:

- ``NAME.pt``: ``torch.save`` of a plain ``dict[str, Tensor]`` (the network's state dict, half
  precision), read back with ``torch.load(weights_only=True)``, which refuses anything else;
- ``NAME.json``: the metadata (format, class names, image size, the model yaml the network was
  trained from, and how the weights were trained and evaluated: data seed, image count, time,
  metrics, the command).

A weights file is data from anywhere, so nothing in it reaches code that evaluates it. The
network's architecture is bt-assembly's own (``weights/block_obb.yaml``, :data:`MODEL_YAML`):
ultralytics' ``parse_model`` ``eval``\\ s a model yaml's ``activation``, looks its module names up
in its globals and its string arguments up in its locals, so a file's model yaml is never handed
to it. The metadata's ``model_yaml`` is a checked record instead: :func:`check_model_yaml`
parses it with ``yaml.safe_load`` and accepts it only when it is the project's architecture,
differing at most in the numbers of :data:`TUNABLE` (within their bounds) and in ``nc`` (the
number of class names); the network is then built from the project's definition with those
numbers, under ultralytics' own restricted (no-``eval``) model construction where it has one.

Every other part is bounded and checked too: both files are read as regular files of at most
:data:`~bt_assembly.files.MAX_JSON_WEIGHTS_BYTES` (metadata) and
:data:`~bt_assembly.files.MAX_TENSOR_WEIGHTS_BYTES` (tensors) bytes, so ``/dev/zero``, a FIFO or
a directory is refused at once; the metadata has exactly the known keys, of the known types and
ranges, and no ``NaN``; the tensors file is a zip archive whose entries together stay under the
tensor limit (no zip bomb), every tensor is a plain dense one backed by its own storage (no
stride trick expands it), integer or floating point, and every floating-point value is finite
and within the half-precision range the format stores. :func:`load_weights` and
:func:`build_network` turn every problem into a one-line :class:`~bt_assembly.errors.UsageError`
that names the file and, where there is one, the key or tensor.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import warnings
import zipfile
import zlib
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..errors import UsageError, one_line
from ..files import (
    MAX_JSON_WEIGHTS_BYTES,
    MAX_TENSOR_WEIGHTS_BYTES,
    FileRefused,
    check_regular,
    check_zip_archive,
    open_bounded,
    parse_strict_json,
    read_text_bounded,
)

FORMAT = "bt-assembly-block-obb/1"
DEFAULT_WEIGHTS = Path(__file__).parent / "weights" / "block_obb.pt"
MODEL_YAML = Path(__file__).parent / "weights" / "block_obb.yaml"

#: The metadata's keys: the required ones, then the records ``vision train`` and
#: ``vision eval --record`` write (free-form, never used to build anything).
REQUIRED_KEYS = ("format", "names", "imgsz", "model_yaml")
RECORD_KEYS = ("training", "evaluation")
#: At most this many classes, each name 1 to :data:`MAX_NAME_CHARS` printable characters.
MAX_NAMES = 16
MAX_NAME_CHARS = 32
#: The training image size: a multiple of 32 within these bounds.
MIN_IMGSZ, MAX_IMGSZ = 32, 1280
#: The longest model yaml text read (the project's is about 1.2 kB).
MAX_MODEL_YAML_CHARS = 16 * 1024
#: The model-yaml numbers a weights file may choose, with their bounds (low exclusive for
#: floats, inclusive for ints; high inclusive). The bounds keep the network at most the size of
#: ultralytics' nano scale (width 0.25, depth 0.33), so a file cannot make the loader build a
#: network of hundreds of megabytes before its tensors are found not to fit.
TUNABLE: dict[str, tuple[type, float, float]] = {
    "depth_multiple": (float, 0.0, 0.33),
    "width_multiple": (float, 0.0, 0.25),
    "max_channels": (int, 8, 1024),
}
#: The largest magnitude of a stored weight: the format stores half precision (float16).
MAX_WEIGHT = 65504.0
#: At most this many entries in the tensors zip archive (the shipped file has about 400).
MAX_ARCHIVE_ENTRIES = 10_000
#: The largest central directory of a tensors file (a few hundred bytes an entry).
MAX_ARCHIVE_DIRECTORY_BYTES = MAX_ARCHIVE_ENTRIES * 1024
#: The dtypes a stored tensor may have: floating point (converted to float32) or int64
#: (batch-norm counters).
FLOAT_DTYPES = ("float16", "bfloat16", "float32", "float64")
INT_DTYPES = ("int64",)


def metadata_path(weights: str | Path) -> Path:
    """The metadata file that goes with a weights file (same name, ``.json``)."""
    return Path(weights).with_suffix(".json")


def save_weights(path: str | Path, state_dict: dict, metadata: dict[str, Any]) -> None:
    """Write ``state_dict`` (tensors only, stored as float16) and its metadata JSON."""
    import torch

    tensors = {}
    for key, value in state_dict.items():
        if not isinstance(value, torch.Tensor):
            raise TypeError(f"state dict entry {key!r} is not a tensor")
        value = value.detach().cpu().contiguous()
        tensors[key] = value.half() if value.is_floating_point() else value.clone()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(tensors, path)
    metadata_path(path).write_text(json.dumps({"format": FORMAT, **metadata}, indent=1) + "\n")


def _refuse(source: str, reason: str) -> UsageError:
    """The one-line error for ``source`` (the file, as the user named it)."""
    return UsageError(one_line(f"{source}: {reason}"))


def _quoted(value: Any, limit: int = 40) -> str:
    """A short, printable rendering of a value read from a file, for a message."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def _safe_load(text: str) -> Any:
    """``yaml.safe_load``, with libyaml's parser where PyYAML has it (the same safe
    constructors, about ten times faster)."""
    import yaml

    return yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))


@lru_cache(maxsize=1)
def _project_architecture() -> dict[str, Any]:
    return _safe_load(MODEL_YAML.read_text(encoding="utf-8"))


def project_architecture() -> dict[str, Any]:
    """The project's own network definition (``weights/block_obb.yaml``), a fresh copy."""
    return copy.deepcopy(_project_architecture())


def _difference(expected: Any, actual: Any, where: str) -> str | None:
    """Where ``actual`` first differs from ``expected`` (None when equal), walking only as far
    as ``expected`` goes, so a crafted structure (aliases, deep nesting) costs no more than the
    project's own definition. Types must match exactly (``True`` is not ``1``)."""
    if isinstance(expected, dict):
        if not isinstance(actual, dict):
            return f"{where or 'the top level'} (not a mapping)"
        for key in actual:
            if key not in expected:
                return f"{where}{'.' if where else ''}{_quoted(key)} (an unknown key)"
        for key, value in expected.items():
            if key not in actual:
                return f"{where}{'.' if where else ''}{key} (missing)"
            found = _difference(value, actual[key], f"{where}{'.' if where else ''}{key}")
            if found:
                return found
        return None
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            return f"{where} (not a list of {len(expected)})"
        for index, value in enumerate(expected):
            found = _difference(value, actual[index], f"{where}[{index}]")
            if found:
                return found
        return None
    if type(actual) is not type(expected) or actual != expected:
        return f"{where} ({_quoted(actual)} instead of {_quoted(expected)})"
    return None


def _tunable(name: str, value: Any, source: str) -> float | int:
    kind, low, high = TUNABLE[name]
    if kind is int:
        ok = type(value) is int and low <= value <= high
        bounds = f"an integer in [{low}, {high}]"
    else:
        ok = type(value) in (int, float) and math.isfinite(value) and low < value <= high
        bounds = f"a number in ({low}, {high}]"
    if not ok:
        raise _refuse(source, f"model yaml: '{name}' must be {bounds}, got {_quoted(value)}")
    return value


def check_model_yaml(model_yaml: Any, classes: int, source: str = "weights") -> dict[str, Any]:
    """The numbers a weights file's model yaml chooses, after checking it is the project's
    architecture.

    The text must parse (``yaml.safe_load``) to exactly :func:`project_architecture`, except
    for the keys of :data:`TUNABLE` (within their bounds) and ``nc``, which must be
    ``classes``. Nothing of the text reaches ultralytics: the caller builds the project's
    definition with the returned numbers.

    Returns:
        ``{"nc": classes, "depth_multiple": ..., "width_multiple": ..., "max_channels": ...}``.

    Raises:
        UsageError: the text is not a string, too long, not YAML, or differs from the
            project's architecture elsewhere (the first difference named).
    """
    if not isinstance(model_yaml, str):
        raise _refuse(source, f"model yaml must be a string, got {type(model_yaml).__name__}")
    if len(model_yaml) > MAX_MODEL_YAML_CHARS:
        raise _refuse(source, f"model yaml is longer than {MAX_MODEL_YAML_CHARS} characters")
    try:
        parsed = _safe_load(model_yaml)
    except Exception as error:  # YAMLError, RecursionError on deep nesting, ...
        reason = (str(error).splitlines() or [type(error).__name__])[0][:120]
        raise _refuse(source, f"model yaml is not valid YAML ({reason})") from None
    expected = project_architecture()
    if not isinstance(parsed, dict):
        raise _refuse(source, "model yaml is not a mapping")
    settings: dict[str, Any] = {}
    for name in TUNABLE:
        settings[name] = _tunable(name, parsed.get(name, expected[name]), source)
    nc = parsed.get("nc")
    if type(nc) is not int or nc != classes:
        raise _refuse(source, f"model yaml: 'nc' must be the number of names ({classes}), got "
                      f"{_quoted(nc)}")
    settings["nc"] = nc
    fixed = {k: v for k, v in expected.items() if k not in TUNABLE and k != "nc"}
    given = {k: v for k, v in parsed.items() if k not in TUNABLE and k != "nc"}
    found = _difference(fixed, given, "")
    if found:
        raise _refuse(source, f"model yaml is not bt-assembly's block detector architecture: "
                      f"it differs at {found}")
    return settings


def check_metadata(metadata: Any, source: str = "weights") -> dict[str, Any]:
    """``metadata`` (the parsed JSON), checked: exactly the known keys, ``format`` this
    format, ``names`` 1 to :data:`MAX_NAMES` distinct short names, ``imgsz`` a multiple of 32
    in [:data:`MIN_IMGSZ`, :data:`MAX_IMGSZ`], ``model_yaml`` the project's architecture
    (:func:`check_model_yaml`), the records mappings.

    Returns:
        ``metadata`` itself.

    Raises:
        UsageError: the first problem, one line.
    """
    if not isinstance(metadata, dict) or metadata.get("format") != FORMAT:
        raise _refuse(source, f"metadata is not {FORMAT}")
    for key in REQUIRED_KEYS:
        if key not in metadata:
            raise _refuse(source, f"metadata lacks '{key}'")
    unknown = [key for key in metadata if key not in REQUIRED_KEYS + RECORD_KEYS]
    if unknown:
        raise _refuse(source, f"metadata has an unknown key {_quoted(unknown[0])} (known: "
                      f"{', '.join(REQUIRED_KEYS + RECORD_KEYS)})")
    names = metadata["names"]
    if not isinstance(names, list) or not 1 <= len(names) <= MAX_NAMES:
        raise _refuse(source, f"metadata: 'names' must be a list of 1 to {MAX_NAMES} class "
                      "names")
    for name in names:
        if not isinstance(name, str) or not 1 <= len(name) <= MAX_NAME_CHARS or \
                not name.isprintable():
            raise _refuse(source, f"metadata: class name {_quoted(name)} is not 1 to "
                          f"{MAX_NAME_CHARS} printable characters")
    if len(set(names)) != len(names):
        raise _refuse(source, "metadata: the class names are not distinct")
    imgsz = metadata["imgsz"]
    if type(imgsz) is not int or not MIN_IMGSZ <= imgsz <= MAX_IMGSZ or imgsz % 32:
        raise _refuse(source, f"metadata: 'imgsz' must be a multiple of 32 in [{MIN_IMGSZ}, "
                      f"{MAX_IMGSZ}], got {_quoted(imgsz)}")
    for key in RECORD_KEYS:
        if key in metadata and not isinstance(metadata[key], dict):
            raise _refuse(source, f"metadata: '{key}' must be a mapping")
    check_model_yaml(metadata["model_yaml"], len(names), source)
    return metadata


def read_metadata(path: str | Path, source: str | None = None) -> dict[str, Any]:
    """The checked metadata of the weights file ``path`` (:func:`check_metadata`).

    Raises:
        UsageError: missing, not a regular file, too large, not strict JSON (``NaN``,
            duplicate keys), or not valid metadata.
    """
    source = source or f"block detector weights '{path}'"
    meta_file = metadata_path(path)
    try:
        text = read_text_bounded(meta_file, MAX_JSON_WEIGHTS_BYTES, "block detector metadata")
    except FileRefused as error:
        if error.reason == "no such file":
            raise _refuse(source, f"metadata file '{meta_file.name}' is missing") from None
        raise _refuse(source, f"metadata file '{meta_file.name}': {error.reason}") from None
    try:
        metadata = parse_strict_json(text, unique_keys=True)
    except (ValueError, RecursionError) as error:
        reason = (str(error).splitlines() or [type(error).__name__])[0][:120]
        raise _refuse(source, f"unreadable metadata '{meta_file.name}': {reason}") from None
    return check_metadata(metadata, source)


def _check_archive(data: io.BytesIO, source: str) -> None:
    """Refuse a tensors file that is no zip archive (torch's legacy format allocates the sizes
    its header claims), whose entries would inflate past the tensor limit, or whose entries do
    not match their checksums (torch itself reads the records without checking them, so a
    flipped byte would otherwise become a changed weight)."""
    if not data.getvalue().startswith(b"PK\x03\x04"):
        raise _refuse(source, "corrupted or not a tensors-only file (not a torch zip archive)")
    try:
        check_zip_archive(data.getvalue(), MAX_TENSOR_WEIGHTS_BYTES,
                          max_members=MAX_ARCHIVE_ENTRIES,
                          max_directory_bytes=MAX_ARCHIVE_DIRECTORY_BYTES)
        with zipfile.ZipFile(data) as archive:
            bad = archive.testzip()  # reads every entry in chunks, checking its CRC
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError, ValueError, OSError,
            EOFError, RuntimeError, zlib.error) as error:
        reason = (str(error).splitlines() or [type(error).__name__])[0][:120]
        raise _refuse(source, f"corrupted or not a tensors-only file ({reason})") from None
    finally:
        data.seek(0)
    if bad is not None:
        raise _refuse(source, f"corrupted or not a tensors-only file (entry {_quoted(bad, 80)} "
                      "does not match its checksum)")


def check_tensor(key: str, value: Any, source: str = "weights"):
    """``value`` as a float32 (floating point) or int64 tensor, after checking it is a plain
    dense tensor within its own storage, of an accepted dtype, and (floating point) finite and
    at most :data:`MAX_WEIGHT` in magnitude.

    Raises:
        UsageError: naming the tensor and what is wrong with it.
    """
    import torch

    name = f"tensor {_quoted(key, 80)}"
    if not isinstance(value, torch.Tensor):
        raise _refuse(source, f"{name} is a {type(value).__name__}, not a tensor")
    if value.layout != torch.strided or value.is_quantized or value.is_meta or \
            value.device.type != "cpu":
        raise _refuse(source, f"{name} is not a plain dense CPU tensor")
    dtype = str(value.dtype).removeprefix("torch.")
    if dtype not in FLOAT_DTYPES + INT_DTYPES:
        raise _refuse(source, f"{name} has dtype {dtype} (expected floating point or int64)")
    # before anything touches its values: a stride-0 view of a tiny storage may claim any shape
    if not value.is_contiguous() or value.storage_offset() < 0 or \
            (value.storage_offset() + value.numel()) * value.element_size() > \
            value.untyped_storage().nbytes():
        raise _refuse(source, f"{name} is not a contiguous tensor within its storage")
    if dtype in INT_DTYPES:
        return value.clone()
    value = value.float()
    largest = float(value.abs().max()) if value.numel() else 0.0  # NaN when any is NaN
    if not math.isfinite(largest):
        raise _refuse(source, f"{name} holds NaN or infinite values")
    if largest > MAX_WEIGHT:
        raise _refuse(source, f"{name} holds values beyond +-{MAX_WEIGHT:g} (the format stores "
                      "half precision)")
    return value


def load_weights(path: str | Path) -> tuple[dict, dict[str, Any]]:
    """Read a weights file and its metadata, both bounded and checked; tensors only
    (``weights_only=True``).

    Returns:
        (state dict of float32 and int64 tensors, metadata checked by :func:`check_metadata`).

    Raises:
        UsageError: for a missing, non-regular, oversized, corrupted or foreign file, invalid
            metadata, or a tensor that is not finite, too large or of the wrong kind (one line,
            the file and the cause named).
    """
    import torch

    path = Path(path)
    source = f"block detector weights '{path}'"
    try:
        check_regular(path, MAX_TENSOR_WEIGHTS_BYTES, "block detector weights")
    except FileRefused as error:
        if error.reason == "no such file":
            raise _refuse(f"block detector weights '{path}'", "not found") from None
        raise
    metadata = read_metadata(path, source)
    data = open_bounded(path, MAX_TENSOR_WEIGHTS_BYTES, "block detector weights")
    _check_archive(data, source)
    try:
        with warnings.catch_warnings():  # torch warns on a sparse tensor; it is refused below
            warnings.simplefilter("ignore")
            tensors = torch.load(data, map_location="cpu", weights_only=True)
    except Exception as error:  # any unpickling failure means a corrupt file
        reason = (str(error).splitlines() or [type(error).__name__])[0][:200]
        raise _refuse(source, f"corrupted or not a tensors-only file ({reason})") from None
    if not isinstance(tensors, dict) or not all(isinstance(k, str) for k in tensors):
        raise _refuse(source, "not a dict of tensors")
    return {key: check_tensor(key, value, source) for key, value in tensors.items()}, metadata


@contextlib.contextmanager
def _restricted_construction() -> Iterator[None]:
    """ultralytics' restricted model construction (no ``eval`` of the activation, only
    ``torch.nn.Module`` layers), where the installed ultralytics has it.

    ultralytics switches it on per thread while it loads a checkpoint with ``safe_only``
    (``_SafeLoad``) or for the whole process with ``ULTRALYTICS_SAFE_LOAD=1``; bt-assembly
    builds a network without loading a checkpoint, so it sets the same per-thread flag. It is
    a second fence: the definition built is the project's own either way.
    """
    try:
        from ultralytics.nn.tasks import _SafeLoad

        local = _SafeLoad._local
    except (ImportError, AttributeError):
        yield
        return
    previous = getattr(local, "active", False)
    local.active = True
    try:
        yield
    finally:
        local.active = previous


def build_network(model_yaml: str, names: list[str], state_dict: dict | None = None,
                  source: str = "weights"):
    """The OBB network of the project's architecture with the numbers ``model_yaml`` chooses
    (:func:`check_model_yaml`), with ``state_dict`` loaded when given.

    Raises:
        UsageError: when the yaml is not the project's architecture, or the tensors do not fit
            the network (names, shapes or kinds).
    """
    from .offline import ultralytics_offline

    settings = check_model_yaml(model_yaml, len(names), source)
    cfg = {**project_architecture(), **settings}
    ultralytics_offline()
    from ultralytics.nn.tasks import OBBModel

    try:
        with _restricted_construction():
            network = OBBModel(cfg=cfg, ch=3, nc=len(names), verbose=False)
    except Exception as error:  # ultralytics raises many kinds
        raise _refuse(source, f"cannot build the network from its model yaml "
                      f"({str(error).splitlines()[0] if str(error) else type(error).__name__})"
                      ) from None
    network.names = dict(enumerate(names))
    if state_dict is not None:
        check_fit(network.state_dict(), state_dict, source)
        network.load_state_dict(state_dict, strict=True)
    return network


def check_fit(expected: dict, state_dict: dict, source: str = "weights") -> None:
    """Check that ``state_dict`` (tensors checked by :func:`check_tensor`) has exactly the
    tensors of the network whose state dict is ``expected``: the same names, shapes, and
    floating point where the network's are.

    Raises:
        UsageError: the counts of missing, unexpected and mis-shaped tensors and the first one,
            or the first tensor of the wrong kind.
    """
    missing = sorted(set(expected) - set(state_dict))
    unexpected = sorted(set(state_dict) - set(expected))
    wrong = [k for k in expected if k in state_dict
             and tuple(state_dict[k].shape) != tuple(expected[k].shape)]
    if missing or unexpected or wrong:
        first = (missing or unexpected or wrong)[0]
        detail = (f"{len(missing)} missing, {len(unexpected)} unexpected, "
                  f"{len(wrong)} mis-shaped tensors; first {_quoted(first, 80)}")
        raise _refuse(source, f"the tensors do not fit the network ({detail})")
    for key, value in expected.items():
        if value.is_floating_point() != state_dict[key].is_floating_point():
            raise _refuse(source, f"tensor {_quoted(key, 80)} has dtype "
                          f"{str(state_dict[key].dtype).removeprefix('torch.')}, the "
                          f"network's is {str(value.dtype).removeprefix('torch.')}")
