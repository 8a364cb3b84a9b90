"""Domain ``vibration``: the held object shaken at 5-60 Hz, with and without slip.

Physics
    The object hangs under its weight (its slide axis tilted so the weight stays under what
    the pads hold while sliding, :func:`~.scenario.restick_tilt`). One or two vibration
    episodes (1-6 s each, 0.2 s fade in and out) shake the gripper: a sinusoid (half the
    episodes) or band noise (``freq_hz`` +/- 1 Hz to half of it), 5-60 Hz, at an acceleration
    whose shear load ``m a`` along the slide is 5-150 % above the margin the weight leaves
    (``intended_slip``, 55 %) or 10-80 % of it; the vibration's direction has a share along the
    grip axis (0-80 degrees off the slide), and in 30 % of the traces the gripper's motor also
    ripples the grip command (2-30 % of the grip). Displacements are capped at 5 mm (at 5 Hz
    that caps the acceleration at about 5 m/s**2). Where the peak shear passes the pads'
    friction the object walks down in micro-slips, one per cycle (or per noise burst), and
    re-sticks in between; a grip ripple lowers the friction limit once per cycle and can do
    the same without any shear vibration. Episodes are marked ``vibration``.

Where slip shows in the normal force
    - coupling ``c``: the shear's oscillation is in the reading whether or not it slips, and a
      micro-slip clips its peaks (the friction can not exceed ``mu N``): a change of the
      waveform, a detector sees it only if the chain passes the vibration's frequency;
    - a curved pad's roll and a taper: the squeeze follows the walked distance (a drift of the
      mean reading that outlasts the episode);
    - the 20 Hz chain matters most here: averaging (``mean``) suppresses 30-60 Hz vibration
      (a boxcar of 50 ms), decimation (``latest``) folds it into 0-10 Hz beats; a bandwidth of
      a few Hz removes it before either.

Where it does not
    ``|c| ~ 0`` on flat untextured pads: micro-slips leave the normal force unchanged; a pure
    grip-axis vibration shows in one finger's reading (``m a / 2``) but never slips, and cancels
    in the mean of both fingers.
"""

from __future__ import annotations

import math

import numpy as np

from .scenario import (
    LAST_START_S,
    CaseSpec,
    draw_held_object,
    duration_for,
    hold_capacity_n,
    log_uniform,
    quiet_start,
    restick_tilt,
)

NAME = "vibration"
#: Cases of the default set.
DEFAULT_CASES = 350
DESCRIPTION = ("the grasp shaken at 5-60 Hz (sinusoid or band noise, along the slide and the "
               "grip axis, grip ripple): micro-slips or none")
#: The largest vibration displacement, m.
MAX_DISPLACEMENT_M = 5e-3


def draw_case(rng: np.random.Generator, case_id: int) -> CaseSpec:
    """One vibration case from its generator (module docstring for the draws)."""
    slips, grip, _, mass, tilt, mech, sensor = draw_held_object(
        rng, slip_share=0.55, slip_preload=(0.3, 0.8), hold_preload=(0.05, 0.6),
        travel_m=(10e-3, 40e-3))
    tilt = restick_tilt(rng, mech, grip, tilt)
    capacity = hold_capacity_n(mech, grip)
    gravity = mass * 9.81 * math.cos(tilt)
    margin = max(capacity - gravity, 0.02 * capacity)
    ripple = bool(rng.random() < 0.3)
    t = quiet_start(rng)
    actions = []
    for _ in range(int(rng.integers(1, 3))):
        if actions and t > LAST_START_S:  # the trace ends at 20 s
            break
        freq = log_uniform(rng, 5.0, 60.0)
        band = 0.0 if rng.random() < 0.5 else float(rng.uniform(1.0, 0.5 * freq))
        beta = float(rng.uniform(0.0, math.radians(80.0)))
        ratio = float(rng.uniform(1.05, 2.5) if slips else rng.uniform(0.1, 0.8))
        accel = ratio * margin / (mass * max(math.cos(beta), 0.05))
        accel = min(accel, MAX_DISPLACEMENT_M * (2.0 * math.pi * freq) ** 2)
        if mass * accel * math.sin(beta) > 0.8 * grip:  # never lift a finger off
            accel = 0.8 * grip / (mass * math.sin(beta))
        duration = float(rng.uniform(1.0, 6.0))
        actions.append({
            "kind": "vibration", "disturbance": "vibration", "t0_s": round(t, 4),
            "duration_s": round(duration, 4), "freq_hz": freq, "band_hz": band,
            "accel_m_s2": accel, "tangential_share": math.cos(beta),
            "normal_share": math.sin(beta) * (1.0 if rng.random() < 0.5 else -1.0),
            "grip_ripple_n": grip * float(rng.uniform(0.02, 0.3)) if ripple else 0.0,
            "noise_seed": int(rng.integers(2**31))})
        t += duration + float(rng.uniform(0.5, 2.5))
    duration = duration_for(actions, float(rng.uniform(1.0, 2.5)))
    scenario = {"intended_slip": slips, "n_episodes": len(actions),
                "freq_hz": actions[0]["freq_hz"], "band_hz": actions[0]["band_hz"],
                "accel_m_s2": actions[0]["accel_m_s2"], "grip_ripple": ripple,
                "gravity_load_n": gravity, "hold_capacity_n": capacity}
    return CaseSpec(domain=NAME, case_id=case_id, duration_s=duration, grip_n=grip,
                    tilt_rad=tilt, normal_gravity_n=0.0, mechanics=mech, sensor=sensor,
                    actions=tuple(actions), scenario=scenario)
