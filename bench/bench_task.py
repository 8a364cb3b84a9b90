"""Benchmark of the assembly task: one episode's wall time and real-time factor with YOLO
vision, where the time goes, and campaign throughput on 1 and 2 workers.

Run: ``python bench/bench_task.py [--episodes N]``; writes ``bench/results/task.json``.

Time shares are measured by wrapping, in one process, the world's ``step`` (physics, servos,
friction, magnets, load cell), its ``camera`` (rendering), the vision plugin's ``detect``, the
slip detector's ``update`` and the tree's tick (everything the runner does minus the above).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from bt_assembly.campaign import Campaign, run_campaign
from bt_assembly.plugins import load_registry
from bt_assembly.resources import builtin_trees
from bt_assembly.runner import Runner
from bt_assembly.tree.loader import load_tree

RESULTS = Path(__file__).resolve().parent / "results" / "task.json"


CALLS: dict[str, int] = defaultdict(int)


def _timed(spent: dict[str, float], key: str, function):
    def wrapper(*args, **kwargs):
        CALLS[key] += 1
        started = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            spent[key] += time.perf_counter() - started
    return wrapper


def profile_episode(seed: int = 1) -> dict[str, float]:
    """One episode of trees/assembly.yaml with every stage timed."""
    registry = load_registry("builtin")
    spec = load_tree(builtin_trees()["assembly"], registry)
    runner = Runner(spec, registry, seed=seed)
    spent: dict[str, float] = defaultdict(float)
    started = time.perf_counter()
    runner.start()
    startup = time.perf_counter() - started
    world = runner.context.world
    world.step = _timed(spent, "physics", world.step)
    world.camera = _timed(spent, "rendering", world.camera)
    vision = runner.context.services["vision"]
    vision.detect = _timed(spent, "vision", vision.detect)
    detector = runner.context.services["slip_detector"]
    detector.update = _timed(spent, "slip_inference", detector.update)
    ticks, outcome = 0, "TICK_LIMIT"
    loop_started = time.perf_counter()
    for _ in range(4000):
        record = runner.tick()
        ticks += 1
        if record["status"] in ("SUCCESS", "FAILURE"):
            outcome = record["status"]
            break
    loop_s = time.perf_counter() - loop_started
    simulated = runner.context.clock.time_s
    runner.close()
    measured = sum(spent.values())
    # detect() is called inside a tick, so is the camera; keep the shares disjoint
    spent["tree_and_runner"] = loop_s - measured
    return {
        "seed": seed, "outcome": outcome, "ticks": ticks,
        "simulated_s": round(simulated, 2), "startup_s": round(startup, 2),
        "wall_s": round(loop_s, 2), "real_time_factor": round(simulated / loop_s, 2),
        "shares": {k: round(v / loop_s, 4) for k, v in sorted(spent.items())},
        "seconds": {k: round(v, 3) for k, v in sorted(spent.items())},
        "slip_inference_us_per_sample": round(
            1e6 * spent["slip_inference"] / max(1, CALLS["slip_inference"]), 1),
        "vision_ms_per_frame": round(1e3 * spent["vision"] / max(1, CALLS["vision"]), 1),
    }


def throughput(episodes: int, workers: int) -> dict[str, float]:
    """Episodes per minute of a fresh campaign on ``workers`` local processes."""
    with tempfile.TemporaryDirectory() as folder:
        campaign = Campaign(str(builtin_trees()["assembly"]), seed=500, episodes=episodes)
        started = time.perf_counter()
        summary = run_campaign(campaign, folder, workers=workers)
        wall = time.perf_counter() - started
    return {"workers": workers, "episodes": episodes, "wall_s": round(wall, 1),
            "episodes_per_min": round(60 * episodes / wall, 2),
            "successes": summary["successes"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4,
                        help="episodes per throughput measurement (4)")
    args = parser.parse_args(argv)
    episode = profile_episode()
    print(json.dumps(episode, indent=1))
    one = throughput(args.episodes, 1)
    two = throughput(args.episodes, 2)
    result = {"cpu_count": os.cpu_count(), "load_average": round(os.getloadavg()[0], 2),
              "python": sys.version.split()[0], "episode": episode,
              "throughput": [one, two],
              "scaling_2_over_1": round(two["episodes_per_min"] / one["episodes_per_min"], 2)}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result["throughput"], indent=1), "scaling", result["scaling_2_over_1"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
