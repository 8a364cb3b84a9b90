"""Leave-one-domain-out: train a guard configuration on every slip domain but one, score it,
event level, on the one held out.

A :class:`GuardConfig` is everything a tree chooses for its guard: the detector family (or the
members of an ensemble), its input feature, the tags it is trained with, whether its input is
normalized per grasp (:mod:`bt_assembly.slip.grasp_normalized`), the aggregator and the guard's
direct checks. :func:`train_guard` trains it on a set of traces (the same number of windows from
every domain, so a big domain does not drown a small one); :func:`score_guard` runs the trained
guard over traces exactly as the tree's ``slip_guard`` decides
(:class:`~bt_assembly.slip.decision.GuardDecision`), with the window probabilities computed in
batch for speed (a window detector's streaming output equals its batch output on the same
window: the detectors' tests check it). :func:`leave_one_domain_out` makes the headline table,
and beside it the in-domain figures: trained on 70 % of every domain's traces, scored on the
other 30 %.

Training tags
    ``"now"`` (the default for the transfer configurations): a window is slip when its last
    sample is slip and at least 2 of its samples are, no slip when none of its samples is, and
    left out of training otherwise (a window whose slip has ended: any answer is harmless
    there, its declaration counts for the slip). This asks the detector what a guard needs,
    "is it slipping now?", and never punishes it for declaring early. The paper's tags
    (``rel_motion_10``, ``rel_motion_5``) are available for its configuration.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..slip.aggregators import make_aggregator
from ..slip.decision import GuardDecision
from ..slip.grasp_normalized import GraspNormalizer
from ..slip.windows import WINDOW, sliding_windows
from .events import EventScore, disturbed_samples, run_decider, score_trace, stable_samples
from .traces import SlipTrace

#: Tag kinds for training (see the module docstring).
TRAINING_TAGS = ("now", "rel_motion_10", "rel_motion_5")
#: Share of each domain's traces trained on for the in-domain figures.
IN_DOMAIN_TRAIN_FRACTION = 0.7


@dataclass(frozen=True)
class GuardConfig:
    """One guard configuration.

    Attributes:
        name: the table's name for it.
        members: ``(family, feature)`` per detector; the guard averages their probabilities
            (one member: that detector). Families: ``heuristic``, ``svm``, ``random_forest``,
            ``rnn``, ``cnn``, ``lstm``.
        tagging: training tags (:data:`TRAINING_TAGS`).
        normalize: None, or the :class:`~bt_assembly.slip.grasp_normalized.GraspNormalizer`
            scale (``"noise"``, ``"level"``) the members are trained and run on.
        aggregator: ``(kind, params)`` of the aggregator.
        threshold: the flag threshold on the (mean) probability.
        lost_fraction, step_fraction: the guard's direct checks (0: off).
        epochs: training epochs of the neural members.
        window: samples per window (the paper's 20; longer context lets a detector see a
            disturbance's transient end, at no cost in latency: the window still ends at the
            latest sample).
        disturbed_share: when set, the share of the training negatives drawn from windows a
            non-slip disturbance acts in (:func:`~bt_assembly.slip_study.events.
            disturbed_samples`), as far as there are such windows: hard negatives for a
            detector that calls taps and nudges slip (None: drawn as they come).
        stable_quantile: when set, the flag threshold is raised (never lowered) to this
            quantile of the trained guard's probabilities on the training traces' quiet stable
            samples (:func:`~bt_assembly.slip_study.events.stable_samples`, no disturbance in
            the window): a threshold calibrated on stable stretches, so that about
            ``1 - stable_quantile`` of a quiet grasp's windows are flagged on the domains it
            knows (the median over the domains).
    """

    name: str
    members: tuple[tuple[str, str], ...]
    tagging: str = "now"
    normalize: str | None = None
    aggregator: tuple[str, Mapping[str, Any]] = ("vote", {"window": 10, "threshold": 7})
    threshold: float = 0.5
    lost_fraction: float = 0.0
    step_fraction: float = 0.0
    epochs: int = 4
    stable_quantile: float | None = None
    window: int = WINDOW
    disturbed_share: float | None = None

    def __post_init__(self) -> None:
        if self.tagging not in TRAINING_TAGS:
            raise ValueError(f"unknown tagging {self.tagging!r}; known: "
                             f"{', '.join(TRAINING_TAGS)}")

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "members": [list(m) for m in self.members],
                "tagging": self.tagging, "normalize": self.normalize,
                "aggregator": [self.aggregator[0], dict(self.aggregator[1])],
                "threshold": self.threshold, "lost_fraction": self.lost_fraction,
                "step_fraction": self.step_fraction, "epochs": self.epochs,
                "stable_quantile": self.stable_quantile, "window": self.window,
                **({"disturbed_share": self.disturbed_share}
                   if self.disturbed_share is not None else {})}


def make_detector(family: str, feature: str, epochs: int, seed: int,
                  window_size: int = WINDOW) -> Any:
    """A new, untrained detector of ``family`` (``heuristic``, ``svm``, ``random_forest``,
    ``rnn``, ``cnn``, ``lstm``) on ``feature``, trained with ``epochs`` and ``seed`` where
    those apply; the classes are imported on first use (torch only for the networks).

    Raises:
        ValueError: an unknown family.
    """
    if family in ("lstm", "rnn", "cnn"):
        from ..slip.neural import NeuralDetector
        return NeuralDetector(family, feature=feature, epochs=epochs, seed=seed,
                              window_size=window_size)
    if family == "svm":
        from ..slip.classical import SvmDetector
        return SvmDetector(feature=feature, seed=seed, window_size=window_size)
    if family == "random_forest":
        from ..slip.classical import RandomForestDetector
        return RandomForestDetector(feature=feature, seed=seed, window_size=window_size)
    if family == "heuristic":
        from ..slip.heuristic import GradientHeuristic
        return GradientHeuristic(window_size=window_size)
    raise ValueError(f"unknown detector family {family!r}")


def _stream(config: GuardConfig, trace: SlipTrace) -> np.ndarray:
    """The stream a member is fed: from the trace's start, normalized when configured."""
    force = np.asarray(trace.force_n, dtype=float)[trace.start:]
    if config.normalize is None:
        return force
    return GraspNormalizer(scale=config.normalize).normalize(force)


