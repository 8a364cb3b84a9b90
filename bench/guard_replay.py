"""Replay recorded gentle pushes through the slip guard's decision, offline: which slips it
would catch, miss or pre-empt, for a choice of detector weights and aggregator.

The guard runs beside the gentle push until its first declaration; after that the recovery
takes over. So its worth on a push is decided by that first declaration alone, and a task set
(:mod:`bt_assembly.slip_study.task_data`: the push's 20 Hz load-cell stream with the block's true
speed in the fingers) can be replayed through it without the simulator: the detector streams
the samples, the aggregator decides, and the guard's lost-grasp and force-step checks (a
reading under ``lost_fraction`` of the first one; a change between two readings beyond
``step_fraction`` of it) run first, as in :class:`~bt_assembly.behaviours.slip_guard.
SlipGuard`. ``--history-s`` replays the guard's ``history_s`` (each value given): the
samples of the last ``history_s`` before its first judged one (from a set's pre-push
samples, format ``/2``) fill the detector's window without a vote. Slips are found in the
true speed as the campaign's monitor finds them (:mod:`bt_assembly.episode`: above 5 mm/s
for two samples, merged across gaps under 1 s, counted from 5 mm of travel). Per push:

- *caught*: declared during a counted slip or within 1 s after it (or before any slip, within
  1 s of one's onset: early);
- *missed*: a counted slip ended more than 1 s before the declaration, or there was none;
- *before any slip*: declared with no slip in progress or beginning within 1 s (the recovery
  then runs with nothing to recover from: safe, but the grip turns firm).

Run ``python bench/guard_replay.py --data data/task_val`` (the validation set, 200 gentle
pushes, half of them tugged: ``generate_task_dataset("data/task_val", seed=30000,
episodes=100, tugs=True, grips=("gentle",))``);
results go to ``bench/results/guard_replay.json``. ``--weights`` names the detectors to try:
each is a weights file (``shipped:task``) or several joined by ``+``, an ensemble averaging
their probabilities (``shipped:task+shipped:task_gradient``, trees/assembly.yaml's guard);
``--no-step`` replays without the force-step check.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from bt_assembly.behaviours.slip_guard import SlipGuard
from bt_assembly.episode import CATCH_WINDOW_S, MERGE_GAP_S, MIN_SLIP_MM, SLIP_SPEED_M_S
from bt_assembly.slip.aggregators import CusumAggregator, VoteAggregator
from bt_assembly.slip.ensemble import EnsembleDetector
from bt_assembly.slip.neural import LstmDetector
from bt_assembly.slip_study.task_data import load_task_dataset

PERIOD_S = 0.05
DEFAULTS = {p.name: p.default for p in SlipGuard.PARAMS}
AGGREGATORS = {
    "vote": lambda: VoteAggregator(window=10, threshold=7),
    "vote6": lambda: VoteAggregator(window=10, threshold=6),
    "vote5": lambda: VoteAggregator(window=10, threshold=5),
    "cusum": lambda: CusumAggregator(),
}


def true_slips(t: np.ndarray, speed: np.ndarray) -> list[list[float]]:
    """[onset, end, travel_mm] of each slip counted as the campaign's monitor counts it."""
    fast = speed > SLIP_SPEED_M_S
    slips: list[list[float]] = []
    i = 0
    while i < len(speed):
        if fast[i] and i + 1 < len(speed) and fast[i + 1]:
            j = i
            while j < len(speed) and fast[j]:
                j += 1
            onset, end = float(t[max(i - 1, 0)]), float(t[j - 1])
            travel = 1000 * float(np.sum(speed[i:j]) * PERIOD_S)
            if slips and onset - slips[-1][1] <= MERGE_GAP_S + PERIOD_S:
                slips[-1][1] = end
                slips[-1][2] += travel
            else:
                slips.append([onset, end, travel])
            i = j
        else:
            i += 1
    return [s for s in slips if s[2] >= MIN_SLIP_MM]


