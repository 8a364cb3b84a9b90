"""Regenerate the paper's slip-detection Tables I, II and III, and what a grasp guard needs.

:func:`build_report` trains every detector of the paper's section III-E on the rig dataset
(:func:`~bt_assembly.slip_study.datasets.load_rig_dataset`, "simulation data") and, for Table II, on
the experimental dataset (:func:`~bt_assembly.slip_study.experimental.load_experimental_dataset`,
the stand-in for the paper's real recordings), evaluates them, and writes into ``out_dir``:

- ``report.md``: the three tables with each cell as "ours (paper)", a table of guard metrics
  beyond the paper, and a short method section with the exact command;
- ``report.json``: every number (keys below);
- ``fig6_lstm.png``: the paper's Fig. 6c/6d: true vs predicted slip of the Table III Model 1
  LSTM on one held-out rig trace and one experimental trace;
- ``fig6.png``: the paper's whole Fig. 6: the Table I heuristic's panels (a: the rig trace,
  b: the experimental one) beside the LSTM's (c, d).

Method
    - Windows: 20 samples of the 20 Hz load-cell force, stride 1
      (:func:`~bt_assembly.slip_study.training.windowed`); tags rel-motion(10), rel-motion(5) or
      incipient(2) (:data:`~bt_assembly.slip_study.training.TAGGINGS`).
    - Rig split: :func:`~bt_assembly.slip_study.training.split_by_condition` (every case whose
      friction is in [0.45, 0.6] or whose force is in [1.5, 2.5] N is held out). The paper used
      a random 70/30 split by case; overlapping windows of neighbouring grid cases make that
      optimistic, so it is reported only for Table III's Model 1 (``table3_model1_by_case``,
      :func:`~bt_assembly.slip_study.training.split_by_case`).
    - Models trained on rig data are tested on the held-out rig cases and on *all* experimental
      instances (never seen). Models trained on experimental data (Table II) use a seeded
      70/30 split by instance and are tested on the held-out rig cases and the 30 % held-out
      instances.
    - Table I: :class:`~bt_assembly.slip.heuristic.GradientHeuristic` (threshold = 3 x the
      largest gradient of the rig training windows that are clean no-slip stretches, no slip
      sample within one window: ``near_slip``, per set), tagging rel-motion(10).
    - Table II: input "force", tagging rel-motion(10) (the paper names neither; these are
      Model 1's). The LSTM trained on rig data is Table III's Model 1 (trained once).
    - Table III: the paper's LSTM on the four inputs x three taggings. The paper prints rows 11
      and 12 as "Force Gradient"; by the table's pattern (4 inputs x 3 taggings, rows 7-9
      already being "Force Gradient") they are "Normalized Force Gradient", and are trained
      as such (``normalized_gradient``); :data:`PAPER` keeps the printed label.
    - Rig-trained learned detectors (Tables II and III) train on windows augmented with
      :data:`~bt_assembly.slip_study.training.RIG_AUGMENTATION` (random gain and extra sensor
      noise, :class:`~bt_assembly.slip_study.training.Augmentation`), as ``slip train`` does; the
      heuristic and the experimental-trained rows train on their windows as they are.
    - Beyond the paper, per Table II detector trained on rig data, on each experimental
      instance: the detector's per-tick probabilities (NaN for the first 19 ticks) through the
      paper's vote aggregator (7 of the last 10 flags) and through the CUSUM (:data:`CUSUM`,
      :func:`~bt_assembly.slip.aggregators.aggregate`), then
      :func:`~bt_assembly.slip_study.metrics.false_alarm_count` /
      :func:`~bt_assembly.slip_study.metrics.false_alarms_per_minute` against the relative-motion
      labels, and :func:`~bt_assembly.slip_study.metrics.detection_latency_s` from the instance's
      slip onset; the pooled rate is all false alarms over all stable-grasp minutes. A false
      alarm is an alarm *raised* on a stable grasp, and the grasp is stable once the slip has
      left the detector's 20-sample window (``settle_samples = 19``,
      :func:`~bt_assembly.slip_study.metrics.stable_mask`): an alarm raised during a slip that
      stays up after it ends is the detection, not a false alarm.
    - What the tags allow (:mod:`~bt_assembly.slip_study.feasibility`): for the issue's latency
      targets (:data:`LATENCY_TARGETS`: under 0.4 s after the vote, 0.2 s after the CUSUM)
      and the taggings rel-motion(10) and (5), the fewest no-slip windows any detector that
      detects every experimental slip must flag for a median latency under the target, and
      the highest experimental window specificity it can then have. Computed from the tags
      alone, before any training.
    - The ablation (:mod:`~bt_assembly.slip_study.ablation`): Model 1 on 48 rig cases with the
      finger's slip mechanisms switched off, so no one need suspect the labels of leaking
      into the signal (4 cases in quick mode).
    - Intervals: 95 % Wilson score intervals of window-level counts
      (:func:`~bt_assembly.slip_study.training.evaluate`); overlapping windows are not independent,
      so they are optimistic.
    - ``quick=True``: 1 epoch, at most :data:`QUICK_TRAIN_WINDOWS` training and
      :data:`QUICK_EVAL_WINDOWS` test windows per model (seeded subsamples), for smoke tests.
    - Everything is seeded with ``seed`` (splits, subsamples, initialisation, batch order).

Keys of ``report.json`` (percentages are in %, 0-100; NaN is written as null)
    ``format``
        ``"bt-assembly-slip-report/1"``.
    ``complete``
        False in the checkpoints written while the report runs, True at the end.
    ``settings``
        ``rig_dir``, ``experimental_dir``, ``out_dir``, ``seed``, ``epochs`` (as used),
        ``quick``, ``max_train_windows`` and ``max_eval_windows`` (null: all).
    ``command``
        ``argv``: the process's command line (program name without its folder); ``cli``:
        whether that is the ``bt-assembly`` command; ``call``: the equivalent Python call.
    ``datasets``
        ``rig``: ``cases``, ``train_cases``, ``test_cases``, ``split`` (``"condition"``),
        ``mu_band``, ``force_band_n``; ``experimental``: ``instances``, ``train_instances``,
        ``test_instances``, ``split`` (``"instance 70/30"``).
    ``table1``, ``table2``, ``table3``
        Lists of rows. Each row: ``model`` (detector name, for Table III the paper's model
        number), ``label`` (the paper's row label), ``trained_on`` (``"rig"`` or
        ``"experimental"``), ``input`` (feature kind), ``tagging``, ``split``, ``cells``,
        ``confusion`` (``{"rig": counts, "experimental": counts}``), ``train_windows``,
        ``train_s``, ``augmentation`` (``{"noise_n": N, "gain": g}``; 0 and 1: none), and
        ``error`` (null, or why the row could not be computed). ``cells``
        maps ``rig_sensitivity``, ``rig_specificity``, ``exp_sensitivity`` and
        ``exp_specificity`` to ``{"ours": %, "paper": % or null, "ci95": [low %, high %],
        "windows": n}``.
    ``table3_model1_by_case``
        One row as above: Model 1 with the paper's random 70/30 split by case.
    ``beyond``
        One entry per Table II detector trained on rig data: ``model``, ``aggregator``
        (``{"kind": "vote", "window": 10, "threshold": 7}``), ``false_alarms``,
        ``stable_minutes``, ``false_alarms_per_min`` (pooled), ``false_alarms_per_min_median``
        (over instances), ``instances_with_false_alarm``, ``slipping_instances``,
        ``detected`` (instances flagged at or after the onset), ``median_latency_s`` (over
        detected instances), ``latency_s`` (per instance, null: missed), ``cusum`` (the same
        keys from ``aggregator`` to ``latency_s``, after :data:`CUSUM`), and
        ``exp_sensitivity`` / ``exp_specificity`` / ``rig_sensitivity`` /
        ``rig_specificity`` as ``{"value": %, "ci95": [low %, high %]}`` (window level,
        before the aggregator).
    ``feasibility``
        One entry per latency target and tagging:
        :func:`~bt_assembly.slip_study.feasibility.dataset_latency_bound`'s result on the
        experimental set (``aggregator``, ``tagging``, ``latency_s``, ``slipping_records``,
        ``needed_in_time``, ``no_slip_windows``, ``min_false_positives``,
        ``max_specificity`` (a fraction, not %) and ``cost_counts``).
    ``figure``
        ``file`` and the rig case / experimental instance plotted.
    ``figure6``
        The same for ``fig6.png`` (the heuristic's and the LSTM's panels, same traces).
    ``ablation``
        Model 1 with the rig's slip mechanisms switched off
        (:func:`~bt_assembly.slip_study.ablation.run_ablation`'s result; fractions, not %), or
        null when Model 1 could not be trained.
    ``runtime_s``
        Wall time of :func:`build_report` so far.

Size: one pipeline (train, evaluate, compare with the paper, write Markdown, JSON and the
figure) whose steps nothing else uses; split, its modules would only pass the same context
between them.
"""

