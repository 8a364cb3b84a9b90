"""The slip-rig dataset on disk: the paper's 3000-case grid, simulated in parallel, in shards.

The paper (section III-A1) varied the normal force from 0.02 N to 5.0 N in 150 steps and the
friction coefficient from 0.2 to 0.8 in 20 steps, 3000 cases recorded at 20 Hz.
:func:`generate_rig_dataset` simulates that grid with :func:`bt_assembly.sim.rig.simulate_rig_case`,
one domain-randomized :class:`~bt_assembly.sim.rig.RigCase` per grid point, and writes it to a
folder; :func:`load_rig_dataset` reads it back as one :class:`RigDataset`.

Grid and case ids
    :func:`rig_grid`: ``forces = linspace(0.02, 5.0, 150)`` N, ``mus = linspace(0.2, 0.8, 20)``,
    both end points included, in force-major order: ``case_id = force_index * frictions +
    mu_index`` (case 0 is (0.02 N, 0.2), case 1 is (0.02 N, 0.23...), case 20 the second force).

Randomization
    Case ``i`` draws from ``numpy.random.default_rng([seed, i])``: first
    :meth:`RigCase.randomized` (kinetic ratio, slide speed, hold time, pad stiffnesses, contact
    time constant, load-cell noise, offset and bandwidth, in that method's order), then the
    load cell's noise seed, ``int(rng.integers(2**32))``. A case's parameters therefore depend
    only on ``(seed, case_id)``, not on the grid size, the shard size or the worker count. Every
    parameter of every case (drawn or default) is recorded in the manifest.

Folder layout (format ``"bt-assembly-rig/1"``)
    - ``manifest.json``: the format name, generator parameters, seed, versions, per-shard case
      ids and SHA-256, per-case parameters (columns, one value per case) and :data:`ARRAYS`, the
      documentation of the shard arrays (dtype, shape, unit).
    - ``shard_00000.npz`` ... : :func:`numpy.savez_compressed` archives of ``shard_size`` cases
      each (the last may hold fewer), with the arrays of :data:`ARRAYS` stacked per case along
      axis 0. No object arrays: every shard loads with ``numpy.load(..., allow_pickle=False)``.

    With the defaults (6.5 s records) a case has 1625 raw samples at 250 Hz and 130 outputs
    at 20 Hz.

Resuming
    Shards are written to a temporary name in the same folder and moved into place with
    :func:`os.replace` (atomic), and the manifest is rewritten the same way after each shard,
    so an interrupted run leaves only complete shards. Re-running with the same parameters
    keeps every shard whose SHA-256 matches the manifest (or, for a shard written just before
    an interruption and not yet in the manifest, that loads cleanly and carries the dataset's
    fingerprint and case ids) and generates the rest. Different parameters raise
    :class:`RigDatasetMismatchError` naming each difference, unless ``overwrite=True``. The
    archives' bytes carry zip timestamps, so a regenerated shard has a new SHA-256 but the same
    arrays. Two generators must not write the same folder at once (there is no lock).

Size: the rig set's plan, shards, generation, checks and loading in one module; the
sharded-dataset part is shared with :mod:`.experimental` and is to move into one module of
its own (issue 17, item 5), which will take this one under 500 lines.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import time
import zipfile
import zlib
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import IO, Any, NamedTuple

import numpy as np

from bt_assembly.errors import BtAssemblyError
from bt_assembly.sim.load_cell import LoadCellConfig
from bt_assembly.sim.rig import RigCase, simulate_rig_case
from bt_assembly.workers import ProgressFn, process_pool, run_bounded

#: The format name and version written into the manifest and every shard.
FORMAT = "bt-assembly-rig/1"
#: The manifest's file name inside a dataset folder.
MANIFEST_NAME = "manifest.json"
#: The paper's normal-force range (first and last grid value), in N.
FORCE_RANGE_N = (0.02, 5.0)
#: The paper's friction-coefficient range (first and last grid value).
MU_RANGE = (0.2, 0.8)
class ArraySpec(NamedTuple):
    """One array of a shard.

    Attributes:
        dtype: numpy dtype name.
        shape: symbolic shape; ``"case"`` is the stacking axis (cases in the shard),
            ``"n_20hz"`` and ``"n_250hz"`` the samples per case at 20 Hz and 250 Hz.
        doc: meaning and unit.
    """

    dtype: str
    shape: tuple[str, ...]
    doc: str


#: The arrays of every shard (and of :class:`RigDataset`, concatenated along ``case``).
ARRAYS: dict[str, ArraySpec] = {
    "case_id": ArraySpec("int64", ("case",), "grid case id (see rig_grid)"),
    "normal_force_n": ArraySpec("float64", ("case",), "set press force of the case, in N"),
    "mu": ArraySpec("float64", ("case",), "static friction coefficient of the case"),
    "noise_seed": ArraySpec("int64", ("case",), "the load cell's noise seed"),
    "onset_s": ArraySpec("float64", ("case",),
                         "first stuck -> sliding transition, in s from the record's start "
                         "(1 ms resolution); NaN if the pad never slipped"),
    "n_slip_events": ArraySpec("int32", ("case",),
                               "stuck -> sliding transitions of the friction switch"),
    "contact_loss_fraction": ArraySpec("float64", ("case",),
                                       "fraction of the physics steps after onset with no "
                                       "normal force (low-force chatter; see sim/rig.py)"),
    "t_20hz_s": ArraySpec("float64", ("case", "n_20hz"),
                          "nominal instants of the 20 Hz stream, in s (k / 20)"),
    "force_20hz_n": ArraySpec("float32", ("case", "n_20hz"),
                              "the load cell's 20 Hz output, in N (what a detector sees)"),
    "true_normal_20hz_n": ArraySpec("float32", ("case", "n_20hz"),
                                    "true normal force at the raw samples the 20 Hz outputs "
                                    "come from (averaged like them for 'mean' decimation), "
                                    "in N"),
    "rel_disp_20hz_m": ArraySpec("float32", ("case", "n_20hz"),
                                 "block displacement relative to the pad since t = 0, along "
                                 "x, in m"),
    "rel_speed_20hz_m_s": ArraySpec("float32", ("case", "n_20hz"),
                                    "tangential block-pad relative speed, in m/s"),
    "slip_20hz": ArraySpec("bool", ("case", "n_20hz"),
                           "relative-motion label: speed > the case's slip_speed_m_s"),
    "t_250hz_s": ArraySpec("float64", ("n_250hz",),
                           "raw sample instants, in s (j / 250), the same for every case"),
    "raw_250hz_n": ArraySpec("float32", ("case", "n_250hz"),
                             "the load cell's raw 250 Hz readings, in N"),
    "true_normal_250hz_n": ArraySpec("float32", ("case", "n_250hz"),
                                     "true normal force (touch sensor) at 250 Hz, in N"),
    "format": ArraySpec("str", (), "the format name, FORMAT"),
    "fingerprint": ArraySpec("str", (), "SHA-256 of the dataset's parameters (the manifest's "
                             "'fingerprint'): ties a shard to its dataset"),
}


class RigDatasetError(BtAssemblyError):
    """A rig dataset folder is missing, incomplete, corrupt or of another format.

    Attributes:
        path: the file (or folder) at fault.
    """

    def __init__(self, path: str | Path, message: str) -> None:
        self.path = Path(path)
        super().__init__(f"{self.path}: {message}")


class RigDatasetMismatchError(RigDatasetError):
    """The target folder holds a dataset generated with other parameters.

    Attributes:
        differences: one line per differing parameter.
    """

    def __init__(self, path: str | Path, differences: Sequence[str]) -> None:
        self.differences = list(differences)
        super().__init__(
            path, "holds a rig dataset with other parameters ("
            + "; ".join(self.differences)
            + "); replace it with --overwrite (overwrite=True in Python), or choose "
            "another folder")


class GridCase(NamedTuple):
    """One point of the rig grid.

    Attributes:
        case_id: position in the grid's order, ``force_index * frictions + mu_index``.
        force_index: index into the force values, 0-based.
        mu_index: index into the friction values, 0-based.
        normal_force_n: the set press force, in N.
        mu: the static friction coefficient.
    """

    case_id: int
    force_index: int
    mu_index: int
    normal_force_n: float
    mu: float


def rig_grid(forces: int = 150, frictions: int = 20) -> list[GridCase]:
    """The paper's grid of rig cases, in force-major order.

    Args:
        forces: number of normal-force values, spaced evenly over :data:`FORCE_RANGE_N`
            (0.02-5.0 N, both included; one value gives 0.02 N).
        frictions: number of friction values, spaced evenly over :data:`MU_RANGE`
            (0.2-0.8, both included; one value gives 0.2).

    Returns:
        ``forces * frictions`` cases; case ``i`` has ``force_index = i // frictions`` and
        ``mu_index = i % frictions``.

    Raises:
        ValueError: ``forces`` or ``frictions`` is below 1.
    """
    if forces < 1 or frictions < 1:
        raise ValueError(f"forces and frictions must be >= 1, got {forces} and {frictions}")
    force_values = np.linspace(*FORCE_RANGE_N, forces).tolist()
    mu_values = np.linspace(*MU_RANGE, frictions).tolist()
    return [GridCase(i * frictions + j, i, j, float(f), float(mu))
            for i, f in enumerate(force_values) for j, mu in enumerate(mu_values)]


def randomized_case(seed: int, point: GridCase) -> tuple[RigCase, int]:
    """The domain-randomized case and load-cell noise seed of one grid point.

    Args:
        seed: the dataset's seed (>= 0).
        point: the grid point.

    Returns:
        ``(case, noise_seed)``, drawn from ``numpy.random.default_rng([seed, case_id])``.
    """
    rng = np.random.default_rng([seed, point.case_id])
    case = RigCase.randomized(point.normal_force_n, point.mu, rng)
    return case, int(rng.integers(2**32))


def case_parameters(case: RigCase, noise_seed: int) -> dict[str, Any]:
    """A case's parameters as a flat mapping (``load_cell_*`` for the load cell's fields).

    The same names as :meth:`bt_assembly.sim.rig.RigTrace.parameters`, with the seed as
    ``noise_seed``.
    """
    params = asdict(case)
    cell = params.pop("load_cell")
    params.update({f"load_cell_{k}": v for k, v in cell.items()})
    params["noise_seed"] = noise_seed
    return params


def case_from_parameters(params: dict[str, Any]) -> tuple[RigCase, int]:
    """Rebuild ``(case, noise_seed)`` from :func:`case_parameters`' mapping."""
    params = dict(params)
    noise_seed = int(params.pop("noise_seed"))
    cell = {k[len("load_cell_"):]: params.pop(k) for k in list(params)
            if k.startswith("load_cell_")}
    return RigCase(**params, load_cell=LoadCellConfig(**cell)), noise_seed


