"""One case of a zoo domain: its drawn mechanics, sensor and schedule, and simulating it.

What every domain shares, so a domain module only says *what happens* to its grasps:

- :func:`draw_mechanics`: the variable mechanics of :class:`~.grasp_model.Mechanics` (pad
  shape, texture, taper, coupling, fingers, servo kind and stiffnesses), drawn the same way in
  every domain from the case's generator;
- the schedule: a list of actions (plain dicts, so a case's parameters are JSON), each a
  ``kind`` with its start ``t0_s``, ``duration_s``, amplitudes and the disturbance it is
  (:data:`~bt_assembly.slip_study.traces.DISTURBANCES`, ``"none"`` when it is the slip's
  cause, not a disturbance); :func:`build_loads` turns it into the model's 1 kHz inputs;
- :func:`run_case`: simulate, measure, label, mark and score a :class:`CaseSpec`; the task a
  worker runs for each case of a set (:mod:`.domain_set`).

Action kinds (amplitudes in brackets)
    ``grip`` (``target_n``): the grip command goes to ``target_n`` over ``duration_s`` (linear;
    5 ms: a step); ``load`` (``peak_n``): a tangential push ramping to ``peak_n`` over
    ``duration_s``, held ``hold_s``, released over ``release_s``; ``pull`` (``speed_m_s``):
    the loader spring's drive moves at ``speed_m_s`` for ``duration_s``, holds ``hold_s``,
    returns over ``release_s``; ``tap`` and ``nudge`` (``tangential_n``, ``normal_n``): a
    half-sine (tap, 5-40 ms) or raised-cosine (nudge, 0.1-0.8 s) force on the object;
    ``move`` (``distance_m``): a minimum-jerk arm move whose acceleration loads the object by
    ``m a`` along ``y`` (share ``tangential_share``) and ``x`` (``normal_share``); ``stop``
    (``speed_m_s``): an abrupt stop from that speed, a half-sine deceleration over
    ``duration_s``; ``vibration`` (``accel_m_s2``, ``grip_ripple_n``): the gripper vibrates at
    ``freq_hz`` (a sinusoid, or band noise ``freq_hz`` +/- ``band_hz`` when ``band_hz`` > 0);
    ``wiggle`` (``angle_rad``): the object is rotated about the grip axis, ``angle_rad sin(2 pi
    f t)``, so gravity's share along the slide oscillates.

Labels and events (20 Hz)
    A sample's relative speed is the slide path covered in the 50 ms ending at it, / 50 ms (so a
    burst shorter than a period still shows), ``rel_disp`` the signed slide distance; a sample
    is slip above 1 mm/s. An *event* is a run of slip samples; runs less than 0.5 s apart are one
    event. A disturbance marks the samples from its start to 0.5 s after its end.

Visibility (per event, from the noiseless stream)
    ``visibility_hint``: :func:`~.sensor_chain.visibility` of the first event (the largest
    change in the 1 s from onset against the 0.5 s before, in noise stds); an event is
    "expected invisible" below :data:`INVISIBLE_BELOW` (3 stds). ``slip_signature_snr``: the
    largest difference, in the 1 s after the first onset, between the noiseless stream and the
    one the same case gives when its friction cannot break (what slip itself does to the
    reading, whatever else moves it), in noise stds.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ..traces import DISTURBANCES, SAMPLE_RATE_HZ
from .grasp_model import DT_S, G_M_S2, Loads, Mechanics, simulate_grasp
from .sensor_chain import STEPS_PER_OUTPUT, SensorChain, measure, visibility

#: Relative speed above which a 20 Hz sample is slip, m/s.
SLIP_SPEED_M_S = 1e-3
#: Events closer than this are one, s.
EVENT_MERGE_S = 0.5
#: An event is "expected invisible" when its visibility_hint is below this, noise stds.
INVISIBLE_BELOW = 3.0
#: How long a disturbance's transient is marked after it ends, s.
TRANSIENT_S = 0.5
#: The quiet settled grasp every trace starts with, at least, s.
QUIET_S = 2.0
#: The longest trace, s, and the latest start of a scheduled action after the first.
MAX_DURATION_S = 20.0
LAST_START_S = 17.0
#: The amplitude fields of each action kind (scaled together by :func:`scaled_actions`).
AMPLITUDES = {"grip": (), "load": ("peak_n",), "pull": ("speed_m_s",),
              "tap": ("tangential_n", "normal_n"), "nudge": ("tangential_n", "normal_n"),
              "move": ("distance_m",), "stop": ("speed_m_s",),
              "vibration": ("accel_m_s2", "grip_ripple_n"), "wiggle": ("angle_rad",)}


@dataclass(frozen=True)
class CaseSpec:
    """Everything one case is simulated from (drawn by a domain from the case's generator).

    Attributes:
        domain: the domain's name.
        case_id: the case's id in its set.
        duration_s: the trace's length, s (a multiple of 0.05).
        grip_n: the grip command of the settled hold, N.
        tilt_rad: angle of the slide axis from the downward vertical (gravity's share along
            the slide is ``cos``), rad.
        normal_gravity_n: gravity's share along the grip axis, N (constant).
        mechanics: the grasp's mechanics.
        sensor: the load cell.
        actions: the schedule (module docstring), in time order.
        scenario: the domain's own scenario parameters (flat JSON values, the same keys in
            every case of the domain).
        never_slip: the domain promises no slip: disturbances are scaled down (by 0.6, at most
            8 times, then dropped) until the grasp never breaks away.
    """

    domain: str
    case_id: int
    duration_s: float
    grip_n: float
    tilt_rad: float
    normal_gravity_n: float
    mechanics: Mechanics
    sensor: SensorChain
    actions: tuple[dict[str, Any], ...]
    scenario: dict[str, Any] = field(default_factory=dict)
    never_slip: bool = False

    @property
    def n_samples(self) -> int:
        """Samples at 20 Hz."""
        return round(self.duration_s * SAMPLE_RATE_HZ) + 1

    def parameters(self) -> dict[str, Any]:
        """Every parameter of the case as flat JSON values (``mech_*``, ``sensor_*``, the
        scenario's, and the schedule as a JSON string)."""
        params: dict[str, Any] = {"duration_s": self.duration_s, "grip_n": self.grip_n,
                                  "tilt_rad": self.tilt_rad,
                                  "normal_gravity_n": self.normal_gravity_n,
                                  "never_slip": self.never_slip}
        params.update({f"mech_{k}": v for k, v in asdict(self.mechanics).items()})
        params.update({f"sensor_{k}": v for k, v in asdict(self.sensor).items()})
        params["coupling_total"] = self.coupling_total
        params.update(self.scenario)
        params["n_actions"] = len(self.actions)
        params["schedule"] = json.dumps(list(self.actions), sort_keys=True)
        return params

    @property
    def coupling_total(self) -> float:
        """The reading's total share of a finger's tangential force: mechanical coupling
        (mean over the instrumented fingers) plus the cell's crosstalk."""
        m = self.mechanics
        c = m.coupling_a if m.instrumented == "one" else 0.5 * (m.coupling_a + m.coupling_b)
        return self.sensor.gain * c + self.sensor.crosstalk


def log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    """A log-uniform draw in [low, high]."""
    return float(np.exp(rng.uniform(math.log(low), math.log(high))))


def draw_mechanics(rng: np.random.Generator, *, mass_kg: float, grip_max_n: float,
                   mu_s: float, travel_stop_m: float, loader_stiffness_n_m: float = 0.0
                   ) -> Mechanics:
    """The variable mechanics of one grasp (see :class:`~.grasp_model.Mechanics`).

    Draws, in this order: kinetic ratio 0.55-0.98, Stribeck speed 0.5-10 mm/s, viscous 0.3-20
    N s/m, texture (40 %: amplitude 3-25 %, wavelength 0.2-3 mm), pad shape (curved in half,
    radius 5-40 mm, raised where needed so that rolling under the largest load costs under 30 %
    of the compression), pad normal stiffness 200-20000 N/m (log-uniform; at least the
    stiffness that keeps ``grip_max_n`` under 6 mm of compression), shear stiffness 0.2-1 of it
    (at least what keeps the shear at the hold's capacity under 3 mm), shear damping ratio
    0.05-0.6, taper (35 %) and waviness (25 %) bounded so that sliding to the travel stop
    never unloads the pad, coupling (30 % within +/- 0.02, else +/- 0.4, each finger),
    one instrumented finger (70 %) or both, servo (position 65 %, else a force loop of 1-15 Hz),
    servo stiffness 1e3-5e4 N/m, jaw mass 0.05-0.5 kg, servo damping ratio 0.2-1.2.

    Args:
        rng: the case's generator.
        mass_kg: the object's mass, kg.
        grip_max_n: the largest grip the case commands, N.
        mu_s: static friction coefficient.
        travel_stop_m: where the slide ends on a support, m (:class:`~.grasp_model.Mechanics`).
        loader_stiffness_n_m: a loader spring on the object, N/m (0: none).
    """
    mu_k = mu_s * float(rng.uniform(0.55, 0.98))
    stribeck = log_uniform(rng, 0.5e-3, 10e-3)
    viscous = log_uniform(rng, 0.3, 20.0)
    textured = rng.random() < 0.4
    tex_amp = float(rng.uniform(0.03, 0.25)) if textured else 0.0
    tex_len = log_uniform(rng, 0.2e-3, 3e-3)
    tex_phase = float(rng.uniform(0.0, 2.0 * math.pi))
    curved = rng.random() < 0.5
    radius = log_uniform(rng, 5e-3, 40e-3)
    k_n = log_uniform(rng, max(200.0, grip_max_n / 0.006), 2e4)
    shear_max = 2.0 * mu_s * grip_max_n
    k_t = max(k_n * float(rng.uniform(0.2, 1.0)), shear_max / (2.0 * 3e-3))
    zeta_t = float(rng.uniform(0.05, 0.6))
    c_t = zeta_t * math.sqrt(2.0 * k_t * mass_kg)  # per pad: 2 zeta sqrt(2 k_t m) / 2
    delta_min = 0.5 * min(grip_max_n, 1.0) / k_n  # compression at the lightest likely grip
    slope = float(rng.uniform(-1.0, 1.0)) * 0.5 * delta_min / travel_stop_m \
        if rng.random() < 0.35 else 0.0
    wave_amp = float(rng.uniform(0.05, 0.3)) * delta_min if rng.random() < 0.25 else 0.0
    wave_len = log_uniform(rng, 1e-3, 10e-3)

    def coupling() -> float:
        return float(rng.uniform(-0.02, 0.02)) if rng.random() < 0.3 else \
            float(rng.uniform(-0.4, 0.4))

    c_a, c_b = coupling(), coupling()
    instrumented = "one" if rng.random() < 0.7 else "both"
    servo = "position" if rng.random() < 0.65 else "force"
    loop_hz = log_uniform(rng, 1.0, 15.0)
    k_s = log_uniform(rng, 1e3, 5e4)
    jaw = log_uniform(rng, 0.05, 0.5)
    zeta_s = float(rng.uniform(0.2, 1.2))
    c_s = 2.0 * zeta_s * math.sqrt((k_s + k_n) * jaw)
    shear = shear_max / (2.0 * k_t)
    compression = (1.5 if curved else 1.0) * grip_max_n / k_n
    radius = max(radius, shear**2 / (2.0 * 0.3 * compression))
    return Mechanics(
        mass_kg=mass_kg, mu_s=mu_s, mu_k=mu_k, stribeck_speed_m_s=stribeck,
        viscous_n_s_m=viscous, texture_amplitude=tex_amp, texture_wavelength_m=tex_len,
        texture_phase=tex_phase, pad_shape="curved" if curved else "flat", pad_radius_m=radius,
        pad_normal_stiffness_n_m=k_n, pad_tangential_stiffness_n_m=k_t,
        pad_tangential_damping_n_s_m=c_t, thickness_slope=slope,
        thickness_amplitude_m=wave_amp, thickness_wavelength_m=wave_len, coupling_a=c_a,
        coupling_b=c_b, instrumented=instrumented, servo_mode=servo,
        servo_stiffness_n_m=k_s, servo_damping_n_s_m=c_s, jaw_mass_kg=jaw,
        force_loop_hz=loop_hz, loader_stiffness_n_m=loader_stiffness_n_m,
        travel_stop_m=travel_stop_m)


def hold_capacity_n(mech: Mechanics, grip_n: float, *, worst: bool = False) -> float:
    """The tangential load a settled grip holds (both pads), N: at the contact's starting point
    on the texture, or (``worst``) at the texture's weakest point."""
    tex = 1.0 - mech.texture_amplitude if worst else \
        1.0 + mech.texture_amplitude * math.sin(mech.texture_phase)
    return 2.0 * mech.mu_s * tex * grip_n


def gravity_pose(rng: np.random.Generator, load_n: float) -> tuple[float, float]:
    """A mass and slide-axis tilt whose gravity load along the slide is ``load_n``.

    Returns ``(mass_kg, tilt_rad)``: the mass log-uniform in 0.05-1 kg, raised to what the load
    needs (``load_n / g``) and capped at 1 kg (then the load is what 1 kg gives upright).
    """
    mass = log_uniform(rng, 0.05, 1.0)
    mass = min(max(mass, 1.02 * load_n / G_M_S2, 0.05), 1.0)
    cos_tilt = min(load_n / (mass * G_M_S2), 1.0)
    return mass, float(math.acos(cos_tilt))


class HeldObject(NamedTuple):
    """What :func:`draw_held_object` draws: whether the case is meant to slip, its grip (N),
    static friction, the object's mass (kg) and slide-axis tilt (rad), the mechanics and the
    load cell's chain."""

    slips: bool
    grip_n: float
    mu_s: float
    mass_kg: float
    tilt_rad: float
    mech: Mechanics
    sensor: SensorChain


def draw_held_object(rng: np.random.Generator, *, slip_share: float,
                     slip_preload: tuple[float, float], hold_preload: tuple[float, float],
                     travel_m: tuple[float, float]) -> HeldObject:
    """The held object of a bursts or vibration case, in this draw order: whether it slips
    (``slip_share``), the grip (log-uniform 0.5-10 N), static friction (0.3-1.2), the gravity
    preload as a share of the hold's capacity (``slip_preload`` or ``hold_preload``), the
    mass and tilt that give it (:func:`gravity_pose`), the mechanics (a travel stop within
    ``travel_m``) and the sensor chain."""
    from .sensor_chain import draw_sensor

    slips = bool(rng.random() < slip_share)
    grip = log_uniform(rng, 0.5, 10.0)
    mu_s = float(rng.uniform(0.3, 1.2))
    preload = float(rng.uniform(*slip_preload) if slips else rng.uniform(*hold_preload))
    mass, tilt = gravity_pose(rng, preload * 2.0 * mu_s * grip)
    mech = draw_mechanics(rng, mass_kg=mass, grip_max_n=min(10.0, 2.0 * grip), mu_s=mu_s,
                          travel_stop_m=float(rng.uniform(*travel_m)))
    return HeldObject(slips, grip, mu_s, mass, tilt, mech, draw_sensor(rng))


def restick_tilt(rng: np.random.Generator, mech: Mechanics, grip_n: float,
                 tilt_rad: float) -> float:
    """A tilt (raised from ``tilt_rad`` where needed) whose gravity load is 50-95 % of what
    the pads hold while sliding (``2 mu_k`` times the grip), so a slip started by a transient
    load stops again instead of running away, rad."""
    kinetic = 2.0 * mech.mu_k * (1.0 - mech.texture_amplitude) * grip_n
    limit = float(rng.uniform(0.5, 0.95)) * kinetic / (mech.mass_kg * G_M_S2)
    return max(tilt_rad, math.acos(min(limit, 1.0)))


def quiet_start(rng: np.random.Generator) -> float:
    """When the first action may start: after 2-3.5 s of quiet settled hold, s."""
    return round(QUIET_S + float(rng.uniform(0.0, 1.5)), 3)


def end_of(action: dict[str, Any]) -> float:
    """When an action's last effect ends, s (hold and release included)."""
    return (action["t0_s"] + action["duration_s"] + action.get("hold_s", 0.0)
            + action.get("release_s", 0.0))


def duration_for(actions: list[dict[str, Any]], tail_s: float, low: float = 6.0,
                 high: float = MAX_DURATION_S) -> float:
    """A trace length that holds the actions and ``tail_s`` after them, in [low, high], a
    multiple of 0.05 s."""
    end = max([QUIET_S, *(end_of(a) for a in actions)]) + tail_s
    return round(min(max(end, low), high) * SAMPLE_RATE_HZ) / SAMPLE_RATE_HZ


def scaled_actions(actions: tuple[dict[str, Any], ...], scale: float,
                   grip_n: float) -> tuple[dict[str, Any], ...]:
    """The schedule with every amplitude scaled (a grip change's departure from ``grip_n``
    too)."""
    out = []
    for action in actions:
        action = dict(action)
        for name in AMPLITUDES[action["kind"]]:
            action[name] = action[name] * scale
        if action["kind"] == "grip":
            action["target_n"] = grip_n + (action["target_n"] - grip_n) * scale
        out.append(action)
    return tuple(out)


def _window(t: np.ndarray, t0: float, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """The steps inside [t0, t0 + duration) and their phase 0..1."""
    inside = (t >= t0) & (t < t0 + duration)
    return inside, (t[inside] - t0) / duration


def _band_noise(n: int, freq_hz: float, band_hz: float, seed: int) -> np.ndarray:
    """Unit-std noise of ``n`` steps with its spectrum in ``freq_hz`` +/- ``band_hz``."""
    rng = np.random.default_rng(seed)
    spectrum = np.fft.rfft(rng.normal(size=n))
    f = np.fft.rfftfreq(n, DT_S)
    spectrum[np.abs(f - freq_hz) > band_hz] = 0.0
    x = np.fft.irfft(spectrum, n)
    std = x.std()
    return x / std if std > 0 else x


def build_loads(spec: CaseSpec, actions: tuple[dict[str, Any], ...] | None = None) -> Loads:
    """The 1 kHz inputs of a case (``actions``: another schedule than the spec's)."""
    actions = spec.actions if actions is None else actions
    n = (spec.n_samples - 1) * STEPS_PER_OUTPUT + 1
    t = np.arange(n) * DT_S
    m = spec.mechanics.mass_kg
    grip = np.full(n, spec.grip_n)
    tang = np.full(n, m * G_M_S2 * math.cos(spec.tilt_rad))
    normal = np.full(n, spec.normal_gravity_n)
    drive = np.zeros(n)
    current_grip = spec.grip_n
    for a in actions:
        kind, t0, dur = a["kind"], a["t0_s"], a["duration_s"]
        if kind == "grip":
            ramp = np.clip((t - t0) / dur, 0.0, 1.0)
            after = t >= t0
            grip[after] = current_grip + (a["target_n"] - current_grip) * ramp[after]
            current_grip = a["target_n"]
        elif kind == "load":
            up = np.clip((t - t0) / dur, 0.0, 1.0)
            down = np.clip((t - t0 - dur - a["hold_s"]) / a["release_s"], 0.0, 1.0)
            tang += a["peak_n"] * (up - down)
        elif kind == "pull":
            up = np.clip(t - t0, 0.0, dur)
            back = np.clip((t - t0 - dur - a["hold_s"]) / a["release_s"], 0.0, 1.0)
            drive += a["speed_m_s"] * up * (1.0 - back)
        elif kind in ("tap", "nudge"):
            inside, phase = _window(t, t0, dur)
            shape = np.sin(np.pi * phase) if kind == "tap" else 0.5 * (1 - np.cos(
                2 * np.pi * phase))
            tang[inside] += a["tangential_n"] * shape
            normal[inside] += a["normal_n"] * shape
        elif kind in ("move", "stop"):
            inside, phase = _window(t, t0, dur)
            if kind == "move":  # minimum-jerk acceleration of a move of distance_m
                acc = a["distance_m"] / dur**2 * (60 * phase - 180 * phase**2
                                                  + 120 * phase**3)
            else:  # a half-sine deceleration whose integral is the speed
                acc = -a["speed_m_s"] * math.pi / (2 * dur) * np.sin(np.pi * phase)
            tang[inside] += m * a["tangential_share"] * acc
            normal[inside] += m * a["normal_share"] * acc
        elif kind == "vibration":
            inside, phase = _window(t, t0, dur)
            ramp = min(0.2, dur / 4) / dur
            envelope = np.clip(np.minimum(phase, 1 - phase) / ramp, 0.0, 1.0)
            tt = t[inside] - t0
            if a["band_hz"] > 0:
                wave = _band_noise(int(inside.sum()), a["freq_hz"], a["band_hz"],
                                   a["noise_seed"]) * math.sqrt(2.0)
            else:
                wave = np.sin(2 * np.pi * a["freq_hz"] * tt)
            acc = a["accel_m_s2"] * envelope * wave
            tang[inside] += m * a["tangential_share"] * acc
            normal[inside] += m * a["normal_share"] * acc
            grip[inside] += a["grip_ripple_n"] * envelope * wave
        elif kind == "wiggle":
            inside, phase = _window(t, t0, dur)
            envelope = np.sin(np.pi * phase) ** 2
            angle = a["angle_rad"] * envelope * np.sin(2 * np.pi * a["freq_hz"] * (t[inside]
                                                                                   - t0))
            tang[inside] += m * G_M_S2 * (np.cos(spec.tilt_rad + angle)
                                          - math.cos(spec.tilt_rad))
        else:
            raise ValueError(f"unknown action kind {kind!r}")
    return Loads(grip_cmd_n=np.maximum(grip, 0.05), tangential_n=tang, normal_n=normal,
                 loader_x_m=drive)


def disturbance_codes(spec: CaseSpec, actions: tuple[dict[str, Any], ...]) -> np.ndarray:
    """The disturbance code per 20 Hz sample (an action's span plus its transient)."""
    t = np.arange(spec.n_samples) / SAMPLE_RATE_HZ
    codes = np.zeros(spec.n_samples, dtype=np.uint8)
    for a in actions:
        kind = a["disturbance"]
        if kind == "none":
            continue
        inside = (t >= a["t0_s"] - 1e-9) & (t <= end_of(a) + TRANSIENT_S + 1e-9)
        codes[inside] = DISTURBANCES.index(kind)
    return codes


def slip_events(slip: np.ndarray) -> list[tuple[int, int]]:
    """Runs of slip samples, ``(first, last)`` index pairs, runs closer than 0.5 s merged."""
    idx = np.flatnonzero(slip)
    if idx.size == 0:
        return []
    gap = round(EVENT_MERGE_S * SAMPLE_RATE_HZ)
    events = [[int(idx[0]), int(idx[0])]]
    for i in idx[1:]:
        if i - events[-1][1] <= gap:
            events[-1][1] = int(i)
        else:
            events.append([int(i), int(i)])
    return [(a, b) for a, b in events]


def _simulate(spec: CaseSpec, actions: tuple[dict[str, Any], ...], never_slip: bool = False):
    loads = build_loads(spec, actions)
    record = simulate_grasp(spec.mechanics, loads, never_slip=never_slip)
    stream, noiseless = measure(spec.sensor, record.reading_n(spec.mechanics),
                                record.finger_tangential_n(spec.mechanics))
    return record, stream, noiseless


def run_case(spec: CaseSpec) -> dict[str, Any]:
    """Simulate one case: its 20 Hz arrays and outcomes (the domain set's per-case arrays,
    float64 where the set stores float32) and ``wall_s``.

    Raises:
        RuntimeError: the case failed (its domain and id in the message).
    """
    start = time.perf_counter()
    try:
        return _run_case(spec, start)
    except Exception as exc:
        raise RuntimeError(f"{spec.domain} case {spec.case_id} failed: {exc}") from exc


def _run_case(spec: CaseSpec, start: float) -> dict[str, Any]:
    actions, scale, attempts = spec.actions, 1.0, 1
    record, stream, noiseless = _simulate(spec, actions)
    while spec.never_slip and record.breakaways and attempts <= 8:
        scale = 0.6**attempts if attempts < 8 else 0.0
        actions = scaled_actions(spec.actions, scale, spec.grip_n) if scale else ()
        record, stream, noiseless = _simulate(spec, actions)
        attempts += 1
    if spec.never_slip and record.breakaways:
        raise RuntimeError("the grasp slips with every disturbance removed: the settled hold "
                           "itself is not stable")
    path = np.concatenate(([0.0], np.cumsum(np.abs(np.diff(record.slide_m)))))
    ends = np.arange(spec.n_samples) * STEPS_PER_OUTPUT
    speed = np.concatenate(([0.0], np.diff(path[ends]) * SAMPLE_RATE_HZ))
    slip = speed > SLIP_SPEED_M_S
    events = slip_events(slip)
    noise = spec.sensor.noise_std_n
    hints = [visibility(noiseless, first, noise) for first, _ in events]
    onset = events[0][0] if events else -1
    signature = math.nan
    if events:
        _, _, counterfactual = _simulate(spec, actions, never_slip=True)
        window = slice(onset, onset + int(SAMPLE_RATE_HZ))
        signature = float(np.abs(noiseless[window] - counterfactual[window]).max() / noise)
    mech = spec.mechanics
    finger_normal = (record.normal_a_n if mech.instrumented == "one"
                     else 0.5 * (record.normal_a_n + record.normal_b_n))
    return {
        "onset_s": onset / SAMPLE_RATE_HZ if events else math.nan,
        "n_slip_events": len(events),
        "n_invisible_events": sum(1 for h in hints if not h >= INVISIBLE_BELOW),
        "visibility_hint": hints[0] if hints else math.nan,
        "slip_signature_snr": signature,
        "n_breakaways": record.breakaways,
        "max_slide_m": float(np.abs(record.slide_m).max()),
        "disturbance_scale": scale,
        "lost_contact": bool((record.normal_n <= 0).any()),
        "t_20hz_s": np.arange(spec.n_samples) / SAMPLE_RATE_HZ,
        "force_20hz_n": stream,
        "noiseless_20hz_n": noiseless,
        "true_normal_20hz_n": finger_normal[ends],
        "tangential_20hz_n": record.tangential_n[ends],
        "rel_disp_20hz_m": record.slide_m[ends],
        "rel_speed_20hz_m_s": speed,
        "disturbance_20hz": disturbance_codes(spec, actions),
        "wall_s": time.perf_counter() - start,
    }
