"""The shipped rig LSTM's decision threshold against the issue's targets: a calibration curve.

A slip detector's ``threshold`` parameter (the probability at or above which a window is
flagged, 0.5 by default; settable in the tree file) trades sensitivity for specificity and
false alarms. This measures the trade for the shipped Model 1 LSTM (``weights: shipped``,
trained on rig data) at thresholds 0.5-0.9, without retraining:

- window sensitivity / specificity on the rig's held-out conditions
  (:func:`~bt_assembly.slip_study.training.split_by_condition`) and on the experimental set
  (``data/xarm``, seed 0);
- false alarms per minute of stable grasp after the vote (7 of 10) and its median latency,
  on the long-hold experimental set of ``bench/slip_false_alarms.py`` (seed 1, 20 s holds,
  34 minutes of stable grasp; generated once, then reused), counted as the report counts
  (:func:`bt_assembly.slip_study.report.after_aggregator`).

The CUSUM accumulates the probabilities themselves, not the flags, so the threshold does not
move it; it is measured once, for reference. This is a measurement, not a choice: a
threshold picked from these rows would be tuned on the data it is then scored on.

Run ``python bench/slip_flag_threshold.py`` (about 5 minutes on 2 cores once the long-hold
set exists; 5 more to generate it); writes ``bench/results/slip_flag_threshold.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from slip_false_alarms import upper_rate  # bench/ is on the path when run as a script

from bt_assembly.slip.neural import LstmDetector
from bt_assembly.slip_study.datasets import load_rig_dataset
from bt_assembly.slip_study.experimental import (
    generate_experimental_dataset,
    load_experimental_dataset,
)
from bt_assembly.slip_study.metrics import ConfusionMatrix
from bt_assembly.slip_study.report import CUSUM, VOTE, after_aggregator
from bt_assembly.slip_study.training import split_by_condition, windowed

RESULTS = Path(__file__).resolve().parent / "results" / "slip_flag_threshold.json"
THRESHOLDS = (0.5, 0.6, 0.7, 0.8, 0.9)


def window_scores(probabilities: np.ndarray, tags: np.ndarray, threshold: float
                  ) -> dict[str, float]:
    """Window sensitivity and specificity (%) of the flags at ``threshold``."""
    matrix = ConfusionMatrix.from_predictions(probabilities >= threshold, tags.astype(bool))
    return {"sensitivity": round(100 * matrix.sensitivity, 2),
            "specificity": round(100 * matrix.specificity, 2)}


def guard_scores(dataset, probabilities: np.ndarray, case_index: np.ndarray, window: int,
                 threshold: float, aggregator: dict) -> dict[str, float | int | None]:
    """False alarms, detections and median latency after ``aggregator`` at ``threshold``."""
    entry = after_aggregator(dataset, probabilities, case_index, window, threshold, aggregator)
    latency = entry["median_latency_s"]
    return {"false_alarms": entry["false_alarms"],
            "false_alarms_per_min": round(entry["false_alarms_per_min"], 3),
            "false_alarms_per_min_upper95": upper_rate(entry["false_alarms"],
                                                       entry["stable_minutes"]),
            "stable_minutes": round(entry["stable_minutes"], 1),
            "detected": entry["detected"], "slipping": entry["slipping_instances"],
            "median_latency_ms": None if latency is None else round(1000 * latency)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rig", default="data/rig")
    parser.add_argument("--experimental", default="data/xarm")
    parser.add_argument("--hold-data", default="data/xarm_hold",
                        help="the long-hold set (generated here if missing)")
    parser.add_argument("--hold-seed", type=int, default=1)
    parser.add_argument("--hold-s", type=float, default=20.0)
    parser.add_argument("--thresholds", type=float, nargs="+", default=list(THRESHOLDS))
    args = parser.parse_args(argv)
    started = time.perf_counter()
    detector = LstmDetector(weights="shipped")
    window = detector.window_size

    rig = load_rig_dataset(args.rig)
    rig_data = windowed(rig, split_by_condition(rig)[1])
    experimental = load_experimental_dataset(args.experimental)
    exp_data = windowed(experimental, np.arange(len(experimental)))
    generate_experimental_dataset(args.hold_data, args.hold_seed, hold_s=args.hold_s)
    hold = load_experimental_dataset(args.hold_data)
    hold_data = windowed(hold, np.arange(len(hold)))
    rig_p, exp_p, hold_p = (detector.predict_proba(d.windows)
                            for d in (rig_data, exp_data, hold_data))

    rows = []
    for threshold in args.thresholds:
        row = {"threshold": threshold,
               "rig": window_scores(rig_p, rig_data.tags, threshold),
               "experimental": window_scores(exp_p, exp_data.tags, threshold),
               "hold_vote": guard_scores(hold, hold_p, hold_data.case_index, window,
                                         threshold, VOTE)}
        rows.append(row)
        vote = row["hold_vote"]
        print(f"threshold {threshold:.2f}: rig {row['rig']['sensitivity']:.1f} / "
              f"{row['rig']['specificity']:.1f}, exp {row['experimental']['sensitivity']:.1f} / "
              f"{row['experimental']['specificity']:.1f}; vote on long holds "
              f"{vote['false_alarms']} alarms in {vote['stable_minutes']} min "
              f"({vote['false_alarms_per_min']}/min, 95 % upper "
              f"{vote['false_alarms_per_min_upper95']}), detected "
              f"{vote['detected']}/{vote['slipping']}, median {vote['median_latency_ms']} ms")
    cusum = guard_scores(hold, hold_p, hold_data.case_index, window, detector.threshold, CUSUM)
    print(f"CUSUM (any threshold): {cusum}")
    report = {"detector": "lstm (weights: shipped)",
              "data": {"rig": args.rig, "rig_split": "held-out conditions",
                       "experimental": args.experimental, "hold": args.hold_data,
                       "hold_seed": args.hold_seed, "hold_s": args.hold_s},
              "rows": rows, "hold_cusum": cusum,
              "wall_s": round(time.perf_counter() - started, 1)}
    RESULTS.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
