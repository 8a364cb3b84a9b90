"""A zoo domain's set on disk: generated in shards, read back as :class:`SlipTrace` lists.

:func:`generate_domain_set` draws every case of a domain (:data:`~.DOMAINS`), simulates them in
a process pool (:func:`~.scenario.run_case`) and writes them with the sharded-dataset machinery
(:mod:`bt_assembly.slip_study.sharded`: seeded, resumable, hashed, ``allow_pickle=False``);
:func:`load_domain_set` checks and reads a folder back.

Randomization
    Case ``i`` of domain ``d`` is drawn from ``numpy.random.default_rng([seed, d.index, i])``
    (:data:`~.DOMAINS`' ``index``: load_ramp 0, bursts 1, vibration 2, disturbed_hold 3), so
    it depends only on the seed and its id, not on the set's size, the shard size or the
    workers. Every drawn parameter (mechanics ``mech_*``, sensor ``sensor_*``, the domain's
    scenario, the schedule as JSON) is a column of the manifest's ``case_parameters``; the
    simulation's outcomes (onset, events, visibility, ...) are per-case shard arrays.

Folder layout (format ``"bt-assembly-slip-domain/1"``)
    :mod:`bt_assembly.slip_study.shard_format`'s: ``manifest.json`` (its ``generator`` names
    the domain) and ``shard_00000.npz`` ... of :data:`ARRAYS`. Traces have their own lengths
    (6-20 s): every 20 Hz array is padded to the longest trace the domain allows (20 s, 401
    samples) and ``n_samples`` says how many are real; padding is NaN (0 for the disturbance
    codes; the instants go on at 20 Hz). The format has no raw stream: ``t_250hz_s`` is empty
    (the shared shard checks read its length).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..shard_format import (
    ArraySpec,
    ShardedDatasetError,
    ShardedDatasetMismatchError,
    ShardFormat,
    load_sharded,
)
from ..sharded import (
    GenerationSummary,
    ShardPlan,
    generate_sharded,
    plan_manifest,
    validated_seed,
    validated_workers,
)
from ..traces import SAMPLE_RATE_HZ, SlipTrace
from . import DOMAINS, Domain
from .grasp_model import DT_S
from .scenario import INVISIBLE_BELOW, MAX_DURATION_S, SLIP_SPEED_M_S, CaseSpec, run_case

#: The format name and version written into the manifest and every shard.
FORMAT = "bt-assembly-slip-domain/1"
#: The longest trace's samples at 20 Hz (the padded length of every 20 Hz array).
MAX_SAMPLES = round(MAX_DURATION_S * SAMPLE_RATE_HZ) + 1

_F32 = ("case", "n_20hz")
#: The arrays of every shard.
ARRAYS: dict[str, ArraySpec] = {
    "case_id": ArraySpec("int64", ("case",), "case id in the domain's set"),
    "n_samples": ArraySpec("int64", ("case",), "real 20 Hz samples of the case (the rest "
                                                "is padding)"),
    "onset_s": ArraySpec("float64", ("case",), "first slip sample's instant, s; NaN: none"),
    "n_slip_events": ArraySpec("int32", ("case",), "runs of slip samples (runs closer than "
                                                    "0.5 s merged)"),
    "n_invisible_events": ArraySpec("int32", ("case",),
                                    f"events whose visibility_hint is < {INVISIBLE_BELOW}"),
    "visibility_hint": ArraySpec("float64", ("case",),
                                 "first event: largest noiseless change in the 1 s from "
                                 "onset against the 0.5 s before, in noise stds; NaN: none"),
    "slip_signature_snr": ArraySpec("float64", ("case",),
                                    "first event: largest noiseless difference to the same "
                                    "case with unbreakable friction, in the 1 s from onset, "
                                    "in noise stds; NaN: none"),
    "n_breakaways": ArraySpec("int32", ("case",), "stick -> slip transitions at 1 kHz"),
    "max_slide_m": ArraySpec("float64", ("case",), "largest slide distance, m"),
    "disturbance_scale": ArraySpec("float64", ("case",),
                                   "amplitude scale the disturbances were simulated at "
                                   "(disturbed_hold's no-slip retries; 1 elsewhere)"),
    "lost_contact": ArraySpec("bool", ("case",), "a pad lost contact at some step"),
    "t_20hz_s": ArraySpec("float64", _F32, "sample instants, s (k / 20)"),
    "force_20hz_n": ArraySpec("float32", _F32, "the load cell's 20 Hz stream, N"),
    "noiseless_20hz_n": ArraySpec("float32", _F32, "the stream without noise and "
                                                   "quantization, N"),
    "true_normal_20hz_n": ArraySpec("float32", _F32, "the instrumented finger(s)' true normal "
                                                     "force at the sample, N"),
    "tangential_20hz_n": ArraySpec("float32", _F32, "friction force carried by both pads at "
                                                    "the sample, N"),
    "rel_disp_20hz_m": ArraySpec("float32", _F32, "signed slide distance, m"),
    "rel_speed_20hz_m_s": ArraySpec("float32", _F32, "slide path in the 50 ms ending at the "
                                                     "sample / 50 ms, m/s"),
    "disturbance_20hz": ArraySpec("uint8", _F32, "disturbance code (traces.DISTURBANCES)"),
    "t_250hz_s": ArraySpec("float64", ("n_250hz",), "empty: this format has no raw stream"),
    "format": ArraySpec("str", (), "the format name, FORMAT"),
    "fingerprint": ArraySpec("str", (), "SHA-256 of the set's parameters (the manifest's "
                                        "'fingerprint')"),
}
#: The per-case outcomes of the simulation (shard arrays that are not 20 Hz series).
OUTCOMES = ("onset_s", "n_slip_events", "n_invisible_events", "visibility_hint",
            "slip_signature_snr", "n_breakaways", "max_slide_m", "disturbance_scale",
            "lost_contact")
_SERIES = ("t_20hz_s", "force_20hz_n", "noiseless_20hz_n", "true_normal_20hz_n",
           "tangential_20hz_n", "rel_disp_20hz_m", "rel_speed_20hz_m_s", "disturbance_20hz")


class DomainSetError(ShardedDatasetError):
    """A slip-domain folder is missing, incomplete, corrupt or of another format.

    Attributes:
        path: the file (or folder) at fault.
    """


class DomainSetMismatchError(ShardedDatasetMismatchError, DomainSetError):
    """The target folder holds a slip-domain set generated with other parameters.

    Attributes:
        differences: one line per differing parameter.
    """

    NOUN = "a slip-domain set"


#: The domain sets' format for the sharded-dataset machinery.
SHARD_FORMAT = ShardFormat(
    name=FORMAT, arrays=ARRAYS, leading=("case_id", "n_samples", "format", "fingerprint",
                                         "t_250hz_s"),
    noun="slip-domain set", generate="generate_domain_set", error=DomainSetError,
    mismatch=DomainSetMismatchError, in_flight_per_worker=4)


def domain(name: str) -> Domain:
    """The domain called ``name``, or a ValueError naming the domains."""
    try:
        return DOMAINS[name]
    except KeyError:
        raise ValueError(f"unknown slip domain {name!r}; known: {', '.join(DOMAINS)}") \
            from None


def draw_case(name: str, seed: int, case_id: int) -> CaseSpec:
    """Case ``case_id`` of domain ``name`` for ``seed`` (module docstring)."""
    dom = domain(name)
    return dom.draw(np.random.default_rng([seed, dom.index, case_id]), case_id)


def _json_value(value: Any) -> Any:
    return value.item() if isinstance(value, np.generic) else value


def _plan(name: str, seed: int, cases: int, shard_size: int) -> ShardPlan:
    """The manifest (without shard hashes) and how to simulate each case."""
    dom = domain(name)
    specs = [draw_case(name, seed, i) for i in range(cases)]
    rows = [{k: _json_value(v) for k, v in spec.parameters().items()} for spec in specs]
    keys = list(rows[0])
    for row in rows:
        if list(row) != keys:
            raise RuntimeError(f"{name}: case parameters differ in their names between cases")
    columns = {"case_id": list(range(cases)), **{k: [row[k] for row in rows] for k in keys}}
    generator = {
        "domain": name, "description": dom.description, "cases": cases,
        "shard_size": shard_size, "internal_step_s": DT_S, "max_samples": MAX_SAMPLES,
        "randomization": f"{name}.draw_case(numpy.random.default_rng([seed, {dom.index}, "
                         "case_id]), case_id)",
    }

    def shard_columns(case_ids: Sequence[int]) -> dict[str, np.ndarray]:
        return {"case_id": np.asarray(case_ids, dtype=np.int64),
                "n_samples": np.array([specs[i].n_samples for i in case_ids], dtype=np.int64)}

    return ShardPlan(manifest=plan_manifest(SHARD_FORMAT, seed, generator, columns,
                                            shard_size),
                     task=_run_case, args=lambda i: (specs[i],), columns=shard_columns)


def _run_case(spec: CaseSpec) -> dict[str, Any]:
    """Simulate one case (in a worker): its arrays padded to :data:`MAX_SAMPLES`."""
    result = run_case(spec)
    n = spec.n_samples
    if n > MAX_SAMPLES:
        raise RuntimeError(f"{spec.domain} case {spec.case_id}: {n} samples, more than "
                           f"{MAX_SAMPLES}")
    for name in _SERIES:
        values = np.asarray(result[name])
        if name == "t_20hz_s":
            result[name] = np.arange(MAX_SAMPLES) / SAMPLE_RATE_HZ
            continue
        pad = 0 if name == "disturbance_20hz" else math.nan
        padded = np.full(MAX_SAMPLES, pad, dtype=values.dtype if pad == 0 else float)
        padded[:n] = values
        result[name] = padded
    result["t_250hz_s"] = np.zeros(0)
    return result


def generate_domain_set(name: str, out_dir: str | Path, seed: int, *, cases: int | None = None,
                        workers: int | None = None, shard_size: int = 50,
                        progress: Any = None, overwrite: bool = False) -> GenerationSummary:
    """Simulate domain ``name``'s set into ``out_dir`` (created if needed), resuming an
    earlier run with the same parameters.

    Args:
        name: a domain of :data:`~.DOMAINS`.
        out_dir: the set's folder.
        seed: the set's seed (>= 0).
        cases: cases in the set (default: the domain's ``default_cases``).
        workers: worker processes (default: the CPUs this process may run on); 1 simulates
            in this process.
        shard_size: cases per shard file.
        progress: ``progress(completed_cases, total_cases)``
            (:func:`~bt_assembly.slip_study.sharded.generate_sharded`).
        overwrite: replace a set of other parameters found in ``out_dir`` instead of raising.

    Returns:
        What was generated and kept, with timings.

    Raises:
        ValueError: an unknown domain or an invalid argument.
        DomainSetMismatchError: ``out_dir`` holds a set with other parameters and
            ``overwrite`` is False.
        RuntimeError: a case failed to simulate (its domain and id in the message).
    """
    dom = domain(name)
    seed = validated_seed(seed)
    cases = dom.default_cases if cases is None else cases
    if cases < 1:
        raise ValueError(f"cases must be >= 1, got {cases}")
    if shard_size < 1:
        raise ValueError(f"shard_size must be >= 1, got {shard_size}")
    workers = validated_workers(workers)
    return generate_sharded(SHARD_FORMAT, out_dir, lambda: _plan(name, seed, cases, shard_size),
                            workers=workers, progress=progress, overwrite=overwrite)


def _outcome(value: Any) -> Any:
    value = _json_value(value)
    return None if isinstance(value, float) and math.isnan(value) else value


def load_domain_set(directory: str | Path, *, verify: bool = True) -> list[SlipTrace]:
    """Load a set written by :func:`generate_domain_set`, one :class:`SlipTrace` per case.

    Each trace's ``params`` hold the case's drawn parameters (the manifest's columns) and its
    outcomes (:data:`OUTCOMES`; NaN as None); ``start`` is 0 (every trace starts with at least
    2 s of settled hold), ``slip_speed_m_s`` 1 mm/s.

    Args:
        directory: the set's folder.
        verify: check every shard's SHA-256 against the manifest (reading is checked
            regardless: format, keys, dtypes, shapes, case ids, zip CRCs).

    Raises:
        DomainSetError: the manifest is missing, unreadable or of another format, or a shard
            is missing, corrupt, of another format or does not match the manifest.
    """
    data = load_sharded(SHARD_FORMAT, directory, verify=verify)
    manifest = data["manifest"]
    name = manifest["generator"]["domain"]
    columns = manifest["case_parameters"]
    traces = []
    for row, case_id in enumerate(data["case_id"].tolist()):
        n = int(data["n_samples"][row])
        if not 0 < n <= MAX_SAMPLES:
            raise DomainSetError(Path(directory), f"case {case_id}: n_samples {n} outside "
                                                  f"[1, {MAX_SAMPLES}]")
        params = {key: values[row] for key, values in columns.items() if key != "case_id"}
        params.update({key: _outcome(data[key][row]) for key in OUTCOMES})
        traces.append(SlipTrace(
            domain=name, trace_id=int(case_id), t_s=data["t_20hz_s"][row, :n].copy(),
            force_n=data["force_20hz_n"][row, :n].astype(float),
            rel_speed_m_s=data["rel_speed_20hz_m_s"][row, :n].astype(float),
            rel_disp_m=data["rel_disp_20hz_m"][row, :n].astype(float),
            disturbance=data["disturbance_20hz"][row, :n].copy(),
            slip_speed_m_s=SLIP_SPEED_M_S, start=0, params=params))
    return traces