from __future__ import annotations

import json
import math
import shlex
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..slip.aggregators import aggregate
from ..workers import process_registry
from .ablation import run_ablation
from .datasets import load_rig_dataset
from .experimental import load_experimental_dataset
from .feasibility import dataset_latency_bound
from .metrics import (
    detection_latency_s,
    false_alarm_count,
    false_alarms_per_minute,
    stable_mask,
)
from .training import (
    NO_AUGMENTATION,
    RIG_AUGMENTATION,
    Augmentation,
    Windowed,
    evaluate,
    fit_labels,
    split_by_case,
    split_by_condition,
    windowed,
)
from .transfer import make_detector

FORMAT = "bt-assembly-slip-report/1"
#: Training windows per model with ``quick=True``.
QUICK_TRAIN_WINDOWS = 2000
#: Test windows per model and dataset with ``quick=True``.
QUICK_EVAL_WINDOWS = 4000
#: The paper's aggregator (section IV): slip when 7 of the last 10 flags are set.
VOTE = {"kind": "vote", "window": 10, "threshold": 7}
#: The faster aggregator of the guard metrics: the CUSUM with its defaults (a step to p = 1
#: is declared on the 4th tick, the vote's on the 7th).
CUSUM = {"kind": "cusum", "drift": 0.5, "threshold": 2.0}
#: The issue's latency targets: the median after the vote under 0.4 s, after the CUSUM 0.2 s.
LATENCY_TARGETS = ((VOTE, 0.4), (CUSUM, 0.2))
#: Held-out bands of :func:`split_by_condition` (its defaults).
MU_BAND = (0.45, 0.6)
FORCE_BAND_N = (1.5, 2.5)
#: The four metric cells of every row.
CELLS = ("rig_sensitivity", "rig_specificity", "exp_sensitivity", "exp_specificity")

TRAINED_ON = {"Simulation data": "rig", "Experimental data": "experimental"}


def _t1(input_: str, labeling: str, spec_sim: float, sens_sim: float, spec_exp: float,
        sens_exp: float, **extra: Any) -> dict[str, Any]:
    return {**extra, "input": input_, "labeling": labeling, "rig_specificity": spec_sim,
            "rig_sensitivity": sens_sim, "exp_specificity": spec_exp,
            "exp_sensitivity": sens_exp}


def _t2(model: str, trained_on: str, sens_sim: float, spec_sim: float, sens_exp: float,
        spec_exp: float) -> dict[str, Any]:
    return {"model": model, "trained_on": trained_on, "rig_sensitivity": sens_sim,
            "rig_specificity": spec_sim, "exp_sensitivity": sens_exp,
            "exp_specificity": spec_exp}


