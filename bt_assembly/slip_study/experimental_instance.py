"""One "experimental" slip instance: its parameters, their draw, its recording in the xArm scene.

The experimental set (:mod:`.experimental`: the dataset on disk) is made of these: the black
block clamped to the table, held in the gripper at a grip level, the fingers slid along it by
a straight arm move, with contact and sensor parameters drawn from ranges the slip rig never
uses (:data:`EXPERIMENTAL_RANGES` against :data:`RIG_RANGES`).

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
    cell's noise).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from bt_assembly.sim.friction import BodySlipSpeed, pair_index
from bt_assembly.sim.recording import Recording
from bt_assembly.sim.rotations import top_down_rotation
from bt_assembly.sim.task_geometry import BLOCK_WIDTH_M, HOLD_HEIGHT_M
from bt_assembly.sim.trajectory import CartesianMove
from bt_assembly.sim.world import LOAD_CELL_PERIOD_S, AssemblyWorld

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
    record = Recording(n_raw, ("raw", "true", "disp", "speed"), ("out", "index"))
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
                record.emit(out=cell.output_n, index=j)
        else:
            record.emit(out=cell.output_n, index=0)
        record.sample(j, raw=cell.raw_n, true=world.gripper.load_cell_n(data),
                      disp=float((world.block_in_tcp(BLOCK) - in_tcp0) @ against),
                      speed=speed_fn(model, data))
        creep = max(creep, float(np.linalg.norm(data.xpos[block] - block0)))
    if getattr(world.arm.move, "failed", False):
        raise RuntimeError("the slide move stopped: IK failed on the way")
    index = record.stream("index")
    raw, true, disp, speed = (record.raw[name] for name in ("raw", "true", "disp", "speed"))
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
        "force_20hz_n": record.stream("out"),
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
