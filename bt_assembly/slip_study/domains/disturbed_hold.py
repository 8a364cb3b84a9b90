"""Domain ``disturbed_hold``: stable holds that never slip, quiet or disturbed.

Physics
    The object is held under its weight at 5-60 % of the hold's worst-case capacity (the
    texture's weakest point). 40 % of the traces (``quiet``) are plain holds of 6-20 s: only the
    sensor's noise, drift and quantization move the reading. The other 60 % get 2-6
    disturbances, 0.3-2.5 s apart, each drawn from:

    - ``grip_change``: the grip command steps (5 ms) or ramps (0.1-2 s) to 50-200 % of the
      current grip, never under 1.4 times the grip that just holds the weight nor over twice
      the initial grip (10 N at most); the servo's dynamics
      (stiffness, damping, force loop) shape the response, overshoot included;
    - ``tap``: a 5-40 ms half-sine force on the object, along the slide (up to 60 % of the
      margin the weight leaves) and the grip axis (up to the grip);
    - ``nudge``: the same as a raised cosine over 0.1-0.8 s;
    - ``wiggle``: the object rotated about the grip axis by 0.05-0.5 rad at 0.5-3 Hz for
      1-4 s: gravity's share along the slide oscillates;
    - ``arm_acceleration``: a minimum-jerk move (0.3-1.5 s) loading the slide by up to 60 % of
      the margin and the grip axis by up to half the grip;
    - ``vibration``: 1-3 s at 5-60 Hz, shear up to 50 % of the margin, with a grip-axis share.

    The domain promises no slip (:attr:`~.scenario.CaseSpec.never_slip`): a trace whose pads
    break away anyway (a dynamic overshoot, a wiggle past the margin) is simulated again with
    every amplitude scaled by 0.6, up to 8 times, then with no disturbance
    (``disturbance_scale`` records the scale kept). Every sample's label is therefore no-slip,
    and every disturbance is marked with its kind for 0.5 s after it.

What it is for
    The false alarms: every one of these moves the normal force (a grip change most of all,
    taps by their spike, wiggle and arm accelerations through the coupling and, with one
    instrumented finger, the grip-axis share; vibration folded by decimation) without any
    relative motion, the situations a detector trained only on slip-or-quiet traces mistakes
    for slip.
"""

from __future__ import annotations

import math

import numpy as np

from .scenario import (
    LAST_START_S,
    CaseSpec,
    draw_mechanics,
    duration_for,
    gravity_pose,
    hold_capacity_n,
    log_uniform,
    quiet_start,
)
from .sensor_chain import draw_sensor

NAME = "disturbed_hold"
#: Cases of the default set.
DEFAULT_CASES = 300
DESCRIPTION = ("stable holds that never slip: quiet, or disturbed by grip changes, taps, "
               "nudges, wiggles, arm accelerations and vibration")
#: The disturbance kinds and how often each is drawn.
KINDS = ("grip_change", "tap", "nudge", "wiggle", "arm_acceleration", "vibration")
WEIGHTS = (0.25, 0.2, 0.15, 0.15, 0.15, 0.1)


