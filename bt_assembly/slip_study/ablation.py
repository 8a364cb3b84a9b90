"""Is the slip signature physical? Detection with the rig's slip mechanisms switched off.

The rig's load cell sees slip only through mechanisms of the simulated finger: the lever
coupling of the pad's shear into the normal force, the static-to-kinetic friction drop, the
face's friction texture and the pad's compliance (:data:`bt_assembly.sim.rig.MECHANISMS`). If
the labels leaked into the signal some other way, switching those off would not hurt
detection. :func:`run_ablation` re-simulates the same cases (a grid over the paper's force
and friction ranges, shaped like the rig set's records, the default noisy load cell) with
each of :data:`VARIANTS` and runs one trained detector on every trace: window-level
sensitivity and specificity (rel-motion(10) tags), and, through the paper's vote (7 of 10),
the share of slipping cases declared within :data:`CATCH_S` of the onset and the median
latency. The slip report (:mod:`bt_assembly.slip_study.report`) runs it on Model 1;
``bench/slip_ablation.py`` on the shipped rig LSTM.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..sim.rig import RigCase, simulate_rig_case
from ..slip.aggregators import aggregate
from ..slip.windows import sliding_windows, tag_windows
from .metrics import ConfusionMatrix, detection_latency_s

#: Mechanisms switched off per variant (:meth:`RigCase.without`).
VARIANTS: dict[str, tuple[str, ...]] = {
    "full": (),
    "no_static_kinetic_compliance": ("static_kinetic", "compliance"),
    "none": ("lever", "static_kinetic", "texture", "compliance"),
}
#: The grid: grip forces in N, friction coefficients, load-cell noise seeds.
FORCES_N = (0.1, 0.5, 1.0, 2.0, 3.5, 5.0)
MUS = (0.2, 0.4, 0.6, 0.8)
SEEDS = (0, 1)
#: A slip counts as declared when the vote declares it within this time of its onset, in s.
CATCH_S = 1.0
#: Record length of each case, in s (the rig set's).
DURATION_S = 6.5


def ablation_case(normal_force_n: float, mu: float) -> RigCase:
    """A grid point as a record of the rig set's shape: a 1.5 s hold, a 2 s slide at 20 mm/s,
    then the drive stops; every other parameter at its default."""
    return RigCase(normal_force_n, mu, slide_speed_m_s=0.02, hold_s=1.5, slide_s=2.0)


def _detection(detector: Any, traces: Sequence[Any]) -> dict[str, Any]:
    """Window-level scores and the vote's detections of ``detector`` on rig traces."""
    matrix = ConfusionMatrix(0, 0, 0, 0)
    latencies, slipping, declared = [], 0, 0
    for trace in traces:
        windows = sliding_windows(trace.out_20hz_n, detector.window_size, copy=True)
        probabilities = detector.predict_proba(windows)
        tags = tag_windows(trace.slip_20hz, detector.window_size, "rel_motion_10")
        matrix = matrix + ConfusionMatrix.from_predictions(
            probabilities >= detector.threshold, tags.astype(bool))
        if not math.isfinite(trace.slip_onset_s):
            continue
        slipping += 1
        ticks = np.concatenate((np.full(detector.window_size - 1, np.nan), probabilities))
        # the vote's defaults are the paper's: 7 of the last 10 flags
        flags = aggregate("vote", ticks, flag_threshold=detector.threshold)
        latency = detection_latency_s(flags, trace.slip_onset_s, trace.t_20hz_s)
        if latency <= CATCH_S:
            declared += 1
            latencies.append(latency)
    return {"windows": matrix.n,
            "sensitivity": matrix.sensitivity, "specificity": matrix.specificity,
            "slipping_cases": slipping,
            "declared_within_1s": declared / slipping if slipping else math.nan,
            "median_latency_s": float(np.median(latencies)) if latencies else None}


def run_ablation(detector: Any, *, forces_n: Sequence[float] = FORCES_N,
                 mus: Sequence[float] = MUS, seeds: Sequence[int] = SEEDS,
                 variants: Mapping[str, tuple[str, ...]] = VARIANTS) -> dict[str, Any]:
    """Detection by ``detector`` on the grid with each variant's mechanisms switched off.

    Args:
        detector: a trained window detector (``predict_proba``, ``window_size``,
            ``threshold``).
        forces_n, mus, seeds: the grid (every force x friction, each with every noise seed).
        variants: name -> mechanisms switched off.

    Returns:
        ``cases``, ``forces_n``, ``mus``, ``seeds``, ``case`` (how a grid point becomes a
        case), and ``variants``: name -> ``mechanisms_off``, ``windows``, ``sensitivity``,
        ``specificity`` (fractions), ``slipping_cases``, ``declared_within_1s`` (fraction)
        and ``median_latency_s`` (of the declared ones).
    """
    cases = [ablation_case(force, mu) for force in forces_n for mu in mus]
    results = {}
    for name, off in variants.items():
        traces = [simulate_rig_case(case.without(*off), seed=seed, duration_s=DURATION_S)
                  for case in cases for seed in seeds]
        results[name] = {"mechanisms_off": list(off), **_detection(detector, traces)}
    return {"cases": len(cases) * len(seeds), "forces_n": list(forces_n), "mus": list(mus),
            "seeds": list(seeds),
            "case": "RigCase(force, mu, slide_speed_m_s=0.02, hold_s=1.5, slide_s=2.0), "
                    f"{DURATION_S} s, default load cell",
            "variants": results}