#: The paper's values, transcribed from its tables in their printed row order (%). "rig" is
#: the paper's "Simulation Data", "exp" its "Experimental Data". Table I and III list
#: specificity before sensitivity, Table II sensitivity first; the keys say which is which.
#: Table II has no row for an LSTM trained on experimental data. Table III rows 11 and 12 keep
#: the printed input "Force Gradient" (by the pattern: "Normalized Force Gradient", see
#: ``feature``).
PAPER: dict[str, list[dict[str, Any]]] = {
    "table1": [_t1("Gradient Force", "Rel. motion", 95.88, 28.09, 86.82, 24.17)],
    "table2": [
        _t2("Basic RNN", "Simulation data", 100, 100, 93.7, 19.3),
        _t2("Basic RNN", "Experimental data", 88.74, 3.68, 80.66, 63.6),
        _t2("CNN", "Simulation data", 85.4, 84.4, 100, 0),
        _t2("CNN", "Experimental data", 93.3, 10.2, 43.1, 63.4),
        _t2("SVM", "Experimental data", 83.5, 84.7, 78.8, 92.4),
        _t2("SVM", "Simulation data", 86.3, 83.7, 72.31, 91.5),
        _t2("Random Forest", "Experimental data", 62.8, 87.1, 92.1, 98.9),
        _t2("Random Forest", "Simulation data", 95.2, 96.1, 78, 93.1),
        _t2("LSTM", "Simulation data", 76, 52, 74, 97),
    ],
    "table3": [
        _t1("Force", "Rel. motion (10)", 96.1, 95.2, 93.1, 78, model=1),
        _t1("Force", "Rel. motion (5)", 98, 98, 92.1, 83, model=2),
        _t1("Force", "Incipient (2)", 81, 86, 81, 3.9, model=3),
        _t1("Normalized Force", "Rel. motion (10)", 97.2, 94.1, 49, 18, model=4),
        _t1("Normalized Force", "Rel. motion (5)", 97, 97, 37, 26, model=5),
        _t1("Normalized Force", "Incipient (2)", 82, 85, 82, 3.8, model=6),
        _t1("Force Gradient", "Rel. motion (10)", 86, 88, 67, 6.6, model=7),
        _t1("Force Gradient", "Rel. motion (5)", 83, 91, 34, 13, model=8),
        _t1("Force Gradient", "Incipient (2)", 83, 76, 81, 5, model=9),
        _t1("Normalized Force Gradient", "Rel. motion (10)", 96, 89, 85, 79, model=10),
        _t1("Force Gradient", "Rel. motion (5)", 96, 92, 82, 94, model=11,
            feature="normalized_gradient"),
        _t1("Force Gradient", "Incipient (2)", 82, 73, 83, 21, model=12,
            feature="normalized_gradient"),
    ],
}

#: Table III's inputs and taggings in the paper's order (rows 11-12: normalized gradient).
TABLE3_FEATURES = ("force", "normalized_force", "gradient", "normalized_gradient")
TABLE3_TAGGINGS = ("rel_motion_10", "rel_motion_5", "incipient_2")
#: Table II's detectors in the paper's order, with the paper's labels.
TABLE2_MODELS = (("rnn", "Basic RNN"), ("cnn", "CNN"), ("svm", "SVM"),
                 ("random_forest", "Random Forest"), ("lstm", "LSTM"))
#: Order in which the rig-trained Table II detectors are trained (cheapest first, so an
#: interrupted run has the most rows; the LSTM is Table III's Model 1).
_TRAIN_ORDER = ("svm", "random_forest", "cnn", "lstm", "rnn")


def paper_table2(model: str, trained_on: str) -> dict[str, Any] | None:
    """The paper's Table II row of a detector name and ``"rig"`` / ``"experimental"``."""
    label = dict(TABLE2_MODELS).get(model)
    for row in PAPER["table2"]:
        if row["model"] == label and TRAINED_ON[row["trained_on"]] == trained_on:
            return row
    return None


def _subsample(data: Windowed, limit: int | None, rng: np.random.Generator) -> Windowed:
    if limit is None or len(data.tags) <= limit:
        return data
    return data.subset(np.sort(rng.choice(len(data.tags), size=limit, replace=False)))


def _pct(value: float) -> float | None:
    return None if value is None or not math.isfinite(value) else round(100.0 * value, 3)


def _pct_pair(pair: tuple[float, float]) -> list[float | None]:
    return [_pct(pair[0]), _pct(pair[1])]


def _clean(value: Any) -> Any:
    """JSON-ready: numpy scalars to Python, NaN and inf to None, tuples to lists."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_clean(v) for v in value.tolist()]
    if isinstance(value, np.integer | bool | np.bool_):
        return value.item() if isinstance(value, np.generic) else value
    if isinstance(value, float | np.floating):
        value = float(value)
        return value if math.isfinite(value) else None
    return value


class _Context:
    """Datasets, splits and windows shared by the report's rows."""

    def __init__(self, rig_dir: Any, experimental_dir: Any, seed: int, quick: bool,
                 registry: Any):
        self.registry = registry if registry is not None else process_registry()
        self.rig = load_rig_dataset(rig_dir)
        self.exp = load_experimental_dataset(experimental_dir)
        self.seed = seed
        self.quick = quick
        self.max_train = QUICK_TRAIN_WINDOWS if quick else None
        self.max_eval = QUICK_EVAL_WINDOWS if quick else None
        self.rig_train, self.rig_test = split_by_condition(self.rig, mu_band=MU_BAND,
                                                           force_band_n=FORCE_BAND_N)
        self.exp_train, self.exp_test = split_by_case(len(self.exp), seed)
        self.exp_all = np.arange(len(self.exp))
        self._cache: dict[tuple[str, str, str], Windowed] = {}
        self._draws = 0

    def windows(self, which: str, tagging: str) -> Windowed:
        key = (which, tagging, "")
        if key not in self._cache:
            dataset, cases = {
                "rig_train": (self.rig, self.rig_train), "rig_test": (self.rig, self.rig_test),
                "exp_train": (self.exp, self.exp_train), "exp_test": (self.exp, self.exp_test),
                "exp_all": (self.exp, self.exp_all),
            }[which]
            self._cache[key] = windowed(dataset, cases, tagging)
        return self._cache[key]

    def rng(self) -> np.random.Generator:
        """A fresh seeded generator per draw, so each row's subsample is reproducible."""
        self._draws += 1
        return np.random.default_rng([self.seed, self._draws])


