"""Is the slip signature physical? Detection with the rig's slip mechanisms switched off.

The rig's load cell sees slip only through mechanisms of the simulated finger: the lever
coupling of the pad's shear into the normal force, the static-to-kinetic friction drop, the
face's friction texture and the pad's compliance (:data:`bt_assembly.sim.rig.MECHANISMS`). If
the labels leaked into the signal some other way, switching those off would not hurt
detection. This re-simulates the same cases (a grid over the paper's force and friction
ranges, the default noisy load cell) with

- ``full``: every mechanism on;
- ``no_static_kinetic_compliance``: no static/kinetic drop and pads 20x stiffer;
- ``none``: all four off (what remains is MuJoCo's soft-contact artefact);

and runs the shipped rig-trained LSTM (Model 1) on each: window-level sensitivity and
specificity (rel-motion(10) tags), and, streaming through the paper's vote (7 of 10), the share
of slipping cases declared within 1 s of onset and the median latency.

Run ``python bench/slip_ablation.py``; writes ``bench/results/slip_ablation.json``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from bt_assembly.sim.rig import RigCase, simulate_rig_case
from bt_assembly.slip.aggregators import VoteAggregator
from bt_assembly.slip.neural import LstmDetector
from bt_assembly.slip.windows import sliding_windows, tag_windows

RESULTS = Path(__file__).resolve().parent / "results" / "slip_ablation.json"
VARIANTS: dict[str, tuple[str, ...]] = {
    "full": (),
    "no_static_kinetic_compliance": ("static_kinetic", "compliance"),
    "none": ("lever", "static_kinetic", "texture", "compliance"),
}
FORCES_N = (0.1, 0.5, 1.0, 2.0, 3.5, 5.0)
MUS = (0.2, 0.4, 0.6, 0.8)
SEEDS = (0, 1)
CATCH_S = 1.0


def evaluate(detector: LstmDetector, traces: list) -> dict[str, float | None]:
    """Window-level sensitivity and specificity, and the vote's detection within 1 s."""
    probabilities, tags = [], []
    detected, latencies, slipping = 0, [], 0
    for trace in traces:
        windows = sliding_windows(trace.out_20hz_n, detector.window_size, copy=True)
        probabilities.append(detector.predict_proba(windows))
        tags.append(tag_windows(trace.slip_20hz, detector.window_size, "rel_motion_10"))
        onset = trace.slip_onset_s
        if not np.isfinite(onset):
            continue
        slipping += 1
        detector.reset()
        vote = VoteAggregator(window=10, threshold=7)
        for t, force in zip(trace.t_20hz_s, trace.out_20hz_n, strict=True):
            p = detector.update(float(force))
            if p == p and vote.update(p >= detector.threshold) and t >= onset:
                if t - onset <= CATCH_S:
                    detected += 1
                    latencies.append(t - onset)
                break
    p, y = np.concatenate(probabilities) >= detector.threshold, np.concatenate(tags) > 0
    return {
        "windows": len(y),
        "sensitivity": round(float((p & y).sum() / max(1, y.sum())), 4),
        "specificity": round(float((~p & ~y).sum() / max(1, (~y).sum())), 4),
        "slipping_cases": slipping,
        "declared_within_1s": round(detected / max(1, slipping), 4),
        "median_latency_s": round(float(np.median(latencies)), 3) if latencies else None,
    }


def main() -> int:
    started = time.perf_counter()
    detector = LstmDetector(weights="shipped")
    cases = [RigCase(n, mu) for n in FORCES_N for mu in MUS]
    results = {}
    for name, off in VARIANTS.items():
        traces = [simulate_rig_case(case.without(*off), seed=seed)
                  for case in cases for seed in SEEDS]
        results[name] = evaluate(detector, traces)
        print(f"{name:<30} {json.dumps(results[name])}")
    report = {"cases": len(cases) * len(SEEDS), "forces_n": FORCES_N, "mus": MUS,
              "seeds": SEEDS, "detector": "lstm (shipped, rig Model 1)", "variants": results,
              "wall_s": round(time.perf_counter() - started, 1)}
    RESULTS.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
