"""Static and kinetic friction for one MuJoCo contact pair.

MuJoCo has a single friction coefficient per contact (static = kinetic), and its soft contacts
creep while they should stick (about 0.2 mm/s at ``impratio`` 10 on the slip rig). Real pads
have a higher breakaway coefficient ``mu_s`` than sliding coefficient ``mu_k``, and that drop is
one of the physical sources of a signature in the normal force at slip onset. This module adds
it with a two-state machine, run once per physics step, that rewrites the tangential friction
of one explicit ``<pair>`` (``model.pair_friction[i, 0:2]``):

- **stuck** (initial state): friction ``mu_s``. When the tangential relative speed at the
  contact exceeds ``slip_speed_m_s`` (default 1 mm/s, five times the creep measured at
  ``impratio`` 10), the pair is **sliding** from the next step on.
- **sliding**: friction ``mu_k``. When the speed stays below ``stick_speed_m_s`` (default
  0.3 mm/s, lower than the onset threshold: hysteresis) for ``stick_steps`` consecutive steps,
  the pair is **stuck** again.
- no contact between the two geoms for ``release_steps`` consecutive steps: the pair is
  reset to stuck (a new touch starts stuck). Shorter gaps (a light pad bouncing while it
  slides) keep the state.

Because MuJoCo itself slides only once the tangential force reaches ``mu * N`` and friction is
``mu_s`` while stuck, breakaway happens at ``mu_s * N``; the switch then drops the friction to
``mu_k * N`` and the stored tangential load is released (stick-slip dynamics, physical).

Limits, to keep in mind when reading results:

- Onset is detected from speed, one step late: the step in which the contact breaks away still
  uses ``mu_s``; the force falls to ``mu_k * N`` over the next steps.
- The threshold must sit above the solver's creep: a contact creeping faster than
  ``slip_speed_m_s`` (low ``impratio``, heavy loads) is declared sliding and loses its static
  friction. Below the re-stick threshold, a sliding contact that slows without stopping keeps
  ``mu_k`` until it has been slow for ``stick_steps`` steps.
- There is no Stribeck curve, no velocity or time dependence of ``mu_s`` (no ageing), and one
  state for the whole pair: several simultaneous contacts of the pair share it (the fastest
  one decides).
- Torsional and rolling coefficients (``pair_friction[i, 2:]``) are left as they are.
- It rewrites the model: use one model per simulated episode (or call :meth:`reset`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

#: A measurement of the tangential relative speed at the pair's contact, in m/s; None when the
#: two geoms are not in contact.
SpeedFn = Callable[[mujoco.MjModel, mujoco.MjData], float | None]


def pair_index(model: mujoco.MjModel, geom1: str, geom2: str) -> int:
    """The index of the explicit ``<pair>`` between two geoms (in either order).

    Args:
        model: the compiled model.
        geom1: name of one geom.
        geom2: name of the other geom.

    Returns:
        The row of ``model.pair_*`` arrays.

    Raises:
        ValueError: a geom does not exist, or no ``<pair>`` joins them.
    """
    ids = []
    for name in (geom1, geom2):
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if gid < 0:
            names = [model.geom(i).name for i in range(model.ngeom)]
            raise ValueError(f"no geom named {name!r}; geoms: {names}")
        ids.append(gid)
    wanted = {ids[0], ids[1]}
    for i in range(model.npair):
        if {int(model.pair_geom1[i]), int(model.pair_geom2[i])} == wanted:
            return i
    raise ValueError(
        f"no <pair> between geoms {geom1!r} and {geom2!r} (the model has {model.npair} pairs); "
        "add an explicit <contact><pair .../></contact> so its friction can be set")


def _skew(w: np.ndarray) -> np.ndarray:
    """The matrix S with S @ r == cross(w, r)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


