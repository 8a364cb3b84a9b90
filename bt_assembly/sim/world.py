"""The assembly world: the xArm-7 scene that trees run against, one control period per tick.

Task Description:
    An xArm-7 with a position-controlled parallel gripper and a fingertip load cell stands at
    the origin of a table. Four 0.15 x 0.04 x 0.04 m blocks (black, blue, red, green) with
    magnetic connectors at both ends lie in the block area; a heavy stack of paper reams lies
    beyond it, at +y. The task (the paper's section II): pick the black block, mate it with the
    blue one, push the heavy object with the assembly.

Randomizations (``reset(seed)``, all drawn from ``numpy.random.default_rng(seed)``):
    - block positions and yaws: :func:`bt_assembly.sim.layout.sample_layout` (reachable,
      non-overlapping, connector ends free);
    - with ``randomize`` on, within the ``randomization`` profile's ranges
      (:mod:`bt_assembly.sim.randomization`; ``nominal``: :data:`RANGES`): pad-block static
      friction (and the kinetic one as a fraction of it), block-table and heavy-table
      friction, the heavy object's mass;
    - with ``randomization: wide``, from a stream of its own: each block's mass, the heavy
      object's place, the lighting, the wrist camera's mounting error (the vision is not
      told), the load cell's noise and offset, and readings one 20 Hz sample late
      (:class:`~bt_assembly.sim.randomization.WideDraw`).

Success Conditions (ground truth, for tests and evaluation):
    black and blue latched (:meth:`AssemblyWorld.latched`) and the heavy object displaced by
    the push (:meth:`AssemblyWorld.heavy_displacement_m`).

Stepping: ``step(period_s)`` runs ``period_s / physics_timestep_s`` physics steps. The arm's
and the gripper's servo commands depend on time alone: they are computed once for the period,
at the times its steps start, and written before each step. After each step the held block's
pad pairs switch between static and kinetic friction; every 4 ms the magnets latch or release
and the load cell is sampled (250 Hz), its 20 Hz output kept for the slip detectors. A
non-finite state or a MuJoCo instability warning raises :class:`SimulationError`. The loop
calls ``mujoco`` on the raw structures the ``Physics`` wraps (dm_control's named indexers cost
more than the work per step), and reads the pad's contact forces from MuJoCo's contact sensor.

Fingertip sensing (why slip shows in the normal force, as on the slip rig):
    - the load cell sits behind the left pad; shear at the pad face loads it through a lever,
      so it reads ``N - kappa |F_t|`` (``load_cell_shear_coupling`` ``kappa`` = 0.25 by
      default, the rig's ``d / L``): the reading falls while a stuck grasp takes up a push and
      steps back when friction drops from static to kinetic at slip onset;
    - a block's faces have a friction texture (``pad_texture_amplitude``): while a pad slides
      along a face, the kinetic friction follows ``mu_k (1 + a p(x))`` at the pad's spot, and
      through the coupling so does the reading. A stuck pad sits on one spot and shows none.

Size: the scene's assembly (model, per-episode randomization, the per-step work MuJoCo does not
do: servo, friction switch, magnets, load cell) and its side of the world contract in one
class; each device and contact model lives in its own module beside it.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ..errors import BtAssemblyError, UsageError
from ..protocols import BlockPose, CameraFrame
from ..resources import scenes_dir
from ..vocabulary.params import Param
from .camera import CameraRig
from .friction import (
    BodySlipSpeed,
    BodySlipSpeeds,
    FrictionTexture,
    StaticKineticFriction,
    pair_index,
)
from .gripper_device import Gripper
from .kinematics import HOME_Q, TCP_SITE, ArmKinematics
from .layout import LayoutConfig, sample_layout
from .load_cell import LoadCell, LoadCellConfig
from .magnets import MagnetConfig, MagnetEvent, MagnetSystem
from .physics import load_physics, physics_of
from .randomization import NOMINAL_RANGES, PROFILES, WideDraw, draw_physics, draw_wide
from .servo import ArmController

BLOCKS = ("black", "blue", "red", "green")
CAMERA_ALIASES = {"wrist": "wrist_cam"}
PADS = ("left_pad", "right_pad")
LOAD_CELL_PERIOD_S = 0.004  # 250 Hz, the paper's acquisition rate
MAGNET_PERIOD_S = 0.004
#: The hard ceiling of the grip force, per jaw (N), for the paper's brittle in-situ materials:
#: ``max_grip_force_n`` defaults to it and a tree's scene parameters may only lower it (a
#: larger value is a validation error at its line). The jaws' hardware could squeeze 25 N
#: (``scenes/xarm7.xml``'s tendon range).
GRIP_FORCE_CEILING_N = 20.0
#: How many 20 Hz load-cell samples :meth:`AssemblyWorld.load_cell_history` keeps (10 s).
HISTORY_SAMPLES = 200

#: Randomization ranges (uniform) used by ``reset`` when ``randomize`` is on, in the
#: ``nominal`` profile; the midpoints are the values used when it is off.
RANGES: dict[str, tuple[float, float]] = NOMINAL_RANGES

#: The heavy object's footprint as a layout keep-out (center, half sizes, yaw), from the scene.
HEAVY_KEEP_OUT = (0.45, 0.33, 0.1485, 0.105, 0.0)


class SimulationError(BtAssemblyError):
    """The physics diverged or became unstable; the message names the time and the cause."""

    exit_code = 4


@dataclass
class EpisodeParameters:
    """The physical parameters drawn for one episode (recorded in run logs)."""

    seed: int
    pad_mu_static: float
    pad_mu_kinetic: float
    block_table_mu: float
    heavy_table_mu: float
    heavy_mass_kg: float
    layout: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    #: The ``wide`` profile's further draws (:meth:`WideDraw.as_dict`); None in ``nominal``.
    wide: dict[str, Any] | None = None


class AssemblyWorld:
    """The xArm-7 assembly scene: table, four magnetic blocks, a heavy object to push.

    Implements the whole world contract, :class:`bt_assembly.world_contract.AssemblyScene`
    (see the module docstring for the task, its randomizations and success conditions).

    Args:
        physics_timestep_s: physics step; must divide the load cell's 4 ms period. 2 ms (the
            default) and 1 ms give the same scripted task within 0.1 mm of slip and 0.01 N of
            grip (measured); 1 ms costs twice the time.
        randomize: draw friction and mass on reset (else the midpoints of :data:`RANGES`).
        randomization: the profile the draws come from (``nominal``: :data:`RANGES`;
            ``wide``: :mod:`bt_assembly.sim.randomization`); ``wide`` needs ``randomize``.
        heavy_mass_kg: fix the heavy object's mass instead of drawing it.
        load_cell_noise_n: the load cell's noise standard deviation.
        load_cell_bandwidth_hz: the load cell's first-order bandwidth.
        load_cell_offset_n: the load cell's zero offset.
        load_cell_shear_coupling: the fingertip's shear coupling ``kappa``: the load cell
            reads ``N - kappa |F_t|`` (see the module docstring).
        pad_texture_amplitude: RMS of the sliding friction's variation along a block's face
            (:class:`~bt_assembly.sim.friction.FrictionTexture`, drawn per episode); 0: none.
        magnet_strength_n: tensile strength of a connector latch.
        max_grip_force_n: the most the jaws may squeeze, in N per jaw: the gripper servo's
            closing force is limited to it (MuJoCo's actuator force range), so no tree or
            plugin can crush a brittle part whatever closure it commands. The firm grip
            squeezes about 13 N; :attr:`peak_grip_force_n` records the largest true force.
        scene_file: an MJCF file to load instead of ``scenes/assembly.xml`` (same names).
        mjcf_model: a ``dm_control.mjcf`` model to compile instead (from Python only: a variant
            of :func:`~bt_assembly.sim.physics.scene_mjcf` edited in a few lines), with the same
            names.
    """

    PARAMS = (
        Param("physics_timestep_s", "float", "Physics step; must divide 4 ms.", default=0.002,
              minimum=0.00025, maximum=0.004, blackboard=False),
        Param("randomize", "bool", "Randomize friction and mass on reset.", default=True,
              blackboard=False),
        Param("randomization", "str", "What reset draws: nominal (friction and the heavy "
              "object's mass in their nominal ranges) or wide (wider ranges, block masses, "
              "the heavy object's place, lighting, camera mounting error, load-cell noise, "
              "offset and a late reading).", default="nominal", choices=PROFILES,
              blackboard=False),
        Param("heavy_mass_kg", "float", "Heavy object mass (drawn when null).", default=None,
              minimum=0.1, maximum=50.0, blackboard=False),
        Param("load_cell_noise_n", "float", "Load-cell noise std.", default=0.01, minimum=0.0,
              maximum=5.0, blackboard=False),
        Param("load_cell_bandwidth_hz", "float", "Load-cell bandwidth.", default=40.0,
              minimum=1.0, maximum=124.0, blackboard=False),
        Param("load_cell_offset_n", "float", "Load-cell zero offset.", default=0.0,
              minimum=-5.0, maximum=5.0, blackboard=False),
        Param("load_cell_shear_coupling", "float", "Fingertip shear read as normal force "
              "(d/L, as the rig's lever).", default=0.25, minimum=0.0, maximum=1.0,
              blackboard=False),
        Param("pad_texture_amplitude", "float", "RMS relative variation of the sliding "
              "friction along a block's face.", default=0.25, minimum=0.0, maximum=0.6,
              blackboard=False),
        Param("magnet_strength_n", "float", "Tensile strength of a latch.", default=15.0,
              minimum=0.1, maximum=1000.0, blackboard=False),
        Param("max_grip_force_n", "float", "Most the jaws may squeeze, per jaw (N): the "
              "servo's closing force limit; a tree may lower it, never raise it past the "
              "scene's 20 N ceiling.", default=GRIP_FORCE_CEILING_N, minimum=0.5,
              maximum=GRIP_FORCE_CEILING_N, blackboard=False),
        Param("scene_file", "str", "Another MJCF file with the same names.", default=None,
              blackboard=False),
    )

    def __init__(self, mjcf_model: Any = None, **params: Any):
        self.params = _validated(self.PARAMS, params)
        if self.params["randomization"] != "nominal" and not self.params["randomize"]:
            raise UsageError(f"scene 'assembly': randomization "
                             f"'{self.params['randomization']}' draws on reset; it needs "
                             f"randomize: true")
        if mjcf_model is not None and self.params["scene_file"]:
            raise UsageError("scene 'assembly': give scene_file or an mjcf model, not both")
        dt = self.params["physics_timestep_s"]
        ratio = LOAD_CELL_PERIOD_S / dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise UsageError(f"scene 'assembly': physics_timestep_s={dt} must divide the load "
                             f"cell's {LOAD_CELL_PERIOD_S * 1000:g} ms period")
        self._load_cell_every = round(ratio)
        # magnets are checked every 4 ms: a connector approaching at 20 mm/s moves 0.08 mm
        self._magnet_every = max(1, round(MAGNET_PERIOD_S / dt))
        path = Path(self.params["scene_file"] or scenes_dir() / "assembly.xml")
        try:
            self.physics = physics_of(mjcf_model) if mjcf_model is not None else \
                load_physics(path)
        except (ValueError, OSError) as error:
            raise UsageError(f"scene '{path}': {error}".splitlines()[0]) from None
        # the devices, the friction switch and the step loop work on MuJoCo's own structures,
        # which the Physics wraps (no copy): named indexing where it reads better, raw arrays
        # in the per-substep loop, where dm_control's indexers would cost more than the work
        self.model: mujoco.MjModel = self.physics.model.ptr
        self.data: mujoco.MjData = self.physics.data.ptr
        self.model.opt.timestep = dt
        self.kinematics = ArmKinematics(self.model)
        self.arm = ArmController(self.kinematics, self.data)
        self.gripper = Gripper(self.model)
        self.gripper.limit_force_n(self.params["max_grip_force_n"])
        self.magnets = MagnetSystem(
            self.model, [f"{b}_conn_{end}" for b in BLOCKS for end in "ab"],
            MagnetConfig(strength_n=self.params["magnet_strength_n"]))
        self._load_cell_config = LoadCellConfig(
            noise_std_n=self.params["load_cell_noise_n"],
            bandwidth_hz=self.params["load_cell_bandwidth_hz"],
            offset_n=self.params["load_cell_offset_n"])
        self.load_cell = LoadCell(self._load_cell_config)
        self.cameras = CameraRig(self.model)
        self._body = {b: self.model.body(b).id for b in (*BLOCKS, "heavy")}
        # what a wide episode scales, as the scene has it
        self._scene_mass = {b: (float(self.model.body_mass[i]),
                                self.model.body_inertia[i].copy())
                            for b, i in self._body.items() if b != "heavy"}
        self._scene_light = (self.model.light_diffuse.copy(), self.model.light_specular.copy())
        self.wide: WideDraw | None = None
        # the readings as the tree gets them: (time stamp, N), and those not yet passed on
        self._reading: tuple[float, float] = (math.nan, math.nan)
        self._late: deque[tuple[float, float]] = deque()
        self._reading_delay = 0
        self._qpos_adr = {b: int(self.model.jnt_qposadr[self.model.body_jntadr[self._body[b]]])
                          for b in self._body}
        self._pad_geom_ids = np.array([self.model.geom(p).id for p in PADS])
        self._pad_geom_set = {int(g) for g in self._pad_geom_ids}
        self._load_cell_pad = self.model.geom(PADS[0]).id
        self._tcp_site = self.model.site(TCP_SITE).id
        self._force6 = np.zeros(6)
        self._pad_contacts = _pad_contact_sensor(self.model, self._load_cell_pad)
        self._block_geoms = {self.model.geom(f"{b}_block").id: b for b in BLOCKS}
        # per geom id: whether it is a pad, and which block it is (-1: none), so the contact
        # list is read with two gathers instead of a scan per pad and block
        self._is_pad = np.zeros(self.model.ngeom, dtype=bool)
        self._is_pad[self._pad_geom_ids] = True
        self._block_of_geom = np.full(self.model.ngeom, -1)
        for geom, block in self._block_geoms.items():
            self._block_of_geom[geom] = BLOCKS.index(block)
        self._pad_pairs = {(p, b): pair_index(self.model, p, f"{b}_block")
                           for p in PADS for b in BLOCKS}
        self._friction: dict[tuple[str, str], StaticKineticFriction] = {}
        # what the step loop measures: both pads' slip speeds on a block in one call
        self._pad_speeds = {block: BodySlipSpeeds(self.model, self._pad_geom_ids,
                                                  self._body[block]) for block in BLOCKS}
        self._steps = 0
        self.events: list[MagnetEvent] = []
        self.load_cell_samples: list[tuple[float, float]] = []
        self._load_cell_history: deque[tuple[float, float]] = deque(maxlen=HISTORY_SAMPLES)
        self.episode: EpisodeParameters | None = None
        self._heavy_start = np.zeros(3)
        #: The largest true (noise-free) load-cell pad normal force since the last reset, N.
        self.peak_grip_force_n = 0.0

    # -- the World protocol ------------------------------------------------------------

    def reset(self, seed: int) -> None:
        """Start an episode: lay out the blocks, draw the physics, home the arm, settle."""
        rng = np.random.default_rng(seed) if self.params["randomize"] else None
        profile = self.params["randomization"]
        mujoco.mj_resetData(self.model, self.data)
        episode = EpisodeParameters(seed=seed, **draw_physics(rng, profile))
        if self.params["heavy_mass_kg"]:  # the last draw: the others are the same without it
            episode.heavy_mass_kg = self.params["heavy_mass_kg"]
        self.wide = draw_wide(seed, BLOCKS) if profile == "wide" else None
        if self.wide is not None:
            episode.wide = self.wide.as_dict()
        self._set_physics(episode)  # first: mj_setConst overwrites data.qpos with qpos0
        keep_out = HEAVY_KEEP_OUT
        if self.wide is not None:
            keep_out = self._move_heavy(self.wide.heavy_offset_m)
            self._light(self.wide.light_scale)
        layout = sample_layout(list(BLOCKS), seed, LayoutConfig(keep_out=(keep_out,)))
        for placement in layout:
            adr = self._qpos_adr[placement.name]
            self.data.qpos[adr:adr + 3] = (placement.x_m, placement.y_m, 0.02)
            self.data.qpos[adr + 3:adr + 7] = (math.cos(placement.yaw_rad / 2), 0.0, 0.0,
                                               math.sin(placement.yaw_rad / 2))
            episode.layout[placement.name] = (placement.x_m, placement.y_m, placement.yaw_rad)
        self.data.qpos[self.kinematics.qpos_adr] = HOME_Q
        mujoco.mj_forward(self.model, self.data)
        self.arm.reset(self.data)
        self.gripper.reset(self.data)
        self.gripper.open()
        self.magnets.reset(self.data)
        if self.wide is not None:
            self.load_cell = LoadCell(replace(self._load_cell_config,
                                              noise_std_n=self.wide.load_cell_noise_n,
                                              offset_n=self.wide.load_cell_offset_n))
        self._reading_delay = self.wide.reading_delay_samples if self.wide is not None else 0
        self._restart_load_cell(seed)
        texture = FrictionTexture(self.params["pad_texture_amplitude"], seed)
        self._friction = {
            (pad, block): StaticKineticFriction(
                self.model, pair, mu_static=episode.pad_mu_static,
                mu_kinetic=episode.pad_mu_kinetic,
                # only pairs of a block between the pads are updated (see _run_steps), so the
                # slip speed can come from body velocities, without scanning the contacts
                speed_fn=BodySlipSpeed(self.model, self.model.geom(pad).id,
                                       self._body[block]),
                texture=texture, position_fn=self._spot_on(block))
            for (pad, block), pair in self._pad_pairs.items()}
        self.episode = episode
        self._steps = 0
        self.events = []
        self._run_steps(round(0.2 / self.model.opt.timestep))  # let the blocks settle
        self.data.time = 0.0
        self._steps = 0
        self.arm.reset(self.data)  # the controllers' clocks start again from t = 0
        self.gripper.reset(self.data)
        self.gripper.open()
        self._restart_load_cell(seed)
        self.peak_grip_force_n = 0.0
        self._heavy_start = self.data.xpos[self._body["heavy"]].copy()

    def _restart_load_cell(self, seed: int) -> None:
        """Reseed the load cell and forget every reading: the tree's, the late ones, the
        period's and the history."""
        self.load_cell.reset(seed)
        self._reading = (math.nan, math.nan)
        self._late.clear()
        self.load_cell_samples = []
        self._load_cell_history.clear()

    def step(self, period_s: float) -> None:
        """Advance by one control period (whole physics steps)."""
        steps = period_s / self.model.opt.timestep
        if abs(steps - round(steps)) > 1e-6 or steps < 1:
            raise UsageError(f"control period {period_s} s is not a whole number of "
                             f"{self.model.opt.timestep} s physics steps")
        self.load_cell_samples = []
        self._run_steps(round(steps))

    def set_pad_friction(self, mu_static: float, mu_kinetic: float) -> None:
        """Override this episode's pad-block friction, after :meth:`reset` and before a grasp.

        Every pad pair's static/kinetic switch takes the two coefficients (and returns to
        stuck), and :attr:`episode` records them; the next :meth:`reset` draws them again. For
        data whose contact parameters must lie outside :data:`RANGES` (the "experimental" slip
        set, :mod:`bt_assembly.slip_study.experimental`).

        Raises:
            UsageError: before the first reset, or unless ``0 < mu_kinetic <= mu_static``.
        """
        if self.episode is None:
            raise UsageError("set_pad_friction: reset the world first")
        if not 0 < mu_kinetic <= mu_static:
            raise UsageError(f"set_pad_friction: need 0 < mu_kinetic <= mu_static, got "
                             f"mu_static={mu_static}, mu_kinetic={mu_kinetic}")
        for friction in self._friction.values():
            friction.mu_static, friction.mu_kinetic = float(mu_static), float(mu_kinetic)
            friction.reset(self.model)
        self.episode.pad_mu_static = float(mu_static)
        self.episode.pad_mu_kinetic = float(mu_kinetic)

    def close(self) -> None:
        self.cameras.close()

    # -- observations --------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """TCP position (m) and rotation matrix in the world frame."""
        return self.kinematics.tcp_pose(self.data)

    def telemetry(self) -> dict[str, Any]:
        """What the run log records of the world every tick (see :mod:`bt_assembly.runlog`)."""
        tcp, _ = self.tcp_pose()
        return {"time_s": round(self.time_s, 6), "load_cell_n": round(self.load_cell_n(), 5),
                "tcp_m": [round(float(v), 5) for v in tcp],
                "gripper_opening_m": round(self.gripper.opening_m(self.data), 5),
                "heavy_displacement_m": round(self.heavy_displacement_m(), 5)}

    def friction_utilization(self) -> float:
        """How close the load-cell pad is to sliding: its shear over ``mu_static`` times its
        normal force (0: no shear; 1: at the static limit; NaN: no contact). Ground truth for
        incipient slip (:mod:`bt_assembly.episode`)."""
        normal = self.gripper.load_cell_n(self.data)
        if not normal > 1e-6 or self.episode is None:
            return math.nan
        return self._left_pad_shear_n() / (self.episode.pad_mu_static * normal)

    def load_cell_n(self) -> float:
        """The latest 20 Hz load-cell reading (N) the tree has been given; NaN before the
        first one (a ``wide`` episode's late readings arrive one sample after they were
        taken)."""
        return self._reading[1]

    def load_cell_sample(self) -> tuple[float, float]:
        """The latest 20 Hz load-cell sample as (its time stamp in s, the reading in N), NaN
        before the first: a reader sees a dropout as a time stamp that stops advancing."""
        return self._reading

    def load_cell_history(self, since_s: float) -> list[tuple[float, float]]:
        """The 20 Hz samples time-stamped after ``since_s`` as (time stamp, reading) pairs,
        oldest first, from the last :data:`HISTORY_SAMPLES` (what a sensor driver's buffer
        holds: a node that starts watching can read what the stream said before it did)."""
        return [sample for sample in self._load_cell_history if sample[0] > since_s]

    def camera(self, name: str = "wrist_cam", width: int = 640, height: int = 480
               ) -> CameraFrame:
        """An RGB-D frame from ``wrist_cam`` (alias ``wrist``) or ``overview``.

        ``frame.meta["true_blocks"]`` holds every block's true :class:`BlockPose` (for the
        ``oracle`` detector and for evaluation; a real camera has no such entry).

        Raises:
            UsageError: for an unknown camera (the message lists the scene's cameras).
        """
        try:
            camera = CAMERA_ALIASES.get(name, name)
            error = None
            if self.wide is not None and camera == CAMERA_ALIASES["wrist"]:
                error = (self.wide.camera_offset_m, self.wide.camera_rotation)
            frame = self.cameras.capture(self.data, camera, width, height, mount_error=error)
        except ValueError as error:
            raise UsageError(str(error)) from None
        # ground truth travels with the frame for the ``oracle`` detector and for evaluation
        frame.meta["true_blocks"] = {block: self.block_pose(block) for block in BLOCKS}
        return frame

    # -- disturbances (fault injection, :mod:`bt_assembly.faults.physical`) -----------------

    def apply_external_force(self, body: str, force_n: Any) -> None:
        """Push on ``body`` (a block or ``heavy``) at its centre of mass with ``force_n``
        ([x, y, z] in N, world frame) from now on; zeros remove the force.

        Raises:
            UsageError: for an unknown body.
        """
        if body not in self._body:
            raise UsageError(f"apply_external_force: unknown body {body!r}; known: "
                             f"{', '.join(self._body)}")
        self.data.xfrc_applied[self._body[body], :3] = np.asarray(force_n, dtype=float)
        self.data.xfrc_applied[self._body[body], 3:] = 0.0

    @property
    def heavy_mass_kg(self) -> float:
        """The heavy object's mass now (kg)."""
        return float(self.model.body_mass[self._body["heavy"]])

    def set_heavy_mass_kg(self, mass_kg: float) -> None:
        """Change the heavy object's mass (and inertia, in proportion) mid-episode."""
        if not mass_kg > 0:
            raise UsageError(f"set_heavy_mass_kg: the mass must be > 0 kg, got {mass_kg!r}")
        heavy = self._body["heavy"]
        self.model.body_inertia[heavy] *= mass_kg / self.model.body_mass[heavy]
        self.model.body_mass[heavy] = mass_kg

    # -- ground truth --------------------------------------------------------------------

    def block_pose(self, block: str) -> BlockPose:
        """The true pose of a block (yaw folded to [-pi/2, pi/2): the block is symmetric)."""
        named = self.physics.named.data
        rotation = named.xmat[block].reshape(3, 3)
        yaw = math.atan2(rotation[1, 0], rotation[0, 0])
        yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2
        return BlockPose(tuple(float(v) for v in named.xpos[block]), yaw)

    def block_in_tcp(self, block: str) -> np.ndarray:
        """A block's center in the TCP frame (m): its change while held is slip in the fingers."""
        position, rotation = self.tcp_pose()
        return rotation.T @ (self.physics.named.data.xpos[block] - position)

    def latched(self, first: str, second: str) -> bool:
        """Whether two blocks are held together by their magnets."""
        return self.magnets.latched(self._body[first], self._body[second])

    def heavy_displacement_m(self) -> float:
        """How far the heavy object has moved on the table since the episode started (m)."""
        moved = self.physics.named.data.xpos["heavy"] - self._heavy_start
        return float(np.linalg.norm(moved[:2]))

    def blocks_between_pads(self) -> set[str]:
        """The blocks touching a pad now."""
        geoms = self.data.contact.geom[: self.data.ncon]
        blocks = self._block_of_geom[geoms[self._is_pad[geoms].any(axis=1)]]
        return {BLOCKS[i] for i in blocks.ravel().tolist() if i >= 0}

    def blocks_gripped(self) -> set[str]:
        """The blocks touching both pads now (held between the jaws)."""
        geoms = self.data.contact.geom[: self.data.ncon]
        touching: dict[str, set[int]] = {}
        for a, b in geoms.tolist():
            for pad, other in ((a, b), (b, a)):
                if pad in self._pad_geom_set and other in self._block_geoms:
                    touching.setdefault(self._block_geoms[other], set()).add(pad)
        return {block for block, pads in touching.items() if len(pads) == 2}

    # -- internals -----------------------------------------------------------------------

    def _set_physics(self, episode: EpisodeParameters) -> None:
        model = self.model
        for pair in self._pad_pairs.values():
            model.pair_friction[pair, 0:2] = episode.pad_mu_static
        for block in BLOCKS:
            model.pair_friction[pair_index(model, "table", f"{block}_block"), 0:2] = \
                episode.block_table_mu
        model.pair_friction[pair_index(model, "table", "heavy_box"), 0:2] = episode.heavy_table_mu
        heavy = self._body["heavy"]
        scale = episode.heavy_mass_kg / model.body_mass[heavy]
        model.body_mass[heavy] = episode.heavy_mass_kg
        model.body_inertia[heavy] *= scale
        if self.wide is not None:
            for block, share in self.wide.block_mass_scale.items():
                mass, inertia = self._scene_mass[block]
                model.body_mass[self._body[block]] = mass * share
                model.body_inertia[self._body[block]] = inertia * share
        mujoco.mj_setConst(model, self.data)

    def _move_heavy(self, offset_m: tuple[float, float]) -> tuple[float, ...]:
        """Displace the heavy object by ``offset_m`` (x, y) from the scene's place (after
        ``mj_setConst``, which puts it back); its keep-out for the block layout."""
        adr = self._qpos_adr["heavy"]
        self.data.qpos[adr:adr + 2] += offset_m
        x, y, *rest = HEAVY_KEEP_OUT
        return (x + offset_m[0], y + offset_m[1], *rest)

    def _light(self, share: float) -> None:
        """Set the scene lights' diffuse and specular intensity to ``share`` of the scene's."""
        diffuse, specular = self._scene_light
        self.model.light_diffuse[:] = diffuse * share
        self.model.light_specular[:] = specular * share

    def _run_steps(self, count: int) -> None:
        """Run ``count`` physics steps with the per-step work of the module docstring.

        The loop is the world's cost per physics step beside ``mj_step`` (bench/bench_world.py
        measures the ratio): what it calls is bound once, the servos' commands come from the
        period's plan, and the per-step work is plain floats where numpy's per-call cost would
        exceed the arithmetic.
        """
        model, data = self.model, self.data
        held = self.blocks_between_pads()
        # per held block: both pads' slip speeds, measured together, and their switches
        frictions = [(self._pad_speeds[b], [self._friction[(p, b)].advance for p in PADS])
                     for b in held]
        kappa = self.params["load_cell_shear_coupling"] if held else 0.0
        magnets, cell = self.magnets, self.load_cell
        step, timestep = mujoco.mj_step, model.opt.timestep
        # the servos' commands depend on time alone: planned for the whole period at once, at
        # the times each step will start (mj_step adds the timestep to data.time)
        times, now = [], data.time
        for _ in range(count):
            times.append(now)
            now += timestep
        arm_commands, write_arm = self.arm.commands(times), self.arm.write
        gripper_commands, write_gripper = self.gripper.commands(data, times), \
            self.gripper.write
        magnet_every, cell_every = self._magnet_every, self._load_cell_every
        samples, history = self.load_cell_samples, self._load_cell_history
        steps = self._steps
        try:
            for k in range(count):
                write_arm(data, arm_commands[k])
                write_gripper(data, gripper_commands[k])
                step(model, data)
                steps += 1
                for speeds, switches in frictions:
                    for switch, speed in zip(switches, speeds(model, data), strict=True):
                        switch(model, data, speed)
                if steps % magnet_every == 0:
                    events = magnets.update(data)
                    if events:
                        self.events.extend(events)
                if steps % cell_every == 0:
                    force = self.gripper.load_cell_n(data)
                    if force > self.peak_grip_force_n:
                        self.peak_grip_force_n = force
                    if kappa:
                        force -= kappa * self._left_pad_shear_n()
                    cell.sample(force, steps * timestep)
                    if cell.new_output:
                        sample = (cell.output_t_s, cell.output_n)
                        if self._reading_delay:  # the driver passes on the one before
                            self._late.append(sample)
                            sample = (self._late.popleft()
                                      if len(self._late) > self._reading_delay else None)
                        if sample is not None:
                            self._reading = sample
                            samples.append(sample)
                            history.append(sample)
        finally:
            self._steps = steps
        self._check_stable()

    def _spot_on(self, block: str):
        """The pads' spot on ``block``'s face (along its long axis, from the TCP), for the
        friction texture."""
        body, tcp = self._body[block], self._tcp_site

        def along(model: mujoco.MjModel, data: mujoco.MjData) -> float:
            axis = data.xmat[body].reshape(3, 3)[:, 0]
            return float(axis @ (data.xpos[body] - data.site_xpos[tcp]))
        return along

    def _left_pad_shear_n(self) -> float:
        """Magnitude of the tangential contact force on the load-cell (left) pad, in N: the sum
        over its contacts of each contact's tangential force.

        Read from the scene's ``left_pad_contacts`` sensor (MuJoCo's own contact sensor, which
        lists the pad's contacts in the order of the contact list with the forces of
        ``mj_contactForce``: the same sum, bit for bit), or, for a scene without that sensor
        or with more contacts than it holds, by a scan of the contact list.
        """
        if self._pad_contacts is not None:
            adr, slots = self._pad_contacts
            values = self.data.sensordata[adr:adr + 4 * slots].tolist()
            found = int(values[0])
            if found <= slots:
                total = 0.0
                for at in range(1, 4 * found, 4):
                    total += math.hypot(values[at + 1], values[at + 2])
                return total
        return self._scanned_left_pad_shear_n()

    def _scanned_left_pad_shear_n(self) -> float:
        """:meth:`_left_pad_shear_n` by a scan of the contact list."""
        data, model, force, total = self.data, self.model, self._force6, 0.0
        # a contact lists the pad once (a geom never touches itself): its row is the index
        # of the pad's entry in the flattened (ncon, 2) geom pairs, halved
        entries = np.flatnonzero(data.contact.geom[: data.ncon].ravel() == self._load_cell_pad)
        for c in (entries >> 1).tolist():
            mujoco.mj_contactForce(model, data, c, force)
            total += math.hypot(force[1], force[2])
        return total

    def _check_stable(self) -> None:
        warnings = {
            "BADQACC": mujoco.mjtWarning.mjWARN_BADQACC,
            "BADQPOS": mujoco.mjtWarning.mjWARN_BADQPOS,
            "BADQVEL": mujoco.mjtWarning.mjWARN_BADQVEL,
            "CONTACTFULL": mujoco.mjtWarning.mjWARN_CONTACTFULL,
            "CNSTRFULL": mujoco.mjtWarning.mjWARN_CNSTRFULL,
        }
        for name, index in warnings.items():
            if self.data.warning[index].number > 0:
                raise SimulationError(f"physics unstable at t={self.data.time:.3f} s: MuJoCo "
                                      f"warning {name} (try a smaller physics_timestep_s)")
        if not (np.isfinite(self.data.qpos).all() and np.isfinite(self.data.qvel).all()):
            raise SimulationError(f"physics diverged at t={self.data.time:.3f} s: non-finite "
                                  "state")


#: The left pad's contact sensor of ``scenes/xarm7.xml``: its data are, per contact slot, the
#: number of contacts found and the force in the contact frame (normal, two tangential).
PAD_CONTACT_SENSOR = "left_pad_contacts"
_FOUND_AND_FORCE = (1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)) | \
    (1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE))