def _versions() -> dict[str, str]:
    import mujoco

    import bt_assembly

    return {"bt_assembly": bt_assembly.__version__, "mujoco": mujoco.__version__,
            "numpy": np.__version__, "python": ".".join(map(str, sys.version_info[:3]))}


#: Versions whose change invalidates existing shards (the others are only recorded).
_COMPARED_VERSIONS = ("bt_assembly", "mujoco")


def _plan(seed: int, forces: int, frictions: int, duration_s: float,
          shard_size: int) -> tuple[dict[str, Any], list[tuple[RigCase, int]]]:
    """The manifest (without shard hashes) and the ``(case, noise_seed)`` of every case."""
    grid = rig_grid(forces, frictions)
    cases = [randomized_case(seed, point) for point in grid]
    rows = [case_parameters(case, noise_seed) for case, noise_seed in cases]
    columns = {name: [row[name] for row in rows] for name in rows[0]}
    columns = {"case_id": [p.case_id for p in grid], "force_index": [p.force_index for p in grid],
               "mu_index": [p.mu_index for p in grid], **columns}
    generator = {
        "forces": forces, "frictions": frictions,
        "normal_force_range_n": list(FORCE_RANGE_N), "mu_range": list(MU_RANGE),
        "duration_s": duration_s, "shard_size": shard_size,
        "order": "force-major: case_id = force_index * frictions + mu_index",
        "randomization": "RigCase.randomized(normal_force_n, mu, "
                         "numpy.random.default_rng([seed, case_id])), then "
                         "noise_seed = int(rng.integers(2**32))",
    }
    versions = _versions()
    fingerprint_source = {"format": FORMAT, "seed": seed, "generator": generator,
                          "versions": {k: versions[k] for k in _COMPARED_VERSIONS},
                          "case_parameters": columns}
    fingerprint = hashlib.sha256(
        json.dumps(fingerprint_source, sort_keys=True).encode()).hexdigest()
    n = len(grid)
    shards = [{"file": f"shard_{s:05d}.npz",
               "case_ids": list(range(start, min(start + shard_size, n))),
               "sha256": None}
              for s, start in enumerate(range(0, n, shard_size))]
    manifest = {
        "format": FORMAT,
        "seed": seed,
        "generator": generator,
        "versions": versions,
        "fingerprint": fingerprint,
        "n_cases": n,
        "complete": False,
        "arrays": {name: {"dtype": spec.dtype, "shape": list(spec.shape), "doc": spec.doc}
                   for name, spec in ARRAYS.items()},
        "shards": shards,
        "case_parameters": columns,
    }
    return manifest, cases


