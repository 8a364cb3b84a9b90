"""Event-level slip scores: was each slip declared, how soon after it physically began, and how
often a stable grasp was called a slip.

Window scores (the paper's Tables I-III) count windows; a guard acts on its first declaration.
With rel-motion(10) tags a window's specificity punishes a detector for declaring early, so a
fast declaration and a high window specificity exclude each other (the earlier slip issue's
proof). What a task needs is scored here, on :class:`~bt_assembly.slip_study.traces.SlipTrace`
records of any domain, for any *decider*: an object with ``reset()`` and ``update(force_n) ->
bool`` (declared now), such as :class:`bt_assembly.slip.decision.GuardDecision`, the guard's
own decision.

Slip events (:func:`slip_events`)
    Runs of slip samples (relative speed above the trace's label threshold) from the first
    sample a guard is fed, runs closer than :data:`MERGE_GAP_S` merged into one event (the
    sticks of a stick-slip slide are one slip), runs of fewer than :data:`MIN_EVENT_SAMPLES`
    dropped as events (a one-sample blip at 20 Hz is 50 ms; their samples still do not count
    as stable grasp). The **onset** is the event's first slip sample: the physical onset to
    within one sample period.

Declared, latency, distance
    An event is declared when the decider's output is up at any sample from
    :data:`EARLY_S` (0.25 s) before its onset (a declaration during incipient slip) to
    :data:`TAIL_S` after its end (a window of 20 still sees the slip for 1 s). A declaration
    between :data:`GREY_S` (1 s) and :data:`EARLY_S` before an onset is neither the slip's nor
    false: the campaign's judgement does not call it false, but it is not credited. An event's
    latency is its first declared sample's time minus the onset's (negative for an early
    declaration); its slip distance is how far the object had slid since the onset then.

Visible events (:func:`visibility_ratio`)
    Whether the normal force shows the slip at all is measured from the force itself, the
    same way on every domain: over the first second of the event against the grasp's first
    (quiet) second, the largest sample-to-sample change, the spread of the changes (ripple) and
    the largest departure from the quiet level. An event is *visible* when one of them stands
    out (twice the largest step, 1.5 times the ripple, three times the departure:
    :data:`VISIBLE_RATIO` after scaling). Invisible events (a slide the coupling does not reach
    the load cell from) are counted and reported apart: no normal-force detector can be
    asked to find them.

False declarations
    A rising edge of the decider's output at a *stable* sample: fed, not slip, outside every
    event's ``[onset - GREY_S, end + TAIL_S)`` and outside the same margin around the dropped
    short runs. Stable time is split into *quiet* (no disturbance in the window of the last
    :data:`~bt_assembly.slip.windows.WINDOW` samples) and *disturbed*; rates are per minute
    of each. A zero count comes with its 95 % upper bound (:func:`poisson_upper_95`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..slip.windows import WINDOW
from .traces import SAMPLE_RATE_HZ, SlipTrace

#: Slip runs closer than this are one event, s.
MERGE_GAP_S = 0.5
#: A slip run (after merging) shorter than this many samples is not an event.
MIN_EVENT_SAMPLES = 2
#: A declaration up to this long before an onset is a declaration of that slip, s (incipient
#: slip: the labels' :data:`~bt_assembly.slip_study.labels.INCIPIENT_WINDOW_S`).
EARLY_S = 0.25
#: Before an onset, declarations up to this long ahead are neither that slip's nor false, s:
#: the campaign's judgement does not call them false (a slip began within 1 s), but a
#: declaration that early is not credited as a detection either.
GREY_S = 1.0
#: A declaration up to this long after a slip ends still counts for it, s (a window's span).
TAIL_S = 1.0
#: An event is visible when the force's change over its first second exceeds this many times
#: that of the stable second before it (:func:`visibility_ratio`).
VISIBLE_RATIO = 2.0
#: Latency targets of the acceptance list, s.
LATENCY_TARGET_S = 0.5


@dataclass(frozen=True)
class SlipEvent:
    """One slip of a trace.

    Attributes:
        onset: index of its first slip sample.
        end: index after its last slip sample.
        visibility: :func:`visibility_ratio` at the onset.
    """

    onset: int
    end: int
    visibility: float

    @property
    def visible(self) -> bool:
        """Whether the normal force shows it (:data:`VISIBLE_RATIO`)."""
        return self.visibility > VISIBLE_RATIO


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(start, end)`` of each run of True in ``mask`` (end exclusive)."""
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _merged_runs(trace: SlipTrace) -> list[tuple[int, int]]:
    """Slip runs from ``trace.start``, runs closer than :data:`MERGE_GAP_S` merged."""
    slip = trace.slip.copy()
    slip[:trace.start] = False
    gap = round(MERGE_GAP_S * SAMPLE_RATE_HZ)
    merged: list[list[int]] = []
    for a, b in _runs(slip):
        if merged and a - merged[-1][1] <= gap:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    return [(a, b) for a, b in merged]


