"""Shared fixtures. Tests load only bt-assembly's own plugins, so an installed third-party
plugin cannot change their outcome (tests that want others ask for them explicitly)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import pytest

os.environ["BT_ASSEMBLY_PLUGINS"] = "builtin"

from bt_assembly import hookimpl, load_registry, load_tree_text
from bt_assembly.runner import Runner
from bt_assembly.slip.detector import WindowDetector
from bt_assembly.testing import RecordedLoadCell, Recorder

REPO = Path(__file__).resolve().parents[1]


@contextmanager
def deadline(seconds: int = 10):
    """Fail instead of hanging: a regression that blocks (a FIFO opened for reading blocks until
    a writer comes) raises after ``seconds``, since SIGALRM interrupts the blocking call."""
    def expired(signum, frame):
        raise TimeoutError(f"still blocked after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="session")
def registry():
    return load_registry("builtin")


def run_text(registry, text: str, *, max_ticks: int = 200, observers=(), **options):
    """Load tree text and run it; returns (result, records)."""
    spec = load_tree_text(text, registry, file="test.yaml")
    recorder = Recorder()
    runner = Runner(spec, registry, observers=[recorder, *observers], **options)
    return runner.run(max_ticks), recorder.records


@pytest.fixture
def run_tree(registry):
    """``run_text`` bound to the built-in registry."""

    def run(text: str, **options):
        return run_text(registry, text, **options)

    return run


def cli(*args: str, env: dict | None = None, cwd: Path | None = None, input: str | None = None):
    """Run ``python -m bt_assembly ARGS`` in a subprocess; returns the CompletedProcess."""
    import subprocess

    environment = {**os.environ, "BT_ASSEMBLY_PLUGINS": "builtin", **(env or {})}
    return subprocess.run([sys.executable, "-m", "bt_assembly", *args], capture_output=True,
                          text=True, env=environment, cwd=cwd or REPO, input=input, timeout=120)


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


class ClockedCell(RecordedLoadCell):
    """:class:`bt_assembly.testing.RecordedLoadCell` that can fail: ``fail_at_s`` makes its
    step raise, and it remembers being closed."""

    def __init__(self, readings=(), fail_at_s=None, noise_n=0.005, **_):
        super().__init__(readings, noise_n)
        self.fail_at_s = fail_at_s
        self.closed = False

    def step(self, period_s):
        if self.fail_at_s is not None and self.time_s >= self.fail_at_s:
            raise RuntimeError("physics diverged")
        super().step(period_s)

    def close(self):
        self.closed = True


class CellPlugin:
    """The scripted scenes (``scripted_cell``, ``clocked_cell``) and the ``below`` detector."""

    @hookimpl
    def bt_assembly_register_scenes(self, register):
        register("scripted_cell", ScriptedCell)
        register("clocked_cell", ClockedCell)

    @hookimpl
    def bt_assembly_register_slip_detectors(self, register):
        register("below", BelowDetector)


@pytest.fixture(scope="session")
def cell_registry():
    """The built-in plugins and :class:`CellPlugin`."""
    return load_registry("builtin", extra=[("cells", CellPlugin())])


def run_plugin_tests(folder: Path, test_file: str) -> subprocess.CompletedProcess:
    """An example plugin's own tests, run as its author would (``pytest`` in its folder, the
    plugin importable from there, only the built-in plugins installed beside it)."""
    environment = {**os.environ, "PYTHONPATH": str(folder), "BT_ASSEMBLY_PLUGINS": "builtin"}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           test_file], cwd=folder, capture_output=True, text=True, timeout=300,
                          env=environment)