class ContactSpeed:
    """Measures the tangential relative speed of two geoms at their contact point.

    Finds the active contact between the two geoms, computes both geoms' velocities at the
    contact point (linear velocity of the geom frame plus ``omega x r``) and returns the norm
    of the relative velocity's component in the contact's tangent plane. With several contacts
    between the two geoms, the largest speed is returned. Buffers are preallocated.
    """

    def __init__(self, model: mujoco.MjModel, geom1: int, geom2: int) -> None:
        """Create the measurement.

        Args:
            model: the compiled model.
            geom1: id of one geom.
            geom2: id of the other geom.
        """
        self.geom1 = int(geom1)
        self.geom2 = int(geom2)
        self._pair = {self.geom1, self.geom2}
        self._vel1 = np.zeros(6)
        self._vel2 = np.zeros(6)

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> float | None:
        """Return the tangential relative speed in m/s, or None without contact."""
        ncon = data.ncon
        if ncon == 0:
            return None
        geoms = data.contact.geom[:ncon]
        mask = (((geoms[:, 0] == self.geom1) & (geoms[:, 1] == self.geom2))
                | ((geoms[:, 0] == self.geom2) & (geoms[:, 1] == self.geom1)))
        if not mask.any():
            return None
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_GEOM, self.geom1,
                                 self._vel1, 0)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_GEOM, self.geom2,
                                 self._vel2, 0)
        points = data.contact.pos[:ncon][mask]
        normals = data.contact.frame[:ncon][mask][:, 0:3]
        # velocity of each geom at the contact points: v + omega x r, with omega x r written
        # as r @ skew(omega).T (np.cross costs tens of microseconds on small arrays)
        rel = (self._vel2[3:] - self._vel1[3:]
               + (points - data.geom_xpos[self.geom2]) @ _skew(self._vel2[:3]).T
               - (points - data.geom_xpos[self.geom1]) @ _skew(self._vel1[:3]).T)
        tangential = rel - np.sum(rel * normals, axis=1, keepdims=True) * normals
        return float(np.sqrt(np.max(np.sum(tangential * tangential, axis=1))))


class BodySlipSpeeds:
    """Tangential slip speeds between one body and several faces touching it (the two pads on
    a held block), from body velocities alone: cheaper than :class:`ContactSpeed` (no scan of
    the contact list), for a caller that already knows they are in contact.

    Each face's point is the center of its ``face_geom``; its normal is that geom's local axis
    ``normal_axis``. The body's velocity is read once per call for all the faces. Always
    returns speeds (never None): contact is the caller's knowledge.

    Args:
        model: the compiled model.
        face_geoms: ids of the geoms whose faces are in contact (the pads).
        other_body: id of the body on the other side (the block).
        normal_axis: 0, 1 or 2, the face geoms' local axis normal to their faces.
    """

    def __init__(self, model: mujoco.MjModel, face_geoms: Sequence[int], other_body: int,
                 normal_axis: int = 1) -> None:
        self.faces = [(int(g), int(model.geom_bodyid[g])) for g in face_geoms]
        self.other_body = int(other_body)
        self.normal_axis = normal_axis
        self._vel_face = np.zeros(6)
        self._vel_other = np.zeros(6)

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> list[float]:
        """The speed at each face, in m/s, in the order of ``face_geoms``."""
        # plain floats: this runs every physics step, and numpy's per-call overhead on
        # 3-vectors would cost more than the arithmetic
        velocity, body = mujoco.mj_objectVelocity, mujoco.mjtObj.mjOBJ_BODY
        velocity(model, data, body, self.other_body, self._vel_other, 0)
        ox, oy, oz = data.xpos[self.other_body].tolist()
        wox, woy, woz, vox, voy, voz = self._vel_other.tolist()
        axis, speeds = self.normal_axis, []
        geom_xpos, geom_xmat, xpos = data.geom_xpos, data.geom_xmat, data.xpos
        for face_geom, face_body in self.faces:
            velocity(model, data, body, face_body, self._vel_face, 0)
            px, py, pz = geom_xpos[face_geom].tolist()
            fx, fy, fz = xpos[face_body].tolist()
            wfx, wfy, wfz, vfx, vfy, vfz = self._vel_face.tolist()
            rfx, rfy, rfz = px - fx, py - fy, pz - fz
            rox, roy, roz = px - ox, py - oy, pz - oz
            # (v_other + w_other x r_other) - (v_face + w_face x r_face)
            relx = vox + woy * roz - woz * roy - (vfx + wfy * rfz - wfz * rfy)
            rely = voy + woz * rox - wox * roz - (vfy + wfz * rfx - wfx * rfz)
            relz = voz + wox * roy - woy * rox - (vfz + wfx * rfy - wfy * rfx)
            matrix = geom_xmat[face_geom].tolist()
            nx, ny, nz = matrix[axis], matrix[3 + axis], matrix[6 + axis]
            along = relx * nx + rely * ny + relz * nz
            tx, ty, tz = relx - along * nx, rely - along * ny, relz - along * nz
            speeds.append(math.sqrt(tx * tx + ty * ty + tz * tz))
        return speeds


class BodySlipSpeed:
    """:class:`BodySlipSpeeds` of one face: a :data:`SpeedFn` for
    :class:`StaticKineticFriction`.

    Args:
        model: the compiled model.
        face_geom: id of the geom whose face is in contact (a pad).
        other_body: id of the body on the other side (the block).
        normal_axis: 0, 1 or 2, the face geom's local axis normal to the face.
    """

    def __init__(self, model: mujoco.MjModel, face_geom: int, other_body: int,
                 normal_axis: int = 1) -> None:
        self._speeds = BodySlipSpeeds(model, (face_geom,), other_body, normal_axis)

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> float:
        return self._speeds(model, data)[0]