def visibility_ratio(force_n: np.ndarray, onset: int, end: int, first: int = 0) -> float:
    """How strongly the force shows a slip that begins at ``onset`` (see the module docstring).

    The reference is the grasp's first second from ``first`` (every domain's traces begin with
    a quiet settled grasp), not the second before the onset: there a rig's drive or a load
    ramp is already taking up shear.

    Args:
        force_n: the 20 Hz readings.
        onset, end: the event's first slip sample and the index after its last.
        first: the first sample of the settled grasp (the trace's ``start``).

    Returns:
        The largest of three ratios, event's first second over the reference second: the
        largest sample-to-sample change; the standard deviation of the changes (a sliding
        pad's ripple) scaled by 4/3 so that 1.5 reads as the threshold 2; the largest
        departure from the reference's median scaled by 2/3 (3 reads as 2). Infinite when
        the reference is perfectly flat and the event is not; 0 with nothing to judge.
    """
    span = int(WINDOW)
    reference = force_n[first:min(first + span, onset)]
    after = force_n[onset:min(end + 1, onset + span, force_n.shape[0])]
    if reference.shape[0] < 3 or after.shape[0] < 2:
        return 0.0
    level = float(np.median(reference))
    steps_ref = np.diff(reference)
    steps_after = np.diff(np.concatenate((force_n[onset - 1:onset], after)))

    def ratio(a: float, b: float) -> float:
        if b > 0:
            return a / b
        return math.inf if a > 0 else 0.0

    return max(ratio(float(np.abs(steps_after).max()), float(np.abs(steps_ref).max())),
               4.0 / 3.0 * ratio(float(steps_after.std()), float(steps_ref.std())),
               2.0 / 3.0 * ratio(float(np.abs(after - level).max()),
                                 float(np.abs(reference - level).max())))


def slip_events(trace: SlipTrace, runs: list[tuple[int, int]] | None = None
                ) -> list[SlipEvent]:
    """The trace's slip events (see the module docstring), in time order; ``runs``: its
    merged slip runs when already computed."""
    force = np.asarray(trace.force_n, dtype=float)
    return [SlipEvent(a, b, visibility_ratio(force, a, b, trace.start))
            for a, b in (_merged_runs(trace) if runs is None else runs)
            if b - a >= MIN_EVENT_SAMPLES]


def stable_samples(trace: SlipTrace, runs: list[tuple[int, int]] | None = None) -> np.ndarray:
    """True at the samples where a declaration is false (fed, away from every slip run);
    ``runs``: the trace's merged slip runs when already computed."""
    stable = np.zeros(trace.n, dtype=bool)
    stable[trace.start:] = True
    early = round(GREY_S * SAMPLE_RATE_HZ)
    tail = round(TAIL_S * SAMPLE_RATE_HZ)
    for a, b in _merged_runs(trace) if runs is None else runs:
        stable[max(0, a - early):min(trace.n, b + tail)] = False
    return stable


def disturbed_samples(trace: SlipTrace) -> np.ndarray:
    """True where a disturbance acted within the last window of samples (the window sees it)."""
    acting = trace.disturbed.astype(np.int64)
    counts = np.cumsum(np.concatenate(([0], acting)))
    lower = np.maximum(np.arange(trace.n) + 1 - int(WINDOW), 0)
    return counts[1:] - counts[lower] > 0


def run_decider(decider: Any, trace: SlipTrace) -> np.ndarray:
    """The decider's output at every sample (False before ``trace.start``), from a reset."""
    decider.reset()
    out = np.zeros(trace.n, dtype=bool)
    force = np.asarray(trace.force_n, dtype=float)
    update = decider.update
    for k in range(trace.start, trace.n):
        out[k] = bool(update(float(force[k])))
    return out


@dataclass
class EventRecord:
    """One event's outcome: see :class:`EventScore`."""

    domain: str
    trace_id: int
    onset_s: float
    duration_s: float
    visible: bool
    declared: bool
    latency_s: float
    distance_m: float


@dataclass
class EventScore:
    """Event-level scores of one decider on a set of traces.

    Attributes:
        events: one :class:`EventRecord` per slip event.
        false_quiet, false_disturbed: false declarations at quiet / disturbed stable samples.
        quiet_s, disturbed_s: stable time of each kind, s.
        traces: number of traces scored.
    """

    events: list[EventRecord] = field(default_factory=list)
    false_quiet: int = 0
    false_disturbed: int = 0
    quiet_s: float = 0.0
    disturbed_s: float = 0.0
    traces: int = 0

    def __iadd__(self, other: EventScore) -> EventScore:
        self.events.extend(other.events)
        self.false_quiet += other.false_quiet
        self.false_disturbed += other.false_disturbed
        self.quiet_s += other.quiet_s
        self.disturbed_s += other.disturbed_s
        self.traces += other.traces
        return self

    def summary(self) -> dict[str, Any]:
        """The headline figures (JSON values; NaN as None): see :func:`summarize`."""
        return summarize(self)


