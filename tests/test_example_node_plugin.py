"""The out-of-tree node-type plugin, ``examples/bt-assembly-example-plugin``: its own tests,
written with bt_assembly.testing, pass as its author would run them."""

from __future__ import annotations

from conftest import REPO, run_plugin_tests

EXAMPLE = REPO / "examples" / "bt-assembly-example-plugin"


def test_the_plugins_own_tests_pass_with_bt_assembly_testing():
    result = run_plugin_tests(EXAMPLE, "test_count_up.py")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "3 passed" in result.stdout
