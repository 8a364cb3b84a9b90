"""The on-disk format of a sharded slip dataset: its description, its files, checking and
reading them.

A slip dataset (the rig grid, :mod:`.datasets`; the experimental xArm set, :mod:`.experimental`)
is a folder of case records written in shards. Each dataset describes its format with a
:class:`ShardFormat` (name, arrays, messages, error classes); what any such folder is, and how
it is read back, lives here once. How a folder is made is :mod:`.sharded`'s.

Folder layout
    - ``manifest.json`` (:data:`MANIFEST_NAME`): the format name, seed, the dataset's
      ``generator`` parameters, versions, the fingerprint (SHA-256 of format, seed, generator,
      the compared versions and every per-case parameter), ``n_cases``, ``complete``, the
      documentation of the shard arrays (``arrays``), per-shard case ids and SHA-256
      (``shards``) and the per-case parameters as columns (``case_parameters``); written
      atomically (:func:`write_manifest`, :func:`atomic_write`).
    - ``shard_00000.npz`` ...: :func:`numpy.savez_compressed` archives of ``shard_size`` cases
      each (the last may hold fewer), every array of the format stacked per case along axis 0
      (those without a ``"case"`` axis, the raw sample instants, shared by all cases), plus
      the format name and the fingerprint. No object arrays: every shard loads with
      ``numpy.load(..., allow_pickle=False)``.

Reading (:func:`load_sharded`)
    Checks the manifest's format, that every shard is generated, each shard's SHA-256
    (``verify``), and, regardless, each shard's format, keys, dtypes, shapes, case ids and zip
    CRCs (:func:`check_shard`); returns the arrays concatenated over the shards, the fields of
    a :class:`ShardedDataset` and the dataset's own.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import zipfile
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, NamedTuple

import numpy as np

from bt_assembly.errors import BtAssemblyError

#: The manifest's file name inside a dataset folder.
MANIFEST_NAME = "manifest.json"


class ArraySpec(NamedTuple):
    """One array of a shard.

    Attributes:
        dtype: numpy dtype name (``"str"``: a unicode scalar).
        shape: symbolic shape; ``"case"`` is the stacking axis (cases in the shard),
            ``"n_20hz"`` and ``"n_250hz"`` the samples per case at 20 Hz and 250 Hz.
        doc: meaning and unit.
    """

    dtype: str
    shape: tuple[str, ...]
    doc: str


class ShardedDatasetError(BtAssemblyError):
    """A dataset folder is missing, incomplete, corrupt or of another format.

    Attributes:
        path: the file (or folder) at fault (the message starts with it).
    """

    def __init__(self, path: str | Path, message: str) -> None:
        self.path = Path(path)
        super().__init__(f"{self.path}: {message}")


class ShardedDatasetMismatchError(ShardedDatasetError):
    """The target folder holds a dataset generated with other parameters.

    Attributes:
        differences: one line per differing parameter.
    """

    #: What the folder holds, for the message ("a rig dataset").
    NOUN = "a dataset"

    def __init__(self, path: str | Path, differences: Sequence[str]) -> None:
        self.differences = list(differences)
        super().__init__(
            path, f"holds {self.NOUN} with other parameters ("
            + "; ".join(self.differences)
            + "); replace it with --overwrite (overwrite=True in Python), or choose "
            "another folder")


@dataclass(frozen=True)
class ShardFormat:
    """What generating (:func:`~bt_assembly.slip_study.sharded.generate_sharded`),
    :func:`check_shard` and :func:`load_sharded` need to know of one dataset format.

    Attributes:
        name: the format name and version, written into the manifest and every shard.
        arrays: the arrays of every shard, in the manifest's order.
        leading: the names written first into a shard archive, in this order (the rest
            follow in ``arrays``' order); the order the format's first writer used, so a
            shard's bytes do not depend on which code wrote it.
        noun: what the folder holds, for messages (``"rig dataset"``).
        generate: the generating function's name, for the "incomplete" message.
        error: raised for a missing, corrupt or foreign file.
        mismatch: raised for a folder with another dataset's parameters.
        in_flight_per_worker: cases submitted ahead per worker process.
    """

    name: str
    arrays: Mapping[str, ArraySpec]
    leading: tuple[str, ...]
    noun: str
    generate: str
    error: type[ShardedDatasetError]
    mismatch: type[ShardedDatasetMismatchError]
    in_flight_per_worker: int = 4


@dataclass(frozen=True)
class ShardedDataset:
    """The fields every loaded slip dataset has (rows are cases in case-id order; ``n``
    cases, ``m`` samples at 20 Hz, ``r`` at 250 Hz), so training and evaluation code takes
    any of them. A dataset's class adds its own arrays.

    Attributes:
        directory: the folder it was loaded from.
        manifest: the parsed ``manifest.json``.
        case_id: case ids, shape (n,), int64.
        normal_force_n: the case's normal force, shape (n,), in N.
        mu: static friction coefficient, shape (n,).
        noise_seed: the seed of the load cell's noise, shape (n,), int64.
        onset_s: slip onset, shape (n,), in s (NaN: never slipped).
        t_20hz_s: 20 Hz instants, shape (n, m), in s.
        force_20hz_n: load-cell 20 Hz output, shape (n, m), float32, in N.
        true_normal_20hz_n: true normal force at the 20 Hz outputs, shape (n, m), float32, N.
        rel_disp_20hz_m: relative displacement, shape (n, m), float32, in m.
        rel_speed_20hz_m_s: relative speed, shape (n, m), float32, in m/s.
        slip_20hz: relative-motion labels, shape (n, m), bool.
        t_250hz_s: raw instants (shared by all cases), shape (r,), in s.
        raw_250hz_n: raw load-cell readings, shape (n, r), float32, in N.
        true_normal_250hz_n: true normal force, shape (n, r), float32, in N.
        parameters: every per-case parameter (the manifest's ``case_parameters``), name ->
            array of shape (n,).
    """

    directory: Path
    manifest: dict[str, Any] = field(repr=False)
    case_id: np.ndarray = field(repr=False)
    normal_force_n: np.ndarray = field(repr=False)
    mu: np.ndarray = field(repr=False)
    noise_seed: np.ndarray = field(repr=False)
    onset_s: np.ndarray = field(repr=False)
    t_20hz_s: np.ndarray = field(repr=False)
    force_20hz_n: np.ndarray = field(repr=False)
    true_normal_20hz_n: np.ndarray = field(repr=False)
    rel_disp_20hz_m: np.ndarray = field(repr=False)
    rel_speed_20hz_m_s: np.ndarray = field(repr=False)
    slip_20hz: np.ndarray = field(repr=False)
    t_250hz_s: np.ndarray = field(repr=False)
    raw_250hz_n: np.ndarray = field(repr=False)
    true_normal_250hz_n: np.ndarray = field(repr=False)
    parameters: dict[str, np.ndarray] = field(repr=False)

    def __len__(self) -> int:
        return int(self.case_id.shape[0])

    @property
    def seed(self) -> int:
        """The dataset's seed."""
        return int(self.manifest["seed"])


def _format_json(value: Any, indent: int = 0) -> str:
    """JSON with nested objects indented and lists of scalars on one line each."""
    pad = "  " * (indent + 1)
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = (f"{pad}{json.dumps(str(k))}: {_format_json(v, indent + 1)}"
                 for k, v in value.items())
        return "{\n" + ",\n".join(items) + "\n" + "  " * indent + "}"
    if isinstance(value, list) and any(isinstance(v, dict | list) for v in value):
        items = (pad + _format_json(v, indent + 1) for v in value)
        return "[\n" + ",\n".join(items) + "\n" + "  " * indent + "]"
    return json.dumps(value, allow_nan=False)


def atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Write ``path`` through a temporary file in the same folder and :func:`os.replace`."""
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_manifest(directory: Path, manifest: dict[str, Any]) -> None:
    text = _format_json(manifest) + "\n"
    atomic_write(directory / MANIFEST_NAME, lambda f: f.write(text.encode()))


def sha256_file(path: Path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_shard(fmt: ShardFormat, path: Path, entry: dict[str, Any],
                fingerprint: str | None) -> dict[str, np.ndarray]:
    """Load a shard and check its format, keys, dtypes, shapes and case ids (and, unless
    ``fingerprint`` is None, that it belongs to that dataset).

    Raises:
        ShardedDatasetError: ``fmt.error`` naming ``path``, for any problem.
    """
    if not path.is_file():
        raise fmt.error(path, "shard is missing")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise fmt.error(path, f"shard is corrupt or unreadable ({exc})") from exc
    found = str(arrays["format"]) if "format" in arrays else None
    if found != fmt.name:
        raise fmt.error(path, f"shard format is {found!r}, expected {fmt.name!r}")
    missing = sorted(set(fmt.arrays) - set(arrays))
    extra = sorted(set(arrays) - set(fmt.arrays))
    if missing or extra:
        raise fmt.error(path, f"shard arrays differ from the format (missing {missing}, "
                              f"unexpected {extra})")
    if fingerprint is not None and str(arrays["fingerprint"]) != fingerprint:
        raise fmt.error(path, "shard belongs to another dataset (fingerprint differs)")
    if arrays["case_id"].tolist() != list(entry["case_ids"]):
        raise fmt.error(path, "shard's case ids differ from the manifest's")
    sizes = {"case": len(entry["case_ids"]),
             "n_250hz": arrays["t_250hz_s"].shape[0] if arrays["t_250hz_s"].ndim == 1 else -1,
             "n_20hz": arrays["t_20hz_s"].shape[-1] if arrays["t_20hz_s"].ndim == 2 else -1}
    for name, spec in fmt.arrays.items():
        arr = arrays[name]
        dtype_ok = arr.dtype.kind == "U" if spec.dtype == "str" else arr.dtype == spec.dtype
        shape = tuple(sizes[s] for s in spec.shape)
        if not dtype_ok or arr.shape != shape:
            raise fmt.error(path, f"array {name!r} has dtype {arr.dtype} and shape "
                                  f"{arr.shape}, expected {spec.dtype} {shape}")
    return arrays


def load_sharded(fmt: ShardFormat, directory: str | Path, *, verify: bool = True
                 ) -> dict[str, Any]:
    """Read a dataset folder of format ``fmt``: the keyword arguments of its dataset class
    (``directory``, ``manifest``, ``parameters`` and every array of the format, the per-case
    ones concatenated over the shards).

    Args:
        fmt: the format.
        directory: the dataset folder.
        verify: check every shard's SHA-256 against the manifest (reading is checked
            regardless: format, keys, dtypes, shapes, case ids, zip CRCs).

    Raises:
        ShardedDatasetError: ``fmt.error``: the manifest is missing, unreadable or of another
            format, or a shard is missing, corrupt, of another format or does not match the
            manifest (the message names the file).
    """
    directory = Path(directory)
    path = directory / MANIFEST_NAME
    if not path.is_file():
        raise fmt.error(path, f"no {fmt.noun} manifest here")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise fmt.error(path, f"manifest is unreadable ({exc})") from exc
    found = manifest.get("format") if isinstance(manifest, dict) else None
    if found != fmt.name:
        raise fmt.error(path, f"format is {found!r}; this bt-assembly reads {fmt.name!r}")
    for entry in manifest["shards"]:
        if entry.get("sha256") is None:
            raise fmt.error(
                directory / entry["file"],
                f"shard not generated yet: the dataset is incomplete; run {fmt.generate} "
                "with the same parameters to finish it")
    per_case = [name for name, spec in fmt.arrays.items() if "case" in spec.shape]
    shared = [name for name, spec in fmt.arrays.items()
              if "case" not in spec.shape and spec.dtype != "str"]
    parts: dict[str, list[np.ndarray]] = {name: [] for name in per_case}
    first: dict[str, np.ndarray] = {}
    for entry in manifest["shards"]:
        shard = directory / entry["file"]
        if verify and shard.is_file() and sha256_file(shard) != entry["sha256"]:
            raise fmt.error(shard, "shard is corrupt: its SHA-256 differs from the "
                                   "manifest's")
        arrays = check_shard(fmt, shard, entry, manifest.get("fingerprint"))
        for name in shared:
            if name not in first:
                first[name] = arrays[name]
            elif not np.array_equal(first[name], arrays[name]):
                raise fmt.error(shard, f"{name} differs from the first shard's")
        if parts["t_20hz_s"] and arrays["t_20hz_s"].shape[1] != parts["t_20hz_s"][0].shape[1]:
            raise fmt.error(shard, "20 Hz length differs from the first shard's")
        for name in per_case:
            parts[name].append(arrays[name])
    joined = {name: np.concatenate(parts[name]) for name in per_case}
    parameters = {name: np.asarray(values)
                  for name, values in manifest["case_parameters"].items()}
    if not np.array_equal(parameters["case_id"], joined["case_id"]):
        raise fmt.error(path, "case ids of the shards differ from case_parameters'")
    return {"directory": directory, "manifest": manifest, "parameters": parameters,
            **first, **joined}
