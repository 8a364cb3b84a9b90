"""Where a campaign's second worker loses time: one episode alone versus two at once.

Campaign throughput on this 2-core machine scales 1.4-1.65x from one worker to two
(`bench/bench_task.py`), not 2x. This runs the same timed episode (``profile_episode`` of
``bench_task.py``: seed 1 of ``trees/assembly.yaml``, each stage wrapped) in a fresh process
alone, then in two fresh processes side by side, and reports each stage's seconds both ways
and the ratio, and each process's start-up (the framework's imports; the plugin registry and
the tree, with the plugins' imports of torch and ultralytics; the runner's start: the world and
the YOLO weights): what the second worker's contention costs, stage by stage. Each
configuration runs ``--rounds`` times; the figures are the medians.

Run ``python bench/campaign_scaling.py [--rounds N]``; writes
``bench/results/campaign_scaling.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results" / "campaign_scaling.json"
HERE = Path(__file__).resolve().parent

CHILD = """
import json, logging, sys, time
started = time.perf_counter()
logging.disable(logging.WARNING)
sys.path.insert(0, {bench!r})
import bench_task
from bt_assembly.plugins import load_registry
from bt_assembly.resources import builtin_trees
from bt_assembly.tree.loader import load_tree
imported = time.perf_counter() - started
started = time.perf_counter()
load_tree(builtin_trees()["assembly"], load_registry("builtin"))  # the plugins' imports
plugins = time.perf_counter() - started
episode = bench_task.profile_episode(1)
print(json.dumps({{"imports_s": round(imported, 3), "plugins_s": round(plugins, 3),
                  **episode}}))
"""


def run_children(count: int) -> list[dict]:
    """``count`` fresh processes, each one timed episode, started together."""
    code = CHILD.format(bench=str(HERE))
    # the environment as a campaign's workers get it (no thread limits set)
    children = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                                 text=True) for _ in range(count)]
    results = []
    for child in children:
        out, _ = child.communicate(timeout=600)
        if child.returncode:
            raise SystemExit(f"a timed episode failed (exit {child.returncode})")
        results.append(json.loads(out.strip().splitlines()[-1]))
    return results


def stages(result: dict) -> dict[str, float]:
    return {"imports": result["imports_s"], "plugins_and_tree": result["plugins_s"],
            "runner_start": result["startup_s"],
            **result["seconds"], "episode_wall": result["wall_s"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=2, help="runs of each configuration (2)")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    alone, paired = [], []
    for _ in range(args.rounds):
        alone.append(stages(run_children(1)[0]))
        paired.extend(stages(r) for r in run_children(2))
    names = list(alone[0])
    table = {}
    for name in names:
        one = statistics.median(r[name] for r in alone)
        two = statistics.median(r[name] for r in paired)
        table[name] = {"alone_s": round(one, 3), "two_at_once_s": round(two, 3),
                       "ratio": round(two / one, 2) if one > 0 else None}
    result = {"cpu_count": os.cpu_count(), "load_average": round(os.getloadavg()[0], 2),
              "rounds": args.rounds, "stages": table,
              "wall_s": round(time.perf_counter() - started, 1)}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1) + "\n")
    print(f"{'stage':16} {'alone s':>9} {'two at once s':>14} {'ratio':>6}")
    for name, row in table.items():
        print(f"{name:16} {row['alone_s']:9.3f} {row['two_at_once_s']:14.3f} "
              f"{row['ratio'] if row['ratio'] is not None else '-':>6}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
