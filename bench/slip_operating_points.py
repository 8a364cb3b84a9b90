"""Operating points of the grasp-normalized CNN: what each knob buys in slips declared and
costs in false declarations on disturbed stable holds, and which disturbances it calls slip.

In domain (trained on 70 % of every zoo domain, scored on the other 30 %, 200 traces per
domain, seed 0, :func:`bt_assembly.slip_study.transfer.leave_one_domain_out`'s split), each
variant of ``grasp_cnn`` (:data:`bt_assembly.slip_study.transfer_report.CONFIGS`) is trained
and scored with the event scores of the transfer report: more training windows and epochs,
disturbed windows as hard negatives (``disturbed_share``), longer votes, a higher calibrated
threshold, the CUSUM. Then the base variant's false declarations on the disturbed-hold test
split are counted by the disturbances acting in the detector's window at each declaration.

Run ``python bench/slip_operating_points.py --data data`` (about 3 minutes on 2 cores, with the
zoo's sets made by ``make slip-data``); writes ``bench/results/slip_operating_points.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from bt_assembly.slip.aggregators import make_aggregator
from bt_assembly.slip.decision import GuardDecision
from bt_assembly.slip.windows import WINDOW
from bt_assembly.slip_study.events import run_decider, stable_samples
from bt_assembly.slip_study.traces import DISTURBANCES, SAMPLE_RATE_HZ
from bt_assembly.slip_study.transfer import (
    _Replay,
    score_guard,
    split_traces,
    train_guard,
)
from bt_assembly.slip_study.transfer_report import CONFIGS, subsample
from bt_assembly.slip_study.zoo import load_zoo

BASE = CONFIGS["grasp_cnn"]
#: name -> (configuration, training windows per domain)
VARIANTS = {
    "grasp_cnn (10k windows a domain, 4 epochs, vote 3/5)": (BASE, 10_000),
    "40k windows a domain, 10 epochs": (replace(BASE, epochs=10), 40_000),
    "disturbed windows 40 % of the negatives": (replace(BASE, disturbed_share=0.4), 10_000),
    "vote 7/10": (replace(BASE, aggregator=("vote", {"window": 10, "threshold": 7})), 10_000),
    "vote 9/10": (replace(BASE, aggregator=("vote", {"window": 10, "threshold": 9})), 10_000),
    "threshold at the quiet 99.9th percentile": (replace(BASE, stable_quantile=0.999), 10_000),
    "CUSUM": (replace(BASE, aggregator=("cusum", {})), 10_000),
}
COLUMNS = ("load_ramp", "bursts", "vibration", "rig")


def breakdown(guard, traces) -> dict[str, dict[str, float]]:
    """False declarations per minute of stable grasp by the disturbances in the window."""
    kind, params = guard.config.aggregator
    seconds, counts = Counter(), Counter()
    for trace in traces:
        replay = _Replay(guard.threshold)
        replay.load(guard.probabilities(trace))
        declared = run_decider(GuardDecision(replay, make_aggregator(kind, **dict(params))),
                               trace)
        stable = stable_samples(trace)
        codes = trace.disturbance if trace.disturbance is not None else np.zeros(trace.n, int)
        rising = declared & ~np.concatenate(([False], declared[:-1]))
        for k in range(trace.start, trace.n):
            if not stable[k]:
                continue
            acting = sorted({DISTURBANCES[int(c)] for c in codes[max(0, k - WINDOW + 1):k + 1]
                             if c})
            label = " + ".join(acting) or "quiet"
            seconds[label] += 1 / SAMPLE_RATE_HZ
            counts[label] += int(rising[k])
    return {label: {"minutes": round(s / 60, 2), "false": counts[label],
                    "per_minute": round(counts[label] / (s / 60), 2)}
            for label, s in seconds.most_common() if s >= 6.0}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data", help="the folder of the zoo's sets")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    zoo = subsample(load_zoo(args.data, missing_ok=True), 200, 0)
    if "disturbed_hold" not in zoo:
        print(f"{args.data}: no disturbed_hold set (make slip-data)")
        return 1
    splits = {name: split_traces(traces, 0) for name, traces in zoo.items()}
    train = {name: split[0] for name, split in splits.items()}
    results: dict[str, object] = {"variants": {}}
    base_guard = None
    started = time.perf_counter()
    for name, (config, windows) in VARIANTS.items():
        guard = train_guard(config, train, seed=0, windows_per_domain=windows)
        base_guard = base_guard or guard
        scores = {domain: score_guard(guard, splits[domain][1]).summary()
                  for domain in (*COLUMNS, "disturbed_hold")}
        results["variants"][name] = {"threshold": round(guard.threshold, 3), "scores": scores}
        print(f"{name}: " + ", ".join(
            f"{d} {scores[d]['declared_pct']:.0f} %" for d in COLUMNS) +
            f"; disturbed hold {scores['disturbed_hold']['false_per_min_disturbed']:.1f} "
            f"false / min", flush=True)
    results["disturbed_hold_breakdown"] = breakdown(base_guard, splits["disturbed_hold"][1])
    results["seconds"] = round(time.perf_counter() - started)
    for label, row in results["disturbed_hold_breakdown"].items():
        print(f"  {label:32} {row['minutes']:5.2f} min {row['false']:3d} false "
              f"({row['per_minute']:.1f} / min)")
    out = Path(__file__).parent / "results" / "slip_operating_points.json"
    out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {out} ({results['seconds']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