#: Wavelength range of the friction texture's components, in m.
TEXTURE_WAVELENGTHS_M = (0.004, 0.02)
#: Sinusoidal components of the friction texture.
TEXTURE_COMPONENTS = 6


class FrictionTexture:
    """Friction that varies along the block's surface: why sliding shows in the normal force.

    A real surface (a 3-D printed block's layer lines and flatness, a rubber pad's wear) does
    not have one friction coefficient: it varies with position. While the pad sticks it sits on
    one spot and the variation is invisible; while it slides it crosses the texture, the
    tangential force follows ``mu_k(x) N`` and, through the lever
    (``N = (tau - d F_t) / L``), so does the normal force: a fluctuation at the speed divided by
    the wavelength (0.25-10 Hz for 4-20 mm at the rig's 5-40 mm/s, up to the 20 Hz stream's
    Nyquist frequency) that exists only during relative motion.

    The profile is ``1 + amplitude * p(x)``: ``p`` a sum of :data:`TEXTURE_COMPONENTS` sines
    with wavelengths log-uniform in :data:`TEXTURE_WAVELENGTHS_M` and uniform phases, drawn
    from ``seed``, scaled to unit RMS, tabulated every 50 um over +/- 80 mm.

    Args:
        amplitude: RMS relative variation (0: no texture).
        seed: seed of the profile.
    """

    _STEP_M = 5e-5
    _HALF_RANGE_M = 0.08

    def __init__(self, amplitude: float, seed: int) -> None:
        rng = np.random.default_rng(seed)
        low, high = TEXTURE_WAVELENGTHS_M
        wavelengths = np.exp(rng.uniform(math.log(low), math.log(high), TEXTURE_COMPONENTS))
        phases = rng.uniform(0.0, 2 * math.pi, TEXTURE_COMPONENTS)
        x = np.arange(-self._HALF_RANGE_M, self._HALF_RANGE_M, self._STEP_M)
        profile = np.sin(2 * math.pi * x[:, None] / wavelengths + phases).sum(axis=1)
        profile /= math.sqrt(TEXTURE_COMPONENTS / 2)
        self.amplitude = float(amplitude)
        self._table = np.maximum(1.0 + self.amplitude * profile, 0.05).tolist()

    def factor(self, x_m: float) -> float:
        """The friction's relative value at position ``x_m`` along the surface."""
        i = int((x_m + self._HALF_RANGE_M) / self._STEP_M)
        return self._table[min(max(i, 0), len(self._table) - 1)]


