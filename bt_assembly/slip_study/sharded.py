"""Generating a sharded slip dataset: planning, simulating in a pool, writing, resuming.

What every simulated slip set (:mod:`.datasets`, :mod:`.experimental`) does the same way to
make its folder (the format: :mod:`.shard_format`). A dataset module gives
:func:`generate_sharded` its :class:`~.shard_format.ShardFormat` and a :class:`ShardPlan`: the
manifest (:func:`plan_manifest` from its ``generator`` fields and per-case parameters), the
function that simulates one case and the per-case arrays its plan already knows.

Generating and resuming
    Cases are simulated in a :func:`~bt_assembly.workers.process_pool` (or in this process
    for one worker); results come back to the parent, which stacks and writes each shard
    once its last case is in. Shards are written to a temporary name in the same folder and
    moved into place with :func:`os.replace` (atomic), and the manifest is rewritten the same
    way after each shard, so an interrupted run leaves only complete shards. Re-running with
    the same parameters keeps every shard whose SHA-256 matches the manifest (or, for a shard
    written just before an interruption and not yet in the manifest, that loads cleanly and
    carries the dataset's fingerprint and case ids) and generates the rest. Different
    parameters raise the format's mismatch error naming each difference, unless
    ``overwrite=True``. The archives' bytes carry zip timestamps, so a regenerated shard has a
    new SHA-256 but the same arrays. Two generators must not write the same folder at once
    (there is no lock).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bt_assembly.slip_study.shard_format import (
    MANIFEST_NAME,
    ShardedDatasetError,
    ShardFormat,
    atomic_write,
    check_shard,
    sha256_file,
    write_manifest,
)
from bt_assembly.workers import ProgressFn, process_pool, run_bounded

#: Versions whose change invalidates existing shards (the others are only recorded).
COMPARED_VERSIONS = ("bt_assembly", "mujoco")


@dataclass(frozen=True)
class ShardPlan:
    """A planned dataset: its manifest and how to simulate and stack its cases.

    Attributes:
        manifest: from :func:`plan_manifest` (shard hashes still ``None``).
        task: simulates one case, ``task(*args(case_id))``, in a worker process (so a
            module-level function): a mapping of the per-case arrays (float64 is fine: they
            are cast to the format's dtypes) and ``wall_s``, its simulation time.
        args: the task's arguments for a case id (picklable).
        columns: a shard's per-case arrays known from the plan (its case ids given), in
            member order: ``case_id`` and the case parameters the format stores.
    """

    manifest: dict[str, Any]
    task: Callable[..., dict[str, Any]]
    args: Callable[[int], tuple[Any, ...]]
    columns: Callable[[Sequence[int]], dict[str, np.ndarray]]


@dataclass(frozen=True)
class GenerationSummary:
    """What one generating call (:func:`generate_sharded`) did.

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


def validated_seed(seed: Any) -> int:
    """``seed`` as an int, or ValueError unless it is an integer >= 0."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return int(seed)


def validated_workers(workers: int | None) -> int:
    """``workers``, by default the CPUs this process may run on; ValueError below 1."""
    workers = default_workers() if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    return workers


def default_workers() -> int:
    """The CPUs this process may run on (:func:`os.cpu_count` where that is unknown)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def versions() -> dict[str, str]:
    """The versions a manifest records (:data:`COMPARED_VERSIONS` among them)."""
    import mujoco

    import bt_assembly

    return {"bt_assembly": bt_assembly.__version__, "mujoco": mujoco.__version__,
            "numpy": np.__version__, "python": ".".join(map(str, sys.version_info[:3]))}


def plan_manifest(fmt: ShardFormat, seed: int, generator: dict[str, Any],
                  columns: dict[str, list[Any]], shard_size: int) -> dict[str, Any]:
    """The manifest of a planned dataset, shard hashes ``None`` and ``complete`` False.

    Args:
        fmt: the format.
        seed: the dataset's seed.
        generator: the dataset's generating parameters (compared on a re-run).
        columns: every per-case parameter, name -> one value per case (``case_id`` first).
        shard_size: cases per shard.
    """
    found = versions()
    source = {"format": fmt.name, "seed": seed, "generator": generator,
              "versions": {k: found[k] for k in COMPARED_VERSIONS},
              "case_parameters": columns}
    fingerprint = hashlib.sha256(json.dumps(source, sort_keys=True).encode()).hexdigest()
    n = len(columns["case_id"])
    shards = [{"file": f"shard_{s:05d}.npz",
               "case_ids": list(range(start, min(start + shard_size, n))),
               "sha256": None}
              for s, start in enumerate(range(0, n, shard_size))]
    return {
        "format": fmt.name,
        "seed": seed,
        "generator": generator,
        "versions": found,
        "fingerprint": fingerprint,
        "n_cases": n,
        "complete": False,
        "arrays": {name: {"dtype": spec.dtype, "shape": list(spec.shape), "doc": spec.doc}
                   for name, spec in fmt.arrays.items()},
        "shards": shards,
        "case_parameters": columns,
    }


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
    for key in COMPARED_VERSIONS:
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


def _shard_arrays(fmt: ShardFormat, plan: ShardPlan, case_ids: Sequence[int],
                  results: dict[int, dict[str, Any]]) -> dict[str, np.ndarray]:
    """Stack one shard's per-case results into the format's arrays, in member order."""
    arrays: dict[str, np.ndarray] = dict(plan.columns(case_ids))
    arrays["format"] = np.array(fmt.name)
    arrays["fingerprint"] = np.array(plan.manifest["fingerprint"])
    for name, spec in fmt.arrays.items():
        if name in arrays or "case" in spec.shape:
            continue
        shared = results[case_ids[0]][name]
        for i in case_ids:
            if not np.array_equal(results[i][name], shared):
                raise RuntimeError(f"case {i}: {name} differs from case {case_ids[0]}")
        arrays[name] = np.asarray(shared, dtype=spec.dtype)
    for name, spec in fmt.arrays.items():
        if name not in arrays:
            arrays[name] = np.stack([np.asarray(results[i][name]) for i in case_ids]).astype(
                spec.dtype, copy=False)
    order = [*fmt.leading, *(name for name in fmt.arrays if name not in fmt.leading)]
    return {name: arrays[name] for name in order}


def _read_existing_manifest(fmt: ShardFormat, directory: Path) -> dict[str, Any] | None:
    path = directory / MANIFEST_NAME
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise fmt.error(path, f"manifest is unreadable ({exc}); delete the folder and "
                              "generate it again") from exc
    if not isinstance(manifest, dict):
        raise fmt.error(path, "manifest is not a JSON object")
    return manifest


def _keep_shard(fmt: ShardFormat, path: Path, entry: dict[str, Any],
                known_sha256: str | None, fingerprint: str) -> str:
    """Whether an existing shard file can stay ("Generating and resuming", module docstring).

    Returns:
        ``"keep"``; ``"regenerate"`` (corrupt, or not the manifest's); or ``"foreign"``: a
        readable shard of another dataset, with no manifest entry to say it is ours.
    """
    if known_sha256 is not None:
        return "keep" if sha256_file(path) == known_sha256 else "regenerate"
    try:
        arrays = check_shard(fmt, path, entry, None)
    except ShardedDatasetError:
        return "regenerate"
    return "keep" if str(arrays["fingerprint"]) == fingerprint else "foreign"


def _shards_to_generate(fmt: ShardFormat, directory: Path, manifest: dict[str, Any],
                        overwrite: bool) -> tuple[list[dict[str, Any]], list[str]]:
    """Compare the folder with the planned ``manifest``: the shard entries still to generate
    and the files kept (their hashes filled in); stale files removed where allowed."""
    old = _read_existing_manifest(fmt, directory)
    if old is not None:
        diffs = _differences(old, manifest)
        if diffs and not overwrite:
            raise fmt.mismatch(directory / MANIFEST_NAME, diffs)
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
            verdict = _keep_shard(fmt, path, entry, known.get(entry["file"]),
                                  manifest["fingerprint"])
        if verdict == "keep":
            entry["sha256"] = known.get(entry["file"]) or sha256_file(path)
            kept.append(entry["file"])
        else:
            todo.append(entry)
            if verdict == "foreign":
                foreign.append(entry["file"])
    if foreign and old is None and not overwrite:
        raise fmt.mismatch(directory, [
            f"{', '.join(foreign)} belong to another dataset and there is no {MANIFEST_NAME}"])
    if overwrite:
        for path in directory.glob("shard_*.npz"):
            if path.name not in kept:
                path.unlink()
    return todo, kept


def generate_sharded(fmt: ShardFormat, out_dir: str | Path, plan: Callable[[], ShardPlan], *,
                     workers: int, progress: ProgressFn | None = None,
                     overwrite: bool = False) -> GenerationSummary:
    """Simulate a planned dataset into ``out_dir`` (created if needed), resuming an earlier
    run (module docstring).

    Args:
        fmt: the dataset's format.
        out_dir: the dataset folder.
        plan: makes the :class:`ShardPlan` (called once the folder exists).
        workers: worker processes (validated by the caller); 1 simulates in this process.
        progress: called as ``progress(completed_cases, total_cases)``, first with the cases
            kept from an earlier run, then after every simulated case; see
            :class:`~bt_assembly.workers.ProgressBar`. An exception raised in it stops the run
            like an interrupt.
        overwrite: replace a dataset with other parameters found in ``out_dir`` (only its
            manifest and shard files are deleted) instead of raising.

    Raises:
        ShardedDatasetMismatchError: ``fmt.mismatch``, when ``out_dir`` holds a dataset with
            other parameters and ``overwrite`` is False.
        RuntimeError: a case failed to simulate (the task's message); the shards completed
            before it are kept.
    """
    start = time.perf_counter()
    directory = Path(out_dir)
    directory.mkdir(parents=True, exist_ok=True)
    for stale in directory.glob(".*.tmp-*"):
        with contextlib.suppress(OSError):
            stale.unlink()
    planned = plan()
    manifest = planned.manifest
    todo, kept = _shards_to_generate(fmt, directory, manifest, overwrite)
    manifest["complete"] = not todo
    write_manifest(directory, manifest)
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
            arrays = _shard_arrays(fmt, planned, entry["case_ids"], results)
            path = directory / entry["file"]
            atomic_write(path, lambda f: np.savez_compressed(f, **arrays))
            entry["sha256"] = sha256_file(path)
            generated.append(entry["file"])
            for i in entry["case_ids"]:
                del results[i]
            manifest["complete"] = len(generated) == len(todo)
            write_manifest(directory, manifest)
        done += 1
        if progress is not None:
            progress(done, total)

    case_ids = [i for e in todo for i in e["case_ids"]]
    workers = max(1, min(workers, len(case_ids)))
    if workers == 1:
        for i in case_ids:
            finish(i, planned.task(*planned.args(i)))
    else:
        with process_pool(workers) as pool:
            run_bounded(lambda i: pool.submit(planned.task, *planned.args(i)), case_ids,
                        fmt.in_flight_per_worker * workers, finish)
    return GenerationSummary(directory=directory, n_cases=total, generated_shards=generated,
                             kept_shards=kept, generated_cases=len(case_ids),
                             wall_s=time.perf_counter() - start, simulate_s=simulate_s,
                             workers=workers)
