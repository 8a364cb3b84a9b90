"""Benchmarks of the framework core (run with `make bench`).

- tick overhead of a 50-node tree in which every node is ticked on every tick, measured two
  ways: py_trees alone (``root.tick_once()``) and a full runner tick (exception guards, status
  and feedback diff, blackboard diff, record, observers);
- load + validate time of a 200-node tree file.

Prints a table and writes ``bench/results/core.json``. Timings are medians over repeats.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("BT_ASSEMBLY_PLUGINS", "builtin")

from bt_assembly import load_registry, load_tree_text
from bt_assembly.runner import Runner


def tree_text(groups: int, leaves: int, *, extra: int = 0, tail: str = "running") -> str:
    """A sequence without memory over ``groups`` sequences of ``leaves`` leaves (successes,
    checks, logs), ``extra`` more successes, then ``tail``: every node is ticked on every tick
    and the tree never finishes."""
    lines = ["version: 1", "blackboard: {count: 0}", "root:", "  sequence:",
             "    memory: false", "    children:"]
    for g in range(groups):
        lines += ["      - sequence:", f"          name: group_{g}", "          memory: false",
                  "          children:"]
        for i in range(leaves):
            kind = ("success", "check_blackboard: {key: count, op: '>=', value: 0}",
                    "log: {message: 'count {count}'}")[i % 3] if g % 4 == 0 else "success"
            item = kind if ":" not in kind else "{" + kind + "}"
            lines.append(f"            - {item}")
    lines += ["      - success"] * extra
    lines.append(f"      - {tail}")
    return "\n".join(lines) + "\n"


def count_nodes(spec) -> int:
    return sum(1 for _ in spec.nodes())


def median_time(function, repeats: int, inner: int) -> float:
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(inner):
            function()
        samples.append((time.perf_counter() - start) / inner)
    return statistics.median(samples)


def main() -> int:
    registry = load_registry("builtin")
    results: dict[str, object] = {
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }

    spec = load_tree_text(tree_text(12, 3), registry, file="bench50.yaml")
    nodes = count_nodes(spec)
    runner = Runner(spec, registry)
    runner.start()
    root = runner.tree.root
    results["tick_tree_nodes"] = nodes
    results["tick_py_trees_us"] = median_time(root.tick_once, 7, 2000) * 1e6
    results["tick_runner_us"] = median_time(runner.tick, 7, 1000) * 1e6
    quiet = Runner(spec, registry, record_blackboard=False)
    quiet.start()
    results["tick_runner_no_blackboard_us"] = median_time(quiet.tick, 7, 1000) * 1e6

    text = tree_text(49, 3, extra=2)
    spec200 = load_tree_text(text, registry, file="bench200.yaml")
    results["load_tree_nodes"] = count_nodes(spec200)
    results["load_validate_ms"] = median_time(
        lambda: load_tree_text(text, registry, file="bench200.yaml"), 7, 10) * 1e3

    print(f"{'benchmark':48} {'value':>10}")
    print(f"{'tick, py_trees only (' + str(nodes) + ' nodes)':48} "
          f"{results['tick_py_trees_us']:>8.1f} us")
    print(f"{'tick, full runner (' + str(nodes) + ' nodes)':48} "
          f"{results['tick_runner_us']:>8.1f} us")
    print(f"{'tick, runner without blackboard diff':48} "
          f"{results['tick_runner_no_blackboard_us']:>8.1f} us")
    print(f"{'load + validate (' + str(results['load_tree_nodes']) + ' nodes)':48} "
          f"{results['load_validate_ms']:>8.2f} ms")
    out = Path(__file__).parent / "results" / "core.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
