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

Resuming, checks and loading
    The sharded-dataset machinery (:mod:`.sharded`): shards written atomically, a re-run with
    the same parameters keeps the shards that match and generates the rest, different
    parameters raise :class:`RigDatasetMismatchError` unless ``overwrite=True``; every shard
    is checked on loading.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from bt_assembly.sim.load_cell import LoadCellConfig
from bt_assembly.sim.rig import RigCase, simulate_rig_case
from bt_assembly.slip_study.shard_format import (
    ArraySpec,
    ShardedDataset,
    ShardedDatasetError,
    ShardedDatasetMismatchError,
    ShardFormat,
    load_sharded,
)
from bt_assembly.slip_study.sharded import (
    GenerationSummary,
    ShardPlan,
    generate_sharded,
    plan_manifest,
    validated_seed,
    validated_workers,
)
from bt_assembly.workers import ProgressFn

#: The format name and version written into the manifest and every shard.
FORMAT = "bt-assembly-rig/1"
#: The paper's normal-force range (first and last grid value), in N.
FORCE_RANGE_N = (0.02, 5.0)
#: The paper's friction-coefficient range (first and last grid value).
MU_RANGE = (0.2, 0.8)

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

class RigDatasetError(ShardedDatasetError):
    """A rig dataset folder is missing, incomplete, corrupt or of another format.

    Attributes:
        path: the file (or folder) at fault.
    """


class RigDatasetMismatchError(ShardedDatasetMismatchError, RigDatasetError):
    """The target folder holds a rig dataset generated with other parameters.

    Attributes:
        differences: one line per differing parameter.
    """

    NOUN = "a rig dataset"


#: The rig set's format for the sharded-dataset machinery.
SHARD_FORMAT = ShardFormat(
    name=FORMAT, arrays=ARRAYS,
    leading=("case_id", "normal_force_n", "mu", "noise_seed", "format", "fingerprint",
             "t_250hz_s"),
    noun="rig dataset", generate="generate_rig_dataset", error=RigDatasetError,
    mismatch=RigDatasetMismatchError, in_flight_per_worker=4)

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


def _plan(seed: int, forces: int, frictions: int, duration_s: float,
          shard_size: int) -> ShardPlan:
    """The manifest (without shard hashes) and how to simulate each case."""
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

    def shard_columns(case_ids: Sequence[int]) -> dict[str, np.ndarray]:
        return {
            "case_id": np.asarray(case_ids, dtype=np.int64),
            "normal_force_n": np.array([cases[i][0].normal_force_n for i in case_ids]),
            "mu": np.array([cases[i][0].mu for i in case_ids]),
            "noise_seed": np.array([cases[i][1] for i in case_ids], dtype=np.int64),
        }

    return ShardPlan(manifest=plan_manifest(SHARD_FORMAT, seed, generator, columns, shard_size),
                     task=_run_case, args=lambda i: (i, cases[i], duration_s),
                     columns=shard_columns)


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
        progress: ``progress(completed_cases, total_cases)`` after the kept shards and
            every simulated case (:func:`~bt_assembly.slip_study.sharded.generate_sharded`).
        overwrite: replace a dataset with other parameters found in ``out_dir`` instead of
            raising (:func:`~bt_assembly.slip_study.sharded.generate_sharded`).

    Returns:
        What was generated and kept, with timings.

    Raises:
        ValueError: an invalid argument.
        RigDatasetMismatchError: ``out_dir`` holds a dataset with other parameters and
            ``overwrite`` is False.
        RuntimeError: a case failed to simulate (its id and parameters in the message); the
            shards completed before it are kept.
    """
    seed = validated_seed(seed)
    if shard_size < 1:
        raise ValueError(f"shard_size must be >= 1, got {shard_size}")
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    workers = validated_workers(workers)
    return generate_sharded(
        SHARD_FORMAT, out_dir,
        lambda: _plan(seed, forces, frictions, float(duration_s), shard_size),
        workers=workers, progress=progress, overwrite=overwrite)


def _run_case(case_id: int, item: tuple[RigCase, int], duration_s: float) -> dict[str, Any]:
    try:
        return _simulate(item[0], item[1], duration_s)
    except Exception as exc:
        raise RuntimeError(f"rig case {case_id} (normal_force_n={item[0].normal_force_n}, "
                           f"mu={item[0].mu}, noise_seed={item[1]}) failed: {exc}") from exc


@dataclass(frozen=True)
class RigDataset(ShardedDataset):
    """A loaded rig dataset: every array of :data:`ARRAYS`, concatenated over the shards.

    Rows are cases in case-id order; ``n`` cases, ``m`` samples at 20 Hz, ``r`` at 250 Hz.
    The fields every slip set has are :class:`~bt_assembly.slip_study.sharded.ShardedDataset`'s
    (``case_id`` is the grid case id, ``normal_force_n`` the set press force); the rig's own:

    Attributes:
        n_slip_events: stuck -> sliding transitions, shape (n,), int32.
        contact_loss_fraction: low-force chatter measure, shape (n,).
    """

    n_slip_events: np.ndarray = field(repr=False, kw_only=True)
    contact_loss_fraction: np.ndarray = field(repr=False, kw_only=True)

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
    return RigDataset(**load_sharded(SHARD_FORMAT, directory, verify=verify))
