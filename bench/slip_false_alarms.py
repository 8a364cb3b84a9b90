"""False alarms of the shipped rig-trained detectors on long stable grasps.

The experimental set (seed 0) holds 5.8 minutes of stable grasp: one false alarm in it is
0.17 per minute, and none would only bound the rate below 0.5 per minute (95 %), too short to
test the issue's target of under 0.1. This generates (once, then reuses) a second
experimental set of the same kind, another seed (1) and 20 s holds instead of 3 s
(:func:`bt_assembly.slip_study.experimental.generate_experimental_dataset`: same disjoint contact
and sensor ranges, 100 instances at the 4 grip levels, each ending in the usual slide), and
runs each shipped rig-trained neural detector (``weights: shipped``) through the vote (7 of
10) and the CUSUM (drift 0.5, threshold 2), with the report's counting
(:func:`bt_assembly.slip_study.report.after_aggregator`: an alarm raised while no slip is in the
detector's window). The 95 % upper bound of the rate is the exact Poisson one.

Run ``python bench/slip_false_alarms.py`` (about 5 minutes the first time on 2 cores);
writes ``bench/results/slip_false_alarms.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from bt_assembly.slip.neural import CnnDetector, LstmDetector, RnnDetector
from bt_assembly.slip_study.experimental import (
    generate_experimental_dataset,
    load_experimental_dataset,
)
from bt_assembly.slip_study.report import CUSUM, VOTE, after_aggregator
from bt_assembly.slip_study.training import windowed

RESULTS = Path(__file__).resolve().parent / "results" / "slip_false_alarms.json"
DETECTORS = {"lstm": LstmDetector, "rnn": RnnDetector, "cnn": CnnDetector}
#: Exact Poisson 95 % upper bounds of the mean for 0..5 observed events.
POISSON_UPPER_95 = (2.996, 4.744, 6.296, 7.754, 9.154, 10.513)


def upper_rate(alarms: int, minutes: float) -> float | None:
    """The 95 % upper bound of the false-alarm rate, per minute (None past 5 alarms)."""
    if alarms >= len(POISSON_UPPER_95) or minutes <= 0:
        return None
    return round(POISSON_UPPER_95[alarms] / minutes, 3)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/xarm_hold", help="where the long-hold set goes")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--hold-s", type=float, default=20.0)
    args = parser.parse_args(argv)
    started = time.perf_counter()
    generate_experimental_dataset(args.data, args.seed, hold_s=args.hold_s)
    dataset = load_experimental_dataset(args.data)
    data = windowed(dataset, np.arange(len(dataset)))
    results = {}
    for name, factory in DETECTORS.items():
        detector = factory(weights="shipped")
        probabilities = detector.predict_proba(data.windows)
        for aggregator in (VOTE, CUSUM):
            entry = after_aggregator(dataset, probabilities, data.case_index,
                                     detector.window_size, detector.threshold, aggregator)
            entry.pop("latency_s")
            entry["false_alarms_per_min_upper95"] = upper_rate(entry["false_alarms"],
                                                               entry["stable_minutes"])
            results[f"{name} {aggregator['kind']}"] = entry
            print(f"{name:<5} {aggregator['kind']:<6} {entry['false_alarms']} alarms in "
                  f"{entry['stable_minutes']:.1f} min ({entry['false_alarms_per_min']:.3f}/min, "
                  f"95 % upper {entry['false_alarms_per_min_upper95']}), "
                  f"{entry['instances_with_false_alarm']} instances; detected "
                  f"{entry['detected']}/{entry['slipping_instances']}, median latency "
                  f"{entry['median_latency_s'] or float('nan'):.3f} s")
    report = {"data": {"folder": args.data, "seed": args.seed, "hold_s": args.hold_s,
                       "instances": len(dataset)},
              "results": results, "wall_s": round(time.perf_counter() - started, 1)}
    RESULTS.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