def score_trace(declared: np.ndarray, trace: SlipTrace) -> EventScore:
    """Score one trace from the decider's output at each of its samples."""
    declared = np.asarray(declared, dtype=bool)
    if declared.shape != (trace.n,):
        raise ValueError(f"declared has shape {declared.shape}, expected ({trace.n},)")
    t = np.asarray(trace.t_s, dtype=float)
    displacement = trace.displacement_m
    early = round(EARLY_S * SAMPLE_RATE_HZ)
    tail = round(TAIL_S * SAMPLE_RATE_HZ)
    score = EventScore(traces=1)
    runs = _merged_runs(trace)  # once: the events and the stable samples both need them
    for event in slip_events(trace, runs):
        lo, hi = max(trace.start, event.onset - early), min(trace.n, event.end + tail)
        hits = np.flatnonzero(declared[lo:hi])
        hit = int(hits[0]) + lo if hits.size else None
        score.events.append(EventRecord(
            domain=trace.domain, trace_id=trace.trace_id, onset_s=float(t[event.onset]),
            duration_s=(event.end - event.onset) / SAMPLE_RATE_HZ, visible=event.visible,
            declared=hit is not None,
            latency_s=float(t[hit] - t[event.onset]) if hit is not None else math.nan,
            distance_m=(abs(float(displacement[hit] - displacement[event.onset]))
                        if hit is not None else math.nan)))
    stable = stable_samples(trace, runs)
    disturbed = disturbed_samples(trace)
    rising = declared & ~np.concatenate(([False], declared[:-1]))
    score.false_quiet = int(np.count_nonzero(rising & stable & ~disturbed))
    score.false_disturbed = int(np.count_nonzero(rising & stable & disturbed))
    score.quiet_s = float(np.count_nonzero(stable & ~disturbed)) / SAMPLE_RATE_HZ
    score.disturbed_s = float(np.count_nonzero(stable & disturbed)) / SAMPLE_RATE_HZ
    return score


def score_traces(make_decider: Callable[[], Any], traces: Iterable[SlipTrace]) -> EventScore:
    """Run a fresh decider (``make_decider()``, reset at every trace) over ``traces``."""
    decider = make_decider()
    total = EventScore()
    for trace in traces:
        total += score_trace(run_decider(decider, trace), trace)
    return total


def poisson_upper_95(count: int) -> float:
    """The 95 % upper confidence bound of a Poisson mean given ``count`` (exact, one-sided)."""
    if count == 0:
        return -math.log(0.05)
    # chi-square quantile via the Wilson-Hilferty approximation (within 1 % for count >= 1)
    k = 2 * (count + 1)
    z = 1.6448536269514722
    return 0.5 * k * (1 - 2 / (9 * k) + z * math.sqrt(2 / (9 * k))) ** 3


def _per_minute(count: int, seconds: float) -> float:
    return count / (seconds / 60.0) if seconds > 0 else math.nan


def _quantile(values: Sequence[float], q: float) -> float:
    return float(np.quantile(values, q)) if len(values) else math.nan


def summarize(score: EventScore) -> dict[str, Any]:
    """The figures the acceptance list asks for, over the *visible* events, and apart for the
    invisible ones: counts, share declared, share within :data:`LATENCY_TARGET_S`, median
    and 90th-percentile latency (s), median slip distance at declaration (mm), false
    declarations per minute on quiet and disturbed stable grasp with their 95 % upper bounds
    (``*_upper95``), and the stable minutes."""
    visible = [e for e in score.events if e.visible]
    invisible = [e for e in score.events if not e.visible]
    hit = [e for e in visible if e.declared]
    latencies = [e.latency_s for e in hit]
    out: dict[str, Any] = {
        "traces": score.traces,
        "events": len(score.events),
        "visible_events": len(visible),
        "declared": len(hit),
        "declared_pct": 100.0 * len(hit) / len(visible) if visible else math.nan,
        "within_0_5s_pct": (100.0 * sum(1 for v in latencies if v <= LATENCY_TARGET_S)
                            / len(visible) if visible else math.nan),
        "median_latency_s": _quantile(latencies, 0.5),
        "p90_latency_s": _quantile(latencies, 0.9),
        "median_distance_mm": 1e3 * _quantile([e.distance_m for e in hit], 0.5),
        "invisible_events": len(invisible),
        "invisible_declared": sum(1 for e in invisible if e.declared),
        "false_quiet": score.false_quiet,
        "false_disturbed": score.false_disturbed,
        "quiet_min": score.quiet_s / 60.0,
        "disturbed_min": score.disturbed_s / 60.0,
        "false_per_min_quiet": _per_minute(score.false_quiet, score.quiet_s),
        "false_per_min_disturbed": _per_minute(score.false_disturbed, score.disturbed_s),
        "false_per_min_quiet_upper95": _per_minute(poisson_upper_95(score.false_quiet),
                                                   score.quiet_s),
        "false_per_min_disturbed_upper95": _per_minute(poisson_upper_95(score.false_disturbed),
                                                       score.disturbed_s),
    }
    return {key: (None if isinstance(value, float) and not math.isfinite(value) else value)
            for key, value in out.items()}
