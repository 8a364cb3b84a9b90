"""The slip rig (the paper's section III-A1): one case = one press force, one friction, one slide.

Task Description
    ``scenes/slip_rig.xml``: a motor presses a compliant pad through a lever onto a prismatic
    block with a set normal force; the block is held still, then driven along x at a constant
    speed until the pad breaks away and slides. :func:`simulate_rig_case` records the true
    normal force (touch sensor) at 250 Hz, passes it through the load-cell model
    (:mod:`bt_assembly.sim.load_cell`) and records the 20 Hz stream with its ground truth:
    block-to-pad relative displacement and speed, and the slip onset time.

    Timeline of a case (``t = 0`` is the start of the record):

    - before ``t = 0``: a settle phase (``settle_s``) with zero friction, so the pad comes to
      rest on the block with the set force and no stored tangential load;
    - ``0 <= t < hold_s``: the block is held (stick; the no-slip data a detector must accept);
    - ``t >= hold_s``: the block's reference accelerates to ``slide_speed_m_s`` with a
      first-order profile (time constant ``drive_tau_s``, so the drive's inertial force stays
      small even at 0.02 N); the pad sticks and shears until the tangential force reaches
      ``mu_s * N``, breaks away, and slides at ``mu_k = mu_kinetic_ratio * mu_s``
      (:class:`bt_assembly.sim.friction.StaticKineticFriction`);
    - ``t >= hold_s + slide_s`` (when ``slide_s`` is set): the drive stops, its speed decaying
      with the same time constant; the pad sticks again and the grasp is stable once more,
      as when a real rig's stage reaches the end of its stroke. Without the stop a record
      would hold almost no stable grasp (one window's worth before the drive starts), and a
      detector trained on it would never learn what a still grasp after a slip looks like.

Physical slip signatures in the normal force (see the scene's header): the lever couples
friction into the normal force, ``N = (tau - d F_t) / L`` (falls while the pad sticks, flat
while it slides, steps up when friction drops from ``mu_s`` to ``mu_k``); the static/kinetic
drop itself releases the stored shear (stick-slip). ``lever_offset_m = 0`` and
``mu_kinetic_ratio = 1`` switch them off for ablations; what remains is MuJoCo's soft-contact
artefact (``bench/rig_signature.py`` measures each share).

Randomizations
    :meth:`RigCase.randomized` draws kinetic ratio, drive speed, hold time, pad compliance,
    contact time constant, load-cell settings (noise, offset, bandwidth), texture, press drift
    and slide time from a generator.
    The physics is deterministic; ``seed`` only seeds the load cell's noise.

Lower limit of the force range (measured, 10 mm/s slide): while sliding, MuJoCo's soft
elliptic contact chatters at small normal forces (the pad loses contact in part of the 1 ms
steps): 0.27 (mu 0.2) to 0.57 (mu 0.8) of the steps at 0.02 N, 0.03-0.18 at 0.1 N, none at
1 N and above. The mean force and the friction ratio stay right (tangential / (mu_k N) =
0.99-1.00), but the clean 20 Hz force then fluctuates by up to about 80 % of N (std) at
0.02 N while sliding: a solver artefact that appears only with slip, reported per trace in
``RigTrace.contact_loss_fraction`` and by ``bench/rig_signature.py``. At 0.02 N it is below the
default load-cell noise (0.01 N) in absolute terms. Slower slides chatter less
(``slide_speed_m_s``); a softer ``solreffriction`` removed it but broke Coulomb's law at
high ``mu * N`` (ratio 0.3-0.7), so it was not used.
"""

from __future__ import annotations

import copy
import functools
import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from bt_assembly.sim.friction import FrictionTexture, StaticKineticFriction
from bt_assembly.sim.load_cell import LoadCell, LoadCellConfig
from bt_assembly.sim.physics import dm_mujoco, dm_wrapper
from bt_assembly.sim.recording import Recording

#: Lever length (hinge axis to pad center, along x) in the scene, in m.
LEVER_LENGTH_M = 0.08
#: Height of the block's top face (the contact plane) in the scene, in m.
CONTACT_PLANE_Z_M = 0.04


def rig_scene_path() -> Path:
    """Path of ``slip_rig.xml`` among the built-in scenes."""
    from bt_assembly.resources import scenes_dir

    return scenes_dir() / "slip_rig.xml"