def _differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """What makes an existing manifest incompatible with the planned one, one line each."""
    diffs: list[str] = []
    if old.get("format") != new["format"]:
        return [f"format {old.get('format')!r} != {new['format']!r}"]
    if old.get("seed") != new["seed"]:
        diffs.append(f"seed {old.get('seed')!r} != {new['seed']!r}")
    old_gen, new_gen = old.get("generator", {}), new["generator"]
    for key in sorted(set(old_gen) | set(new_gen)):
        if old_gen.get(key) != new_gen.get(key):
            diffs.append(f"{key} {old_gen.get(key)!r} != {new_gen.get(key)!r}")
    old_ver = old.get("versions", {})
    for key in _COMPARED_VERSIONS:
        if old_ver.get(key) != new["versions"][key]:
            diffs.append(f"{key} version {old_ver.get(key)!r} != {new['versions'][key]!r}")
    if not diffs and old.get("fingerprint") != new["fingerprint"]:
        old_cols, new_cols = old.get("case_parameters", {}), new["case_parameters"]
        changed = sorted(name for name in set(old_cols) | set(new_cols)
                         if old_cols.get(name) != new_cols.get(name))
        diffs.append("per-case parameters differ (" + ", ".join(changed[:5])
                     + (", ..." if len(changed) > 5 else "")
                     + "): the randomization changed")
    return diffs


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