def _row(ctx: _Context, *, model: str, label: str, trained_on: str, feature: str,
         tagging: str, epochs: int, paper: dict[str, Any] | None,
         train: Windowed, rig_test: Windowed, exp_test: Windowed, split: str
         ) -> tuple[dict[str, Any], Any]:
    """Train one detector and evaluate it: the report row and the detector (None on error)."""
    train = _subsample(train, ctx.max_train, ctx.rng())
    rig_eval = _subsample(rig_test, ctx.max_eval, ctx.rng())
    exp_eval = _subsample(exp_test, ctx.max_eval, ctx.rng())
    row: dict[str, Any] = {"model": model, "label": label, "trained_on": trained_on,
                           "input": feature, "tagging": tagging, "split": split,
                           "train_windows": len(train.tags), "train_s": None,
                           "error": None, "confusion": {"rig": None, "experimental": None},
                           "cells": {}}
    detector = make_detector(model, feature, epochs, ctx.seed)
    # as `slip train` does: rig data is augmented for the learned detectors
    augmentation = RIG_AUGMENTATION if trained_on == "rig" and detector.AUGMENTED_TRAINING \
        else NO_AUGMENTATION
    row["augmentation"] = augmentation.as_dict()
    windows = augmentation.apply(train.windows, ctx.seed)
    started = time.perf_counter()
    try:
        detector.fit(windows, fit_labels(detector, train))
    except (ValueError, RuntimeError) as error:
        row["error"] = f"training failed: {error}"
        detector = None
    row["train_s"] = round(time.perf_counter() - started, 3)
    results = {}
    if detector is not None:
        for prefix, data in (("rig", rig_eval), ("exp", exp_eval)):
            if len(data.tags) == 0:
                results[prefix] = None
                continue
            results[prefix] = evaluate(detector, data)
            row["confusion"]["rig" if prefix == "rig" else "experimental"] = \
                results[prefix]["confusion"]
    for cell in CELLS:
        prefix, metric = cell.split("_", 1)
        result = results.get(prefix)
        row["cells"][cell] = {
            "ours": _pct(result[metric]) if result else None,
            "paper": None if paper is None else paper[cell],
            "ci95": _pct_pair(result[f"{metric}_ci95"]) if result else [None, None],
            "windows": int(result["windows"]) if result else 0,
        }
    return row, detector


def after_aggregator(dataset: Any, probabilities: np.ndarray, case_index: np.ndarray,
                     window: int, flag_threshold: float, aggregator: dict[str, Any], *,
                     registry: Any = None) -> dict[str, Any]:
    """False alarms and latencies of a detector's probabilities after one aggregator.

    Args:
        dataset: a slip dataset (``slip_20hz``, ``t_20hz_s``, ``onset_s`` per row).
        probabilities: the detector's probability per window of every row, in the order of
            :func:`~bt_assembly.slip_study.training.windowed` over ``range(len(dataset))``.
        case_index: the row of each window.
        window: the detector's window (its first ``window - 1`` ticks have no output).
        flag_threshold: the detector's decision threshold (for the vote).
        aggregator: ``{"kind": NAME, **params}``: ``vote``, ``cusum`` or a plugin's.
        registry: the plugin registry ``NAME`` is looked up in (None: the built-ins).

    Returns:
        ``aggregator``, ``false_alarms`` (alarms raised while no slip is in the window,
        :func:`~bt_assembly.slip_study.metrics.false_alarm_count` with ``settle_samples =
        window - 1``), ``stable_minutes``, ``false_alarms_per_min`` (pooled),
        ``false_alarms_per_min_median`` (over rows), ``instances_with_false_alarm``,
        ``slipping_instances``, ``detected``, ``median_latency_s`` and ``latency_s`` (per
        slipping row; NaN: missed).
    """
    params = {k: v for k, v in aggregator.items() if k != "kind"}
    alarms, stable_samples, rates, latencies = 0, 0, [], []
    with_alarm = slipping = 0
    for row_index in range(len(dataset)):
        p = probabilities[case_index == row_index]
        ticks = np.concatenate((np.full(window - 1, np.nan), p))
        flags = aggregate(aggregator["kind"], ticks, flag_threshold=flag_threshold,
                          registry=registry, **params)
        labels = np.asarray(dataset.slip_20hz[row_index], dtype=bool)
        t = np.asarray(dataset.t_20hz_s[row_index], dtype=float)
        onset = float(dataset.onset_s[row_index])
        count = false_alarm_count(flags, labels, window - 1)
        alarms += count
        with_alarm += int(count > 0)
        stable_samples += int(np.count_nonzero(stable_mask(labels, window - 1)))
        rates.append(false_alarms_per_minute(flags, labels, settle_samples=window - 1))
        if math.isfinite(onset):
            slipping += 1
            latencies.append(detection_latency_s(flags, onset, t))
    minutes = stable_samples / 20.0 / 60.0
    detected = [v for v in latencies if math.isfinite(v)]
    finite_rates = [v for v in rates if math.isfinite(v)]
    return {
        "aggregator": dict(aggregator), "false_alarms": alarms, "stable_minutes": minutes,
        "false_alarms_per_min": alarms / minutes if minutes > 0 else None,
        "false_alarms_per_min_median": float(np.median(finite_rates)) if finite_rates else None,
        "instances_with_false_alarm": with_alarm, "slipping_instances": slipping,
        "detected": len(detected),
        "median_latency_s": float(np.median(detected)) if detected else None,
        "latency_s": latencies,
    }


def _guard_metrics(ctx: _Context, model: str, detector: Any, row: dict[str, Any]
                   ) -> dict[str, Any]:
    """False alarms per minute and detection latency after the vote (and the CUSUM), per
    experimental trace."""
    entry: dict[str, Any] = {"model": model, "aggregator": dict(VOTE), "false_alarms": None,
                             "stable_minutes": None, "false_alarms_per_min": None,
                             "false_alarms_per_min_median": None,
                             "instances_with_false_alarm": None, "slipping_instances": None,
                             "detected": None, "median_latency_s": None, "latency_s": [],
                             "cusum": None, "error": row["error"]}
    for cell in CELLS:
        entry[cell] = {"value": row["cells"][cell]["ours"], "ci95": row["cells"][cell]["ci95"]}
    if detector is None:
        return entry
    data = ctx.windows("exp_all", "rel_motion_10")
    probabilities = detector.predict_proba(data.windows)
    args = (probabilities, data.case_index, detector.window_size, detector.threshold)
    entry.update(after_aggregator(ctx.exp, *args, VOTE, registry=ctx.registry))
    entry["cusum"] = after_aggregator(ctx.exp, *args, CUSUM, registry=ctx.registry)
    return entry


def _ablation(detector: Any, quick: bool) -> dict[str, Any] | None:
    """Model 1 on rig cases with the slip mechanisms switched off (None: no Model 1)."""
    if detector is None:
        return None
    grid = dict(forces_n=(1.0, 4.0), mus=(0.5,), seeds=(0,)) if quick else {}
    return run_ablation(detector, **grid)


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    return plt


