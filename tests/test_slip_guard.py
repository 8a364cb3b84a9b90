"""The slip_guard node against a scripted load cell: inactive without a settled grasp, resets
on every new grasp, declares slip through the tree's aggregator, and fails safe on a broken
sensor."""

from __future__ import annotations

import math

import pytest

from bt_assembly import hookimpl, load_registry, load_tree_text
from bt_assembly.runner import Runner
from bt_assembly.slip.detector import WindowDetector

from conftest import Recorder


class ScriptedCell:
    """A scene whose load cell plays a list of readings, one per control period."""

    PARAMS = None

    def __init__(self, readings=(), **_):
        self.readings = list(readings)
        self.ticks = 0

    def reset(self, seed):
        self.ticks = 0

    def step(self, period_s):
        self.ticks += 1

    def close(self):
        pass

    def load_cell_n(self):
        return self.readings[min(self.ticks, len(self.readings) - 1)]


class BelowDetector(WindowDetector):
    """Probability 1 when the newest sample of a window is below ``limit`` N, else 0."""

    PARAMS = None

    def __init__(self, window_size=3, threshold=0.5, limit=1.0, **_):
        super().__init__(window_size, threshold)
        self.limit = limit

    def fit(self, windows, labels):
        pass

    def predict_proba(self, windows):
        return (windows[:, -1] < self.limit).astype(float)

    def save(self, path):
        pass

    @classmethod
    def load(cls, path):
        return cls()


class Plugin:
    @hookimpl
    def bt_assembly_register_scenes(self, register):
        register("scripted_cell", ScriptedCell)

    @hookimpl
    def bt_assembly_register_slip_detectors(self, register):
        register("below", BelowDetector)


@pytest.fixture(scope="module")
def guard_registry():
    return load_registry("builtin", extra=[("guard_test", Plugin())])


def run_guard(registry, readings, *, settled=True, aggregator="", max_ticks=60):
    text = f"""
version: 1
scene: {{name: scripted_cell, params: {{readings: {list(readings)}}}}}
plugins:
  slip_detector: below
{aggregator}
blackboard: {{grasp_settled: {str(settled).lower()}}}
root:
  slip_guard: {{settle_ticks: 0}}
"""
    spec = load_tree_text(text, registry, file="guard.yaml")
    recorder = Recorder()
    result = Runner(spec, registry, observers=[recorder]).run(max_ticks)
    events = [e for r in recorder.records if r.get("type") == "tick" for e in r["events"]]
    return result, events


def test_steady_force_never_declares_slip(guard_registry):
    result, events = run_guard(guard_registry, [2.0] * 80)
    assert result.outcome == "TICK_LIMIT"
    assert events == []


def test_vote_declares_on_the_seventh_flag(guard_registry):
    readings = [2.0] * 10 + [0.5] * 30
    result, events = run_guard(guard_registry, readings)
    assert result.outcome == "FAILURE"
    (slip,) = [e for e in events if e["kind"] == "slip"]
    # the detector flags from the first low sample (tick 10); the vote needs 7 flags
    assert slip["time_s"] == pytest.approx((10 + 6) * 0.05)


def test_cusum_from_the_tree_file_declares_sooner(guard_registry):
    readings = [2.0] * 10 + [0.5] * 30
    _, events = run_guard(guard_registry, readings, aggregator=(
        "  slip_aggregator: {name: cusum, params: {drift: 0.5, threshold: 2.0}}"))
    (slip,) = [e for e in events if e["kind"] == "slip"]
    assert slip["time_s"] == pytest.approx((10 + 3) * 0.05)


def test_inactive_without_a_settled_grasp(guard_registry):
    result, events = run_guard(guard_registry, [0.1] * 80, settled=False)
    assert result.outcome == "TICK_LIMIT"
    assert events == []


@pytest.mark.parametrize("bad", [math.nan, math.inf, 1e6])
def test_invalid_reading_is_a_sensor_fault_not_no_slip(guard_registry, bad):
    result, events = run_guard(guard_registry, [2.0] * 5 + [bad] * 10)
    assert result.outcome == "FAILURE"
    assert [e["kind"] for e in events] == ["sensor_fault"]
    assert "sensor fault" in events[0]["message"]


def test_unknown_aggregator_is_a_load_error(guard_registry):
    from bt_assembly.errors import TreeError

    with pytest.raises(TreeError, match=r"slip_aggregator: unknown .*'votes'.*did you mean"):
        load_tree_text("version: 1\nplugins:\n  slip_aggregator: votes\nroot: success\n",
                       guard_registry, file="t.yaml")
