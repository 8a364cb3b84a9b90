"""The two slip-detector contracts and the one aggregator registry: a streaming-only detector
registers and runs a guard, a half-trainable one is refused, a plugin aggregator serves trees
and the study's ``aggregate`` alike, and the guard's default aggregator comes from the
registry."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

from bt_assembly import hookimpl, load_registry, load_tree_text
from bt_assembly.context import RunContext, SimClock
from bt_assembly.errors import UsageError
from bt_assembly.protocols import (
    FLAG,
    PROBABILITY,
    StreamingSlipDetector,
    TrainableSlipDetector,
    aggregator_input,
    slip_flag,
)
from bt_assembly.runner import Runner
from bt_assembly.slip.aggregators import VoteAggregator, aggregate, make_aggregator
from bt_assembly.slip_study.training import train_detector

from conftest import CellPlugin, Recorder


class StreamingOnly:
    """Flags every sample under 1 N; no fit, save or load: streaming only."""

    def __init__(self, threshold: float = 0.5):
        self.window_size = 1
        self.threshold = threshold

    def reset(self):
        pass

    def update(self, force_n):
        return 1.0 if force_n < 1.0 else 0.0


class HalfTrainable(StreamingOnly):
    def fit(self, windows, labels): ...


class EveryOther:
    """Declares on every second tick it is fed a flag (a plugin aggregator fed flags: it
    declares no INPUT)."""

    PARAMS = ()

    def __init__(self):
        self.flags = 0

    def update(self, flag):
        self.flags += bool(flag)
        return self.flags >= 2

    def reset(self):
        self.flags = 0


def registry_with(**kinds):
    hooks = {}
    for kind, registrations in kinds.items():
        def hook(register, registrations=registrations):
            for name, factory in registrations.items():
                register(name, factory)
        hooks[f"bt_assembly_register_{kind}"] = hookimpl(hook)
    return load_registry("builtin", extra=[("cells", CellPlugin()),
                                           ("extra", types.SimpleNamespace(**hooks))])


def test_streaming_only_detector_registers_and_guards():
    registry = registry_with(slip_detectors={"streaming": StreamingOnly},
                             slip_aggregators={"every_other": EveryOther})
    assert registry.plugins["extra"].status == "ok", registry.plugins["extra"].error
    text = """
version: 1
scene: {name: scripted_cell, params: {readings: [2.0, 2.0, 2.0, 0.5, 0.5, 0.5]}}
plugins:
  slip_detector: streaming
  slip_aggregator: every_other
blackboard: {grasp_settled: true}
root:
  slip_guard: {settle_ticks: 0, stuck_samples: 0, step_fraction: 0.0, lost_fraction: 0.0}
"""
    recorder = Recorder()
    spec = load_tree_text(text, registry, file="streaming.yaml")
    result = Runner(spec, registry, observers=[recorder]).run(20)
    assert result.outcome == "FAILURE"
    events = [e for r in recorder.records if r.get("type") == "tick" for e in r["events"]]
    (slip,) = [e for e in events if e["kind"] == "slip"]
    assert slip["time_s"] == pytest.approx(4 * 0.05)  # the second flagged sample
    with pytest.raises(UsageError, match="streaming-only"):
        train_detector(StreamingOnly, "streaming", data="nowhere", out="nowhere.json")


def test_half_trainable_detector_is_refused():
    registry = registry_with(slip_detectors={"half": HalfTrainable})
    info = registry.plugins["extra"]
    assert info.status == "broken"
    assert "lacks predict_proba, save, load required by the protocol" in info.error


def test_contract_defaults():
    detector = StreamingOnly(threshold=0.7)  # no flag of its own: slip_flag has the rule
    assert slip_flag(detector, 0.7) and not slip_flag(detector, 0.69)
    assert not slip_flag(detector, math.nan)

    class Subclassed(StreamingOnly, StreamingSlipDetector):  # inherits flag
        pass

    subclassed = Subclassed(threshold=0.7)
    assert isinstance(subclassed, StreamingSlipDetector)
    assert not isinstance(subclassed, TrainableSlipDetector)
    assert subclassed.flag(0.7) and not subclassed.flag(math.nan)
    assert aggregator_input(EveryOther()) == FLAG
    assert aggregator_input(make_aggregator("cusum")) == PROBABILITY


def test_plugin_aggregator_in_the_study_and_the_default_from_the_registry():
    registry = registry_with(slip_aggregators={"every_other": EveryOther})
    flags = aggregate("every_other", np.array([0.9, 0.1, 0.8, 0.2]), registry=registry)
    assert flags.tolist() == [False, False, True, True]
    with pytest.raises(ValueError, match="unknown aggregator"):
        aggregate("every_other", np.zeros(3))  # not a built-in
    context = RunContext(clock=SimClock(), registry=registry)
    assert isinstance(context.default_service("slip_aggregator"), VoteAggregator)
    with pytest.raises(LookupError):
        RunContext(clock=SimClock()).default_service("slip_aggregator")
    with pytest.raises(LookupError):
        context.default_service("vision")