def _disturbance(rng: np.random.Generator, kind: str, t0: float, grip: float,
                 margin: float, mass: float, min_grip: float, max_grip: float) -> dict:
    """One disturbance of ``kind`` starting at ``t0`` under the grip command ``grip`` and the
    margin it leaves over the weight (module docstring for the ranges); a grip change stays
    within [1.4 ``min_grip``, ``max_grip``] (and 10 N)."""
    t0 = round(t0, 4)
    side = 1.0 if rng.random() < 0.5 else -1.0
    if kind == "grip_change":
        target = min(max(grip * float(rng.uniform(0.5, 2.0)), 1.4 * min_grip), max_grip, 10.0)
        step = rng.random() < 0.4
        return {"kind": "grip", "disturbance": kind, "t0_s": t0,
                "duration_s": 0.005 if step else round(float(rng.uniform(0.1, 2.0)), 4),
                "target_n": target}
    if kind in ("tap", "nudge"):
        duration = float(rng.uniform(0.005, 0.04) if kind == "tap" else rng.uniform(0.1, 0.8))
        return {"kind": kind, "disturbance": kind, "t0_s": t0, "duration_s": round(duration, 4),
                "tangential_n": side * margin * float(rng.uniform(0.0, 0.6)),
                "normal_n": grip * float(rng.uniform(-1.0, 1.0))}
    if kind == "wiggle":
        return {"kind": "wiggle", "disturbance": kind, "t0_s": t0,
                "duration_s": round(float(rng.uniform(1.0, 4.0)), 4),
                "freq_hz": float(rng.uniform(0.5, 3.0)),
                "angle_rad": float(rng.uniform(0.05, 0.5))}
    if kind == "arm_acceleration":
        duration = float(rng.uniform(0.3, 1.5))
        accel = margin * float(rng.uniform(0.1, 0.6)) / mass
        beta = float(rng.uniform(0.0, math.radians(70.0)))
        tangential = math.cos(beta)
        normal = math.sin(beta) * side
        if mass * accel * abs(normal) > 0.5 * grip:
            normal = math.copysign(0.5 * grip / (mass * accel), normal)
        return {"kind": "move", "disturbance": kind, "t0_s": t0,
                "duration_s": round(duration, 4),
                "distance_m": side * accel / max(tangential, 0.05) * duration**2 / 5.7735,
                "tangential_share": tangential, "normal_share": normal}
    freq = log_uniform(rng, 5.0, 60.0)
    beta = float(rng.uniform(0.0, math.radians(80.0)))
    accel = margin * float(rng.uniform(0.05, 0.5)) / (mass * max(math.cos(beta), 0.05))
    accel = min(accel, 5e-3 * (2.0 * math.pi * freq) ** 2, 0.5 * grip / mass)
    return {"kind": "vibration", "disturbance": kind, "t0_s": t0,
            "duration_s": round(float(rng.uniform(1.0, 3.0)), 4), "freq_hz": freq,
            "band_hz": 0.0 if rng.random() < 0.5 else float(rng.uniform(1.0, 0.5 * freq)),
            "accel_m_s2": accel, "tangential_share": math.cos(beta),
            "normal_share": math.sin(beta) * side, "grip_ripple_n": 0.0,
            "noise_seed": int(rng.integers(2**31))}


def draw_case(rng: np.random.Generator, case_id: int) -> CaseSpec:
    """One disturbed-hold case from its generator (module docstring for the draws)."""
    quiet = bool(rng.random() < 0.4)
    grip = log_uniform(rng, 0.5, 10.0)
    mu_s = float(rng.uniform(0.3, 1.2))
    preload = float(rng.uniform(0.05, 0.6))
    mass, tilt = gravity_pose(rng, preload * 2.0 * mu_s * grip)
    mech = draw_mechanics(rng, mass_kg=mass, grip_max_n=min(10.0, 2.0 * grip), mu_s=mu_s,
                          travel_stop_m=0.02)
    sensor = draw_sensor(rng)
    worst = hold_capacity_n(mech, grip, worst=True)
    gravity = mass * 9.81 * math.cos(tilt)
    if gravity > 0.6 * worst:  # the texture's weak point: tilt further
        tilt = math.acos(0.6 * worst / (mass * 9.81))
        gravity = 0.6 * worst
    per_newton = worst / grip
    min_grip = gravity / per_newton
    actions = []
    kinds = []
    if quiet:
        duration = round(float(rng.uniform(6.0, 20.0)) * 20) / 20
    else:
        t = quiet_start(rng)
        now = grip  # the grip command when the next disturbance starts
        for _ in range(int(rng.integers(2, 7))):
            if actions and t > LAST_START_S:  # the trace ends at 20 s
                break
            kind = str(rng.choice(KINDS, p=WEIGHTS))
            margin = per_newton * now - gravity
            action = _disturbance(rng, kind, t, now, margin, mass, min_grip, 2.0 * grip)
            if action["kind"] == "grip":
                now = action["target_n"]
            actions.append(action)
            kinds.append(kind)
            t = action["t0_s"] + action["duration_s"] + float(rng.uniform(0.3, 2.5))
        duration = duration_for(actions, float(rng.uniform(1.0, 3.0)), low=8.0)
    scenario = {"quiet": quiet, "n_disturbances": len(actions),
                "kinds": ",".join(kinds), "gravity_load_n": gravity,
                "hold_capacity_n": worst}
    return CaseSpec(domain=NAME, case_id=case_id, duration_s=duration, grip_n=float(grip),
                    tilt_rad=tilt, normal_gravity_n=0.0, mechanics=mech, sensor=sensor,
                    actions=tuple(actions), scenario=scenario, never_slip=True)
