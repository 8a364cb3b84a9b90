"""What the tags allow: the fewest false positives any detector needs to alarm soon enough.

Detectors are scored per window against tags (rel-motion(10): a window is slip once 10 of
its 20 samples slip), while a guard's latency runs from the slip's onset. The windows that
end in the first samples after an onset hold a few slipping samples and are tagged no-slip,
so an aggregator that is to alarm soon after the onset must be fed flags on no-slip windows:
false positives, whatever the detector. This module counts them from the tags alone, before
any detector is trained, so a pair of targets (a latency and a specificity) can be checked
for compatibility on a dataset:

- :class:`AlarmRequirement`: how many flagged windows an aggregator needs to alarm, and over
  how many recent ticks (:func:`alarm_requirement`: the vote's ``threshold`` of its
  ``window``; the CUSUM's ``ceil(threshold / (1 - drift))`` since its reset).
- :func:`alarm_cost`: for one record, the fewest no-slip windows that must be flagged for an
  alarm within ``latency_s`` of the onset.
- :func:`latency_bound`: over a dataset, the fewest false positives with which a detector
  that detects every slip has a median latency below ``latency_s``, and the highest window
  specificity it can then have.

The bound is exact for the window arithmetic and holds for any detector: an alarm at a tick
needs ``min_flags`` flags among the windows the aggregator sees up to that tick, and at most
as many of those can be slip-tagged as the tags say.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..slip.aggregators import make_aggregator
from .metrics import TIME_TOLERANCE_S
from .training import record_tags


@dataclass(frozen=True)
class AlarmRequirement:
    """What an aggregator needs to alarm.

    Attributes:
        min_flags: flagged windows an alarm needs.
        span: ticks they must fall in, ending at the alarm's (None: any since the reset).
    """

    min_flags: int
    span: int | None = None

    def __post_init__(self) -> None:
        if self.min_flags < 1:
            raise ValueError(f"min_flags must be >= 1, got {self.min_flags}")
        if self.span is not None and self.span < self.min_flags:
            raise ValueError(f"span ({self.span}) must be >= min_flags ({self.min_flags})")


def alarm_requirement(kind: str, flag_threshold: float = 0.5, **params: Any
                      ) -> AlarmRequirement:
    """The requirement of an aggregator (:mod:`~bt_assembly.slip.aggregators`) by name.

    - ``"vote"``: ``threshold`` flags among the last ``window`` ticks.
    - ``"cusum"``: each tick adds ``p - drift`` at most ``1 - drift``, so an alarm needs
      ``ceil(threshold / (1 - drift))`` ticks with ``p > drift``, and each of those is a flag
      when ``drift >= flag_threshold``. With a lower drift, unflagged windows add evidence and
      there is no bound in flags.

    Args:
        kind: ``"vote"`` or ``"cusum"``.
        flag_threshold: the detector's decision threshold (for the CUSUM).
        **params: the aggregator's parameters (defaults: the aggregator's).

    Raises:
        ValueError: an unknown kind, or a CUSUM whose drift is below ``flag_threshold`` or 1.
    """
    aggregator = make_aggregator(kind, **params)
    if kind == "vote":
        return AlarmRequirement(aggregator.threshold, aggregator.window)
    if aggregator.drift < flag_threshold or aggregator.drift >= 1.0:
        raise ValueError(f"a CUSUM with drift {aggregator.drift} has no bound in flags at the "
                         f"flag threshold {flag_threshold}: it needs drift in "
                         f"[{flag_threshold}, 1)")
    needed = aggregator.threshold / (1.0 - aggregator.drift)
    return AlarmRequirement(max(1, math.ceil(needed - 1e-9)))


def alarm_cost(tags: np.ndarray, t_s: np.ndarray, onset_s: float, latency_s: float,
               requirement: AlarmRequirement, window_size: int = 20) -> float:
    """The fewest no-slip windows that must be flagged for an alarm soon after the onset.

    Tick ``k`` (sample ``k``) sees the window ending at sample ``k``, window index
    ``k - window_size + 1``; the first ``window_size - 1`` ticks have none. An alarm counts as
    the detection at a tick with ``onset_s <= t_s[k] < onset_s + latency_s`` (the report's
    latency: the first alarm at or after the onset).

    Args:
        tags: the record's window tags, shape (n - window_size + 1,), True: slip.
        t_s: the record's sample instants, shape (n,), in s.
        onset_s: the slip's onset in s (NaN: the record never slips).
        latency_s: the latency to beat, in s.
        requirement: the aggregator's (:func:`alarm_requirement`).
        window_size: the detector's window, in samples.

    Returns:
        The count (a whole number), ``inf`` when no tick in time has enough windows behind
        it, NaN for a record without slip.

    Raises:
        ValueError: ``tags`` and ``t_s`` do not fit ``window_size``.
    """
    tag = np.asarray(tags, dtype=bool)
    t = np.asarray(t_s, dtype=float)
    if tag.ndim != 1 or t.ndim != 1 or len(tag) != max(0, len(t) - window_size + 1):
        raise ValueError(f"{len(tag)} tags do not fit {len(t)} samples in windows of "
                         f"{window_size}")
    if not math.isfinite(onset_s):
        return math.nan
    slip_before = np.concatenate(([0], np.cumsum(tag, dtype=np.int64)))
    ticks = np.flatnonzero((t >= onset_s - TIME_TOLERANCE_S)
                           & (t - onset_s < latency_s - TIME_TOLERANCE_S))
    last = ticks - (window_size - 1)
    last = last[last >= 0]
    if last.size == 0:
        return math.inf
    span = requirement.span
    first = np.zeros_like(last) if span is None else np.maximum(0, last - span + 1)
    seen = last - first + 1
    slip = slip_before[last + 1] - slip_before[first]
    cost = np.where(seen >= requirement.min_flags,
                    np.maximum(0, requirement.min_flags - slip), math.inf)
    return float(cost.min())


def latency_bound(records: Iterable[tuple[np.ndarray, np.ndarray, float]], latency_s: float,
                  requirement: AlarmRequirement, window_size: int = 20) -> dict[str, Any]:
    """The fewest false positives for a median latency below ``latency_s``, and what is left.

    The median is over detected slips, as the report's. For a detector that detects all ``n``
    slipping records, a median below ``latency_s`` needs at least ``ceil(n / 2)`` of them
    detected in time; the cheapest such detector flags the no-slip windows of the
    ``ceil(n / 2)`` cheapest records (:func:`alarm_cost`) and nothing else that is tagged
    no-slip.

    Args:
        records: ``(tags, t_s, onset_s)`` per record (all of a dataset's records: the
            no-slip windows of records without slip count in the specificity).
        latency_s: the latency to beat, in s.
        requirement: the aggregator's (:func:`alarm_requirement`).
        window_size: the detector's window, in samples.

    Returns:
        ``latency_s``, ``slipping_records``, ``needed_in_time`` (``ceil(n / 2)``),
        ``no_slip_windows``, ``min_false_positives`` (None when too few records can alarm in
        time at all), ``max_specificity`` (``1 - min_false_positives / no_slip_windows``;
        None likewise) and ``cost_counts`` (cost -> records, ``"inf"`` for none in time).
    """
    costs, no_slip = [], 0
    for tags, t_s, onset_s in records:
        no_slip += int(np.count_nonzero(~np.asarray(tags, dtype=bool)))
        cost = alarm_cost(tags, t_s, onset_s, latency_s, requirement, window_size)
        if not math.isnan(cost):
            costs.append(cost)
    needed = math.ceil(len(costs) / 2)
    cheapest = sorted(costs)[:needed]
    feasible = needed > 0 and math.isfinite(cheapest[-1])
    minimum = int(sum(cheapest)) if feasible else None
    counts = Counter("inf" if math.isinf(cost) else str(int(cost)) for cost in sorted(costs))
    return {
        "latency_s": latency_s, "slipping_records": len(costs), "needed_in_time": needed,
        "no_slip_windows": no_slip, "min_false_positives": minimum,
        "max_specificity": (1.0 - minimum / no_slip) if minimum is not None and no_slip
        else None,
        "cost_counts": dict(counts),
    }


def dataset_latency_bound(dataset: Any, latency_s: float, aggregator: dict[str, Any], *,
                          tagging: str = "rel_motion_10", flag_threshold: float = 0.5,
                          window_size: int = 20) -> dict[str, Any]:
    """:func:`latency_bound` over every row of a slip dataset, for one aggregator.

    Args:
        dataset: a slip dataset (rig, experimental or task: ``t_20hz_s``, ``onset_s`` and
            what :func:`~bt_assembly.slip_study.training.record_tags` reads).
        latency_s: the latency to beat, in s.
        aggregator: ``{"kind": "vote" | "cusum", **params}`` (as the report's).
        tagging: the windows' tagging (:data:`~bt_assembly.slip_study.training.TAGGINGS`).
        flag_threshold: the detector's decision threshold.
        window_size: the detector's window, in samples.

    Returns:
        :func:`latency_bound`'s result with ``aggregator`` and ``tagging`` added.
    """
    params = {k: v for k, v in aggregator.items() if k != "kind"}
    requirement = alarm_requirement(aggregator["kind"], flag_threshold, **params)
    records = ((record_tags(dataset, row, tagging, window_size),
                np.asarray(dataset.t_20hz_s[row], dtype=float), float(dataset.onset_s[row]))
               for row in range(len(dataset)))
    result = latency_bound(records, latency_s, requirement, window_size)
    return {"aggregator": dict(aggregator), "tagging": tagging, **result}