def window_tags(slip: np.ndarray, tagging: str, window: int = WINDOW) -> np.ndarray:
    """Per window of ``slip`` (per-sample labels): 1 slip, 0 no slip, -1 left out.

    ``"near_slip"`` (what the heuristic calibrates on, :attr:`~bt_assembly.slip.heuristic.
    GradientHeuristic.FIT_LABELS`): 1 when a slip sample lies in the window or within one
    window before or after it, else 0 (a clean no-slip stretch).
    """
    counts = np.convolve(slip.astype(np.int64), np.ones(window, dtype=np.int64), "valid")
    if tagging == "near_slip":
        padded = np.concatenate((np.zeros(window, dtype=np.int64), counts,
                                 np.zeros(window, dtype=np.int64)))
        near = np.convolve(padded, np.ones(2 * window + 1, dtype=np.int64), "valid")
        return (near > 0).astype(np.int64)
    if tagging == "now":
        last = slip[window - 1:]
        return np.where(counts == 0, 0, np.where(last & (counts >= 2), 1, -1))
    needed = {"rel_motion_10": 10, "rel_motion_5": 5}[tagging]
    return (counts >= needed).astype(np.int64)


def training_windows(config: GuardConfig, traces: Sequence[SlipTrace], limit: int,
                     rng: np.random.Generator, tagging: str | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """At most ``limit`` tagged windows of ``traces`` (drawn at random when there are more),
    tagged by ``tagging`` (default: the configuration's)."""
    windows, tags, disturbed = [], [], []
    for trace in traces:
        stream = _stream(config, trace)
        if stream.shape[0] < config.window:
            continue
        tag = window_tags(trace.slip[trace.start:], tagging or config.tagging, config.window)
        keep = tag >= 0
        windows.append(sliding_windows(stream, config.window, copy=True)[keep])
        tags.append(tag[keep])
        if config.disturbed_share is not None:
            disturbed.append(disturbed_samples(trace)[trace.start:][config.window - 1:][keep])
    if not windows:
        return np.zeros((0, config.window)), np.zeros(0, dtype=np.int64)
    x, y = np.concatenate(windows), np.concatenate(tags)
    if len(y) <= limit:
        return x, y
    share = config.disturbed_share
    if share is None or tagging == "near_slip":
        pick = np.sort(rng.choice(len(y), size=limit, replace=False))
        return x[pick], y[pick]
    hard = np.concatenate(disturbed)
    slip, quiet = np.flatnonzero(y == 1), np.flatnonzero((y == 0) & ~hard)
    shaken = np.flatnonzero((y == 0) & hard)
    n_slip = min(len(slip), round(limit * len(slip) / len(y)))
    n_shaken = min(len(shaken), round(share * (limit - n_slip)))
    n_quiet = min(len(quiet), limit - n_slip - n_shaken)
    pick = np.sort(np.concatenate([rng.choice(part, n, replace=False) for part, n in (
        (slip, n_slip), (quiet, n_quiet), (shaken, n_shaken))]).astype(np.int64))
    return x[pick], y[pick]


@dataclass
class TrainedGuard:
    """A trained configuration: its members, ready to score."""

    config: GuardConfig
    members: list[Any] = field(default_factory=list)
    threshold: float = math.nan

    def __post_init__(self) -> None:
        if not math.isfinite(self.threshold):
            self.threshold = self.config.threshold

    def probabilities(self, trace: SlipTrace) -> np.ndarray:
        """The mean member probability at every fed sample (NaN while the window fills)."""
        stream = _stream(self.config, trace)
        out = np.full(stream.shape[0], math.nan)
        window = self.config.window
        if stream.shape[0] >= window:
            windows = sliding_windows(stream, window, copy=True)
            out[window - 1:] = np.mean([m.predict_proba(windows) for m in self.members], axis=0)
        return out

    def streaming(self) -> Any:
        """A streaming detector of this configuration (what a tree would run): the members
        normalize their own stream per grasp when the configuration does."""
        for member in self.members:
            member.threshold = self.threshold
            if self.config.normalize is not None:
                member.grasp_normalizer = GraspNormalizer(scale=self.config.normalize)
        if len(self.members) == 1:
            return self.members[0]
        from ..slip.ensemble import EnsembleDetector
        return EnsembleDetector(members=self.members, combine="mean",
                                threshold=self.threshold)


def train_guard(config: GuardConfig, domains: Mapping[str, Sequence[SlipTrace]], *,
                seed: int = 0, windows_per_domain: int = 30_000) -> TrainedGuard:
    """Train every member of ``config`` on the same number of windows from each domain."""
    data: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def tagged(tagging: str) -> tuple[np.ndarray, np.ndarray]:
        if tagging not in data:
            rng = np.random.default_rng(seed)
            parts = [training_windows(config, traces, windows_per_domain, rng, tagging)
                     for _, traces in sorted(domains.items())]
            data[tagging] = (np.concatenate([p[0] for p in parts]),
                             np.concatenate([p[1] for p in parts]))
        return data[tagging]

    members = []
    for family, feature in config.members:
        detector = make_detector(family, feature, config.epochs, seed, config.window)
        near = getattr(detector, "FIT_LABELS", "tags") == "near_slip"
        detector.fit(*tagged("near_slip" if near else config.tagging))
        detector.threshold = config.threshold
        members.append(detector)
    guard = TrainedGuard(config, members)
    if config.stable_quantile is not None:
        guard.threshold = max(config.threshold, _stable_quantile(guard, domains,
                                                                 config.stable_quantile))
    return guard


def _stable_quantile(guard: TrainedGuard, domains: Mapping[str, Sequence[SlipTrace]],
                     quantile: float) -> float:
    """The median over ``domains`` of the ``quantile`` of the guard's probabilities at each
    domain's quiet stable samples."""
    per_domain = []
    for _, traces in sorted(domains.items()):
        values = []
        for trace in traces:
            p = guard.probabilities(trace)
            quiet = (stable_samples(trace) & ~disturbed_samples(trace))[trace.start:]
            values.append(p[quiet & np.isfinite(p)])
        joined = np.concatenate(values) if values else np.zeros(0)
        if joined.size:
            per_domain.append(float(np.quantile(joined, quantile)))
    return float(np.median(per_domain)) if per_domain else guard.threshold


class _Replay:
    """A "detector" that returns precomputed probabilities, one per update (for batch
    scoring through the guard's own decision)."""

    def __init__(self, threshold: float):
        self.threshold = threshold
        self.values: np.ndarray = np.zeros(0)
        self.k = 0

    def load(self, values: np.ndarray) -> None:
        self.values, self.k = values, 0

    def reset(self) -> None:
        self.k = 0

    def update(self, force_n: float) -> float:
        value = float(self.values[self.k])
        self.k += 1
        return value


def score_guard(guard: TrainedGuard, traces: Sequence[SlipTrace]) -> EventScore:
    """Event-level scores of the trained guard on ``traces`` (its decision as the tree's)."""
    config = guard.config
    replay = _Replay(guard.threshold)
    kind, params = config.aggregator
    decision = GuardDecision(replay, make_aggregator(kind, **dict(params)),
                             lost_fraction=config.lost_fraction,
                             step_fraction=config.step_fraction)
    total = EventScore()
    for trace in traces:
        replay.load(guard.probabilities(trace))
        total += score_trace(run_decider(decision, trace), trace)
    return total


def split_traces(traces: Sequence[SlipTrace], seed: int,
                 fraction: float = IN_DOMAIN_TRAIN_FRACTION
                 ) -> tuple[list[SlipTrace], list[SlipTrace]]:
    """A seeded split of one domain's traces: ``fraction`` for training, the rest held out."""
    order = np.random.default_rng(seed).permutation(len(traces))
    cut = round(fraction * len(traces))
    return [traces[i] for i in np.sort(order[:cut])], [traces[i] for i in np.sort(order[cut:])]


def leave_one_domain_out(config: GuardConfig, domains: Mapping[str, Sequence[SlipTrace]], *,
                         seed: int = 0, windows_per_domain: int = 30_000,
                         progress: Callable[[str], None] | None = None
                         ) -> dict[str, dict[str, Any]]:
    """For each domain: the scores of ``config`` trained on all the others (``held_out``) and
    trained on 70 % of every domain including it (``in_domain``, scored on its other 30 %).

    Returns:
        ``{domain: {"held_out": summary, "in_domain": summary}}`` (:func:`events.summarize`).
    """
    names = sorted(domains)
    results: dict[str, dict[str, Any]] = {name: {} for name in names}
    splits = {name: split_traces(domains[name], seed) for name in names}
    pooled = train_guard(config, {n: splits[n][0] for n in names}, seed=seed,
                         windows_per_domain=windows_per_domain)
    for name in names:
        results[name]["in_domain"] = score_guard(pooled, splits[name][1]).summary()
    for name in names:
        if progress is not None:
            progress(f"{config.name}: holding out {name}")
        others = {n: domains[n] for n in names if n != name}
        guard = train_guard(config, others, seed=seed, windows_per_domain=windows_per_domain)
        results[name]["held_out"] = score_guard(guard, domains[name]).summary()
    return results
