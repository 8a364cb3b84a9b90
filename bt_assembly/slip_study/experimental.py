"""The "experimental" slip dataset: the xArm scene, block clamped, fingers slid along it.

The paper (section III-A2) clamped a 3-D printed block to the table, held it in the gripper at
four grip forces set by the gripper's position command, commanded the arm to move so that the
block slid in the fingers, and recorded 100 slip instances at 250 Hz, down-sampled to 20 Hz.
:func:`generate_experimental_dataset` does the same in :class:`~bt_assembly.sim.world.AssemblyWorld`
with contact and sensor parameters drawn from ranges the slip rig never uses
(:data:`EXPERIMENTAL_RANGES` against :data:`RIG_RANGES`), so that this set plays the role of the
paper's real data (README, "Slip detection"; the design notes are not shipped): never train
the reported simulation models on it, so that their scores on it measure the gap to another
setup. :func:`load_experimental_dataset` reads it back with the rig dataset's field names for
the 20 Hz traces, so training and evaluation code takes either set.

One instance: :mod:`.experimental_instance` (the world set-up, the approach, the aligned
record and its ground truth, the randomization of its parameters).

Grip levels
    Instance ``i``'s grip level is ``grip_levels_mm[i * levels // instances]``: consecutive
    blocks of ``instances / levels`` instances per level (25 each for the paper's 100 and 4),
    one shard per level by default.

Folder layout (format ``"bt-assembly-xarm/1"``): the sharded-dataset layout
(:mod:`bt_assembly.slip_study.shard_format`), as the rig dataset's: ``manifest.json`` (format,
seed, generator parameters, versions, fingerprint, per-shard case ids and SHA-256,
per-instance parameters as columns, the ranges used and the rig's, :data:`ARRAYS`), and
``shard_00000.npz`` ... written atomically, no object arrays
(``numpy.load(..., allow_pickle=False)``). Re-running with the same parameters keeps the
shards that match; other parameters raise :class:`ExperimentalDatasetMismatchError` unless
``overwrite=True``.

Here: the set's grip levels, arrays and manifest fields; one instance is
:mod:`.experimental_instance`'s, generating and resuming :mod:`.sharded`'s, the format's
checks and reading :mod:`.shard_format`'s.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from bt_assembly.slip_study import sharded
from bt_assembly.slip_study.datasets import ARRAYS as RIG_ARRAYS
from bt_assembly.slip_study.datasets import RigDatasetError, RigDatasetMismatchError
from bt_assembly.slip_study.experimental_instance import (
    CLAMP_MASS_KG,
    EXPERIMENTAL_RANGES,
    RIG_RANGES,
    SLIP_SPEED_M_S,
    ExperimentalInstance,
    draw_instance,
    simulate_experimental_instance,
)
from bt_assembly.slip_study.shard_format import (
    ArraySpec,
    ShardedDataset,
    ShardFormat,
    load_sharded,
)
from bt_assembly.slip_study.sharded import GenerationSummary, ShardPlan

#: The format name and version written into the manifest and every shard.
FORMAT = "bt-assembly-xarm/1"
#: The paper's four grip levels stand-in: closure past the block's faces, per jaw, in mm.
#: 2.1, 3.6, 4.7 and 6.1 N on the load cell during the hold (mean of 25 instances each, seed 0;
#: per-instance ranges 1.6-2.7, 3.0-4.1, 4.2-5.2, 5.4-6.8 N: the pads' spring and the cell's
#: offset are drawn): three within the rig's 0.02-5 N force range, the last the assembly
#: task's gentle grip (8.5 mm).
GRIP_LEVELS_MM = (3.0, 5.0, 6.5, 8.5)


class ExperimentalDatasetError(RigDatasetError):
    """An experimental dataset folder is missing, incomplete, corrupt or of another format.

    Attributes:
        path: the file (or folder) at fault (the message starts with it).
    """


class ExperimentalDatasetMismatchError(RigDatasetMismatchError, ExperimentalDatasetError):
    """The target folder holds an experimental dataset generated with other parameters.

    Attributes:
        differences: one line per differing parameter.
    """

    NOUN = "an experimental dataset"


#: The arrays of every shard (and of :class:`ExperimentalDataset`, concatenated along
#: ``case``). The 20 Hz names and meanings are the rig dataset's.
# fields with the rig's meaning reuse its specs, so the two formats cannot drift apart
ARRAYS: dict[str, ArraySpec] = {
    "case_id": ArraySpec("int64", ("case",), "instance id"),
    "grip_level_mm": ArraySpec("float64", ("case",),
                               "gripper closure past the block's faces, per jaw, in mm"),
    "mu": ArraySpec("float64", ("case",), "pad-block static friction coefficient"),
    "normal_force_n": ArraySpec("float64", ("case",),
                                "mean true normal force (left pad) during the hold, in N"),
    "noise_seed": ArraySpec("int64", ("case",),
                            "the world's reset seed (layout and load-cell noise)"),
    "onset_s": ArraySpec("float64", ("case",),
                         "first raw instant with rel speed > 1 mm/s, in s from the record's "
                         "start (4 ms resolution); NaN if the pads never slipped"),
    "clamp_creep_m": ArraySpec("float64", ("case",),
                               "largest displacement of the clamped block during the record, "
                               "in m"),
    "t_20hz_s": RIG_ARRAYS["t_20hz_s"],
    "force_20hz_n": RIG_ARRAYS["force_20hz_n"],
    "true_normal_20hz_n": ArraySpec("float32", ("case", "n_20hz"),
                                    "true normal force at the raw samples the 20 Hz outputs "
                                    "come from, in N"),
    "rel_disp_20hz_m": ArraySpec("float32", ("case", "n_20hz"),
                                 "block displacement relative to the pads since t = 0, "
                                 "along the slide, in m"),
    "rel_speed_20hz_m_s": RIG_ARRAYS["rel_speed_20hz_m_s"],
    "slip_20hz": ArraySpec("bool", ("case", "n_20hz"),
                           "relative-motion label: speed > 1 mm/s"),
    "t_250hz_s": RIG_ARRAYS["t_250hz_s"],
    "raw_250hz_n": RIG_ARRAYS["raw_250hz_n"],
    "true_normal_250hz_n": ArraySpec("float32", ("case", "n_250hz"),
                                     "true normal force (left pad touch sensor), in N"),
    "rel_disp_250hz_m": ArraySpec("float32", ("case", "n_250hz"),
                                  "rel_disp at 250 Hz, in m"),
    "rel_speed_250hz_m_s": ArraySpec("float32", ("case", "n_250hz"),
                                     "rel_speed at 250 Hz, in m/s"),
    "format": RIG_ARRAYS["format"],
    "fingerprint": RIG_ARRAYS["fingerprint"],
}

#: The experimental set's format for the sharded-dataset machinery.
SHARD_FORMAT = ShardFormat(
    name=FORMAT, arrays=ARRAYS,
    leading=("case_id", "grip_level_mm", "mu", "noise_seed", "t_250hz_s", "format",
             "fingerprint"),
    noun="experimental dataset", generate="generate_experimental_dataset",
    error=ExperimentalDatasetError, mismatch=ExperimentalDatasetMismatchError,
    in_flight_per_worker=2)


def _plan(seed: int, instances: int, grip_levels_mm: Sequence[float], shard_size: int,
          motion: dict[str, float]) -> ShardPlan:
    levels = [float(g) for g in grip_levels_mm]
    plan = [draw_instance(seed, i, levels[i * len(levels) // instances], **motion)
            for i in range(instances)]
    columns = {f.name: [getattr(p, f.name) for p in plan] for f in fields(ExperimentalInstance)}
    generator = {
        "instances": instances, "grip_levels_mm": levels, "shard_size": shard_size,
        **motion, "clamp_mass_kg": CLAMP_MASS_KG, "slip_speed_m_s": SLIP_SPEED_M_S,
        "grip_assignment": "grip_levels_mm[case_id * levels // instances]",
        "randomization": "draw_instance(seed, case_id, ...): numpy.random.default_rng("
                         "[seed, case_id]) over EXPERIMENTAL_RANGES",
        "ranges": {k: list(v) for k, v in EXPERIMENTAL_RANGES.items()},
        "rig_ranges": {k: list(v) for k, v in RIG_RANGES.items()},
    }

    def shard_columns(case_ids: Sequence[int]) -> dict[str, np.ndarray]:
        return {
            "case_id": np.asarray(case_ids, dtype=np.int64),
            "grip_level_mm": np.array([plan[i].grip_level_mm for i in case_ids]),
            "mu": np.array([plan[i].pad_mu_static for i in case_ids]),
            "noise_seed": np.array([plan[i].episode_seed for i in case_ids], dtype=np.int64),
        }

    manifest = sharded.plan_manifest(SHARD_FORMAT, seed, generator, columns, shard_size)
    return ShardPlan(manifest=manifest, task=_run_instance, args=lambda i: (plan[i],),
                     columns=shard_columns)


def _run_instance(instance: ExperimentalInstance) -> dict[str, Any]:
    try:
        return simulate_experimental_instance(instance)
    except Exception as exc:
        raise RuntimeError(f"experimental instance {instance.case_id} "
                           f"({asdict(instance)}) failed: {exc}") from exc


def generate_experimental_dataset(
    out_dir: str | Path,
    seed: int,
    *,
    instances: int = 100,
    grip_levels_mm: Sequence[float] = GRIP_LEVELS_MM,
    workers: int | None = None,
    hold_s: float = 3.0,
    slide_distance_m: float = 0.04,
    slide_speed_m_s: float = 0.025,
    tail_s: float = 0.5,
    grip_settle_s: float = 2.0,
    shard_size: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    overwrite: bool = False,
) -> GenerationSummary:
    """Simulate the experimental slip instances into ``out_dir`` (created if needed).

    Args:
        out_dir: the dataset folder.
        seed: the dataset's seed (>= 0).
        instances: slip instances (the paper: 100); a multiple of the number of grip levels.
        grip_levels_mm: the grip levels, closure past contact per jaw in mm (0 to 21).
        workers: worker processes (default: the CPUs available); 1 runs in this process.
        hold_s: stable grasp recorded before the move, in s.
        slide_distance_m: commanded TCP travel along the block, in m (0 to 0.05: the pads stay
            on the 0.15 m block).
        slide_speed_m_s: the move's peak speed (minimum-jerk), in m/s.
        tail_s: stillness recorded after the move, in s.
        grip_settle_s: settling after the gripper command, before the record, in s.
        shard_size: instances per shard (default: one grip level per shard).
        progress: called as ``progress(completed, total)``, first with the instances kept
            from an earlier run, then after each simulated one.
        overwrite: replace a dataset with other parameters instead of raising.

    Returns:
        What was generated and kept, with timings (:class:`GenerationSummary`).

    Raises:
        ValueError: an invalid argument.
        ExperimentalDatasetMismatchError: ``out_dir`` holds a dataset with other parameters.
        RuntimeError: an instance failed (its parameters in the message).
    """
    seed = sharded.validated_seed(seed)
    levels = [float(g) for g in grip_levels_mm]
    if not levels or any(not 0.0 <= g <= 21.0 for g in levels):
        raise ValueError(f"grip_levels_mm must be 1+ closures in 0..21 mm, got {levels}")
    if instances < 1 or instances % len(levels):
        raise ValueError(f"instances ({instances}) must be a positive multiple of the "
                         f"{len(levels)} grip levels")
    if not 0.0 < slide_distance_m <= 0.05:
        raise ValueError(f"slide_distance_m must be in (0, 0.05] m, got {slide_distance_m}")
    for name, value in (("hold_s", hold_s), ("slide_speed_m_s", slide_speed_m_s),
                        ("tail_s", tail_s), ("grip_settle_s", grip_settle_s)):
        if not value > 0:
            raise ValueError(f"{name} must be > 0, got {value}")
    shard_size = instances // len(levels) if shard_size is None else shard_size
    if shard_size < 1:
        raise ValueError(f"shard_size must be >= 1, got {shard_size}")
    workers = sharded.validated_workers(workers)
    motion = {"hold_s": float(hold_s), "slide_distance_m": float(slide_distance_m),
              "slide_speed_m_s": float(slide_speed_m_s), "tail_s": float(tail_s),
              "grip_settle_s": float(grip_settle_s)}
    return sharded.generate_sharded(SHARD_FORMAT, out_dir,
                            lambda: _plan(seed, instances, levels, shard_size, motion),
                            workers=workers, progress=progress, overwrite=overwrite)


@dataclass(frozen=True)
class ExperimentalDataset(ShardedDataset):
    """A loaded experimental dataset: the arrays of :data:`ARRAYS` over the shards.

    Rows are instances in id order; the fields every slip set has are
    :class:`~bt_assembly.slip_study.sharded.ShardedDataset`'s, with the rig dataset's names and
    meanings (:class:`~bt_assembly.slip_study.datasets.RigDataset`), so code reading
    ``t_20hz_s``, ``force_20hz_n``, ``rel_disp_20hz_m``, ``rel_speed_20hz_m_s``,
    ``slip_20hz``, ``onset_s``, ``mu`` or ``normal_force_n`` takes either set.
    ``parameters`` holds every per-instance parameter (:class:`ExperimentalInstance`).
    The set's own arrays: ``grip_level_mm``, ``clamp_creep_m``, ``rel_disp_250hz_m`` and
    ``rel_speed_250hz_m_s`` (:data:`ARRAYS`).
    """

    grip_level_mm: np.ndarray = field(repr=False, kw_only=True)
    clamp_creep_m: np.ndarray = field(repr=False, kw_only=True)
    rel_disp_250hz_m: np.ndarray = field(repr=False, kw_only=True)
    rel_speed_250hz_m_s: np.ndarray = field(repr=False, kw_only=True)

    def instance(self, index: int) -> ExperimentalInstance:
        """Row ``index``'s parameters, to re-simulate it with
        :func:`simulate_experimental_instance`."""
        return ExperimentalInstance(**{name: values[index].item()
                                       for name, values in self.parameters.items()})


def load_experimental_dataset(directory: str | Path, *, verify: bool = True
                              ) -> ExperimentalDataset:
    """Load a dataset written by :func:`generate_experimental_dataset`.

    Args:
        directory: the dataset folder.
        verify: check every shard's SHA-256 against the manifest (format, keys, dtypes,
            shapes, case ids and zip CRCs are checked regardless).

    Raises:
        ExperimentalDatasetError: the manifest is missing, unreadable or of another format, or
            a shard is missing, corrupt or does not match it (the message names the file).
    """
    return ExperimentalDataset(**load_sharded(SHARD_FORMAT, directory, verify=verify))