def _atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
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


def _write_manifest(directory: Path, manifest: dict[str, Any]) -> None:
    text = _format_json(manifest) + "\n"
    _atomic_write(directory / MANIFEST_NAME, lambda f: f.write(text.encode()))


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _simulate(case: RigCase, noise_seed: int, duration_s: float) -> dict[str, Any]:
    """Simulate one case (in a worker) and return its per-case arrays in float64."""
    trace = simulate_rig_case(case, seed=noise_seed, duration_s=duration_s)
    cell = case.load_cell
    m = trace.t_20hz_s.shape[0]
    ratio = cell.sample_rate_hz / cell.output_rate_hz
    # the raw indices the load cell's outputs come from (see bt_assembly.sim.load_cell)
    ends = np.array([math.floor(k * ratio + 1e-9) for k in range(m)], dtype=np.int64)
    normal = trace.true_normal_250hz_n
    if cell.decimation == "latest":
        normal_20hz = normal[ends]
    else:
        starts = np.concatenate([[0], ends[:-1] + 1])
        normal_20hz = np.array([normal[a:b + 1].mean() for a, b in zip(starts, ends,
                                                                        strict=True)])
    return {
        "onset_s": trace.slip_onset_s,
        "n_slip_events": sum(1 for _, kind in trace.events if kind == "slip"),
        "contact_loss_fraction": trace.contact_loss_fraction,
        "t_20hz_s": trace.t_20hz_s,
        "force_20hz_n": trace.out_20hz_n,
        "true_normal_20hz_n": normal_20hz,
        "rel_disp_20hz_m": trace.rel_disp_20hz_m,
        "rel_speed_20hz_m_s": trace.rel_speed_20hz_m_s,
        "slip_20hz": trace.slip_20hz,
        "t_250hz_s": trace.t_250hz_s,
        "raw_250hz_n": trace.raw_250hz_n,
        "true_normal_250hz_n": trace.true_normal_250hz_n,
        "wall_s": trace.wall_s,
    }