def _figure_traces(ctx: _Context) -> tuple[int, int]:
    """The traces Fig. 6 shows: a representative held-out rig case (slipping, at the median
    force of those that slip) and the first slipping experimental instance."""
    slipping = ctx.rig_test[np.isfinite(ctx.rig.onset_s[ctx.rig_test])]
    if len(slipping) == 0:
        slipping = ctx.rig_test
    forces = ctx.rig.normal_force_n[slipping]
    rig_row = int(slipping[np.argmin(np.abs(forces - np.median(forces)))])
    exp_slipping = np.flatnonzero(np.isfinite(ctx.exp.onset_s))
    return rig_row, int(exp_slipping[0]) if len(exp_slipping) else 0


def _draw_trace(ax: Any, dataset: Any, row: int, detector: Any, title: str) -> None:
    """One panel: the trace's rel-motion(10) tags and the detector's flags (none: zeros),
    with its normal force on a second axis."""
    data = windowed(dataset, np.array([row]), "rel_motion_10")
    window = detector.window_size if detector is not None else 20
    t = np.asarray(dataset.t_20hz_s[row], dtype=float)[window - 1:]
    predicted = detector.predict(data.windows).astype(int) if detector is not None \
        else np.zeros(len(t), dtype=int)
    ax.step(t, data.tags, where="post", color="black", label="true slip (tag)")
    ax.step(t, 0.96 * predicted, where="post", color="tab:red", linestyle="--",
            label="predicted slip")
    ax.set_ylim(-0.1, 1.15)
    ax.set_yticks([0, 1])
    ax.set_ylabel("slip")
    ax.set_title(title)
    force = ax.twinx()
    force.plot(dataset.t_20hz_s[row], dataset.force_20hz_n[row], color="tab:blue",
               alpha=0.4, linewidth=1)
    force.set_ylabel("normal force (N)", color="tab:blue")
    ax.legend(loc="upper left", fontsize=8)


def _figure_entry(ctx: _Context, path: Path, rig_row: int, exp_row: int) -> dict[str, Any]:
    return {"file": path.name, "rig_case_index": rig_row,
            "rig_case_id": int(ctx.rig.case_id[rig_row]), "experimental_index": exp_row,
            "experimental_case_id": int(ctx.exp.case_id[exp_row])}


