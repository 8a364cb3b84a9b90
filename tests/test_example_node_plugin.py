"""The out-of-tree node-type plugin, ``examples/bt-assembly-example-plugin``: its own tests,
written with bt_assembly.testing, pass as its author would run them."""

from __future__ import annotations

import os
import subprocess
import sys

from conftest import REPO

EXAMPLE = REPO / "examples" / "bt-assembly-example-plugin"


def test_the_plugins_own_tests_pass_with_bt_assembly_testing():
    environment = {**os.environ, "PYTHONPATH": str(EXAMPLE), "BT_ASSEMBLY_PLUGINS": "builtin"}
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                             "test_count_up.py"], cwd=EXAMPLE, capture_output=True, text=True,
                            timeout=300, env=environment)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "3 passed" in result.stdout