class StaticKineticFriction:
    """Switches one contact pair's friction between ``mu_s`` (stuck) and ``mu_k`` (sliding).

    Call :meth:`update` after every ``mujoco.mj_step``; it measures the tangential speed,
    advances the stuck/sliding state and writes the pair's friction for the next step.

    Attributes:
        pair: row of the pair in ``model.pair_*``.
        mu_static: friction while stuck.
        mu_kinetic: friction while sliding.
        slip_speed_m_s: tangential speed above which a stuck contact is sliding.
        stick_speed_m_s: speed below which a sliding contact counts towards re-sticking.
        stick_steps: consecutive slow steps needed to re-stick.
        release_steps: consecutive steps without contact after which the pair is stuck again.
        sliding: the current state.
        speed_m_s: the latest measured speed (NaN without contact).
        events: ``(time_s, "slip" | "stick")`` for every transition since :meth:`reset`.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        pair: int | tuple[str, str],
        *,
        mu_static: float,
        mu_kinetic: float,
        slip_speed_m_s: float = 1e-3,
        stick_speed_m_s: float = 3e-4,
        stick_steps: int = 5,
        release_steps: int = 20,
        speed_fn: SpeedFn | None = None,
        texture: FrictionTexture | None = None,
        position_fn: Callable[[mujoco.MjModel, mujoco.MjData], float] | None = None,
    ) -> None:
        """Create the switch and set the pair's friction to ``mu_static``.

        Args:
            model: the compiled model; its ``pair_friction`` row is rewritten.
            pair: the pair's index, or the names of its two geoms.
            mu_static: breakaway coefficient, > 0.
            mu_kinetic: sliding coefficient, in (0, mu_static].
            slip_speed_m_s: onset threshold, > 0 (m/s).
            stick_speed_m_s: re-stick threshold, in (0, slip_speed_m_s) (m/s).
            stick_steps: physics steps the speed must stay under ``stick_speed_m_s``, >= 1.
            release_steps: physics steps without contact that end a slide, >= 1.
            speed_fn: measures the tangential relative speed (m/s, None without contact);
                defaults to :class:`ContactSpeed` on the pair's two geoms.
            texture: while sliding, the kinetic coefficient follows
                ``mu_kinetic * texture.factor(position_fn(model, data))``.
            position_fn: where on the textured surface the contact is, in m (with
                ``texture``).

        Raises:
            ValueError: an argument is out of range or the pair does not exist.
        """
        if isinstance(pair, tuple):
            index = pair_index(model, *pair)
        else:
            index = int(pair)
            if not 0 <= index < model.npair:
                raise ValueError(f"pair index {index} out of range: the model has "
                                 f"{model.npair} pairs")
        if not mu_static > 0:
            raise ValueError(f"mu_static must be > 0, got {mu_static}")
        if not 0 < mu_kinetic <= mu_static:
            raise ValueError(
                f"mu_kinetic must be in (0, mu_static={mu_static}], got {mu_kinetic}")
        if not slip_speed_m_s > 0:
            raise ValueError(f"slip_speed_m_s must be > 0, got {slip_speed_m_s}")
        if not 0 < stick_speed_m_s < slip_speed_m_s:
            raise ValueError(
                f"stick_speed_m_s must be in (0, slip_speed_m_s={slip_speed_m_s}) "
                f"(hysteresis), got {stick_speed_m_s}")
        if int(stick_steps) < 1:
            raise ValueError(f"stick_steps must be >= 1, got {stick_steps}")
        if int(release_steps) < 1:
            raise ValueError(f"release_steps must be >= 1, got {release_steps}")
        self.pair = index
        self.mu_static = float(mu_static)
        self.mu_kinetic = float(mu_kinetic)
        self.slip_speed_m_s = float(slip_speed_m_s)
        self.stick_speed_m_s = float(stick_speed_m_s)
        self.stick_steps = int(stick_steps)
        self.release_steps = int(release_steps)
        if texture is not None and position_fn is None:
            raise ValueError("a friction texture needs a position_fn")
        self.texture = texture if texture is not None and texture.amplitude > 0 else None
        self.position_fn = position_fn
        self.speed_fn: SpeedFn = speed_fn if speed_fn is not None else ContactSpeed(
            model, model.pair_geom1[index], model.pair_geom2[index])
        self.reset(model)

    def reset(self, model: mujoco.MjModel) -> None:
        """Return to stuck, clear the events and write ``mu_static`` into the model."""
        self.sliding = False
        self.speed_m_s = float("nan")
        self.events: list[tuple[float, str]] = []
        self._slow = 0
        self._absent = 0
        self._set(model, self.mu_static)

    @property
    def slip_onsets_s(self) -> list[float]:
        """The times of every stuck -> sliding transition, in s."""
        return [t for t, kind in self.events if kind == "slip"]

    def _set(self, model: mujoco.MjModel, mu: float) -> None:
        row = model.pair_friction[self.pair]
        row[0] = mu
        row[1] = mu

    def update(self, model: mujoco.MjModel, data: mujoco.MjData) -> bool:
        """Advance the state from the current step and set the friction for the next one.

        Args:
            model: the model whose pair friction is rewritten.
            data: the state just after ``mj_step``.

        Returns:
            True while sliding.
        """
        return self.advance(model, data, self.speed_fn(model, data))

    def advance(self, model: mujoco.MjModel, data: mujoco.MjData, speed: float | None) -> bool:
        """:meth:`update` with the speed measured by the caller (m/s, None without contact):
        for a caller that measures several pairs at once (:class:`BodySlipSpeeds`)."""
        if speed is None:
            self.speed_m_s = float("nan")
            self._absent += 1
            if self.sliding and self._absent >= self.release_steps:
                self.sliding = False
                self._slow = 0
                self.events.append((float(data.time), "stick"))
                self._set(model, self.mu_static)
            return self.sliding
        self._absent = 0
        self.speed_m_s = speed
        if not self.sliding:
            if speed > self.slip_speed_m_s:
                self.sliding = True
                self._slow = 0
                self.events.append((float(data.time), "slip"))
                self._set(model, self.mu_kinetic)
        elif speed < self.stick_speed_m_s:
            self._slow += 1
            if self._slow >= self.stick_steps:
                self.sliding = False
                self._slow = 0
                self.events.append((float(data.time), "stick"))
                self._set(model, self.mu_static)
        else:
            self._slow = 0
        if self.sliding and self.texture is not None:
            self._set(model, self.mu_kinetic * self.texture.factor(self.position_fn(model, data)))
        return self.sliding
