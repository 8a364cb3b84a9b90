"""Benchmark of a shipped guard's decision per 20 Hz sample: detector, aggregator and checks.

The slip guard's cost in a running tree is one :meth:`GuardDecision.update` per load-cell
sample (:mod:`bt_assembly.slip.decision`). This times it for the guards of the shipped trees
(built from the tree files, :func:`bt_assembly.slip_study.tree_guards.tree_guard`) and for the
zoo-trained, grasp-normalized CNN (``weights: "shipped:zoo"``, 3 of 5 votes), each fed the
same synthetic grasp stream as ``bench_slip_stream.py`` after its window is full; median, 99th
percentile and mean of ``--samples`` single calls, torch on one thread. The slip-transfer
issue's budget: 100 us per sample for the guard's detector.

Run: ``python bench/bench_slip_guard.py [--samples N]``; writes
``bench/results/slip_guard.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from bench_slip_stream import force_stream, summary

from bt_assembly.slip.aggregators import VoteAggregator
from bt_assembly.slip.decision import GuardDecision
from bt_assembly.slip.neural import CnnDetector
from bt_assembly.slip_study.tree_guards import tree_guard

RESULTS = Path(__file__).resolve().parent / "results" / "slip_guard.json"
BUDGET_US = 100.0
#: The task load cell's quantization step, in N (``trees/assembly.yaml``'s envelope
#: ``resolution_n``): a stream off it is another cell's, judged by the zoo CNN.
TASK_RESOLUTION_N = 0.005


def on_grid(samples: np.ndarray, step_n: float) -> np.ndarray:
    """``samples`` rounded to multiples of ``step_n``, as a quantizing load cell reads them."""
    return np.round(samples / step_n) * step_n


def time_decider(decider, samples: np.ndarray, skip: int) -> np.ndarray:
    """Per-call wall times (s) of ``decider.update`` after ``skip`` samples (the decider is
    reset first and left as the stream leaves it: an ensemble's ``judging`` says which of its
    groups judged the grasp)."""
    decider.reset()
    update, clock = decider.update, time.perf_counter_ns
    spent = np.empty(len(samples))
    for k, force_n in enumerate(float(f) for f in samples):
        started = clock()
        update(force_n)
        spent[k] = clock() - started
    return spent[skip:] * 1e-9


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=5000, help="timed samples (5000)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    load = round(os.getloadavg()[0], 2)
    skip = 100
    samples = force_stream(skip + args.samples)
    # trees/assembly.yaml's guard routes a grasp by its first window: the 3 N stream is
    # outside its task pair's envelope (the zoo CNN judges it), the same stream at the task's
    # 5.5 N grip with 0.03 N of noise, read on the task cell's 5 mN grid, inside it (the two
    # LSTMs judge it; off the grid the CNN would)
    task_grip = on_grid(force_stream(skip + args.samples, noise_n=0.03) + 2.5,
                        TASK_RESOLUTION_N)
    guards = {"assembly (a 3 N grasp: the zoo CNN)": (tree_guard("assembly").make_decider,
                                                      samples),
              "assembly (a 5.5 N grasp: the two LSTMs)": (tree_guard("assembly").make_decider,
                                                          task_grip),
              "assembly_paper": (tree_guard("assembly_paper").make_decider, samples)}
    guards["cnn shipped:zoo, vote 3 of 5"] = (lambda: GuardDecision(
        CnnDetector(weights="shipped:zoo"), VoteAggregator(window=5, threshold=3)), samples)
    rows = []
    for name, (make, stream) in guards.items():
        decider = make()
        spent = time_decider(decider, stream, skip)
        judged_by = getattr(decider.detector, "judging", None)
        rows.append({"guard": name, **summary(spent),
                     **({"judged_by": judged_by} if judged_by is not None else {})})
    result = {"load_average": load, "samples": args.samples, "budget_us": BUDGET_US,
              "torch_threads": torch.get_num_threads(), "guards": rows}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1) + "\n")
    print(f"guard decision per 20 Hz sample, {args.samples} samples, 1 torch thread, load "
          f"average {load} (budget {BUDGET_US:g} us)")
    for row in rows:
        judged = f"  judged by {row['judged_by']}" if "judged_by" in row else ""
        print(f"{row['guard']:40s} median {row['median_us']:7.1f} us  p99 "
              f"{row['p99_us']:7.1f} us  mean {row['mean_us']:7.1f} us{judged}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
