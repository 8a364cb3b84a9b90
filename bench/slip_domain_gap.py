"""Why rig-trained detectors may not transfer: what slip looks like in each slip set.

A detector trained on the rig must read the "experimental" xArm set's load cell, which is
noisier (0.025-0.04 N against 0.005-0.02 N) and sits behind another contact. This measures,
per set (rig, "experimental" xArm, task) and per tag (0: no slip, 1: slip, rel-motion(10)),
the windows the detectors see: the mean force level, the standard deviation of a window
centred on its own mean (what the neural detectors' ``window`` scaling keeps), its ratio to
the mean level, and the std of the window's sample-to-sample gradient.

It then measures what training-time augmentation (:class:`~bt_assembly.slip_study.training.
Augmentation`) does: a detector (``--detector``, the LSTM by default) trained on the rig's
training split (split by condition) as is, with extra white noise (each window's std drawn
from U(0, ``noise``) N), with a random gain on the centred window (log-uniform in
[1, ``gain``]), and with both (the shipped rig weights' setting, ``RIG_AUGMENTATION``), each
evaluated on the rig's held-out conditions (also per grip-force band) and on the experimental
set (window level), and how often it flags the experimental windows tagged no-slip, by the
number of their 20 samples that slip (0: a fully stable window; 1-9: straddling an onset or a
slip's end, below rel-motion(10)'s count of 10).

Run ``python bench/slip_domain_gap.py`` after ``make slip-data`` (``--no-train`` skips the
augmentation runs); writes ``bench/results/slip_domain_gap.json``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from bt_assembly.slip.neural import NeuralDetector
from bt_assembly.slip.windows import window_counts
from bt_assembly.slip_study.datasets import load_rig_dataset
from bt_assembly.slip_study.experimental import load_experimental_dataset
from bt_assembly.slip_study.labels import relative_motion_labels
from bt_assembly.slip_study.task_data import load_task_dataset
from bt_assembly.slip_study.training import Augmentation, evaluate, split_by_condition, windowed

#: (name, extra noise std bound in N, gain bound) of each augmentation run.
AUGMENTATIONS = (("none", 0.0, 1.0), ("noise 0.05 N", 0.05, 1.0), ("gain x4", 0.0, 4.0),
                 ("gain x4 + noise 0.05 N", 0.05, 4.0))


def window_statistics(windows: np.ndarray) -> dict[str, float]:
    """Mean level, mean centred std (and its ratio to the mean level) and gradient std."""
    level = float(windows.mean())
    spread = float((windows - windows.mean(axis=1, keepdims=True)).std(axis=1).mean())
    return {"windows": len(windows), "level_n": round(level, 3),
            "centred_std_n": round(spread, 4), "relative_std": round(spread / level, 4),
            "gradient_std_n": round(float(np.diff(windows, axis=1).std(axis=1).mean()), 4)}


#: Grip-force bands (N) of the held-out rig scores: where the rig's sensitivity is lost.
FORCE_BANDS_N = ((0.0, 0.3), (0.3, 1.0), (1.0, 2.0), (2.0, 3.5), (3.5, 5.01))


def percent(metrics: dict) -> list[float]:
    return [round(100 * metrics["sensitivity"], 1), round(100 * metrics["specificity"], 1)]


def false_positives_by_slip_samples(detector: NeuralDetector, data,
                                    slip_samples: np.ndarray) -> dict[str, list]:
    """Per count of slipping samples in a no-slip-tagged window (0-9): windows, flagged %."""
    flags = detector.predict(data.windows).astype(bool)
    out = {}
    for count in range(10):
        keep = (data.tags == 0) & (slip_samples == count)
        if keep.any():
            out[str(count)] = [int(keep.sum()), round(100 * float(flags[keep].mean()), 1)]
    return out


def by_force(detector: NeuralDetector, data, forces: np.ndarray) -> dict[str, list[float]]:
    """Sensitivity and specificity (%) of ``detector`` per grip-force band of the cases."""
    out = {}
    for low, high in FORCE_BANDS_N:
        keep = (forces >= low) & (forces < high)
        out[f"{low:g}-{min(high, 5.0):g} N"] = percent(evaluate(detector, data.subset(keep)))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rig", default="data/rig")
    parser.add_argument("--experimental", default="data/xarm")
    parser.add_argument("--task", default="data/task")
    parser.add_argument("--detector", default="lstm", choices=["lstm", "rnn", "cnn"])
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-train", action="store_true", help="statistics only")
    parser.add_argument("--json", default="bench/results/slip_domain_gap.json")
    args = parser.parse_args()
    rig = load_rig_dataset(args.rig)
    xarm = load_experimental_dataset(args.experimental)
    datasets = {"rig": rig, "experimental": xarm}
    train_rows, test_rows = split_by_condition(rig)
    train, held_out = windowed(rig, train_rows), windowed(rig, test_rows)
    experimental = windowed(xarm, np.arange(len(xarm)))
    windows = {"rig": (np.concatenate([train.windows, held_out.windows]),
                       np.concatenate([train.tags, held_out.tags])),
               "experimental": (experimental.windows, experimental.tags)}
    if Path(args.task).is_dir():
        datasets["task"] = task = load_task_dataset(args.task)
        data = windowed(task, np.arange(len(task)))
        windows["task"] = (data.windows, data.tags)
    statistics = {}
    for name, (x, tags) in windows.items():
        statistics[name] = {str(tag): window_statistics(x[tags == tag]) for tag in (0, 1)}
        print(name, json.dumps(statistics[name]))
    runs = []
    held_forces = rig.normal_force_n[held_out.case_index]
    experimental_slip_samples = np.concatenate([
        window_counts(relative_motion_labels(speed)) for speed in xarm.rel_speed_20hz_m_s])
    if not args.no_train:
        for name, noise, gain in AUGMENTATIONS:
            detector = NeuralDetector(args.detector, epochs=args.epochs, seed=args.seed)
            started = time.perf_counter()
            augmentation = Augmentation(noise_n=noise, gain=gain)
            detector.fit(augmentation.apply(train.windows, args.seed), train.tags)
            run = {"augmentation": name, "noise_n": noise, "gain": gain,
                   "train_wall_s": round(time.perf_counter() - started, 1),
                   "rig_held_out": percent(evaluate(detector, held_out)),
                   "rig_held_out_by_force": by_force(detector, held_out, held_forces),
                   "experimental": percent(evaluate(detector, experimental)),
                   "experimental_flagged_by_slip_samples": false_positives_by_slip_samples(
                       detector, experimental, experimental_slip_samples)}
            runs.append(run)
            print(json.dumps(run))
    result = {"data": {name: {"folder": str(ds.directory), "seed": ds.seed}
                       for name, ds in datasets.items()},
              "tagging": "rel_motion_10", "statistics": statistics,
              "augmentation": {"detector": args.detector, "epochs": args.epochs, "seed": args.seed,
                               "runs": runs}}
    Path(args.json).write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
