"""A lumped-parameter model of an object held between two compliant fingers, at 1 kHz.

Why a model of its own: the rig (:mod:`bt_assembly.sim.rig`) and the MuJoCo scenes give one
kind of finger, one contact law and one way of loading. The zoo's domains need grasps whose
*mechanics* differ from case to case (how the grip is made, how the pad shears and rolls, how
friction falls and ripples, how the shear leaks into the load cell), so that a slip detector
trained on some of them meets a mechanism it has not seen in the held-out one.

Coordinates
    ``x`` is the grip axis (the load cell's axis), ``y`` the slide direction in the pads'
    plane (gravity pulls along ``+y`` by ``cos(tilt)``). Both fingers close symmetrically on
    the object; finger ``a`` is the instrumented one (``b`` too when ``instrumented == "both"``).

Normal (grip) subsystem
    Each jaw is a mass ``jaw_mass_kg`` on the gripper servo, a spring ``servo_stiffness_n_m``
    and damper ``servo_damping_n_s_m`` towards the commanded closure, pressing the pad into the
    object. The pad's compression ``delta = q - h(s) - u**2 / (2 R)`` gives the normal force:
    ``k_n * delta`` on a flat pad, ``k_h * delta**1.5`` (Hertz-like: the contact stiffens with
    load) on a curved one. ``q`` is the jaw closure, ``h(s)`` the object's half-thickness
    profile at the slide distance ``s`` (a taper ``thickness_slope`` and a waviness: sliding
    changes the squeeze), ``u**2 / (2 R)`` the approach lost when a curved fingertip of radius
    ``R`` rolls by the pad shear ``u``. The servo is either a position servo (the command is
    the closure calibrated for the commanded grip on the flat reference) or a force loop (an
    integral controller, bandwidth ``force_loop_hz``, on the gripper's own force estimate):
    the latter reacts to a squeeze change after slip. The jaw is integrated semi-implicitly
    (linearized contact stiffness), so stiff pads stay stable at 1 kHz. An external force
    along ``x`` (arm acceleration ``m a_x``, a tap) is shared quasi-statically: ``N_a = N +
    f_x / 2``, ``N_b = N - f_x / 2``; it shows in one finger's reading and cancels in the mean.

Tangential subsystem
    The object (mass ``mass_kg``) sits on the two pads' shear springs (``2 k_t``, damping
    ``2 c_t``; ``u`` the shear) and, optionally, a loader spring ``loader_stiffness_n_m`` pulled
    by a drive (a tensile tester's string). Stuck, object and pad surfaces move together: a
    linear oscillator, stepped exactly (matrix exponential), with the friction force carried
    ``F = 2 k_t u + 2 c_t u'``; it breaks away when ``|F| > mu_s tex(s) (N_a + N_b)``. Sliding,
    the friction is ``(mu_k + (mu_s - mu_k) exp(-(w / v_s)**2)) tex(s) (N_a + N_b) + b |w|``
    (a Stribeck fall with slip speed ``w`` and a viscous rise), the massless pad surface relaxes
    exponentially to that force, the object is driven by load minus friction, and it re-sticks
    when the slip speed reverses. The surface texture ``tex(s) = 1 + a sin(2 pi s / lambda +
    phi)`` makes friction ripple along the slide. Sustained sliding, stick-slip (velocity
    weakening against the loader's or the pads' compliance) and re-sticking follow from these
    rules; nothing is scripted.

Outputs (per 1 ms step): the common normal force and each finger's, the friction force carried
by the pads (``tangential``, both pads), the slide distance ``s`` and its speed, the pad shear.
A 10 s trace takes about 10-20 ms (a plain Python loop over precomputed input lists).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

#: The internal step, in s (1 kHz). The 20 Hz output period is 50 steps.
DT_S = 1e-3
#: Standard gravity, in m/s**2.
G_M_S2 = 9.81


@dataclass(frozen=True)
class Mechanics:
    """One grasp's mechanics (every field is recorded with the case).

    Attributes:
        mass_kg: the object's mass, kg.
        mu_s: static friction coefficient.
        mu_k: kinetic friction coefficient at high slip speed (<= mu_s).
        stribeck_speed_m_s: slip speed over which friction falls from mu_s to mu_k, m/s.
        viscous_n_s_m: viscous friction rise with slip speed (both pads), N s/m.
        texture_amplitude: relative ripple of friction along the slide (0: untextured).
        texture_wavelength_m: the texture's period along the slide, m.
        texture_phase: the texture's phase at s = 0, rad.
        pad_shape: ``"flat"`` (linear contact) or ``"curved"`` (Hertz-like, rolls).
        pad_radius_m: the curved fingertip's radius, m (ignored on a flat pad).
        pad_normal_stiffness_n_m: the pad's normal stiffness at the initial grip, N/m.
        pad_tangential_stiffness_n_m: one pad's shear stiffness, N/m.
        pad_tangential_damping_n_s_m: one pad's shear damping, N s/m.
        thickness_slope: taper of the object's half-thickness along the slide, m/m.
        thickness_amplitude_m: waviness of the half-thickness, m.
        thickness_wavelength_m: the waviness' period, m.
        coupling_a: share of finger a's tangential force read as normal by its cell.
        coupling_b: the same for finger b.
        instrumented: ``"one"`` (finger a's reading) or ``"both"`` (the mean of both).
        servo_mode: ``"position"`` or ``"force"`` (see the module docstring).
        servo_stiffness_n_m: the jaw servo's stiffness, N/m.
        servo_damping_n_s_m: the jaw servo's damping, N s/m.
        jaw_mass_kg: the jaw's reflected mass, kg.
        force_loop_hz: the force loop's bandwidth, Hz (``servo_mode == "force"``).
        loader_stiffness_n_m: the loader spring on the object, N/m (0: none).
        travel_stop_m: the slide ends at this distance either way, m: the object lands on a
            support (its flange, the table) that takes the load beyond what the pads hold.
    """

    mass_kg: float
    mu_s: float
    mu_k: float
    stribeck_speed_m_s: float
    viscous_n_s_m: float
    texture_amplitude: float
    texture_wavelength_m: float
    texture_phase: float
    pad_shape: Literal["flat", "curved"]
    pad_radius_m: float
    pad_normal_stiffness_n_m: float
    pad_tangential_stiffness_n_m: float
    pad_tangential_damping_n_s_m: float
    thickness_slope: float
    thickness_amplitude_m: float
    thickness_wavelength_m: float
    coupling_a: float
    coupling_b: float
    instrumented: Literal["one", "both"]
    servo_mode: Literal["position", "force"]
    servo_stiffness_n_m: float
    servo_damping_n_s_m: float
    jaw_mass_kg: float
    force_loop_hz: float
    loader_stiffness_n_m: float = 0.0
    travel_stop_m: float = 1.0


@dataclass(frozen=True)
class Loads:
    """What acts on the grasp at each 1 ms step (arrays of one length ``n``).

    Attributes:
        grip_cmd_n: the commanded grip force, N.
        tangential_n: external load on the object along ``y`` (gravity, inertia of the arm's
            acceleration, pushes, taps, vibration), N.
        normal_n: external force on the object along ``x`` (inertia, taps), N; shared
            between the fingers (module docstring).
        loader_x_m: the loader drive's position, m (used when the loader is stiff > 0).
    """

    grip_cmd_n: np.ndarray
    tangential_n: np.ndarray
    normal_n: np.ndarray
    loader_x_m: np.ndarray


@dataclass(frozen=True)
class GraspRecord:
    """A simulated grasp at the 1 kHz steps.

    Attributes:
        normal_n: the common normal force (pad compression), N.
        normal_a_n: finger a's normal force, N.
        normal_b_n: finger b's normal force, N.
        tangential_n: friction force carried by both pads together, N (each carries half).
        slide_m: slide distance of the object relative to the pads, m (signed).
        slip_speed_m_s: signed slide speed, m/s.
        shear_m: pad shear, m.
        breakaways: stick -> slip transitions.
    """

    normal_n: np.ndarray
    normal_a_n: np.ndarray
    normal_b_n: np.ndarray
    tangential_n: np.ndarray
    slide_m: np.ndarray
    slip_speed_m_s: np.ndarray
    shear_m: np.ndarray
    breakaways: int

    def reading_n(self, mech: Mechanics) -> np.ndarray:
        """The instrumented finger(s)' true reading: normal force plus the shear coupling."""
        half = 0.5 * self.tangential_n
        a = self.normal_a_n + mech.coupling_a * half
        if mech.instrumented == "one":
            return a
        return 0.5 * (a + self.normal_b_n + mech.coupling_b * half)

    def finger_tangential_n(self, mech: Mechanics) -> np.ndarray:
        """The tangential force through the instrumented finger(s) (the cell's crosstalk)."""
        return 0.5 * self.tangential_n


def _expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring a Taylor series (small matrices)."""
    norm = float(np.abs(a).sum(axis=1).max())
    squarings = max(0, math.ceil(math.log2(norm)) + 1) if norm > 0.5 else 0
    scaled = a / 2.0**squarings
    result = np.eye(a.shape[0])
    term = np.eye(a.shape[0])
    for k in range(1, 16):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def stick_step(mass_kg: float, stiffness_n_m: float, damping_n_s_m: float,
               dt_s: float = DT_S) -> tuple[float, float, float, float, float, float]:
    """The exact one-step map of the stuck oscillator ``m u'' = f - k u - c u'`` with ``f``
    held over the step: ``(p00, p01, p10, p11, g0, g1)`` with ``u' = p00 u + p01 v + g0 f``,
    ``v' = p10 u + p11 v + g1 f``."""
    aug = np.zeros((3, 3))
    aug[0, 1] = 1.0
    aug[1, 0] = -stiffness_n_m / mass_kg
    aug[1, 1] = -damping_n_s_m / mass_kg
    aug[1, 2] = 1.0 / mass_kg
    e = _expm(aug * dt_s)
    return (float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]), float(e[0, 2]),
            float(e[1, 2]))


