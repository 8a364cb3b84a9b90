"""Domain ``bursts``: lifts, lowerings and abrupt stops of the arm that make the object slip in
short bursts (and some that do not).

Physics
    The object hangs in the grasp under its own weight (10-85 % of the hold's capacity). The
    arm then makes 1-4 moves, 0.5-2 s apart, each a minimum-jerk move (70 %: duration
    0.25-1.5 s, the acceleration first one way then the other) or an abrupt stop (a half-sine
    deceleration over 30-150 ms from up to 1.5 m/s, a jerky halt). In the gripper's frame each
    one loads the object by ``m a``: along the slide (``tangential_share``, a lift's start and a
    lowering's end press the object out of the grip) and along the grip axis (``normal_share``,
    a sideways move: it loads one finger and unloads the other). In about 65 % of the traces
    the first move's peak load exceeds the margin left by the weight (by 5-150 %), the others
    draw 30-250 %: the object slips while the inertial load is above the pads' friction, a few
    ms to a few hundred, then re-sticks (a burst); the rest stay under the margin. Accelerations
    are capped at 40 m/s**2 and moves at 0.6 m, so a light object on a firm grip may not slip
    although it was meant to (the labels say what happened). The weight is kept under what the
    pads hold while sliding (50-95 % of ``2 mu_k N``, by tilting the slide axis), so a burst
    ends when the load falls back, except in 10 % of the traces (``runaway``) where, once
    slipping, the object keeps going down to its travel stop (5-40 mm). Moves are marked
    ``arm_acceleration``.

Where slip shows in the normal force
    - the burst's shear fall (static to kinetic) through the coupling ``c``;
    - the curved fingertip's roll coming back (the normal force steps up);
    - sliding on a taper or wavy object: a squeeze step that stays after the burst (the object
      is held at another thickness), which a force servo then undoes;
    - but the move itself moves the reading too, slip or not: ``c m a`` along the slide and,
      with one instrumented finger, half of ``m a`` along the grip axis; a detector must tell
      a burst from the acceleration that caused it.

Where it does not
    Flat, untextured pads with ``|c| ~ 0`` on a uniform object, both fingers averaged (the
    grip-axis load cancels): a burst of a few mm leaves no trace in the reading at all; short
    bursts (under a 50 ms period) are also smeared by averaging or missed by decimation.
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
    quiet_start,
    restick_tilt,
)

NAME = "bursts"
#: Cases of the default set.
DEFAULT_CASES = 400
DESCRIPTION = ("lifts, lowerings and abrupt stops of the arm: inertial loads that make the "
               "object slip in short bursts, or not")
#: The arm's limits: peak acceleration (m/s**2), move length (m), stop speed (m/s).
MAX_ACCEL_M_S2 = 40.0
MAX_MOVE_M = 0.6
MAX_STOP_SPEED_M_S = 1.5


def _move(rng: np.random.Generator, t0: float, load_n: float, mass_kg: float,
          tangential: float, normal: float, grip_n: float) -> dict:
    """A move whose peak inertial load pressing the object out along the slide is ``load_n``
    (> 0), within the arm's limits; ``tangential`` (> 0) and ``normal`` are its direction's
    shares along the slide and the grip axis (reduced so that the grip-axis load never lifts
    a finger off: under ``grip_n``)."""
    accel = min(load_n / (mass_kg * max(tangential, 0.05)), MAX_ACCEL_M_S2)
    if mass_kg * accel * abs(normal) > 0.8 * grip_n:
        normal = math.copysign(0.8 * grip_n / (mass_kg * accel), normal)
    if rng.random() < 0.7:
        duration = float(rng.uniform(0.25, 1.5))
        distance = accel * duration**2 / 5.7735
        if distance > MAX_MOVE_M:
            distance = MAX_MOVE_M
            duration = math.sqrt(5.7735 * distance / accel)
        # a lift (+): its first half presses the object out; a lowering (-): its end does
        lead = 1.0 if rng.random() < 0.5 else -1.0
        return {"kind": "move", "disturbance": "arm_acceleration", "t0_s": round(t0, 4),
                "duration_s": round(duration, 4), "distance_m": lead * distance,
                "tangential_share": tangential, "normal_share": normal}
    duration = float(rng.uniform(0.03, 0.15))
    speed = min(2.0 * duration * accel / math.pi, MAX_STOP_SPEED_M_S)
    # the stop's acceleration is negative: a lowering's stop (share < 0) presses the object out
    return {"kind": "stop", "disturbance": "arm_acceleration", "t0_s": round(t0, 4),
            "duration_s": round(duration, 4), "speed_m_s": speed,
            "tangential_share": -tangential, "normal_share": normal}


def draw_case(rng: np.random.Generator, case_id: int) -> CaseSpec:
    """One bursts case from its generator (module docstring for the draws)."""
    slips, grip, _, mass, tilt, mech, sensor = draw_held_object(
        rng, slip_share=0.65, slip_preload=(0.4, 0.85), hold_preload=(0.1, 0.6),
        travel_m=(5e-3, 40e-3))
    runaway = bool(rng.random() < 0.1)
    if not runaway:
        tilt = restick_tilt(rng, mech, grip, tilt)
    capacity = hold_capacity_n(mech, grip)
    gravity = mass * 9.81 * math.cos(tilt)
    margin = max(capacity - gravity, 0.02 * capacity)
    n_moves = int(rng.integers(1, 5))
    t = quiet_start(rng)
    actions = []
    ratios = []
    for k in range(n_moves):
        if actions and t > LAST_START_S:  # the trace ends at 20 s
            break
        if slips:
            ratio = float(rng.uniform(1.05, 2.5) if k == 0 else rng.uniform(0.3, 2.5))
        else:
            ratio = float(rng.uniform(0.2, 0.8))
        ratios.append(ratio)
        beta = float(rng.uniform(0.0, math.radians(60.0)))
        normal = math.sin(beta) * (1.0 if rng.random() < 0.5 else -1.0)
        action = _move(rng, t, ratio * margin, mass, math.cos(beta), normal, grip)
        actions.append(action)
        t = action["t0_s"] + action["duration_s"] + float(rng.uniform(0.5, 2.0))
    duration = duration_for(actions, float(rng.uniform(1.0, 2.5)))
    peak = max(abs(a.get("distance_m", 0.0)) * 5.7735 / a["duration_s"]**2
               if a["kind"] == "move" else a["speed_m_s"] * math.pi / (2 * a["duration_s"])
               for a in actions)
    scenario = {"intended_slip": slips, "runaway": runaway, "n_moves": len(actions),
                "peak_accel_m_s2": peak, "first_load_ratio": ratios[0], "gravity_load_n": gravity,
                "hold_capacity_n": capacity}
    return CaseSpec(domain=NAME, case_id=case_id, duration_s=duration, grip_n=grip,
                    tilt_rad=tilt, normal_gravity_n=0.0, mechanics=mech, sensor=sensor,
                    actions=tuple(actions), scenario=scenario)
