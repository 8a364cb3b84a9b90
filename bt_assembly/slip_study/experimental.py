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

One instance (``t = 0`` is the start of the record)
    1. A fresh world (``randomize=False``; layout from the instance's ``episode_seed``) with
       the instance's pad and load-cell parameters. The black block is *clamped*: its mass is
       set to :data:`CLAMP_MASS_KG` (inertia scaled) before the reset, so the table's friction
       (0.4 x 490 N) holds it against the pads' drag (under 25 N) the way a C-clamp's press
       would; the scene file is not changed. Its measured creep is recorded
       (``clamp_creep_m``, at most micrometres).
    2. Approach: TCP above the block's center at 0.06 m (0.2 m/s), down to the hold height
       (0.05 m/s), top-down at the block's yaw, the jaws pre-closed to 6 mm clear of the
       block's faces on the way; then the gripper closes the instance's grip
       level (mm past the block's faces, per jaw: :meth:`Gripper.command_closure`) and
       settles for ``grip_settle_s``.
    3. Record, aligned to an even 20 Hz output of the load cell so that raw sample ``j`` is at
       ``j / 250`` s and 20 Hz output ``k`` at ``k / 20`` s (raw index ``floor(12.5 k)``),
       exactly like the rig's records: ``0 <= t < hold_s`` stable grasp; at ``t = hold_s`` a
       straight-line TCP move of ``slide_distance_m`` along the block's long axis (sign drawn
       per instance), minimum-jerk profile with peak speed ``slide_speed_m_s``
       (:class:`~bt_assembly.sim.trajectory.CartesianMove`; duration ``1.875 d / v``); the arm's
       servos deflect until the pads' static friction breaks, then the pads slide along the
       clamped block; ``tail_s`` of stillness after the move.

Ground truth (every 4 ms, at the raw samples)
    - ``rel_disp``: the block's center in the TCP frame (:meth:`AssemblyWorld.block_in_tcp`)
      minus its value at ``t = 0``, projected on the direction opposite to the move: the
      block's displacement relative to the pads, positive as the fingers slide on.
    - ``rel_speed``: tangential block-pad speed at the left (load-cell) pad's face,
      :class:`~bt_assembly.sim.friction.BodySlipSpeed`, the measure the pads' friction switch
      uses.
    - ``onset_s``: the first raw instant with ``rel_speed > SLIP_SPEED_M_S`` (1 mm/s, the
      friction switch's and the rig's threshold), 4 ms resolution; NaN if never.
    - ``slip_20hz``: ``rel_speed_20hz_m_s > SLIP_SPEED_M_S``, as the rig's label.

Randomization
    Instance ``i`` draws from ``numpy.random.default_rng([seed, i])``, in this order:
    ``pad_mu_static``, ``pad_mu_kinetic_ratio``, ``pad_contact_timeconst_s``,
    ``pad_normal_stiffness_n_m``, ``load_cell_noise_std_n``, ``load_cell_offset_n`` (magnitude
    then sign), ``load_cell_bandwidth_hz`` (uniform within :data:`EXPERIMENTAL_RANGES`), the
    slide's sign, then ``episode_seed = int(rng.integers(2**31))`` (the layout and the load
    cell's noise). The grip level is ``grip_levels_mm[i * levels // instances]``: consecutive
    blocks of ``instances / levels`` instances per level (25 each for the paper's 100 and 4),
    one shard per level by default.

Folder layout (format ``"bt-assembly-xarm/1"``): like the rig dataset's
(:mod:`bt_assembly.slip_study.datasets`): ``manifest.json`` (format, seed, generator parameters,
versions, fingerprint, per-shard case ids and SHA-256, per-instance parameters as columns, the
ranges used and the rig's, :data:`ARRAYS`), and ``shard_00000.npz`` ... written atomically,
no object arrays (``numpy.load(..., allow_pickle=False)``). Re-running with the same
parameters keeps the shards whose SHA-256 matches the manifest; other parameters raise
:class:`ExperimentalDatasetMismatchError` unless ``overwrite=True``.

Size: the recording of one instance in the assembly world and the set's generation and
loading; its shard handling is :mod:`.datasets`' (to become one sharded-dataset module,
issue 17, item 5).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import time
import zipfile
import zlib
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from bt_assembly.sim.friction import BodySlipSpeed, pair_index
from bt_assembly.sim.rotations import top_down_rotation
from bt_assembly.sim.task_geometry import BLOCK_WIDTH_M, HOLD_HEIGHT_M
from bt_assembly.sim.trajectory import CartesianMove
from bt_assembly.sim.world import LOAD_CELL_PERIOD_S, AssemblyWorld
from bt_assembly.slip_study.datasets import (
    _COMPARED_VERSIONS,
    MANIFEST_NAME,
    ArraySpec,
    GenerationSummary,
    RigDatasetError,
    RigDatasetMismatchError,
    _atomic_write,
    _default_workers,
    _sha256,
    _versions,
    _write_manifest,
)
from bt_assembly.slip_study.datasets import ARRAYS as RIG_ARRAYS
from bt_assembly.workers import process_pool, run_bounded

#: The format name and version written into the manifest and every shard.
FORMAT = "bt-assembly-xarm/1"
#: The paper's four grip levels stand-in: closure past the block's faces, per jaw, in mm.
#: 2.1, 3.6, 4.7 and 6.1 N on the load cell during the hold (mean of 25 instances each, seed 0;
#: per-instance ranges 1.6-2.7, 3.0-4.1, 4.2-5.2, 5.4-6.8 N: the pads' spring and the cell's
#: offset are drawn): three within the rig's 0.02-5 N force range, the last the assembly
#: task's gentle grip (8.5 mm).
GRIP_LEVELS_MM = (3.0, 5.0, 6.5, 8.5)
#: Mass given to the clamped black block (kg, from 0.1): the table's friction holds it.
CLAMP_MASS_KG = 50.0
#: Relative speed above which the pads slide (m/s): the friction switch's and the rig's.
SLIP_SPEED_M_S = 1e-3
#: The clamped block.
BLOCK = "black"

#: The rig's ranges of the same quantities (``RigCase.randomized`` and ``rig_grid``; pad
#: stiffness log-uniform within x/1.5 of 5000 N/m), for comparison and tests.
RIG_RANGES: dict[str, tuple[float, float]] = {
    "pad_mu_static": (0.2, 0.8),
    "pad_mu_kinetic_ratio": (0.7, 0.95),
    "pad_contact_timeconst_s": (0.015, 0.03),
    "pad_normal_stiffness_n_m": (5000.0 / 1.5, 5000.0 * 1.5),
    "load_cell_noise_std_n": (0.005, 0.02),
    "load_cell_offset_n": (-0.05, 0.05),
    "load_cell_bandwidth_hz": (25.0, 60.0),
}
#: The experimental set's ranges (uniform), each disjoint from the rig's. The offset's range is
#: its magnitude (the sign is drawn). Rubber pads on PLA grip harder than the rig's pads and
#: lose more friction when sliding; the contact is stiffer; the cell is noisier, worse tared
#: and has a faster conditioner.
EXPERIMENTAL_RANGES: dict[str, tuple[float, float]] = {
    "pad_mu_static": (0.85, 1.0),
    "pad_mu_kinetic_ratio": (0.55, 0.68),
    "pad_contact_timeconst_s": (0.008, 0.012),
    "pad_normal_stiffness_n_m": (2400.0, 3200.0),
    "load_cell_noise_std_n": (0.025, 0.04),
    "load_cell_offset_n": (0.08, 0.2),
    "load_cell_bandwidth_hz": (70.0, 110.0),
}

_PAD_SLIDES = ("left_pad_slide", "right_pad_slide")
_PADS = ("left_pad", "right_pad")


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

    def __init__(self, path: str | Path, differences: Sequence[str]) -> None:
        self.differences = list(differences)
        RigDatasetError.__init__(
            self, path, "holds an experimental dataset with other parameters ("
            + "; ".join(self.differences)
            + "); replace it with --overwrite (overwrite=True in Python), or choose "
            "another folder")


@dataclass(frozen=True)
class ExperimentalInstance:
    """One slip instance's parameters (see the module docstring for their meaning).

    Attributes:
        case_id: the instance's index in the dataset.
        grip_level_mm: closure past the block's faces, per jaw, in mm.
        pad_mu_static: pad-block breakaway friction.
        pad_mu_kinetic_ratio: sliding / breakaway friction.
        pad_contact_timeconst_s: solref time constant of the pad-block pairs, in s.
        pad_normal_stiffness_n_m: spring of each pad's slide joint, in N/m.
        load_cell_noise_std_n: the load cell's noise std, in N.
        load_cell_offset_n: the load cell's offset, in N.
        load_cell_bandwidth_hz: the load cell's bandwidth, in Hz.
        slide_sign: +1 or -1, the move's sense along the block's long axis.
        episode_seed: the world's reset seed (layout, load-cell noise).
        hold_s: stable grasp before the move, in s.
        slide_distance_m: the commanded TCP travel, in m.
        slide_speed_m_s: the move's peak speed, in m/s.
        duration_s: record length, in s.
        grip_settle_s: settling after the gripper command, before the record, in s.
    """

    case_id: int
    grip_level_mm: float
    pad_mu_static: float
    pad_mu_kinetic_ratio: float
    pad_contact_timeconst_s: float
    pad_normal_stiffness_n_m: float
    load_cell_noise_std_n: float
    load_cell_offset_n: float
    load_cell_bandwidth_hz: float
    slide_sign: int
    episode_seed: int
    hold_s: float
    slide_distance_m: float
    slide_speed_m_s: float
    duration_s: float
    grip_settle_s: float

    @property
    def pad_mu_kinetic(self) -> float:
        return self.pad_mu_static * self.pad_mu_kinetic_ratio


def record_duration_s(hold_s: float, slide_distance_m: float, slide_speed_m_s: float,
                      tail_s: float) -> float:
    """Hold, the minimum-jerk move (``1.875 d / v``) and the tail, in s."""
    return hold_s + 1.875 * slide_distance_m / slide_speed_m_s + tail_s


def draw_instance(seed: int, case_id: int, grip_level_mm: float, *, hold_s: float = 3.0,
                  slide_distance_m: float = 0.04, slide_speed_m_s: float = 0.025,
                  tail_s: float = 0.5, grip_settle_s: float = 2.0) -> ExperimentalInstance:
    """Instance ``case_id``'s parameters, from ``numpy.random.default_rng([seed, case_id])``."""
    rng = np.random.default_rng([seed, case_id])
    ranges = EXPERIMENTAL_RANGES

    def uniform(name: str) -> float:
        return float(rng.uniform(*ranges[name]))

    values: dict[str, Any] = {name: uniform(name) for name in (
        "pad_mu_static", "pad_mu_kinetic_ratio", "pad_contact_timeconst_s",
        "pad_normal_stiffness_n_m", "load_cell_noise_std_n", "load_cell_offset_n")}
    values["load_cell_offset_n"] *= 1.0 if rng.random() < 0.5 else -1.0
    values["load_cell_bandwidth_hz"] = uniform("load_cell_bandwidth_hz")
    slide_sign = 1 if rng.random() < 0.5 else -1
    episode_seed = int(rng.integers(2**31))
    return ExperimentalInstance(
        case_id=int(case_id), grip_level_mm=float(grip_level_mm), slide_sign=slide_sign,
        episode_seed=episode_seed, hold_s=float(hold_s),
        slide_distance_m=float(slide_distance_m), slide_speed_m_s=float(slide_speed_m_s),
        duration_s=record_duration_s(hold_s, slide_distance_m, slide_speed_m_s, tail_s),
        grip_settle_s=float(grip_settle_s), **values)


def _world_for(instance: ExperimentalInstance) -> AssemblyWorld:
    """A reset world with the instance's contact, sensor and clamp settings."""
    world = AssemblyWorld(randomize=False,
                          load_cell_noise_n=instance.load_cell_noise_std_n,
                          load_cell_bandwidth_hz=instance.load_cell_bandwidth_hz,
                          load_cell_offset_n=instance.load_cell_offset_n)
    model = world.model
    body = model.body(BLOCK).id
    model.body_inertia[body] *= CLAMP_MASS_KG / model.body_mass[body]
    model.body_mass[body] = CLAMP_MASS_KG  # reset's mj_setConst takes the new mass
    for joint in _PAD_SLIDES:
        jid = model.joint(joint).id
        dof = int(model.jnt_dofadr[jid])
        k0 = float(model.jnt_stiffness[jid])
        model.dof_damping[dof] *= math.sqrt(instance.pad_normal_stiffness_n_m / k0)
        model.jnt_stiffness[jid] = instance.pad_normal_stiffness_n_m
    for pad in _PADS:
        pair = pair_index(model, pad, f"{BLOCK}_block")
        model.pair_solref[pair] = (instance.pad_contact_timeconst_s, 1.0)
    world.reset(instance.episode_seed)
    world.set_pad_friction(instance.pad_mu_static, instance.pad_mu_kinetic)
    return world


def _run_move(world: AssemblyWorld, position_m, yaw_rad: float, speed_m_s: float,
              timeout_s: float = 20.0) -> None:
    world.arm.start(CartesianMove(world.kinematics, position_m, top_down_rotation(yaw_rad),
                                  speed_m_s=speed_m_s))
    waited = 0.0
    while world.arm.busy:
        world.step(LOAD_CELL_PERIOD_S)
        waited += LOAD_CELL_PERIOD_S
        if waited > timeout_s:
            raise RuntimeError(f"move to {tuple(position_m)} did not finish in {timeout_s} s")
    if getattr(world.arm.move, "failed", False):
        raise RuntimeError(f"move to {tuple(position_m)} stopped: IK failed on the way")


def _settle(world: AssemblyWorld, seconds: float) -> None:
    for _ in range(round(seconds / LOAD_CELL_PERIOD_S)):
        world.step(LOAD_CELL_PERIOD_S)


def simulate_experimental_instance(instance: ExperimentalInstance) -> dict[str, Any]:
    """Simulate one instance; its per-instance arrays (float64) and ``wall_s``.

    Raises:
        RuntimeError: a move failed, or the record could not be aligned to the load cell.
    """
    wall0 = time.perf_counter()
    world = _world_for(instance)
    try:
        return _record(world, instance) | {"wall_s": time.perf_counter() - wall0}
    finally:
        world.close()


def _record(world: AssemblyWorld, instance: ExperimentalInstance) -> dict[str, Any]:
    model, data = world.model, world.data
    pose = world.block_pose(BLOCK)
    x, y, _ = pose.position_m
    yaw = pose.yaw_rad
    world.gripper.command_opening_m(BLOCK_WIDTH_M / 2 + 0.006)  # 6 mm clear of each face
    _run_move(world, (x, y, 0.06), yaw, 0.2)
    _run_move(world, (x, y, HOLD_HEIGHT_M), yaw, 0.05)
    _settle(world, 0.1)
    world.gripper.command_closure(BLOCK_WIDTH_M, instance.grip_level_mm / 1000.0)
    _settle(world, instance.grip_settle_s)
    # align t = 0 with an even 20 Hz output: then raw j is at j/250 s and output k at k/20 s
    cell = world.load_cell
    for _ in range(26):
        world.step(LOAD_CELL_PERIOD_S)
        if cell.new_output and (cell.output_count - 1) % 2 == 0:
            break
    else:
        raise RuntimeError("the load cell produced no even 20 Hz output in 0.1 s")

    block = model.body(BLOCK).id
    speed_fn = BodySlipSpeed(model, model.geom(_PADS[0]).id, block)
    direction = instance.slide_sign * np.array([math.cos(yaw), math.sin(yaw), 0.0])
    tcp0, rot0 = world.tcp_pose()
    against = rot0.T @ -direction  # the block's motion relative to the TCP, in the TCP frame
    in_tcp0 = world.block_in_tcp(BLOCK).copy()
    block0 = data.xpos[block].copy()
    n_raw = round(instance.duration_s / LOAD_CELL_PERIOD_S)
    hold_steps = round(instance.hold_s / LOAD_CELL_PERIOD_S)
    raw = np.empty(n_raw)
    true = np.empty(n_raw)
    disp = np.empty(n_raw)
    speed = np.empty(n_raw)
    out: list[float] = []
    out_index: list[int] = []
    creep = 0.0
    target = tcp0 + instance.slide_distance_m * direction
    for j in range(n_raw):
        if j > 0:
            if j == hold_steps + 1:  # the move's clock starts at t = hold_s
                world.arm.start(CartesianMove(world.kinematics, target,
                                              top_down_rotation(yaw),
                                              speed_m_s=instance.slide_speed_m_s))
            world.step(LOAD_CELL_PERIOD_S)
            if cell.new_output:
                out.append(cell.output_n)
                out_index.append(j)
        else:
            out.append(cell.output_n)
            out_index.append(0)
        raw[j] = cell.raw_n
        true[j] = world.gripper.load_cell_n(data)
        disp[j] = float((world.block_in_tcp(BLOCK) - in_tcp0) @ against)
        speed[j] = speed_fn(model, data)
        creep = max(creep, float(np.linalg.norm(data.xpos[block] - block0)))
    if getattr(world.arm.move, "failed", False):
        raise RuntimeError("the slide move stopped: IK failed on the way")
    index = np.asarray(out_index)
    expected = np.floor(np.arange(len(index)) * 12.5 + 1e-9).astype(int)
    if not np.array_equal(index, expected):
        raise RuntimeError("20 Hz outputs are off the floor(12.5 k) raw grid")
    above = np.flatnonzero(speed > SLIP_SPEED_M_S)
    hold = slice(0, hold_steps + 1)
    return {
        "normal_force_n": float(np.mean(true[hold])),
        "onset_s": float(above[0] * LOAD_CELL_PERIOD_S) if above.size else math.nan,
        "clamp_creep_m": creep,
        "t_20hz_s": np.arange(len(index)) / 20.0,
        "force_20hz_n": np.asarray(out),
        "true_normal_20hz_n": true[index],
        "rel_disp_20hz_m": disp[index],
        "rel_speed_20hz_m_s": speed[index],
        "slip_20hz": speed[index] > SLIP_SPEED_M_S,
        "t_250hz_s": np.arange(n_raw) * LOAD_CELL_PERIOD_S,
        "raw_250hz_n": raw,
        "true_normal_250hz_n": true,
        "rel_disp_250hz_m": disp,
        "rel_speed_250hz_m_s": speed,
    }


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


def _plan(seed: int, instances: int, grip_levels_mm: Sequence[float], shard_size: int,
          motion: dict[str, float]) -> tuple[dict[str, Any], list[ExperimentalInstance]]:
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
    versions = _versions()
    source = {"format": FORMAT, "seed": seed, "generator": generator,
              "versions": {k: versions[k] for k in _COMPARED_VERSIONS},
              "case_parameters": columns}
    fingerprint = hashlib.sha256(json.dumps(source, sort_keys=True).encode()).hexdigest()
    shards = [{"file": f"shard_{s:05d}.npz",
               "case_ids": list(range(start, min(start + shard_size, instances))),
               "sha256": None}
              for s, start in enumerate(range(0, instances, shard_size))]
    manifest = {
        "format": FORMAT, "seed": seed, "generator": generator, "versions": versions,
        "fingerprint": fingerprint, "n_cases": instances, "complete": False,
        "arrays": {name: {"dtype": spec.dtype, "shape": list(spec.shape), "doc": spec.doc}
                   for name, spec in ARRAYS.items()},
        "shards": shards, "case_parameters": columns,
    }
    return manifest, plan


def _shard_arrays(fingerprint: str, plan: Sequence[ExperimentalInstance],
                  case_ids: Sequence[int], results: dict[int, dict[str, Any]]
                  ) -> dict[str, np.ndarray]:
    arrays: dict[str, np.ndarray] = {
        "case_id": np.asarray(case_ids, dtype=np.int64),
        "grip_level_mm": np.array([plan[i].grip_level_mm for i in case_ids]),
        "mu": np.array([plan[i].pad_mu_static for i in case_ids]),
        "noise_seed": np.array([plan[i].episode_seed for i in case_ids], dtype=np.int64),
        "t_250hz_s": np.asarray(results[case_ids[0]]["t_250hz_s"], dtype=np.float64),
        "format": np.array(FORMAT),
        "fingerprint": np.array(fingerprint),
    }
    for name, spec in ARRAYS.items():
        if name not in arrays:
            arrays[name] = np.stack([np.asarray(results[i][name]) for i in case_ids]).astype(
                spec.dtype, copy=False)
    return arrays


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
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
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
    workers = _default_workers() if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    start = time.perf_counter()
    directory = Path(out_dir)
    directory.mkdir(parents=True, exist_ok=True)
    for stale in directory.glob(".*.tmp-*"):
        with contextlib.suppress(OSError):
            stale.unlink()
    motion = {"hold_s": float(hold_s), "slide_distance_m": float(slide_distance_m),
              "slide_speed_m_s": float(slide_speed_m_s), "tail_s": float(tail_s),
              "grip_settle_s": float(grip_settle_s)}
    manifest, plan = _plan(int(seed), instances, levels, shard_size, motion)
    known: dict[str, str | None] = {}
    old_path = directory / MANIFEST_NAME
    if old_path.is_file():
        try:
            old = json.loads(old_path.read_text())
        except (OSError, ValueError):
            old = None
        if not isinstance(old, dict) or old.get("fingerprint") != manifest["fingerprint"]:
            if not overwrite:
                raise ExperimentalDatasetMismatchError(old_path, _differences(old, manifest))
            for path in directory.glob("shard_*.npz"):
                path.unlink()
        else:
            known = {e["file"]: e.get("sha256") for e in old.get("shards", [])}
    elif any(directory.glob("shard_*.npz")) and not overwrite:
        raise ExperimentalDatasetMismatchError(
            directory, [f"shard files but no {MANIFEST_NAME}"])
    todo, kept = [], []
    for entry in manifest["shards"]:
        path = directory / entry["file"]
        sha = known.get(entry["file"])
        if sha is not None and path.is_file() and _sha256(path) == sha:
            entry["sha256"] = sha
            kept.append(entry["file"])
        else:
            todo.append(entry)
    manifest["complete"] = not todo
    _write_manifest(directory, manifest)
    done = instances - sum(len(e["case_ids"]) for e in todo)
    if progress is not None:
        progress(done, instances)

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
            arrays = _shard_arrays(manifest["fingerprint"], plan, entry["case_ids"], results)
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
            progress(done, instances)

    case_ids = [i for e in todo for i in e["case_ids"]]
    workers = max(1, min(workers, len(case_ids))) if case_ids else 1
    if workers == 1:
        for i in case_ids:
            finish(i, _run_instance(plan[i]))
    else:
        _run_pool(case_ids, plan, workers, finish)
    return GenerationSummary(directory=directory, n_cases=instances, generated_shards=generated,
                             kept_shards=kept, generated_cases=len(case_ids),
                             wall_s=time.perf_counter() - start, simulate_s=simulate_s,
                             workers=workers)


def _differences(old: Any, new: dict[str, Any]) -> list[str]:
    if not isinstance(old, dict):
        return ["the manifest is unreadable"]
    if old.get("format") != new["format"]:
        return [f"format {old.get('format')!r} != {new['format']!r}"]
    diffs = []
    if old.get("seed") != new["seed"]:
        diffs.append(f"seed {old.get('seed')!r} != {new['seed']!r}")
    old_gen, new_gen = old.get("generator", {}), new["generator"]
    for key in sorted(set(old_gen) | set(new_gen)):
        if old_gen.get(key) != new_gen.get(key):
            diffs.append(f"{key} {old_gen.get(key)!r} != {new_gen.get(key)!r}")
    for key in _COMPARED_VERSIONS:
        if old.get("versions", {}).get(key) != new["versions"][key]:
            diffs.append(f"{key} version {old.get('versions', {}).get(key)!r} != "
                         f"{new['versions'][key]!r}")
    return diffs or ["per-instance parameters differ: the randomization changed"]


def _run_pool(case_ids: Sequence[int], plan: Sequence[ExperimentalInstance], workers: int,
              finish: Callable[[int, dict[str, Any]], None]) -> None:
    """Simulate in a process pool (at most ``2 * workers`` in flight), results in the parent."""
    with process_pool(workers) as pool:
        run_bounded(lambda i: pool.submit(_run_instance, plan[i]), case_ids, 2 * workers,
                    finish)


@dataclass(frozen=True)
class ExperimentalDataset:
    """A loaded experimental dataset: the arrays of :data:`ARRAYS` over the shards.

    Rows are instances in id order; the 20 Hz fields have the rig dataset's names and
    meanings (:class:`~bt_assembly.slip_study.datasets.RigDataset`), so code reading
    ``t_20hz_s``, ``force_20hz_n``, ``rel_disp_20hz_m``, ``rel_speed_20hz_m_s``,
    ``slip_20hz``, ``onset_s``, ``mu`` or ``normal_force_n`` takes either set.
    ``parameters`` holds every per-instance parameter (:class:`ExperimentalInstance`).
    """

    directory: Path
    manifest: dict[str, Any] = field(repr=False)
    case_id: np.ndarray = field(repr=False)
    grip_level_mm: np.ndarray = field(repr=False)
    mu: np.ndarray = field(repr=False)
    normal_force_n: np.ndarray = field(repr=False)
    noise_seed: np.ndarray = field(repr=False)
    onset_s: np.ndarray = field(repr=False)
    clamp_creep_m: np.ndarray = field(repr=False)
    t_20hz_s: np.ndarray = field(repr=False)
    force_20hz_n: np.ndarray = field(repr=False)
    true_normal_20hz_n: np.ndarray = field(repr=False)
    rel_disp_20hz_m: np.ndarray = field(repr=False)
    rel_speed_20hz_m_s: np.ndarray = field(repr=False)
    slip_20hz: np.ndarray = field(repr=False)
    t_250hz_s: np.ndarray = field(repr=False)
    raw_250hz_n: np.ndarray = field(repr=False)
    true_normal_250hz_n: np.ndarray = field(repr=False)
    rel_disp_250hz_m: np.ndarray = field(repr=False)
    rel_speed_250hz_m_s: np.ndarray = field(repr=False)
    parameters: dict[str, np.ndarray] = field(repr=False)

    def __len__(self) -> int:
        return int(self.case_id.shape[0])

    @property
    def seed(self) -> int:
        return int(self.manifest["seed"])

    def instance(self, index: int) -> ExperimentalInstance:
        """Row ``index``'s parameters, to re-simulate it with
        :func:`simulate_experimental_instance`."""
        return ExperimentalInstance(**{name: values[index].item()
                                       for name, values in self.parameters.items()})


def _check_shard(path: Path, entry: dict[str, Any], fingerprint: str | None
                 ) -> dict[str, np.ndarray]:
    if not path.is_file():
        raise ExperimentalDatasetError(path, "shard is missing")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise ExperimentalDatasetError(path, f"shard is corrupt or unreadable ({exc})") from exc
    fmt = str(arrays["format"]) if "format" in arrays else None
    if fmt != FORMAT:
        raise ExperimentalDatasetError(path, f"shard format is {fmt!r}, expected {FORMAT!r}")
    missing, extra = sorted(set(ARRAYS) - set(arrays)), sorted(set(arrays) - set(ARRAYS))
    if missing or extra:
        raise ExperimentalDatasetError(path, f"shard arrays differ from the format (missing "
                                             f"{missing}, unexpected {extra})")
    if fingerprint is not None and str(arrays["fingerprint"]) != fingerprint:
        raise ExperimentalDatasetError(path, "shard belongs to another dataset "
                                             "(fingerprint differs)")
    if arrays["case_id"].tolist() != list(entry["case_ids"]):
        raise ExperimentalDatasetError(path, "shard's case ids differ from the manifest's")
    sizes = {"case": len(entry["case_ids"]),
             "n_250hz": arrays["t_250hz_s"].shape[0] if arrays["t_250hz_s"].ndim == 1 else -1,
             "n_20hz": arrays["t_20hz_s"].shape[-1] if arrays["t_20hz_s"].ndim == 2 else -1}
    for name, spec in ARRAYS.items():
        arr = arrays[name]
        dtype_ok = arr.dtype.kind == "U" if spec.dtype == "str" else arr.dtype == spec.dtype
        shape = tuple(sizes[s] for s in spec.shape)
        if not dtype_ok or arr.shape != shape:
            raise ExperimentalDatasetError(path, f"array {name!r} has dtype {arr.dtype} and "
                                                 f"shape {arr.shape}, expected {spec.dtype} "
                                                 f"{shape}")
    return arrays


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
    directory = Path(directory)
    path = directory / MANIFEST_NAME
    if not path.is_file():
        raise ExperimentalDatasetError(path, "no experimental dataset manifest here")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ExperimentalDatasetError(path, f"manifest is unreadable ({exc})") from exc
    fmt = manifest.get("format") if isinstance(manifest, dict) else None
    if fmt != FORMAT:
        raise ExperimentalDatasetError(path, f"format is {fmt!r}; this bt-assembly reads "
                                             f"{FORMAT!r}")
    parts: dict[str, list[np.ndarray]] = {n: [] for n, s in ARRAYS.items() if "case" in s.shape}
    t_250: np.ndarray | None = None
    for entry in manifest["shards"]:
        shard = directory / entry["file"]
        if entry.get("sha256") is None:
            raise ExperimentalDatasetError(shard, "shard not generated yet: the dataset is "
                                                  "incomplete; run generate_experimental_"
                                                  "dataset with the same parameters")
        if verify and shard.is_file() and _sha256(shard) != entry["sha256"]:
            raise ExperimentalDatasetError(shard, "shard is corrupt: its SHA-256 differs from "
                                                  "the manifest's")
        arrays = _check_shard(shard, entry, manifest.get("fingerprint"))
        if t_250 is None:
            t_250 = arrays["t_250hz_s"]
        elif not np.array_equal(t_250, arrays["t_250hz_s"]):
            raise ExperimentalDatasetError(shard, "raw instants differ from the first shard's")
        for name in parts:
            parts[name].append(arrays[name])
    joined = {name: np.concatenate(values) for name, values in parts.items()}
    parameters = {name: np.asarray(values)
                  for name, values in manifest["case_parameters"].items()}
    if not np.array_equal(parameters["case_id"], joined["case_id"]):
        raise ExperimentalDatasetError(path, "case ids of the shards differ from "
                                             "case_parameters'")
    assert t_250 is not None
    return ExperimentalDataset(directory=directory, manifest=manifest, t_250hz_s=t_250,
                               parameters=parameters, **joined)