def _pad_contact_sensor(model: mujoco.MjModel, pad_geom: int) -> tuple[int, int] | None:
    """``(sensordata address, contact slots)`` of :data:`PAD_CONTACT_SENSOR` when the scene
    has it as expected (a contact sensor of every contact of ``pad_geom``, unreduced, with the
    fields found and force), else None."""
    sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, PAD_CONTACT_SENSOR)
    if sensor < 0:
        return None
    fields, reduce, slots = (int(v) for v in model.sensor_intprm[sensor][:3])
    expected = (model.sensor_type[sensor] == mujoco.mjtSensor.mjSENS_CONTACT
                and model.sensor_objtype[sensor] == mujoco.mjtObj.mjOBJ_GEOM
                and model.sensor_objid[sensor] == pad_geom and model.sensor_refid[sensor] < 0
                and fields == _FOUND_AND_FORCE and reduce == 0 and slots > 0
                and model.sensor_dim[sensor] == 4 * slots)
    return (int(model.sensor_adr[sensor]), slots) if expected else None


def _validated(declared: tuple[Param, ...], params: dict[str, Any]) -> dict[str, Any]:
    """Check keyword parameters against declarations (the same checks a tree file gets)."""
    by_name = {p.name: p for p in declared}
    for key in params:
        if key not in by_name:
            raise UsageError(f"scene 'assembly': unknown parameter '{key}'; "
                             f"available: {', '.join(by_name)}")
    values = {p.name: params.get(p.name, p.default) for p in declared}
    for name, value in values.items():
        problem = by_name[name].check(value)  # null passes where the default is null
        if problem:
            raise UsageError(f"scene 'assembly': parameter '{name}' {problem}")
    return values
