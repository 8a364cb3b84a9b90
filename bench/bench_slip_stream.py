"""Benchmark of streaming slip inference: the time of one ``update(force_n)`` per 20 Hz sample.

The slip guard calls its detector's ``update`` once per load-cell sample, so this per-sample
time is what each detector costs a running tree (the issue's budget: under 0.2 ms for the
LSTM on CPU). Every detector of ``plugins/slip_detectors.py`` (heuristic, svm, random_forest,
rnn, cnn, lstm) is built through the plugin registry from its shipped weights
(``weights=shipped``, ``--variant shipped:task`` for the task-set ones) and fed one synthetic
grasp stream (about 3 N with load-cell noise and a 0.3 N slip drop every 5 s); after the
window fills and ``--warmup`` samples more, each of ``--samples`` calls is timed on its own
(``time.perf_counter_ns``) and the median, 99th percentile and mean are reported. Torch runs
on one thread (``torch.set_num_threads(1)``), as in a campaign worker.

The neural detectors stream through their numpy path (``stream_backend = "numpy"``, see
:mod:`bt_assembly.slip.neural`); they are timed a second time with ``stream_backend =
"torch"`` (one torch model call per sample, the path before it), and the largest difference
between the two backends' probabilities over the stream is recorded.

Run: ``python bench/bench_slip_stream.py [--samples N] [--warmup N] [--variant V]``; prints a
table and writes ``bench/results/slip_stream.json``. CPU timings depend on what else runs on
the machine; the JSON records the load average at the start.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import torch

from bt_assembly import load_registry

RESULTS = Path(__file__).resolve().parent / "results" / "slip_stream.json"
#: The detectors, in the order of the table.
DETECTORS = ("heuristic", "svm", "random_forest", "rnn", "cnn", "lstm")
#: The issue's per-sample budget for the LSTM, in microseconds.
BUDGET_US = 200.0


def force_stream(n: int, seed: int = 0, noise_n: float = 0.01) -> np.ndarray:
    """A grasp at about 3 N: ``noise_n`` of noise, a slow drift and a 0.3 N slip every 100
    samples."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    force = 3.0 + 0.2 * np.sin(2 * np.pi * k / 700) + noise_n * rng.standard_normal(n)
    force -= 0.3 * (k % 100 >= 60)
    return force


def time_stream(detector, samples: np.ndarray, warmup: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-call wall times (s) of ``detector.update`` after the window and ``warmup`` samples,
    and every returned probability."""
    detector.reset()
    update, clock = detector.update, time.perf_counter_ns
    values = [float(f) for f in samples]
    probabilities = np.empty(len(values))
    spent = np.empty(len(values))
    for k, force_n in enumerate(values):
        started = clock()
        probabilities[k] = update(force_n)
        spent[k] = clock() - started
    skip = detector.window_size - 1 + warmup
    return spent[skip:] * 1e-9, probabilities


def summary(spent: np.ndarray) -> dict[str, float]:
    return {"median_us": round(float(np.median(spent)) * 1e6, 1),
            "p99_us": round(float(np.percentile(spent, 99)) * 1e6, 1),
            "mean_us": round(float(spent.mean()) * 1e6, 1)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=5000, help="timed samples (5000)")
    parser.add_argument("--warmup", type=int, default=500,
                        help="untimed samples after the window fills (500)")
    parser.add_argument("--variant", default="shipped",
                        help="shipped weights to load: shipped (default) or shipped:task")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    load = round(os.getloadavg()[0], 2)
    registry = load_registry("builtin")
    samples = force_stream(19 + args.warmup + args.samples)
    rows: list[dict[str, object]] = []
    for name in DETECTORS:
        detector = registry.get("slip_detectors", name).factory(weights=args.variant)
        spent, fast = time_stream(detector, samples, args.warmup)
        row: dict[str, object] = {"detector": name, "backend": "numpy", **summary(spent)}
        rows.append(row)
        if hasattr(detector, "stream_backend"):
            detector.stream_backend = "torch"
            spent, slow = time_stream(detector, samples, args.warmup)
            detector.stream_backend = "numpy"
            ready = ~np.isnan(fast)
            row["max_abs_diff_vs_torch"] = float(np.abs(fast[ready] - slow[ready]).max())
            rows.append({"detector": name, "backend": "torch", **summary(spent)})
    lstm = {row["backend"]: row for row in rows if row["detector"] == "lstm"}
    result = {
        "python": sys.version.split()[0], "machine": platform.machine(),
        "cpu_count": os.cpu_count(), "load_average": load, "torch": torch.__version__,
        "numpy": np.__version__, "torch_threads": torch.get_num_threads(),
        "variant": args.variant, "samples": args.samples, "warmup": args.warmup,
        "budget_us": BUDGET_US,
        "lstm_median_within_budget": lstm["numpy"]["median_us"] < BUDGET_US,
        "lstm_speedup_median": round(lstm["torch"]["median_us"] / lstm["numpy"]["median_us"], 1),
        "detectors": rows,
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1) + "\n")
    print(f"streaming update() per 20 Hz sample, {args.samples} samples, 1 torch thread, "
          f"weights {args.variant}, load average {load}")
    print(f"{'detector':15s} {'backend':8s} {'median us':>10s} {'p99 us':>10s} {'mean us':>10s}"
          f" {'max |diff| vs torch':>20s}")
    for row in rows:
        diff = row.get("max_abs_diff_vs_torch")
        print(f"{row['detector']:15s} {row['backend']:8s} {row['median_us']:10.1f} "
              f"{row['p99_us']:10.1f} {row['mean_us']:10.1f} "
              f"{'' if diff is None else f'{diff:.1e}':>20s}")
    print(f"lstm: {lstm['torch']['median_us']:.0f} -> {lstm['numpy']['median_us']:.0f} us "
          f"median ({result['lstm_speedup_median']}x); budget {BUDGET_US:.0f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
