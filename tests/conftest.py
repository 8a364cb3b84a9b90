"""Shared fixtures. Tests load only bt-assembly's own plugins, so an installed third-party
plugin cannot change their outcome (tests that want others ask for them explicitly)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

os.environ["BT_ASSEMBLY_PLUGINS"] = "builtin"

from bt_assembly import load_registry, load_tree_text
from bt_assembly.runner import Runner

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def registry():
    return load_registry("builtin")


@pytest.fixture
def run_tree(registry):
    """Load tree text and run it; returns (result, records)."""

    def run(text: str, *, max_ticks: int = 200, seed: int = 0, substitutions=()):
        spec = load_tree_text(text, registry, file="test.yaml")
        records: list[dict] = []

        class Collect:
            def on_start(self, header):
                records.append(header)

            def on_tick(self, record):
                records.append(record)

            def on_end(self, summary):
                records.append(summary)

        runner = Runner(spec, registry, seed=seed, substitutions=substitutions,
                        observers=[Collect()])
        return runner.run(max_ticks), records

    return run


def cli(*args: str, env: dict | None = None, cwd: Path | None = None, input: str | None = None):
    """Run ``python -m bt_assembly ARGS`` in a subprocess; returns the CompletedProcess."""
    import subprocess

    environment = {**os.environ, "BT_ASSEMBLY_PLUGINS": "builtin", **(env or {})}
    return subprocess.run([sys.executable, "-m", "bt_assembly", *args], capture_output=True,
                          text=True, env=environment, cwd=cwd or REPO, input=input, timeout=120)