def _shard_arrays(manifest: dict[str, Any], case_ids: Sequence[int],
                  cases: Sequence[tuple[RigCase, int]],
                  results: dict[int, dict[str, Any]]) -> dict[str, np.ndarray]:
    """Stack one shard's per-case results into the arrays of :data:`ARRAYS`."""
    arrays: dict[str, np.ndarray] = {
        "case_id": np.asarray(case_ids, dtype=np.int64),
        "normal_force_n": np.array([cases[i][0].normal_force_n for i in case_ids]),
        "mu": np.array([cases[i][0].mu for i in case_ids]),
        "noise_seed": np.array([cases[i][1] for i in case_ids], dtype=np.int64),
        "format": np.array(FORMAT),
        "fingerprint": np.array(manifest["fingerprint"]),
    }
    t_250 = results[case_ids[0]]["t_250hz_s"]
    for i in case_ids:
        if not np.array_equal(results[i]["t_250hz_s"], t_250):
            raise RuntimeError(f"case {i}: raw sample instants differ from case {case_ids[0]}")
    arrays["t_250hz_s"] = np.asarray(t_250, dtype=np.float64)
    for name, spec in ARRAYS.items():
        if name in arrays:
            continue
        arrays[name] = np.stack([np.asarray(results[i][name]) for i in case_ids]).astype(
            spec.dtype, copy=False)
    return arrays


def _check_shard(path: Path, entry: dict[str, Any], fingerprint: str | None,
                 expected_format: str = FORMAT) -> dict[str, np.ndarray]:
    """Load a shard and check its format, keys, dtypes, shapes and case ids.

    Raises:
        RigDatasetError: naming ``path``, for any problem.
    """
    if not path.is_file():
        raise RigDatasetError(path, "shard is missing")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise RigDatasetError(path, f"shard is corrupt or unreadable ({exc})") from exc
    fmt = str(arrays["format"]) if "format" in arrays else None
    if fmt != expected_format:
        raise RigDatasetError(path, f"shard format is {fmt!r}, expected {expected_format!r}")
    missing = sorted(set(ARRAYS) - set(arrays))
    extra = sorted(set(arrays) - set(ARRAYS))
    if missing or extra:
        raise RigDatasetError(path, f"shard arrays differ from the format (missing {missing}, "
                                    f"unexpected {extra})")
    if fingerprint is not None and str(arrays["fingerprint"]) != fingerprint:
        raise RigDatasetError(path, "shard belongs to another dataset (fingerprint differs)")
    if arrays["case_id"].tolist() != list(entry["case_ids"]):
        raise RigDatasetError(path, "shard's case ids differ from the manifest's")
    n = len(entry["case_ids"])
    sizes = {"case": n, "n_250hz": arrays["t_250hz_s"].shape[0] if
             arrays["t_250hz_s"].ndim == 1 else -1,
             "n_20hz": arrays["t_20hz_s"].shape[-1] if arrays["t_20hz_s"].ndim == 2 else -1}
    for name, spec in ARRAYS.items():
        arr = arrays[name]
        dtype_ok = arr.dtype.kind == "U" if spec.dtype == "str" else arr.dtype == spec.dtype
        shape = tuple(sizes[s] for s in spec.shape)
        if not dtype_ok or arr.shape != shape:
            raise RigDatasetError(path, f"array {name!r} has dtype {arr.dtype} and shape "
                                        f"{arr.shape}, expected {spec.dtype} {shape}")
    return arrays


