"""Domain ``load_ramp``: a held object loaded until it slips, slowly or fast, then released.

Physics
    After a quiet settled hold (2-3.5 s) the tangential load on the object rises until the
    pads' static friction gives way, in one of three ways (``loader``):

    - ``pull`` (45 %): a drive pulls the object through a loader spring (50-3000 N/m), like a
      tensile tester. The load rises at the ramp rate until breakaway; the drive then keeps
      going for a bounded travel (3-25 mm), so the object either slides steadily behind it or
      stick-slips (velocity-weakening friction against the loader's and pads' compliance),
      then the drive stops (the spring relaxes, the object re-sticks) and returns (release);
    - ``push`` (30 %): a force ramp on the object (a finger or tool pushing) to 2-40 % above
      the hold's capacity, held 0.1-1 s, released over 0.1-1 s: sustained, accelerating slide
      that ends on re-sticking or on the travel stop (3-30 mm, the object's flange);
    - ``grip_release`` (25 %): the tangential load (gravity) stays, the grip command ramps
      down to 50-95 % of the grip that just holds, stays there 0.1-1 s, then re-grips: slide
      under a falling grip, caught again. Its grip ramps are marked ``grip_change``; a pull or
      push is the slip's cause, not a disturbance (code 0).

    Ramps are ``slow`` (65 %: 0.2-5 N/s, 2-9 s to slip) or ``fast`` (5-60 N/s, 0.3-1.5 s).

Where slip shows in the normal force
    - shear coupling / crosstalk ``c``: the reading follows ``c`` times the rising shear, and
      at breakaway the shear drops from the static to the kinetic level (a step of ``c (mu_s -
      mu_k) N``), then ripples with stick-slip;
    - curved pads: the fingertip rolls with the shear, the approach ``u**2 / 2R`` comes back
      when the shear falls at breakaway: the normal force steps up;
    - texture: friction ripples along the slide, and so does the coupled reading (period
      ``wavelength / slide speed``);
    - taper or waviness: sliding changes the squeeze (position servo: ``k_eff dh``); a force
      servo then pulls the grip back to its command (a transient);
    - ``grip_release``: the commanded fall of the grip itself, which the detector sees
      whether or not the object slips (the slip starts part-way down it).

Where it does not
    A flat, untextured, uniform pad with ``|c| ~ 0`` (coupling and crosstalk cancelling, or
    both near zero) under a position or force servo: the normal force does not change at all
    when the object starts to slide (``pull`` and ``push``); each case records
    ``visibility_hint`` and ``slip_signature_snr`` (:mod:`.scenario`) so a report counts those.
"""

from __future__ import annotations

import numpy as np

from .scenario import (
    CaseSpec,
    draw_mechanics,
    duration_for,
    gravity_pose,
    hold_capacity_n,
    log_uniform,
    quiet_start,
)
from .sensor_chain import draw_sensor

NAME = "load_ramp"
#: Cases of the default set.
DEFAULT_CASES = 300
DESCRIPTION = ("a held object loaded until it slips (spring pull, force push or grip release; "
               "slow 0.2-5 N/s or fast ramps): sustained sliding, stick-slip, release")


def draw_case(rng: np.random.Generator, case_id: int) -> CaseSpec:
    """One load-ramp case from its generator (module docstring for the draws)."""
    loader = str(rng.choice(["pull", "push", "grip_release"], p=[0.45, 0.30, 0.25]))
    fast = bool(rng.random() < 0.35)
    grip = log_uniform(rng, 0.5, 10.0)
    mu_s = float(rng.uniform(0.3, 1.2))
    to_slip = float(rng.uniform(0.3, 1.5) if fast else rng.uniform(2.0, 9.0))
    preload = float(rng.uniform(0.3, 0.7) if loader == "grip_release"
                    else rng.uniform(0.05, 0.6))
    mass, tilt = gravity_pose(rng, preload * 2.0 * mu_s * grip)
    loader_k = log_uniform(rng, 50.0, 3000.0) if loader == "pull" else 0.0
    stop = float(rng.uniform(5e-3, 40e-3) if loader == "pull" else rng.uniform(3e-3, 30e-3))
    mech = draw_mechanics(rng, mass_kg=mass, grip_max_n=min(10.0, 2.0 * grip), mu_s=mu_s,
                          travel_stop_m=stop, loader_stiffness_n_m=loader_k)
    sensor = draw_sensor(rng)
    capacity = hold_capacity_n(mech, grip)
    gravity = mass * 9.81 * float(np.cos(tilt))
    pads_share = 1.0
    if loader == "pull":  # the loader spring carries part of the weight from the start
        kt = 2.0 * mech.pad_tangential_stiffness_n_m
        pads_share = kt / (kt + loader_k)
    margin = max(capacity - gravity * pads_share, 0.05 * capacity)
    rate_range = (5.0, 60.0) if fast else (0.2, 5.0)
    t0 = quiet_start(rng)
    actions: list[dict] = []
    drive_speed = 0.0
    if loader == "grip_release":
        threshold = grip * gravity / capacity
        target = max(threshold * float(rng.uniform(0.5, 0.95)), 0.1)
        rate = float(np.clip((grip - threshold) / to_slip, *rate_range))
        to_slip = (grip - threshold) / rate
        down = max((grip - target) / rate, 0.005)
        actions.append({"kind": "grip", "disturbance": "grip_change", "t0_s": t0,
                        "duration_s": round(down, 4), "target_n": target})
        t1 = t0 + down + float(rng.uniform(0.1, 1.0))
        actions.append({"kind": "grip", "disturbance": "grip_change", "t0_s": round(t1, 4),
                        "duration_s": round(float(rng.uniform(0.05, 0.5)), 4),
                        "target_n": grip * float(rng.uniform(0.8, 1.2))})
    elif loader == "pull":
        rate = float(np.clip(margin / to_slip, *rate_range))
        drive_speed = rate / (loader_k * pads_share)
        to_slip = margin / rate
        travel = float(rng.uniform(3e-3, 25e-3))
        extra = min(float(rng.uniform(0.3, 1.5)) * to_slip, travel / drive_speed)
        actions.append({"kind": "pull", "disturbance": "none", "t0_s": t0,
                        "duration_s": round(to_slip + extra, 4), "speed_m_s": drive_speed,
                        "hold_s": round(float(rng.uniform(0.5, 2.0)), 4),
                        "release_s": round(float(rng.uniform(0.3, 2.0)), 4)})
    else:
        rate = float(np.clip(margin / to_slip, *rate_range))
        peak = margin * float(rng.uniform(1.02, 1.4))
        actions.append({"kind": "load", "disturbance": "none", "t0_s": t0,
                        "duration_s": round(peak / rate, 4), "peak_n": peak,
                        "hold_s": round(float(rng.uniform(0.1, 1.0)), 4),
                        "release_s": round(float(rng.uniform(0.1, 1.0)), 4)})
    duration = duration_for(actions, float(rng.uniform(1.0, 3.0)))
    scenario = {"loader": loader, "ramp_speed": "fast" if fast else "slow",
                "ramp_rate_n_s": rate, "time_to_slip_s": float(to_slip),
                "gravity_load_n": gravity, "hold_capacity_n": capacity,
                "loader_drive_speed_m_s": drive_speed}
    return CaseSpec(domain=NAME, case_id=case_id, duration_s=duration, grip_n=grip,
                    tilt_rad=tilt, normal_gravity_n=0.0, mechanics=mech, sensor=sensor,
                    actions=tuple(actions), scenario=scenario)