def first_declaration(force: np.ndarray, t: np.ndarray, detector, aggregator,
                      step_fraction: float = DEFAULTS["step_fraction"], start: int = 0,
                      history_s: float = 0.0) -> float | None:
    """When a guard started at sample ``start`` (the push's first) would first declare slip
    (None: never); ``history_s`` as the guard's parameter."""
    first = start + DEFAULTS["settle_ticks"]
    detector.reset()
    aggregator.reset()
    if first >= len(force):
        return None
    reference = float(force[first])
    if history_s:
        for j in np.flatnonzero((t > t[first] - history_s) & (np.arange(len(t)) < first)):
            detector.update(float(force[j]))
    for i in range(first, len(force)):
        if force[i] < DEFAULTS["lost_fraction"] * reference:
            return float(t[i])
        if step_fraction and i > first and abs(force[i] - force[i - 1]) > \
                step_fraction * reference:
            return float(t[i])
        p = float(detector.update(float(force[i])))
        if p != p:
            continue
        value = p if aggregator.INPUT == "probability" else p >= detector.threshold
        if aggregator.update(value):
            return float(t[i])
    return None


def replay(dataset, detector, make_aggregator, step_fraction: float,
           history_s: float = 0.0) -> dict:
    """Counts of caught, missed and before-any-slip pushes, and the median latency."""
    counts = {"pushes": 0, "caught_or_no_slip": 0, "missed": 0, "before_any_slip": 0}
    latencies, missed_seeds = [], []
    for k, entry in enumerate(dataset.manifest["kept"]):
        if not entry["grip"].startswith("gentle"):
            continue
        t, force = dataset.t_20hz_s[k], np.asarray(dataset.force_20hz_n[k], dtype=float)
        start = dataset.pre_samples[k]
        slips = true_slips(t[start:], np.asarray(dataset.rel_speed_20hz_m_s[k][start:],
                                                 dtype=float))
        declared = first_declaration(force, t, detector, make_aggregator(), step_fraction,
                                     start, history_s)
        counts["pushes"] += 1
        if slips and (declared is None or declared > slips[0][1] + CATCH_WINDOW_S):
            counts["missed"] += 1
            missed_seeds.append(entry["seed"])
            continue
        counts["caught_or_no_slip"] += 1
        if declared is None:
            continue
        during = next((s for s in slips if s[0] <= declared <= s[1] + CATCH_WINDOW_S), None)
        if during is not None:
            latencies.append(declared - during[0])
        elif not slips or slips[0][0] - declared > CATCH_WINDOW_S:
            counts["before_any_slip"] += 1
    return {**counts, "median_latency_s": round(float(np.median(latencies)), 3)
            if latencies else None, "missed_seeds": missed_seeds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/task_val")
    parser.add_argument("--weights", nargs="+",
                        default=["shipped:task", "shipped:task+shipped:task_gradient"])
    parser.add_argument("--aggregators", nargs="+", default=["vote", "vote6"],
                        choices=AGGREGATORS)
    parser.add_argument("--no-step", action="store_true", help="no force-step check")
    parser.add_argument("--history-s", type=float, nargs="+", default=[0.0, 1.0],
                        help="the guard's history_s values to try (a set of format /2 has "
                        "the pre-push samples they need)")
    parser.add_argument("--json", default="bench/results/guard_replay.json")
    args = parser.parse_args()
    dataset = load_task_dataset(args.data)
    rows = []
    step_fraction = 0.0 if args.no_step else DEFAULTS["step_fraction"]
    for weights in args.weights:
        members = [LstmDetector(weights=w) for w in weights.split("+")]
        detector = members[0] if len(members) == 1 else EnsembleDetector(members)
        for name in args.aggregators:
            for history_s in args.history_s:
                row = {"weights": weights, "aggregator": name, "step_fraction": step_fraction,
                       "history_s": history_s,
                       **replay(dataset, detector, AGGREGATORS[name], step_fraction,
                                history_s)}
                rows.append(row)
                print(json.dumps(row))
    result = {"data": args.data, "seed": dataset.seed, "guard": DEFAULTS, "rows": rows}
    Path(args.json).write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
