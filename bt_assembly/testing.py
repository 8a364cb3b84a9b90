"""Helpers for a plugin's own tests: run a tree against a recorded load cell, keep what it did.

A plugin author tests a node type or a slip detector the way the project tests its own::

    from bt_assembly.testing import recorded_cell_registry, run_tree, slip_events

    registry = recorded_cell_registry(("force_drop", my_plugin_module))
    result, records = run_tree('''
        version: 1
        scene: {name: recorded_cell, params: {readings: [3.0, 3.0, 3.0, 0.9, 0.9]}}
        plugins: {slip_detector: force_drop}
        blackboard: {grasp_settled: true}
        root: {slip_guard: {settle_ticks: 0}}
        ''', registry)
    assert result.outcome == "FAILURE" and slip_events(records)

- :class:`RecordedLoadCell` is a scene (``recorded_cell``) whose 20 Hz load cell plays a list of
  readings, time-stamped, with a little alternating noise as a live cell has, and the sample
  buffer the assembly world keeps (what ``slip_guard`` and its ``history_s`` read). It does
  nothing else: no arm, no camera.
- :func:`run_tree` loads tree text (or a file) and runs it tick by tick, returning the
  :class:`~bt_assembly.runner.RunResult` and every run-log record (header, ticks, end).
- :func:`stream` feeds a slip detector a list of readings through ``update`` (what the guard
  calls every tick) and returns its outputs.
"""

from __future__ import annotations

import textwrap
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from . import hookimpl
from .plugins import Registry, load_registry
from .runner import Runner, RunResult
from .tree.loader import load_tree, load_tree_text


class Recorder:
    """A tick observer that keeps every record (header, ticks, end) in :attr:`records`."""

    def __init__(self) -> None:
        self.records: list[dict[str, Any]] = []

    def on_start(self, header: dict[str, Any]) -> None:
        self.records.append(header)

    def on_tick(self, record: dict[str, Any]) -> None:
        self.records.append(record)

    def on_end(self, summary: dict[str, Any]) -> None:
        self.records.append(summary)


class RecordedLoadCell:
    """A scene whose time-stamped 20 Hz load cell plays ``readings`` (N), one per control
    period, the last one held; odd samples get ``noise_n`` added (a live cell is never two
    readings alike, and the guard calls ``stuck_samples`` identical ones a stuck sensor)."""

    PARAMS = None
    PERIOD_S = 0.05

    def __init__(self, readings: Sequence[float] = (), noise_n: float = 0.005, **_: Any):
        self.readings = [float(r) for r in readings] or [0.0]
        self.noise_n = float(noise_n)
        self.ticks = 0

    def reset(self, seed: int) -> None:
        self.ticks = 0

    @property
    def time_s(self) -> float:
        return self.ticks * self.PERIOD_S

    def step(self, period_s: float) -> None:
        self.ticks += 1

    def close(self) -> None:
        pass

    def _sample(self, k: int) -> tuple[float, float]:
        value = self.readings[min(k, len(self.readings) - 1)]
        return k * self.PERIOD_S, value + (self.noise_n if k % 2 else 0.0)

    def load_cell_sample(self) -> tuple[float, float]:
        return self._sample(self.ticks)

    def load_cell_n(self) -> float:
        return self.load_cell_sample()[1]

    def load_cell_history(self, since_s: float) -> list[tuple[float, float]]:
        return [s for s in map(self._sample, range(self.ticks + 1)) if s[0] > since_s]

    def telemetry(self) -> dict[str, Any]:
        """The run log's ``world`` entry: the time and the load cell's reading."""
        return {"time_s": round(self.time_s, 6), "load_cell_n": self.load_cell_n()}


class _RecordedCellPlugin:
    @hookimpl
    def bt_assembly_register_scenes(self, register: Any) -> None:
        register("recorded_cell", RecordedLoadCell)


def recorded_cell_registry(*plugins: tuple[str, object], selection: str = "builtin"
                           ) -> Registry:
    """The registry of the ``selection`` of installed plugins, the ``recorded_cell`` scene,
    and ``plugins`` (``(name, module or object with hook implementations)`` pairs: the plugin
    under test, registered in process as its entry point would)."""
    return load_registry(selection, extra=[("testing", _RecordedCellPlugin()), *plugins])


def run_tree(tree: str | Path, registry: Registry, *, max_ticks: int = 200, seed: int = 0,
             observers: Iterable[Any] = (), **options: Any
             ) -> tuple[RunResult, list[dict[str, Any]]]:
    """Load ``tree`` (tree text, or a :class:`~pathlib.Path` to a tree file) and run it for at
    most ``max_ticks``; ``options`` go to :class:`~bt_assembly.runner.Runner`
    (``substitutions``). Returns the result and every run-log record."""
    spec = load_tree(tree, registry) if isinstance(tree, Path) else load_tree_text(
        textwrap.dedent(tree), registry, file="test.yaml")
    recorder = Recorder()
    runner = Runner(spec, registry, seed=seed, observers=[recorder, *observers], **options)
    return runner.run(max_ticks), recorder.records


def events(records: Iterable[dict[str, Any]], kind: str | None = None) -> list[dict[str, Any]]:
    """The events of the tick records (``kind``: only those, e.g. ``slip``, ``log``)."""
    return [e for r in records if r.get("type") == "tick" for e in r.get("events", [])
            if kind is None or e.get("kind") == kind]


def slip_events(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The guard's slip declarations of a run (``events(records, "slip")``)."""
    return events(records, "slip")


def stream(detector: Any, readings: Iterable[float]) -> list[float]:
    """Reset ``detector`` and feed it ``readings`` one ``update`` at a time, as the slip guard
    does at 20 Hz; its outputs (NaN while its window fills)."""
    detector.reset()
    return [float(detector.update(float(r))) for r in readings]