@functools.lru_cache(maxsize=4)
def _base_model(path: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(path)


#: Longest block travel :meth:`RigCase.randomized` draws, in m (the slide's range is +-0.06 m).
MAX_SLIDE_M = 0.05

#: Physical slip mechanisms that :meth:`RigCase.without` can switch off (ablations).
MECHANISMS = ("lever", "static_kinetic", "texture", "compliance")
@dataclass(frozen=True)
class RigCase:
    """One rig case: the paper's two variables plus the contact and sensor parameters.

    Attributes:
        normal_force_n: set press force ``N0 = tau / L`` in N (the paper's grid: 0.02-5.0).
        mu: static (breakaway) friction coefficient of the pad-block pair (0.2-0.8).
        mu_kinetic_ratio: ``mu_k / mu``, in (0, 1]; 1 switches the static/kinetic drop off.
        slide_speed_m_s: final block speed in m/s.
        hold_s: time the block is held before the drive starts, in s.
        slide_s: time the drive runs before it stops, in s; None (the default) runs it to the
            end of the record.
        drive_tau_s: time constant of the block speed's rise, in s.
        lever_offset_m: height of the hinge axis above the contact plane, in m; 0 switches the
            lever's friction-to-normal-force coupling off.
        pad_shear_stiffness_n_m: pad spring along the slide, in N/m.
        pad_normal_stiffness_n_m: pad spring along the press, in N/m.
        contact_timeconst_s: the pair's solref time constant, in s.
        contact_dampratio: the pair's solref damping ratio.
        timestep_s: physics step in s (must divide the load cell's raw period).
        settle_s: frictionless settle phase before ``t = 0``, in s.
        slip_speed_m_s: relative speed above which the pad slides (friction switch and
            relative-motion labels), in m/s.
        stick_speed_m_s: re-stick threshold of the friction switch, in m/s.
        texture_amplitude: RMS of the sliding friction's relative variation along the block's
            surface (:class:`~bt_assembly.sim.friction.FrictionTexture`); 0 switches it off.
        texture_seed: seed of the texture's profile.
        press_drift_per_s: relative drift of the press torque per second from ``t = 0``
            (a real grip's slow creep: a stable grasp is not perfectly constant).
        load_cell: the load-cell settings.
    """

    normal_force_n: float
    mu: float
    mu_kinetic_ratio: float = 0.85
    slide_speed_m_s: float = 0.01
    hold_s: float = 1.0
    slide_s: float | None = None
    drive_tau_s: float = 0.1
    lever_offset_m: float = 0.02
    pad_shear_stiffness_n_m: float = 2000.0
    pad_normal_stiffness_n_m: float = 5000.0
    contact_timeconst_s: float = 0.02
    contact_dampratio: float = 1.0
    timestep_s: float = 0.001
    settle_s: float = 0.3
    slip_speed_m_s: float = 1e-3
    stick_speed_m_s: float = 3e-4
    texture_amplitude: float = 0.25
    texture_seed: int = 0
    press_drift_per_s: float = 0.0
    load_cell: LoadCellConfig = field(default_factory=LoadCellConfig)

    def __post_init__(self) -> None:
        if not 0 < self.normal_force_n <= 40:
            raise ValueError(f"normal_force_n must be in (0, 40] N, got {self.normal_force_n}")
        if not 0 < self.mu <= 2:
            raise ValueError(f"mu must be in (0, 2], got {self.mu}")
        if not 0 < self.mu_kinetic_ratio <= 1:
            raise ValueError(f"mu_kinetic_ratio must be in (0, 1], got {self.mu_kinetic_ratio}")
        if not 0 <= self.lever_offset_m <= 0.05:
            raise ValueError(f"lever_offset_m must be in [0, 0.05] m, got {self.lever_offset_m}")
        for name in ("slide_speed_m_s", "drive_tau_s", "pad_shear_stiffness_n_m",
                     "pad_normal_stiffness_n_m", "contact_timeconst_s", "contact_dampratio",
                     "timestep_s", "slip_speed_m_s", "stick_speed_m_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not abs(self.press_drift_per_s) <= 0.2:
            raise ValueError(f"press_drift_per_s must be in [-0.2, 0.2], got "
                             f"{self.press_drift_per_s}")
        if not 0 <= self.texture_amplitude <= 0.6:
            raise ValueError(f"texture_amplitude must be in [0, 0.6], got "
                             f"{self.texture_amplitude}")
        if self.hold_s < 0 or self.settle_s < 0:
            raise ValueError("hold_s and settle_s must be >= 0")
        if self.slide_s is not None and not self.slide_s > 0:
            raise ValueError(f"slide_s must be > 0 or None, got {self.slide_s}")
        if self.slide_speed_m_s <= self.slip_speed_m_s:
            raise ValueError(
                f"slide_speed_m_s ({self.slide_speed_m_s}) must exceed slip_speed_m_s "
                f"({self.slip_speed_m_s}), or the slide is never labelled as slip")
        if self.contact_timeconst_s < 2 * self.timestep_s:
            raise ValueError("contact_timeconst_s must be at least twice timestep_s")
        steps = (1.0 / self.load_cell.sample_rate_hz) / self.timestep_s
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ValueError(
                f"timestep_s={self.timestep_s} must divide the load cell's raw period "
                f"1/{self.load_cell.sample_rate_hz:g} s")

    @property
    def mu_kinetic(self) -> float:
        """The sliding friction coefficient ``mu * mu_kinetic_ratio``."""
        return self.mu * self.mu_kinetic_ratio

    @classmethod
    def randomized(cls, normal_force_n: float, mu: float, rng: np.random.Generator,
                   **overrides: object) -> RigCase:
        """A case with contact, drive and sensor parameters drawn from ``rng``.

        Ranges: ``mu_kinetic_ratio`` U(0.7, 0.95); ``slide_speed_m_s`` U(5, 40) mm/s;
        ``hold_s`` U(1, 2.5); pad stiffnesses log-uniform within x/1.5 of the defaults;
        ``contact_timeconst_s`` U(0.015, 0.03); load cell: ``noise_std_n`` U(0.005, 0.02),
        ``offset_n`` U(-0.05, 0.05), ``bandwidth_hz`` U(25, 60); ``texture_amplitude``
        U(0.15, 0.35), a ``texture_seed``, ``press_drift_per_s`` U(-0.03, 0.03) and
        ``slide_s`` U(1, 2.5), cut to :data:`MAX_SLIDE_M` / ``slide_speed_m_s`` so the block
        stays on its slide (drawn last, in that order).

        Why these: the slide speeds cover a gripper dragged by an arm (the xArm scene's slides
        peak near 25 mm/s); fast sliding over the textured face makes the normal force chatter
        the way a fingertip's stick-slip does, where 5-15 mm/s left a sliding pad smoother
        than a held one (``bench/slip_domain_gap.py``). The hold before and the stillness
        after the slide give the record stable-grasp windows on both sides of a slip.

        Args:
            normal_force_n: set press force in N.
            mu: static friction coefficient.
            rng: the generator to draw from.
            **overrides: fields to set instead of drawing them.

        Returns:
            The case.
        """
        def log_uniform(center: float) -> float:
            return float(center * math.exp(rng.uniform(-math.log(1.5), math.log(1.5))))

        cell = LoadCellConfig(noise_std_n=float(rng.uniform(0.005, 0.02)),
                              offset_n=float(rng.uniform(-0.05, 0.05)),
                              bandwidth_hz=float(rng.uniform(25.0, 60.0)))
        values: dict[str, object] = dict(
            mu_kinetic_ratio=float(rng.uniform(0.7, 0.95)),
            slide_speed_m_s=float(rng.uniform(0.005, 0.04)),
            hold_s=float(rng.uniform(1.0, 2.5)),
            pad_shear_stiffness_n_m=log_uniform(2000.0),
            pad_normal_stiffness_n_m=log_uniform(5000.0),
            contact_timeconst_s=float(rng.uniform(0.015, 0.03)),
            load_cell=cell,
        )
        values["texture_amplitude"] = float(rng.uniform(0.15, 0.35))
        values["texture_seed"] = int(rng.integers(2**31))
        values["press_drift_per_s"] = float(rng.uniform(-0.03, 0.03))
        values["slide_s"] = float(rng.uniform(1.0, 2.5))
        values.update(overrides)
        if "slide_s" not in overrides:
            values["slide_s"] = min(float(values["slide_s"]),  # type: ignore[arg-type]
                                    MAX_SLIDE_M / float(values["slide_speed_m_s"]))  # type: ignore[arg-type]
        return cls(normal_force_n=float(normal_force_n), mu=float(mu), **values)  # type: ignore[arg-type]

    def without(self, *mechanisms: str) -> RigCase:
        """This case with physical slip mechanisms switched off, for ablations.

        Args:
            *mechanisms: any of :data:`MECHANISMS`: ``"lever"`` (``lever_offset_m = 0``),
                ``"static_kinetic"`` (``mu_kinetic_ratio = 1``), ``"texture"``
                (``texture_amplitude = 0``) and ``"compliance"`` (pad springs 20x stiffer).

        Returns:
            The modified case.

        Raises:
            ValueError: an unknown mechanism name.
        """
        changes: dict[str, float] = {}
        for name in mechanisms:
            if name == "lever":
                changes["lever_offset_m"] = 0.0
            elif name == "static_kinetic":
                changes["mu_kinetic_ratio"] = 1.0
            elif name == "texture":
                changes["texture_amplitude"] = 0.0
            elif name == "compliance":
                changes["pad_shear_stiffness_n_m"] = 20 * self.pad_shear_stiffness_n_m
                changes["pad_normal_stiffness_n_m"] = 20 * self.pad_normal_stiffness_n_m
            else:
                raise ValueError(f"unknown mechanism {name!r}; known: {', '.join(MECHANISMS)}")
        return replace(self, **changes)


@dataclass
class RigTrace:
    """What one rig case recorded. Times are from the start of the record (after settling).

    Attributes:
        case: the case simulated.
        seed: the load cell's noise seed.
        t_250hz_s: raw sample instants, shape (n,).
        true_normal_250hz_n: touch-sensor normal force at those instants, in N.
        true_tangential_250hz_n: magnitude of the pair's tangential contact force, in N.
        drive_force_250hz_n: force of the block's drive servo, in N (friction plus the block's
            inertia).
        raw_250hz_n: the load cell's raw readings, in N.
        t_20hz_s: nominal instants of the decimated stream, shape (m,).
        out_20hz_n: the load cell's 20 Hz readings, in N (what a slip detector sees).
        rel_disp_20hz_m: block displacement relative to the pad's contact point since ``t = 0``,
            along x, at the 20 Hz instants, in m.
        rel_speed_20hz_m_s: tangential relative speed at the contact at the 20 Hz instants,
            in m/s.
        slip_20hz: relative-motion label, ``rel_speed_20hz_m_s > case.slip_speed_m_s``.
        slip_onset_s: first stuck -> sliding transition (1 physics-step resolution), NaN if
            the pad never slipped.
        events: every ``(time_s, "slip" | "stick")`` transition of the friction switch.
        contact_loss_fraction: fraction of the physics steps after onset in which the pad
            carried no normal force (the low-force chatter; see the module docstring).
        wall_s: wall-clock time of the simulation, in s.
    """

    case: RigCase
    seed: int
    t_250hz_s: np.ndarray
    true_normal_250hz_n: np.ndarray
    true_tangential_250hz_n: np.ndarray
    drive_force_250hz_n: np.ndarray
    raw_250hz_n: np.ndarray
    t_20hz_s: np.ndarray
    out_20hz_n: np.ndarray
    rel_disp_20hz_m: np.ndarray
    rel_speed_20hz_m_s: np.ndarray
    slip_20hz: np.ndarray
    slip_onset_s: float
    events: list[tuple[float, str]]
    contact_loss_fraction: float
    wall_s: float

    def parameters(self) -> dict[str, object]:
        """The case's parameters and the seed as a flat JSON-ready mapping."""
        params = asdict(self.case)
        cell = params.pop("load_cell")
        params.update({f"load_cell_{k}": v for k, v in cell.items()})
        params["seed"] = self.seed
        return params


class _RigSpeed:
    """Tangential relative speed of block and pad at the pad's lowest point, from kinematics.

    Defined with or without contact (the pad stays on the block; a bouncing pad is off it by
    micrometres), so the friction switch and the labels see the same signal.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self._pad = model.geom("pad").id
        self._radius = float(model.geom_size[self._pad, 0])
        self._block_dof = int(model.joint("block_x").dofadr[0])
        self._vel = np.zeros(6)

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> float:
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_GEOM, self._pad, self._vel, 0)
        wx, wy, _, vx, vy, _ = self._vel.tolist()
        # velocity of the point r = (0, 0, -radius) from the pad's center: v + w x r
        pad_vx = vx - self._radius * wy
        pad_vy = vy + self._radius * wx
        return math.hypot(data.qvel[self._block_dof] - pad_vx, pad_vy)


def drive_reference_m(s: float, speed_m_s: float, tau_s: float,
                      slide_s: float | None = None) -> float:
    """The block drive's position reference ``s`` seconds after the drive starts, in m.

    The speed rises as ``v (1 - exp(-s / tau))``; after ``slide_s`` (if set) it decays as
    ``v_stop exp(-(s - slide_s) / tau)``, so the block comes to rest
    ``v_stop * tau`` past where it was at the stop. Zero before the start (``s <= 0``).
    """
    if s <= 0:
        return 0.0
    if slide_s is None or s <= slide_s:
        return speed_m_s * (s - tau_s * (1.0 - math.exp(-s / tau_s)))
    at_stop = drive_reference_m(slide_s, speed_m_s, tau_s)
    speed_at_stop = speed_m_s * (1.0 - math.exp(-slide_s / tau_s))
    return at_stop + speed_at_stop * tau_s * (1.0 - math.exp(-(s - slide_s) / tau_s))


def _configure(model: mujoco.MjModel, case: RigCase) -> None:
    """Write the case's parameters into a fresh copy of the scene's model."""
    model.opt.timestep = case.timestep_s
    lever = model.body("lever").id
    mount = model.body("pad_mount").id
    radius = float(model.geom_size[model.geom("pad").id, 0])
    model.body_pos[lever, 2] = CONTACT_PLANE_Z_M + case.lever_offset_m
    model.body_pos[mount, 2] = radius - case.lever_offset_m
    for joint, stiffness in (("pad_x", case.pad_shear_stiffness_n_m),
                             ("pad_z", case.pad_normal_stiffness_n_m)):
        jid = model.joint(joint).id
        dof = int(model.jnt_dofadr[jid])
        k0 = float(model.jnt_stiffness[jid])
        # keep the scene's damping ratio
        model.dof_damping[dof] *= math.sqrt(stiffness / k0)
        model.jnt_stiffness[jid] = stiffness
    pair = 0
    model.pair_solref[pair] = (case.contact_timeconst_s, case.contact_dampratio)


def simulate_rig_case(case: RigCase, seed: int = 0, duration_s: float = 4.0) -> RigTrace:
    """Simulate one rig case and record the load cell and the ground truth.

    Args:
        case: the case.
        seed: seed of the load cell's noise (the physics has no randomness).
        duration_s: length of the record after settling, in s.

    Returns:
        The trace.

    Raises:
        ValueError: ``duration_s`` is not positive.
        RuntimeError: the physics diverged (a non-finite state).
    """
    if not duration_s > 0:
        raise ValueError(f"duration_s must be > 0, got {duration_s}")
    wall0 = time.perf_counter()
    model = copy.deepcopy(_base_model(str(rig_scene_path())))
    _configure(model, case)
    # stepped on MuJoCo's own structures (the 250 Hz loop below), held by a dm_control Physics
    data = dm_mujoco.Physics.from_model(dm_wrapper.MjModel(model)).data.ptr
    pair = 0
    press = model.actuator("press").id
    drive = model.actuator("drive").id
    touch_adr = int(model.sensor_adr[model.sensor("pad_touch").id])
    block_q = int(model.jnt_qposadr[model.joint("block_x").id])
    pad_geom = model.geom("pad").id
    geoms = {int(model.pair_geom1[pair]), int(model.pair_geom2[pair])}

    data.ctrl[press] = case.normal_force_n * LEVER_LENGTH_M
    data.ctrl[drive] = 0.0
    model.pair_friction[pair, 0:2] = 0.0
    step = mujoco.mj_step
    for _ in range(round(case.settle_s / case.timestep_s)):
        step(model, data)
    data.time = 0.0

    speed = _RigSpeed(model)
    x_block0 = float(data.qpos[block_q])
    x_pad0 = float(data.geom_xpos[pad_geom, 0])

    def along_block(model: mujoco.MjModel, data: mujoco.MjData) -> float:
        """The pad's spot on the block's face: relative displacement since ``t = 0``."""
        return (data.qpos[block_q] - x_block0) - (data.geom_xpos[pad_geom, 0] - x_pad0)

    texture = FrictionTexture(case.texture_amplitude, case.texture_seed) \
        if case.texture_amplitude > 0 else None
    friction = StaticKineticFriction(
        model, pair, mu_static=case.mu, mu_kinetic=case.mu_kinetic,
        slip_speed_m_s=case.slip_speed_m_s, stick_speed_m_s=case.stick_speed_m_s,
        speed_fn=speed, texture=texture, position_fn=along_block)
    cell = LoadCell(case.load_cell, seed)

    dt = case.timestep_s
    per_sample = round(1.0 / case.load_cell.sample_rate_hz / dt)
    n_steps = round(duration_s / dt)
    n_raw = (n_steps + per_sample - 1) // per_sample
    record = Recording(n_raw, ("t", "normal", "tangential", "drive", "raw"),
                       ("t", "out", "disp", "speed"))
    force6 = np.zeros(6)

    v, tau, hold = case.slide_speed_m_s, case.drive_tau_s, case.hold_s
    sensordata, ctrl, qpos, geom_xpos = data.sensordata, data.ctrl, data.qpos, data.geom_xpos
    update = friction.update
    press_torque, drift = case.normal_force_n * LEVER_LENGTH_M, case.press_drift_per_s
    onset_step = -1
    steps_lost = 0
    j = 0
    for i in range(n_steps):
        if i % per_sample == 0:
            # sample the state at t = i * dt (before stepping), so raw sample j is at j * 4 ms
            t_s = i * dt
            fn = float(sensordata[touch_adr])
            ft = 0.0
            for c in range(data.ncon):
                g = data.contact.geom[c]
                if int(g[0]) in geoms and int(g[1]) in geoms:
                    mujoco.mj_contactForce(model, data, c, force6)
                    ft = math.hypot(force6[1], force6[2])
            if not math.isfinite(fn) or not math.isfinite(ft):
                raise RuntimeError(f"rig physics diverged at t = {t_s:.3f} s ({case})")
            record.sample(j, t=t_s, normal=fn, tangential=ft,
                          drive=data.actuator_force[drive], raw=cell.sample(fn, t_s))
            if cell.new_output:
                record.emit(t=cell.output_t_s, out=cell.output_n,
                            disp=(qpos[block_q] - x_block0) - (geom_xpos[pad_geom, 0] - x_pad0),
                            speed=speed(model, data))
            j += 1
        if drift:
            ctrl[press] = press_torque * (1.0 + drift * i * dt)
        ctrl[drive] = drive_reference_m(i * dt - hold, v, tau, case.slide_s)
        step(model, data)
        was_sliding = friction.sliding
        update(model, data)
        if onset_step < 0:
            if friction.sliding and not was_sliding:
                onset_step = i
        elif sensordata[touch_adr] <= 0.0:
            steps_lost += 1
    if not np.all(np.isfinite(qpos)):
        raise RuntimeError(f"rig physics diverged ({case})")
    onset_s = friction.slip_onsets_s[0] if friction.events else math.nan
    after = n_steps - onset_step - 1 if onset_step >= 0 else 0
    speed_arr = record.stream("speed")
    raw = record.raw
    return RigTrace(
        case=case, seed=seed, t_250hz_s=raw["t"], true_normal_250hz_n=raw["normal"],
        true_tangential_250hz_n=raw["tangential"], drive_force_250hz_n=raw["drive"],
        raw_250hz_n=raw["raw"], t_20hz_s=record.stream("t"), out_20hz_n=record.stream("out"),
        rel_disp_20hz_m=record.stream("disp"), rel_speed_20hz_m_s=speed_arr,
        slip_20hz=speed_arr > case.slip_speed_m_s, slip_onset_s=onset_s,
        events=list(friction.events),
        contact_loss_fraction=steps_lost / after if after > 0 else 0.0,
        wall_s=time.perf_counter() - wall0)