def _figure(ctx: _Context, detector: Any, path: Path) -> dict[str, Any]:
    """Fig. 6c/6d: true vs predicted slip of Model 1 on one rig and one experimental trace."""
    plt = _pyplot()
    rig_row, exp_row = _figure_traces(ctx)
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), constrained_layout=True)
    traces = ((ctx.rig, rig_row, "(c) Simulated (rig) data, LSTM Model 1"),
              (ctx.exp, exp_row, "(d) Experimental data, LSTM Model 1"))
    for ax, (dataset, row, title) in zip(axes, traces, strict=True):
        _draw_trace(ax, dataset, row, detector, title)
    axes[-1].set_xlabel("time (s)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return _figure_entry(ctx, path, rig_row, exp_row)


def _figure6(ctx: _Context, heuristic: Any, lstm: Any, path: Path) -> dict[str, Any]:
    """The paper's Fig. 6: the Table I heuristic (a: rig trace, b: experimental trace) beside
    Model 1 (c, d), on the traces of :func:`_figure`."""
    plt = _pyplot()
    rig_row, exp_row = _figure_traces(ctx)
    fig, axes = plt.subplots(2, 2, figsize=(15, 6), constrained_layout=True)
    threshold = getattr(heuristic, "threshold_n_s", None)
    name = "heuristic" + (f" ({threshold:.2g} N/s)" if threshold is not None else "")
    panels = (((0, 0), ctx.rig, rig_row, heuristic, f"(a) Simulated (rig) data, {name}"),
              ((1, 0), ctx.exp, exp_row, heuristic, f"(b) Experimental data, {name}"),
              ((0, 1), ctx.rig, rig_row, lstm, "(c) Simulated (rig) data, LSTM Model 1"),
              ((1, 1), ctx.exp, exp_row, lstm, "(d) Experimental data, LSTM Model 1"))
    for where, dataset, row, detector, title in panels:
        _draw_trace(axes[where], dataset, row, detector, title)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return _figure_entry(ctx, path, rig_row, exp_row)


# -- markdown ----------------------------------------------------------------------------------

def _fmt(value: float | None, digits: int = 1) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _cell(row: dict[str, Any] | None, key: str) -> str:
    if row is None:
        return "…"
    cell = row["cells"][key]
    paper = "—" if cell["paper"] is None else f"{cell['paper']:g}"
    return f"{_fmt(cell['ours'])} ({paper})"


_INPUT_LABELS = {"force": "Force", "normalized_force": "Normalized Force",
                 "gradient": "Force Gradient", "normalized_gradient": "Normalized Force Gradient"}
_TAGGING_LABELS = {"rel_motion_10": "Rel. motion (10)", "rel_motion_5": "Rel. motion (5)",
                   "incipient_2": "Incipient (2)"}


def _markdown(report: dict[str, Any]) -> str:
    spec_first = ("rig_specificity", "rig_sensitivity", "exp_specificity", "exp_sensitivity")
    sens_first = CELLS
    head_spec = ("Specificity (sim) | Sensitivity (sim) | Specificity (exp) | "
                 "Sensitivity (exp)")
    head_sens = ("Sensitivity (sim) | Specificity (sim) | Sensitivity (exp) | "
                 "Specificity (exp)")
    settings, datasets = report["settings"], report["datasets"]
    rig, exp = datasets["rig"], datasets["experimental"]
    lines = ["# Slip-detection report: the paper's Tables I-III regenerated", ""]
    if not report["complete"]:
        lines += ["**Incomplete: checkpoint written while the report runs (… = not yet "
                  "computed).**", ""]
    lines += ["Each cell is *ours (paper)*, in %. \"sim\" is the rig dataset (the paper's "
              "simulation data), \"exp\" the experimental dataset. — : no paper value.", ""]

    lines += ["## Table I: heuristic model", "",
              f"| Input | Labeling approach | {head_spec} |", "|---|---|---|---|---|---|"]
    for row in report["table1"]:
        lines.append("| Gradient Force | Rel. motion (10) | "
                     + " | ".join(_cell(row, k) for k in spec_first) + " |")
    thresholds = [r["threshold_n_s"] for r in report["table1"] if r.get("threshold_n_s")]
    if thresholds:
        lines += ["", f"Threshold {thresholds[0]:.3g} N/s: 3 x the largest gradient of the "
                  "clean no-slip rig training windows (per set)."]

    lines += ["", "## Table II: detectors trained on simulation and experimental data", "",
              f"| Model | Trained on | {head_sens} |", "|---|---|---|---|---|---|"]
    by_key = {(r["model"], r["trained_on"]): r for r in report["table2"]}
    for model, label in TABLE2_MODELS:
        for trained_on, text in (("rig", "Simulation data"), ("experimental",
                                                               "Experimental data")):
            row = by_key.get((model, trained_on))
            lines.append(f"| {label} | {text} | "
                         + " | ".join(_cell(row, k) for k in sens_first) + " |")
    lines += ["", "The paper has no row for an LSTM trained on experimental data. "
              "Experimental-trained rows are tested on the held-out 30 % of instances; "
              "rig-trained rows on all experimental instances."]

    lines += ["", "## Table III: LSTM trained on simulation data (rig split by condition)", "",
              f"| Model | Input | Labeling approach | {head_spec} |",
              "|---|---|---|---|---|---|---|"]
    by_number = {r["model"]: r for r in report["table3"]}
    for number in range(1, 13):
        feature = TABLE3_FEATURES[(number - 1) // 3]
        tagging = TABLE3_TAGGINGS[(number - 1) % 3]
        row = by_number.get(number)
        lines.append(f"| {number} | {_INPUT_LABELS[feature]} | {_TAGGING_LABELS[tagging]} | "
                     + " | ".join(_cell(row, k) for k in spec_first) + " |")
    by_case = report.get("table3_model1_by_case")
    lines += ["", "Model 1 with the paper's random 70/30 split by case (optimistic: windows of "
              "neighbouring grid cases are nearly identical):", "",
              f"| Model | Split | {head_spec} |", "|---|---|---|---|---|---|",
              "| 1 | by case 70/30 | " + " | ".join(_cell(by_case, k) for k in spec_first)
              + " |", "",
              "The paper prints the input of rows 11 and 12 as \"Force Gradient\"; by the "
              "table's pattern (4 inputs x 3 taggings) they are \"Normalized Force Gradient\" "
              "and are trained as such here."]

    lines += ["", "## Beyond the paper: guard metrics of the rig-trained Table II detectors", "",
              "On every experimental instance, after the paper's vote aggregator (slip when 7 "
              "of the last 10 flags are set) and after the CUSUM (drift 0.5, threshold 2). "
              "A false alarm is an alarm raised on a stable grasp: no slip in the detector's "
              "20-sample window (an alarm raised during a slip that stays up after it is the "
              "detection). Latency: from the slip onset to the first alarm at or after it. "
              "Sensitivity and specificity are window level, "
              "before the aggregator, with 95 % Wilson intervals (optimistic: overlapping "
              "windows are not independent).", "",
              "| Model | False alarms / min stable | Instances with a false alarm | "
              "Detected / slipping | Median latency (s) | CUSUM: false alarms / min | "
              "CUSUM: median latency (s) | Sensitivity exp (95 % CI) | "
              "Specificity exp (95 % CI) |", "|---|---|---|---|---|---|---|---|---|"]
    labels = dict(TABLE2_MODELS)
    for entry in report["beyond"]:
        def ci(key: str, e: dict[str, Any] = entry) -> str:
            value, (low, high) = e[key]["value"], e[key]["ci95"]
            return f"{_fmt(value)} ({_fmt(low)}-{_fmt(high)})"
        cusum = entry.get("cusum") or {}
        lines.append(
            f"| {labels[entry['model']]} | {_fmt(entry['false_alarms_per_min'], 2)} | "
            f"{entry['instances_with_false_alarm']} / {exp['instances']} | "
            f"{entry['detected']} / {entry['slipping_instances']} | "
            f"{_fmt(entry['median_latency_s'], 2)} | "
            f"{_fmt(cusum.get('false_alarms_per_min'), 2)} | "
            f"{_fmt(cusum.get('median_latency_s'), 2)} | {ci('exp_sensitivity')} | "
            f"{ci('exp_specificity')} |")

    lines += _feasibility_lines(report.get("feasibility"))
    lines += _ablation_lines(report.get("ablation"))

    errors = [f"- {table} {r['label']} ({r['trained_on']}): {r['error']}"
              for table in ("table1", "table2", "table3") for r in report[table] if r["error"]]
    if errors:
        lines += ["", "## Rows that could not be computed", "", *errors]

    lines += ["", "## Method", "",
              (f"- Command: `{report['command']['argv']}` (equivalent Python call: "
               f"`{report['command']['call']}`)" if report["command"]["cli"] else
               f"- Command (Python): `{report['command']['call']}` (process: "
               f"`{report['command']['argv']}`)"),
              f"- Rig data: {rig['cases']} cases from `{settings['rig_dir']}`, split by "
              f"condition: the {rig['test_cases']} cases with friction in "
              f"[{rig['mu_band'][0]}, {rig['mu_band'][1]}] or force in "
              f"[{rig['force_band_n'][0]}, {rig['force_band_n'][1]}] N are held out for "
              f"testing, {rig['train_cases']} train. The paper's random 70/30 split by case "
              "is shown only for Model 1.",
              f"- Experimental data: {exp['instances']} instances from "
              f"`{settings['experimental_dir']}`; rig-trained models are tested on all of "
              f"them; experimental-trained models (Table II) train on {exp['train_instances']} "
              f"instances and test on {exp['test_instances']} (seeded 70/30 by instance).",
              "- Windows of 20 samples at 20 Hz, stride 1. Table I: gradient-threshold "
              "heuristic (3 x the largest gradient of the clean no-slip rig training windows, "
              "no slip sample within one window), "
              "tagging rel-motion(10). Table II: input force, tagging rel-motion(10); the "
              "rig-trained LSTM is Table III's Model 1.",
              _augmentation_line(report),
              f"- Seed {settings['seed']}, {settings['epochs']} epoch(s) for the neural "
              f"networks{'; quick mode: subsampled windows' if settings['quick'] else ''}. "
              f"Runtime {report['runtime_s']:.0f} s.",
              f"- Figure: `{report['figure']['file']}`" if report.get("figure") else
              "- Figure: not drawn yet.",
              *([f"- Fig. 6 (heuristic a-b beside LSTM c-d): `{report['figure6']['file']}`"]
                if report.get("figure6") else [])]
    return "\n".join(lines) + "\n"


def _feasibility_lines(bounds: list[dict[str, Any]] | None) -> list[str]:
    """The report's section on what the tags allow (none in an older report)."""
    if not bounds:
        return []
    lines = ["", "## What the tags allow: latency against specificity", "",
             "From the experimental set's tags alone, before any detector: the windows that "
             "end just after an onset hold a few slipping samples and are tagged no-slip, so "
             "an aggregator that alarms soon after the onset must be fed flags on them. For a "
             "detector that detects every slip, a median latency under the target needs half "
             "the slips detected in time; the fewest no-slip windows it must then flag, and "
             "the highest window specificity left (`bt_assembly/slip/feasibility.py`):", "",
             "| Aggregator | Latency target | Tagging | No-slip windows flagged per slip in "
             "time | Fewest false positives | Highest specificity (exp) |",
             "|---|---|---|---|---|---|"]
    for bound in bounds:
        kind = bound["aggregator"]["kind"]
        per_slip = ", ".join(f"{cost} ({n} slips)" for cost, n in bound["cost_counts"].items())
        lines.append(f"| {kind} | < {bound['latency_s'] * 1000:.0f} ms | "
                     f"{_TAGGING_LABELS[bound['tagging']]} | {per_slip} | "
                     f"{_fmt(bound['min_false_positives'], 0)} of {bound['no_slip_windows']} | "
                     f"{_fmt(_pct(bound['max_specificity']))} |")
    return lines


#: How the ablation's variants read in the report.
_VARIANT_LABELS = {"full": "all on",
                   "no_static_kinetic_compliance": "no static/kinetic drop, pads 20x stiffer",
                   "none": "none (no lever, drop, texture or compliance)"}


def _ablation_lines(ablation: dict[str, Any] | None) -> list[str]:
    """The report's ablation section (none when Model 1 could not be trained)."""
    if not ablation:
        return []
    lines = ["", "## The slip signature is physical: ablation", "",
             f"Model 1 on {ablation['cases']} rig cases re-simulated with the finger's slip "
             f"mechanisms switched off (forces {ablation['forces_n']} N x friction "
             f"{ablation['mus']}, noise seeds {ablation['seeds']}; {ablation['case']}). If the "
             "labels leaked into the signal, detection would survive the mechanisms going.", "",
             "| Mechanisms | Window sensitivity | Window specificity | "
             "Slips declared within 1 s (vote 7/10) | Median latency (s) |",
             "|---|---|---|---|---|"]
    for name, v in ablation["variants"].items():
        lines.append(f"| {_VARIANT_LABELS.get(name, name)} | {_fmt(_pct(v['sensitivity']))} | "
                     f"{_fmt(_pct(v['specificity']))} | "
                     f"{_fmt(_pct(v['declared_within_1s']))} | "
                     f"{_fmt(v['median_latency_s'], 2)} |")
    return lines


def _augmentation_line(report: dict[str, Any]) -> str:
    """The Method line on the rig-trained rows' training-time augmentation."""
    used = {(a["noise_n"], a["gain"]) for table in ("table2", "table3")
            for r in report[table] if r["trained_on"] == "rig"
            and (a := r.get("augmentation")) and Augmentation(**a).active}
    if not used:
        return "- No training-time augmentation."
    text = ", ".join(f"gain log-uniform in [1, {gain:g}] on the window's variation and white "
                     f"noise of std U(0, {noise:g}) N" for noise, gain in sorted(used))
    return (f"- Rig-trained learned detectors (not the heuristic) train on augmented "
            f"windows: {text} (`Augmentation` in bt_assembly/slip/training.py). "
            "Experimental-trained rows train on their windows as they are.")


def _write(out_dir: Path, report: dict[str, Any]) -> None:
    clean = _clean(report)
    for name, text in (("report.json", json.dumps(clean, indent=1, allow_nan=False) + "\n"),
                       ("report.md", _markdown(clean))):
        temporary = out_dir / (name + ".tmp")
        temporary.write_text(text, encoding="utf-8")
        temporary.replace(out_dir / name)


def build_report(rig_dir: str | Path, experimental_dir: str | Path, out_dir: str | Path, *,
                 seed: int = 0, epochs: int = 10, quick: bool = False,
                 progress: Callable[[str], Any] | None = print,
                 registry: Any = None) -> dict[str, Any]:
    """Regenerate Tables I-III (and guard metrics) and write them into ``out_dir``.

    Args:
        rig_dir: a rig dataset folder
            (:func:`~bt_assembly.slip_study.datasets.generate_rig_dataset`).
        experimental_dir: an experimental dataset folder
            (:func:`~bt_assembly.slip_study.experimental.generate_experimental_dataset`).
        out_dir: where ``report.md``, ``report.json`` and ``fig6_lstm.png`` go (created).
        seed: seed of the splits, subsamples and training.
        epochs: training epochs of the neural networks (1 when ``quick``).
        quick: 1 epoch and subsampled windows (see the module docstring), for smoke tests.
        progress: called with one line of text per step (None: silent).
        registry: the plugin registry whose slip aggregators the guard metrics run (the
            one a tree would use; None: the default plugins', :func:`~bt_assembly.workers.
            process_registry`).

    Returns:
        The report as written to ``report.json`` (keys: the module docstring).

    Raises:
        RigDatasetError: a dataset folder is missing or corrupt.
    """
    started = time.perf_counter()
    say = progress if progress is not None else (lambda _text: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    epochs = 1 if quick else int(epochs)
    ctx = _Context(rig_dir, experimental_dir, seed, quick, registry)
    call = (f"build_report({str(rig_dir)!r}, {str(experimental_dir)!r}, {str(out_dir)!r}, "
            f"seed={seed}, epochs={epochs}, quick={quick})")
    report: dict[str, Any] = {
        "format": FORMAT, "complete": False,
        "settings": {"rig_dir": str(rig_dir), "experimental_dir": str(experimental_dir),
                     "out_dir": str(out_dir), "seed": seed, "epochs": epochs, "quick": quick,
                     "max_train_windows": ctx.max_train, "max_eval_windows": ctx.max_eval},
        "command": {"argv": shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]]),
                    "cli": Path(sys.argv[0]).name in ("bt-assembly", "__main__.py"),
                    "call": call},
        "datasets": {
            "rig": {"cases": len(ctx.rig), "train_cases": len(ctx.rig_train),
                    "test_cases": len(ctx.rig_test), "split": "condition",
                    "mu_band": list(MU_BAND), "force_band_n": list(FORCE_BAND_N)},
            "experimental": {"instances": len(ctx.exp), "train_instances": len(ctx.exp_train),
                             "test_instances": len(ctx.exp_test), "split": "instance 70/30"},
        },
        "table1": [], "table2": [], "table3": [], "table3_model1_by_case": None,
        "beyond": [], "figure": None, "figure6": None, "ablation": None, "runtime_s": 0.0,
        "feasibility": [dataset_latency_bound(ctx.exp, latency, aggregator, tagging=tagging)
                        for aggregator, latency in LATENCY_TARGETS
                        for tagging in ("rel_motion_10", "rel_motion_5")],
    }

    def checkpoint(text: str, row: dict[str, Any] | None = None) -> None:
        report["runtime_s"] = round(time.perf_counter() - started, 3)
        if row is not None:
            cells = row["cells"]
            text += (f": sim sens {_fmt(cells['rig_sensitivity']['ours'])} spec "
                     f"{_fmt(cells['rig_specificity']['ours'])}, exp sens "
                     f"{_fmt(cells['exp_sensitivity']['ours'])} spec "
                     f"{_fmt(cells['exp_specificity']['ours'])} (train {row['train_s']:.1f} s)"
                     + (f" [{row['error']}]" if row["error"] else ""))
        _write(out, report)
        say(f"[{report['runtime_s']:7.1f} s] {text}")

    say(f"slip report: rig {len(ctx.rig)} cases ({len(ctx.rig_train)} train / "
        f"{len(ctx.rig_test)} held out by condition), experimental {len(ctx.exp)} instances; "
        f"{epochs} epoch(s){', quick' if quick else ''}")
    rig_test = ctx.windows("rig_test", "rel_motion_10")
    exp_all = ctx.windows("exp_all", "rel_motion_10")

    # Table I
    row, heuristic = _row(ctx, model="heuristic", label="Gradient Force / Rel. motion",
                  trained_on="rig", feature="gradient", tagging="rel_motion_10", epochs=epochs,
                  paper=PAPER["table1"][0], train=ctx.windows("rig_train", "rel_motion_10"),
                  rig_test=rig_test, exp_test=exp_all, split="condition")
    row["threshold_n_s"] = getattr(heuristic, "threshold_n_s", None)
    report["table1"].append(row)
    checkpoint("Table I heuristic", row)

    # Table II, rig-trained (the LSTM is Table III's Model 1), with the guard metrics
    labels = dict(TABLE2_MODELS)
    model1 = None
    for model in _TRAIN_ORDER:
        row, detector = _row(ctx, model=model, label=labels[model], trained_on="rig",
                             feature="force", tagging="rel_motion_10", epochs=epochs,
                             paper=paper_table2(model, "rig"),
                             train=ctx.windows("rig_train", "rel_motion_10"),
                             rig_test=rig_test, exp_test=exp_all, split="condition")
        report["table2"].append(row)
        report["beyond"].append(_guard_metrics(ctx, model, detector, row))
        if model == "lstm":
            model1 = detector
            t3 = {**row, "model": 1, "label": "Force / Rel. motion (10)", "cells": {
                k: {**v, "paper": PAPER["table3"][0][k]} for k, v in row["cells"].items()}}
            report["table3"].append(t3)
            report["figure"] = _figure(ctx, model1, out / "fig6_lstm.png")
            report["figure6"] = _figure6(ctx, heuristic, model1, out / "fig6.png")
            report["ablation"] = _ablation(model1, quick)
        checkpoint(f"Table II {labels[model]} trained on rig", row)

    # Table II, experimental-trained (70/30 by instance)
    for model in _TRAIN_ORDER:
        row, _ = _row(ctx, model=model, label=labels[model], trained_on="experimental",
                      feature="force", tagging="rel_motion_10", epochs=epochs,
                      paper=paper_table2(model, "experimental"),
                      train=ctx.windows("exp_train", "rel_motion_10"), rig_test=rig_test,
                      exp_test=ctx.windows("exp_test", "rel_motion_10"),
                      split="instance 70/30")
        report["table2"].append(row)
        checkpoint(f"Table II {labels[model]} trained on experimental", row)
    order = {key: i for i, key in enumerate((m, t) for m, _ in TABLE2_MODELS
                                            for t in ("rig", "experimental"))}
    report["table2"].sort(key=lambda r: order[(r["model"], r["trained_on"])])
    report["beyond"].sort(key=lambda e: [m for m, _ in TABLE2_MODELS].index(e["model"]))

    # Table III, models 2-12
    for number in range(2, 13):
        feature = TABLE3_FEATURES[(number - 1) // 3]
        tagging = TABLE3_TAGGINGS[(number - 1) % 3]
        paper = PAPER["table3"][number - 1]
        row, _ = _row(ctx, model="lstm", label=f"{_INPUT_LABELS[feature]} / "
                      f"{_TAGGING_LABELS[tagging]}", trained_on="rig", feature=feature,
                      tagging=tagging, epochs=epochs, paper=paper,
                      train=ctx.windows("rig_train", tagging),
                      rig_test=ctx.windows("rig_test", tagging),
                      exp_test=ctx.windows("exp_all", tagging), split="condition")
        row["model"] = number
        report["table3"].append(row)
        checkpoint(f"Table III model {number}", row)

    # Model 1 with the paper's 70/30 split by case
    by_train, by_test = split_by_case(len(ctx.rig), seed)
    row, _ = _row(ctx, model="lstm", label="Force / Rel. motion (10)", trained_on="rig",
                  feature="force", tagging="rel_motion_10", epochs=epochs,
                  paper=PAPER["table3"][0],
                  train=windowed(ctx.rig, by_train, "rel_motion_10"),
                  rig_test=windowed(ctx.rig, by_test, "rel_motion_10"), exp_test=exp_all,
                  split="case 70/30")
    row["model"] = 1
    report["table3_model1_by_case"] = row
    report["complete"] = True
    checkpoint("Table III model 1, split by case", row)
    say(f"wrote {out / 'report.md'}, {out / 'report.json'}, {out / 'fig6_lstm.png'}, "
        f"{out / 'fig6.png'}")
    return _clean(report)