def hertz_constant(mech: Mechanics, grip_n: float) -> float:
    """The curved pad's ``k_h`` with ``dN/ddelta = pad_normal_stiffness_n_m`` at ``grip_n``."""
    # N = k_h d**1.5, dN/dd = 1.5 k_h d**0.5 = k  ->  d = 1.5 N / k, k_h = N / d**1.5
    delta = 1.5 * grip_n / mech.pad_normal_stiffness_n_m
    return grip_n / delta**1.5


def compression_for(mech: Mechanics, k_h: float, force_n: float) -> float:
    """The pad compression that carries ``force_n`` (inverse contact law), m."""
    force_n = max(force_n, 0.0)
    if mech.pad_shape == "flat":
        return force_n / mech.pad_normal_stiffness_n_m
    return (force_n / k_h) ** (2.0 / 3.0)


def thickness(mech: Mechanics, slide_m: float) -> float:
    """The object's half-thickness change at slide distance ``slide_m`` (0 at s = 0), m."""
    h = mech.thickness_slope * slide_m
    if mech.thickness_amplitude_m:
        k = 2.0 * math.pi / mech.thickness_wavelength_m
        h += mech.thickness_amplitude_m * math.sin(k * slide_m)
    return h


def simulate_grasp(mech: Mechanics, loads: Loads, *, never_slip: bool = False,
                   dt_s: float = DT_S) -> GraspRecord:
    """Step the grasp through ``loads`` from its settled state under the first step's loads.

    Args:
        mech: the mechanics.
        loads: the inputs per step.
        never_slip: make static friction unbreakable (the counterfactual "had it not
            slipped" that measures what slip itself does to the reading).
        dt_s: the step, s.

    Returns:
        The record; ``breakaways`` counts stick -> slip transitions.
    """
    grip = np.asarray(loads.grip_cmd_n, dtype=float)
    n = grip.shape[0]
    m = mech.mass_kg
    kt = 2.0 * mech.pad_tangential_stiffness_n_m
    ct = 2.0 * mech.pad_tangential_damping_n_s_m
    kl = mech.loader_stiffness_n_m
    p00, p01, p10, p11, g0, g1 = stick_step(m, kt + kl, ct, dt_s)
    relax = math.exp(-dt_s * kt / ct) if ct > 0 else 0.0
    curved = mech.pad_shape == "curved"
    k_n = mech.pad_normal_stiffness_n_m
    k_h = hertz_constant(mech, float(grip[0])) if curved else 0.0
    inv2r = 0.5 / mech.pad_radius_m if curved else 0.0
    ks, cs, mj = mech.servo_stiffness_n_m, mech.servo_damping_n_s_m, mech.jaw_mass_kg
    force_mode = mech.servo_mode == "force"
    loop_gain = 2.0 * math.pi * mech.force_loop_hz * dt_s
    k_ref = ks * k_n / (ks + k_n)
    mu_s, dmu = mech.mu_s, mech.mu_s - mech.mu_k
    inv_vs = 1.0 / mech.stribeck_speed_m_s
    visc = mech.viscous_n_s_m
    tex_a = mech.texture_amplitude
    tex_k = 2.0 * math.pi / mech.texture_wavelength_m
    tex_phi = mech.texture_phase
    big = 1e12 if never_slip else 1.0
    slope, wave_a = mech.thickness_slope, mech.thickness_amplitude_m
    wave_k = 2.0 * math.pi / mech.thickness_wavelength_m

    # the calibrated closure command of a position servo (flat reference, no roll)
    grip_list = grip.tolist()
    q_ff = [compression_for(mech, k_h, g) + g / ks for g in grip_list]
    tang = np.asarray(loads.tangential_n, dtype=float).tolist()
    xd = np.asarray(loads.loader_x_m, dtype=float).tolist()

    # settled initial state: stuck, shear carrying the first load, jaw in equilibrium
    f0 = tang[0] + kl * xd[0]
    u = f0 / (kt + kl)
    v = 0.0
    s = 0.0
    h_s = 0.0
    tex = 1.0 + tex_a * math.sin(tex_phi)
    delta = compression_for(mech, k_h, float(grip[0]))
    roll = inv2r * u * u
    q = delta + roll
    q_int = 0.0
    if force_mode:
        q_int = q + float(grip[0]) / ks - q_ff[0]
    else:  # the position servo settles where k_s (q_cmd - q) = N(q - roll)
        lo, hi = 0.0, q_ff[0]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            d = max(mid - roll, 0.0)
            f = k_n * d if not curved else k_h * d * math.sqrt(d)
            if ks * (q_ff[0] - mid) > f:
                lo = mid
            else:
                hi = mid
        q = 0.5 * (lo + hi)
    qd = 0.0
    stuck = True
    at_stop = False
    stop = mech.travel_stop_m
    direction = 1.0
    w = 0.0
    breakaways = 0

    out_n = [0.0] * n
    out_f = [0.0] * n
    out_s = [0.0] * n
    out_u = [0.0] * n
    exp = math.exp
    sqrt = math.sqrt
    sin = math.sin
    for j in range(n):
        # normal force from the pad's compression
        d = q - h_s - inv2r * u * u
        if d <= 0.0:
            normal = 0.0
            k_loc = 0.0
        elif curved:
            root = sqrt(d)
            normal = k_h * d * root
            k_loc = 1.5 * k_h * root
        else:
            normal = k_n * d
            k_loc = k_n
        limit = 2.0 * normal
        # tangential
        if stuck:
            drive = tang[j] + kl * (xd[j] - s)
            u, v = p00 * u + p01 * v + g0 * drive, p10 * u + p11 * v + g1 * drive
            friction = kt * u + ct * v
            hold = mu_s * big * tex * limit
            if friction > hold or -friction > hold:
                if at_stop and friction * direction > 0.0:  # the support takes the rest
                    friction = direction * hold
                    u = (friction - ct * v) / kt
                else:
                    stuck = False
                    at_stop = False
                    breakaways += 1
                    direction = 1.0 if friction > 0 else -1.0
                    w = 0.0
        else:
            mu = mu_s - dmu * (1.0 - exp(-(w * inv_vs) ** 2))
            friction = direction * (mu * tex * limit + visc * w)
            u_inf = friction / kt
            u_new = u_inf + (u - u_inf) * relax
            y = s + u
            drive = tang[j] + kl * (xd[j] - y)
            v += dt_s * (drive - friction) / m
            y += v * dt_s
            s_new = y - u_new
            ws = (s_new - s) / dt_s
            u = u_new
            if ws * direction <= 0.0:  # the slide reverses: it sticks
                stuck = True
                u = y - s
            else:
                if s_new * direction >= stop:  # landed on the support
                    s_new = direction * stop
                    stuck = True
                    at_stop = True
                    v = 0.0
                s = s_new
                w = ws * direction
                h_s = slope * s + (wave_a * sin(wave_k * s) if wave_a else 0.0)
                tex = 1.0 + tex_a * sin(tex_k * s + tex_phi)
        # jaw: k_s (q_cmd - q) - c_s q' - N = m_j q'', semi-implicit in q
        if force_mode:
            q_int += loop_gain * (grip_list[j] - normal) / k_ref
        q_cmd = q_ff[j] + q_int
        qd = (qd + dt_s / mj * (ks * (q_cmd - q) - normal)) / (
            1.0 + dt_s * (cs + dt_s * (ks + k_loc)) / mj)
        q += dt_s * qd
        out_n[j] = normal
        out_f[j] = friction
        out_s[j] = s
        out_u[j] = u
    normal = np.asarray(out_n)
    fx = 0.5 * np.asarray(loads.normal_n, dtype=float)
    slide = np.asarray(out_s)
    speed = np.concatenate(([0.0], np.diff(slide) / dt_s))
    return GraspRecord(normal_n=normal, normal_a_n=np.maximum(normal + fx, 0.0),
                       normal_b_n=np.maximum(normal - fx, 0.0), tangential_n=np.asarray(out_f),
                       slide_m=slide, slip_speed_m_s=speed, shear_m=np.asarray(out_u),
                       breakaways=breakaways)
