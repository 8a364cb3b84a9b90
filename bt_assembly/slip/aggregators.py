"""Slip-flag aggregators: turn a detector's per-tick output into the guard's slip decision.

A detector classifies one window per control tick (20 Hz); isolated false positives on a
stable grasp must not trigger the recovery. The paper (section IV) adds "an additional slip
flag aggregator (verification) layer": "the latest ten slip flags are collected, and the slip
is declared only if more than six flags indicate slippage" (:class:`VoteAggregator`). Its
price is latency: after a clean onset it declares slip on the 7th tick, 0.3 s after the first
flag.

:class:`CusumAggregator` accumulates evidence from the probability itself (Page's one-sided
CUSUM): confident slip windows count more than marginal ones, so it can declare sooner at the
same false-alarm rate. Equal false-alarm rate is a property of the detector's probabilities on
stable grasps, not of the aggregator alone: :func:`calibrate_cusum_threshold` picks the
threshold that meets a target rate (for example the vote's, measured with
:func:`bt_assembly.slip_study.metrics.false_alarms_per_minute`) on stable-grasp probability traces.

Both are streaming (``update`` once per tick, ``reset`` when a new grasp is settled), declare
their parameters as ``PARAMS`` (:class:`bt_assembly.vocabulary.params.Param`) so a tree file can
choose and tune them, and carry a ``name``; they implement
:class:`bt_assembly.protocols.SlipAggregator` (``INPUT``: what ``update`` is fed). The plugin
registry holds them (:data:`AGGREGATORS` are the built-ins it registers), for trees and the
slip report alike. :func:`aggregate` runs one over a whole trace for evaluation.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from bt_assembly.protocols import FLAG, PROBABILITY, aggregator_input
from bt_assembly.vocabulary.params import Param


def _validated(declared: tuple[Param, ...], params: dict[str, Any], owner: str) -> dict[str, Any]:
    """Defaults filled in and each value checked against its declaration."""
    known = {p.name: p for p in declared}
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise ValueError(f"{owner}: unknown parameter(s) {', '.join(unknown)}; "
                         f"known: {', '.join(known)}")
    values = {name: params.get(name, p.default) for name, p in known.items()}
    for name, value in values.items():
        problem = known[name].check(value)
        if problem:
            raise ValueError(f"{owner}: parameter '{name}' {problem}")
    return values


class VoteAggregator:
    """The paper's aggregator: slip when ``threshold`` of the last ``window`` flags are set.

    With the defaults (10, 7) this is "more than six of the last ten flags". The count runs over
    the flags seen since :meth:`reset` when fewer than ``window`` have been seen (the missing
    ones count as no slip), so seven flags in a row right after a reset declare slip on the
    seventh. The output is not latched: it falls again when the count drops below
    ``threshold``.

    Args:
        window: number of recent flags kept.
        threshold: minimum number of set flags among them to declare slip, ``<= window``.

    Raises:
        ValueError: a parameter out of its declared range, or ``threshold > window``.
    """

    name: ClassVar[str] = "vote"
    INPUT: ClassVar[str] = FLAG
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("window", "int", "Number of recent slip flags the vote looks at.", default=10,
              minimum=1, maximum=1000, blackboard=False),
        Param("threshold", "int", "Set flags among them needed to declare slip.", default=7,
              minimum=1, maximum=1000, blackboard=False),
    )

    def __init__(self, **params: Any) -> None:
        values = _validated(self.PARAMS, params, "aggregator 'vote'")
        self.window: int = values["window"]
        self.threshold: int = values["threshold"]
        if self.threshold > self.window:
            raise ValueError(f"aggregator 'vote': threshold ({self.threshold}) must be <= "
                             f"window ({self.window})")
        self._flags = [False] * self.window
        self._next = 0
        self._count = 0

    def update(self, flag: bool) -> bool:
        """Feed one tick's slip flag (a NaN, e.g. a detector not yet ready, counts as no slip).

        Returns:
            Whether at least ``threshold`` of the last ``window`` flags are set.
        """
        new = bool(flag) and bool(flag == flag)  # NaN != NaN
        k = self._next
        self._count += int(new) - int(self._flags[k])
        self._flags[k] = new
        self._next = k + 1 if k + 1 < self.window else 0
        return self._count >= self.threshold

    def reset(self) -> None:
        """Forget every flag."""
        self._flags = [False] * self.window
        self._next = 0
        self._count = 0

    @property
    def evidence(self) -> float:
        """How far the vote is toward a declaration: the set flags over ``threshold`` (1 and
        above: declared)."""
        return self._count / self.threshold

    def __repr__(self) -> str:
        return f"VoteAggregator(window={self.window}, threshold={self.threshold})"


class CusumAggregator:
    """One-sided CUSUM on the slip probability: slip once accumulated evidence reaches a threshold.

    Per tick, ``S = min(threshold, max(0, S + p - drift))`` and slip is declared while
    ``S >= threshold``. Probabilities above ``drift`` add evidence in proportion to their
    excess, those below drain it, so a stable grasp whose probabilities stay under ``drift``
    never accumulates anything. ``S`` is capped at ``threshold``, so a long slip does not build
    up a debt: the declaration falls on the first tick with ``p < drift``, like the vote's
    falls when the count drops.

    With the defaults (drift 0.5, threshold 2.0) a step to p = 1 is declared on the 4th tick
    (the vote: 7th), and to p = 0.8 on the 7th. Worst case for the CUSUM: a detector whose
    false positives are confident (p near 1) gains nothing from the magnitudes, and the
    default then needs only 4 false positives in a row where the vote needs 7 of 10; tune the
    threshold for equal false alarms with :func:`calibrate_cusum_threshold`.

    Args:
        drift: reference probability subtracted each tick (the CUSUM's ``k``), in [0, 1].
        threshold: evidence needed to declare slip (the CUSUM's ``h``), in probability-ticks.

    Raises:
        ValueError: a parameter out of its declared range.
    """

    name: ClassVar[str] = "cusum"
    INPUT: ClassVar[str] = PROBABILITY
    PARAMS: ClassVar[tuple[Param, ...]] = (
        Param("drift", "float", "Probability subtracted per tick; below it evidence drains.",
              default=0.5, minimum=0.0, maximum=1.0, blackboard=False),
        Param("threshold", "float", "Accumulated evidence at which slip is declared.",
              default=2.0, minimum=1e-6, maximum=1000.0, blackboard=False),
    )

    def __init__(self, **params: Any) -> None:
        values = _validated(self.PARAMS, params, "aggregator 'cusum'")
        self.drift: float = float(values["drift"])
        self.threshold: float = float(values["threshold"])
        self.statistic = 0.0

    def update(self, probability: float) -> bool:
        """Feed one tick's slip probability in [0, 1].

        A NaN (the detector has not seen a full window yet) leaves the statistic unchanged.

        Returns:
            Whether the accumulated evidence has reached ``threshold``.
        """
        p = float(probability)
        if p == p:
            s = self.statistic + p - self.drift
            self.statistic = 0.0 if s < 0.0 else (self.threshold if s > self.threshold else s)
        return self.statistic >= self.threshold

    def reset(self) -> None:
        """Set the accumulated evidence to 0."""
        self.statistic = 0.0

    @property
    def evidence(self) -> float:
        """How far the CUSUM is toward a declaration: the statistic over ``threshold`` (1:
        declared)."""
        return self.statistic / self.threshold

    def __repr__(self) -> str:
        return f"CusumAggregator(drift={self.drift}, threshold={self.threshold})"


#: The aggregators by name.
#: The built-in aggregators by name: what the built-in ``slip_detectors`` plugin registers
#: (``plugins/slip_detectors.py``), so a tree, the slip report and a plugin's own aggregators
#: all come from the plugin registry.
AGGREGATORS: dict[str, type[VoteAggregator] | type[CusumAggregator]] = {
    VoteAggregator.name: VoteAggregator,
    CusumAggregator.name: CusumAggregator,
}


def make_aggregator(kind: str, *, registry: Any = None, **params: Any) -> Any:
    """A new aggregator by name with validated parameters: a registered slip aggregator of
    ``registry`` (a :class:`bt_assembly.plugins.Registry`: the built-ins and every plugin's),
    or, without one, a built-in (:data:`AGGREGATORS`).

    Raises:
        ValueError: an unknown built-in or parameter.
        UsageError: a name ``registry`` does not know.
    """
    if registry is not None:
        return registry.get("slip_aggregators", kind).factory(**params)
    if kind not in AGGREGATORS:
        raise ValueError(f"unknown aggregator {kind!r}; known: {', '.join(AGGREGATORS)}")
    return AGGREGATORS[kind](**params)


def aggregate(kind: str, values: np.ndarray | Sequence[float], flag_threshold: float = 0.5, *,
              registry: Any = None, **params: Any) -> np.ndarray:
    """Run a fresh aggregator over one trace, as the guard would tick by tick.

    Args:
        kind: the aggregator's name (``"vote"``, ``"cusum"``, or a plugin's in ``registry``).
        values: per-tick detector output, shape (n,). For an aggregator fed flags (``vote``):
            flags (boolean), or probabilities, which are flagged where ``>= flag_threshold``
            (NaN: no flag). For one fed probabilities (``cusum``): probabilities in [0, 1]
            (NaN: skipped).
        flag_threshold: the detector's decision threshold, for flags from probabilities.
        registry: where ``kind`` is looked up (:func:`make_aggregator`; None: the built-ins).
        **params: the aggregator's parameters (its ``PARAMS``).

    Returns:
        Boolean array of shape (n,): the aggregator's output after each tick. Equal to calling
        ``update`` on each value in turn after a ``reset``.

    Raises:
        ValueError: an unknown kind or parameter, or ``values`` not 1-D.
    """
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise ValueError(f"values must be 1-D, got shape {arr.shape}")
    aggregator = make_aggregator(kind, registry=registry, **params)
    fed_flags = aggregator_input(aggregator) == FLAG
    if fed_flags:
        arr = arr if arr.dtype == bool else np.asarray(arr, dtype=float) >= flag_threshold
    if isinstance(aggregator, VoteAggregator):
        cumulative = np.concatenate(([0], np.cumsum(arr, dtype=np.int64)))
        ends = np.arange(1, arr.shape[0] + 1)
        counts = cumulative[ends] - cumulative[np.maximum(ends - aggregator.window, 0)]
        return counts >= aggregator.threshold
    update = aggregator.update
    fed = arr.tolist() if fed_flags else np.asarray(arr, dtype=float).tolist()
    return np.fromiter((bool(update(v)) for v in fed), dtype=bool, count=arr.shape[0])


def calibrate_cusum_threshold(stable_probabilities: Sequence[np.ndarray | Sequence[float]],
                              target_alarms_per_minute: float, drift: float = 0.5,
                              sample_rate_hz: float = 20.0, tolerance: float = 1e-3,
                              max_threshold: float = 1000.0) -> float:
    """The smallest CUSUM threshold whose false-alarm rate on stable grasps meets a target.

    Each trace is run from a reset (as the guard does per grasp); an alarm is a run of
    consecutive declared ticks (as in :func:`bt_assembly.slip_study.metrics.false_alarm_count`). The
    rate is found by bisection on the threshold; the returned value meets the target on the
    data given (it is the upper end of the final bracket).

    Args:
        stable_probabilities: the detector's probabilities on stable-grasp traces (no slip),
            one 1-D array per trace.
        target_alarms_per_minute: the rate to meet (0: no alarm at all on these traces).
        drift: the CUSUM's drift.
        sample_rate_hz: the tick rate, in Hz.
        tolerance: width of the final bracket, in probability-ticks.
        max_threshold: the largest threshold tried.

    Returns:
        The threshold.

    Raises:
        ValueError: no stable sample, a negative target, or no threshold up to
            ``max_threshold`` meets the target.
    """
    traces = [np.asarray(p, dtype=float) for p in stable_probabilities]
    n_samples = sum(t.shape[0] for t in traces)
    if n_samples == 0:
        raise ValueError("calibrate_cusum_threshold needs at least one stable sample")
    if not target_alarms_per_minute >= 0:
        raise ValueError(f"target_alarms_per_minute must be >= 0, got {target_alarms_per_minute}")
    minutes = n_samples / sample_rate_hz / 60.0

    def rate(threshold: float) -> float:
        alarms = 0
        for trace in traces:
            out = aggregate("cusum", trace, drift=drift, threshold=threshold)
            alarms += int(np.count_nonzero(out[1:] & ~out[:-1])) + int(out[:1].sum())
        return alarms / minutes

    if rate(max_threshold) > target_alarms_per_minute:
        raise ValueError(f"no CUSUM threshold up to {max_threshold} meets "
                         f"{target_alarms_per_minute} alarms per minute")
    low, high = 1e-6, max_threshold
    if rate(low) <= target_alarms_per_minute:
        return low
    while high - low > tolerance:
        middle = 0.5 * (low + high)
        if rate(middle) <= target_alarms_per_minute:
            high = middle
        else:
            low = middle
    return high
