"""The out-of-tree slip detector of the README ("Writing a plugin"), as a user would write it:
``examples/bt-assembly-slip-detector-plugin``, one module and its ``pyproject.toml``."""

from __future__ import annotations

import ast
import importlib.util
import math
import re
import tomllib

import pytest

from bt_assembly import load_registry, load_tree, load_tree_text
from bt_assembly.protocols import StreamingSlipDetector
from bt_assembly.runner import Runner

from conftest import REPO, CellPlugin, Recorder, run_plugin_tests

EXAMPLE = REPO / "examples" / "bt-assembly-slip-detector-plugin"


@pytest.fixture(scope="module")
def plugin():
    """The example's module, loaded from its file as its entry point would load it."""
    spec = importlib.util.spec_from_file_location("bt_assembly_force_drop",
                                                  EXAMPLE / "bt_assembly_force_drop.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def registry(plugin):
    return load_registry("builtin", extra=[("force_drop", plugin), ("cells", CellPlugin())])


def test_the_entry_point_names_the_one_module():
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text(encoding="utf-8"))
    assert project["project"]["entry-points"]["bt_assembly.plugins"] == {
        "force_drop": "bt_assembly_force_drop"}
    assert project["tool"]["setuptools"]["py-modules"] == ["bt_assembly_force_drop"]


def test_it_registers_as_a_streaming_detector(registry, plugin):
    registration = registry.get("slip_detectors", "force_drop")
    assert registration.factory is plugin.ForceDropDetector
    detector = plugin.ForceDropDetector(drop=0.2, window_size=4)
    assert isinstance(detector, StreamingSlipDetector)
    outputs = [detector.update(f) for f in (5.0, 5.0, 5.0, 5.0, 3.0, 3.0, 3.0)]
    assert all(math.isnan(p) for p in outputs[:3])
    assert outputs[3:] == [0.0, 0.25, 0.5, 0.75]
    assert not detector.flag(0.25) and detector.flag(0.5) and not detector.flag(math.nan)
    detector.reset()
    assert math.isnan(detector.update(3.0))


def test_a_guard_declares_slip_with_it(registry):
    text = """
version: 1
scene: {name: scripted_cell, params: {readings: [5.0, 5.1, 4.9, 5.0, 5.1, 4.9, 4.6, 4.3, 4.0,
                                                 3.8, 3.9, 3.8, 3.9]}}
plugins:
  slip_detector: {name: force_drop, params: {drop: 0.2, window_size: 5}}
  slip_aggregator: {name: vote, params: {window: 3, threshold: 2}}
blackboard: {grasp_settled: true}
root:
  parallel:
    policy: success_on_one
    children:
      - scripted: {script: "running*40,success"}
      - slip_guard: {settle_ticks: 0, stuck_samples: 0}
"""
    spec = load_tree_text(text, registry, file="guarded.yaml")
    recorder = Recorder()
    result = Runner(spec, registry, observers=[recorder]).run(100)
    events = [e for r in recorder.records if r.get("type") == "tick" for e in r["events"]]
    assert result.outcome == "FAILURE"
    (slip,) = events
    assert slip["kind"] == "slip" and slip["message"].startswith("slip declared at p = ")
    assert slip["data"].get("cause") != "force_step"  # the detector's vote, not the step check


def test_its_tree_runs_the_builtin_task_with_it(registry):
    spec = load_tree(EXAMPLE / "trees" / "assembly_force_drop.yaml", registry)
    assert spec.plugins["slip_detector"][0].name == "force_drop"
    assert any(f.endswith("assembly.yaml") for f in spec.files[1:])


def _without_docstrings(source: str) -> str:
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) and \
                isinstance(getattr(body[0], "value", None), ast.Constant) and \
                isinstance(body[0].value.value, str):
            node.body = body[1:] or [ast.Pass()]
    tree.body = [n for n in tree.body if not (isinstance(n, ast.ImportFrom)
                                              and n.module == "__future__")]
    return ast.dump(tree)


def test_the_readme_shows_the_module_in_full():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    section = readme.split("### A slip detector in one file", 1)[1]
    shown = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    module = (EXAMPLE / "bt_assembly_force_drop.py").read_text(encoding="utf-8")
    assert _without_docstrings(shown) == _without_docstrings(module)


def test_the_plugins_own_tests_pass_with_bt_assembly_testing():
    result = run_plugin_tests(EXAMPLE, "test_force_drop.py")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "2 passed" in result.stdout