@dataclass(frozen=True)
class GenerationSummary:
    """What one :func:`generate_rig_dataset` call did.

    Attributes:
        directory: the dataset folder.
        n_cases: cases in the dataset.
        generated_shards: shard files simulated and written by this call.
        kept_shards: shard files kept from an earlier call.
        generated_cases: cases simulated by this call.
        wall_s: wall-clock time of the call, in s.
        simulate_s: summed simulation time of the generated cases (all workers), in s.
        workers: worker processes used (1: simulated in the calling process).
    """

    directory: Path
    n_cases: int
    generated_shards: list[str]
    kept_shards: list[str]
    generated_cases: int
    wall_s: float
    simulate_s: float
    workers: int

    @property
    def cases_per_s(self) -> float:
        """Generated cases per second of wall-clock time (NaN if nothing was generated)."""
        return self.generated_cases / self.wall_s if self.generated_cases else math.nan


def _default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def generate_rig_dataset(
    out_dir: str | Path,
    seed: int,
    *,
    workers: int | None = None,
    forces: int = 150,
    frictions: int = 20,
    duration_s: float = 6.5,
    shard_size: int = 100,
    progress: ProgressFn | None = None,
    overwrite: bool = False,
) -> GenerationSummary:
    """Simulate the rig grid into ``out_dir`` (created if needed), resuming an earlier run.

    Args:
        out_dir: the dataset folder.
        seed: the dataset's seed (>= 0); with the grid it fixes every case's randomization
            and noise (see the module docstring).
        workers: worker processes (default: the CPUs this process may run on, as
            :func:`os.cpu_count` on an unrestricted machine); 1 simulates in this process.
        forces: normal-force values of the grid (the paper: 150).
        frictions: friction values of the grid (the paper: 20).
        duration_s: length of each case's record, in s (the rig's default: 6.5 s, which
            holds the hold phase (1-2.5 s), onset, the slide (up to 2.5 s) and at least 1 s
            of stillness after it; 130 samples at 20 Hz, as long as an experimental instance).
        shard_size: cases per shard file.
        progress: called as ``progress(completed_cases, total_cases)``, first with the cases
            kept from an earlier run, then after every simulated case; see
            :class:`~bt_assembly.workers.ProgressBar`. An exception raised in it stops the run
            like an interrupt.
        overwrite: replace a dataset with other parameters found in ``out_dir`` (only its
            manifest and shard files are deleted) instead of raising.

    Returns:
        What was generated and kept, with timings.

    Raises:
        ValueError: an invalid argument.
        RigDatasetMismatchError: ``out_dir`` holds a dataset with other parameters and
            ``overwrite`` is False.
        RuntimeError: a case failed to simulate (its id and parameters in the message); the
            shards completed before it are kept.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    seed = int(seed)
    if shard_size < 1:
        raise ValueError(f"shard_size must be >= 1, got {shard_size}")
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    workers = _default_workers() if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    start = time.perf_counter()
    directory = Path(out_dir)
    directory.mkdir(parents=True, exist_ok=True)
    for stale in directory.glob(".*.tmp-*"):
        with contextlib.suppress(OSError):
            stale.unlink()
    manifest, cases = _plan(seed, forces, frictions, float(duration_s), shard_size)
    old = _read_existing_manifest(directory)
    if old is not None:
        diffs = _differences(old, manifest)
        if diffs and not overwrite:
            raise RigDatasetMismatchError(directory / MANIFEST_NAME, diffs)
        if diffs:
            for path in directory.glob("shard_*.npz"):
                path.unlink()
            (directory / MANIFEST_NAME).unlink()
            old = None
    known = {e["file"]: e.get("sha256") for e in old["shards"]} if old else {}
    todo: list[dict[str, Any]] = []
    kept: list[str] = []
    foreign: list[str] = []
    for entry in manifest["shards"]:
        path = directory / entry["file"]
        verdict = "regenerate"
        if path.is_file():
            verdict = _keep_shard(path, entry, known.get(entry["file"]), manifest["fingerprint"])
        if verdict == "keep":
            entry["sha256"] = known.get(entry["file"]) or _sha256(path)
            kept.append(entry["file"])
        else:
            todo.append(entry)
            if verdict == "foreign":
                foreign.append(entry["file"])
    if foreign and old is None and not overwrite:
        raise RigDatasetMismatchError(directory, [
            f"{', '.join(foreign)} belong to another dataset and there is no {MANIFEST_NAME}"])
    if overwrite:
        for path in directory.glob("shard_*.npz"):
            if path.name not in kept:
                path.unlink()
    manifest["complete"] = not todo
    _write_manifest(directory, manifest)
    total = manifest["n_cases"]
    done = total - sum(len(e["case_ids"]) for e in todo)
    if progress is not None:
        progress(done, total)

    results: dict[int, dict[str, Any]] = {}
    owner = {i: e for e in todo for i in e["case_ids"]}
    remaining = {e["file"]: len(e["case_ids"]) for e in todo}
    generated: list[str] = []
    simulate_s = 0.0

    def finish(case_id: int, result: dict[str, Any]) -> None:
        nonlocal done, simulate_s
        results[case_id] = result
        simulate_s += result.pop("wall_s")
        entry = owner[case_id]
        remaining[entry["file"]] -= 1
        if remaining[entry["file"]] == 0:
            arrays = _shard_arrays(manifest, entry["case_ids"], cases, results)
            path = directory / entry["file"]
            _atomic_write(path, lambda f: np.savez_compressed(f, **arrays))
            entry["sha256"] = _sha256(path)
            generated.append(entry["file"])
            for i in entry["case_ids"]:
                del results[i]
            manifest["complete"] = len(generated) == len(todo)
            _write_manifest(directory, manifest)
        done += 1
        if progress is not None:
            progress(done, total)

    case_ids = [i for e in todo for i in e["case_ids"]]
    workers = max(1, min(workers, len(case_ids)))
    if workers == 1:
        for i in case_ids:
            finish(i, _run_case(i, cases[i], duration_s))
    else:
        _run_pool(case_ids, cases, duration_s, workers, finish)
    return GenerationSummary(directory=directory, n_cases=total, generated_shards=generated,
                             kept_shards=kept, generated_cases=len(case_ids),
                             wall_s=time.perf_counter() - start, simulate_s=simulate_s,
                             workers=workers)


def _run_case(case_id: int, item: tuple[RigCase, int], duration_s: float) -> dict[str, Any]:
    try:
        return _simulate(item[0], item[1], duration_s)
    except Exception as exc:
        raise RuntimeError(f"rig case {case_id} (normal_force_n={item[0].normal_force_n}, "
                           f"mu={item[0].mu}, noise_seed={item[1]}) failed: {exc}") from exc


def _run_pool(case_ids: Sequence[int], cases: Sequence[tuple[RigCase, int]],
              duration_s: float, workers: int,
              finish: Callable[[int, dict[str, Any]], None]) -> None:
    """Simulate ``case_ids`` in a process pool, handing results to ``finish`` in the parent.

    At most ``4 * workers`` cases are in flight, so results arrive close to submission order
    and few finished cases wait in memory for the rest of their shard.
    """
    with process_pool(workers) as pool:
        run_bounded(lambda i: pool.submit(_run_case, i, cases[i], duration_s), case_ids,
                    4 * workers, finish)


def _read_existing_manifest(directory: Path) -> dict[str, Any] | None:
    path = directory / MANIFEST_NAME
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise RigDatasetError(path, f"manifest is unreadable ({exc}); delete the folder and "
                                    "generate it again") from exc
    if not isinstance(manifest, dict):
        raise RigDatasetError(path, "manifest is not a JSON object")
    return manifest


def _keep_shard(path: Path, entry: dict[str, Any], known_sha256: str | None,
                fingerprint: str) -> str:
    """Whether an existing shard file can stay (see "Resuming" in the module docstring).

    Returns:
        ``"keep"``; ``"regenerate"`` (corrupt, or not the manifest's); or ``"foreign"``: a
        readable shard of another dataset, with no manifest entry to say it is ours.
    """
    if known_sha256 is not None:
        return "keep" if _sha256(path) == known_sha256 else "regenerate"
    try:
        arrays = _check_shard(path, entry, None)
    except RigDatasetError:
        return "regenerate"
    return "keep" if str(arrays["fingerprint"]) == fingerprint else "foreign"


@dataclass(frozen=True)
class RigDataset:
    """A loaded rig dataset: every array of :data:`ARRAYS`, concatenated over the shards.

    Rows are cases in case-id order; ``n`` cases, ``m`` samples at 20 Hz, ``r`` at 250 Hz.

    Attributes:
        directory: the folder it was loaded from.
        manifest: the parsed ``manifest.json``.
        case_id: grid case ids, shape (n,), int64.
        normal_force_n: set press force, shape (n,), in N.
        mu: static friction coefficient, shape (n,).
        noise_seed: load-cell noise seeds, shape (n,), int64.
        onset_s: slip onset, shape (n,), in s (NaN: never slipped).
        n_slip_events: stuck -> sliding transitions, shape (n,), int32.
        contact_loss_fraction: low-force chatter measure, shape (n,).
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
    n_slip_events: np.ndarray = field(repr=False)
    contact_loss_fraction: np.ndarray = field(repr=False)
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

    def rig_case(self, index: int) -> tuple[RigCase, int]:
        """The ``(case, noise_seed)`` of row ``index``, to re-simulate it with
        :func:`~bt_assembly.sim.rig.simulate_rig_case`."""
        params = {name: values[index].item() for name, values in self.parameters.items()
                  if name not in ("case_id", "force_index", "mu_index")}
        return case_from_parameters(params)


def load_rig_dataset(directory: str | Path, *, verify: bool = True) -> RigDataset:
    """Load a dataset written by :func:`generate_rig_dataset`.

    Args:
        directory: the dataset folder.
        verify: check every shard's SHA-256 against the manifest (reading is checked
            regardless: format, keys, dtypes, shapes, case ids, zip CRCs).

    Returns:
        The dataset.

    Raises:
        RigDatasetError: the manifest is missing, unreadable or of another format, or a shard
            is missing, corrupt, of another format or does not match the manifest (the message
            names the file).
    """
    directory = Path(directory)
    path = directory / MANIFEST_NAME
    if not path.is_file():
        raise RigDatasetError(path, "no rig dataset manifest here")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise RigDatasetError(path, f"manifest is unreadable ({exc})") from exc
    fmt = manifest.get("format") if isinstance(manifest, dict) else None
    if fmt != FORMAT:
        raise RigDatasetError(path, f"format is {fmt!r}; this bt-assembly reads {FORMAT!r}")
    for entry in manifest["shards"]:
        if entry.get("sha256") is None:
            raise RigDatasetError(
                directory / entry["file"],
                "shard not generated yet: the dataset is incomplete; run "
                "generate_rig_dataset with the same parameters to finish it")
    parts: dict[str, list[np.ndarray]] = {name: [] for name in ARRAYS}
    t_250: np.ndarray | None = None
    for entry in manifest["shards"]:
        shard = directory / entry["file"]
        if verify and shard.is_file() and _sha256(shard) != entry["sha256"]:
            raise RigDatasetError(shard, "shard is corrupt: its SHA-256 differs from the "
                                         "manifest's")
        arrays = _check_shard(shard, entry, manifest.get("fingerprint"))
        if t_250 is None:
            t_250 = arrays["t_250hz_s"]
        elif not np.array_equal(t_250, arrays["t_250hz_s"]):
            raise RigDatasetError(shard, "raw sample instants differ from the first shard's")
        if parts["t_20hz_s"] and arrays["t_20hz_s"].shape[1] != parts["t_20hz_s"][0].shape[1]:
            raise RigDatasetError(shard, "20 Hz length differs from the first shard's")
        for name, spec in ARRAYS.items():
            if "case" in spec.shape:
                parts[name].append(arrays[name])
    joined = {name: np.concatenate(parts[name]) for name, spec in ARRAYS.items()
              if "case" in spec.shape}
    columns = manifest["case_parameters"]
    parameters = {name: np.asarray(values) for name, values in columns.items()}
    if not np.array_equal(parameters["case_id"], joined["case_id"]):
        raise RigDatasetError(path, "case ids of the shards differ from case_parameters'")
    assert t_250 is not None
    return RigDataset(directory=directory, manifest=manifest, t_250hz_s=t_250,
                      parameters=parameters, **joined)
