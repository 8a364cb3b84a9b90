"""Slips that begin while no guard watches: in which phase, how far they move the block, and
whether the episode still succeeds.

The campaign judgement (:mod:`bt_assembly.episode`) counts a slip that begins outside a slip
guard's watch apart (``unguarded_slips``: 133 in the nominal campaign's 100 episodes) and does
not ask whether it mattered. This runs seeded episodes of a tree with a monitor that records
each such slip: the task node running when it began (the deepest RUNNING node), how far it
moved the block in the fingers before it stopped (the largest displacement from where it
began, in mm), and the episode's outcome. The episode's judgement is the campaign's own
(:func:`bt_assembly.episode.run_episode`), unchanged.

Run ``python bench/unguarded_slips.py [--episodes N] [--seed S] [--workers W] [--tree T]``;
writes ``bench/results/unguarded_slips.json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bt_assembly import episode
from bt_assembly.resources import builtin_trees

RESULTS = Path(__file__).resolve().parent / "results" / "unguarded_slips.json"
#: What :class:`UnguardedSlipMonitor` recorded in this process's last episode.
RECORDED: list[dict[str, Any]] = []


@dataclass
class UnguardedSlipMonitor(episode.TaskMonitor):
    """The campaign's monitor, also recording each unguarded slip's phase and travel."""

    _running: set[str] = field(default_factory=set)  # the nodes RUNNING now
    _open: dict[str, Any] | None = None  # the unguarded slip in progress

    def observe(self, world: Any, record: dict[str, Any], period_s: float) -> None:
        for path, status in record.get("changed", {}).items():
            (self._running.add if status == "RUNNING" else self._running.discard)(path)
        super().observe(world, record, period_s)
        open_slip = self._open
        if open_slip is not None:
            in_tcp = np.asarray(world.block_in_tcp(self.block), dtype=float)
            travel = 1000 * float(np.linalg.norm(in_tcp - open_slip["start"]))
            open_slip["travel_mm"] = max(open_slip["travel_mm"], travel)
            if self._fast_ticks == 0:
                RECORDED.append({k: v for k, v in open_slip.items() if k != "start"})
                self._open = None

    def _slip_began(self, onset_s: float, start: np.ndarray, now: float,
                    period_s: float) -> None:
        before = self.unguarded_slips
        super()._slip_began(onset_s, start, now, period_s)
        if self.unguarded_slips > before:
            running = sorted(self._running, key=lambda p: p.count("/"))
            phase = running[-1].rsplit("/", 1)[-1] if running else "-"
            self._open = {"onset_s": round(onset_s, 3), "phase": phase, "start": start.copy(),
                          "travel_mm": 0.0}


def one_episode(tree: str, seed: int) -> dict[str, Any]:
    episode.TaskMonitor = UnguardedSlipMonitor  # this worker's episodes record their slips
    RECORDED.clear()
    result = episode.run_episode(tree, seed)
    return {"seed": seed, "success": result.success, "failure_reason": result.failure_reason,
            "unguarded_slips": result.unguarded_slips, "slips": list(RECORDED)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", default=str(builtin_trees()["assembly"]))
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    started = time.perf_counter()
    seeds = list(range(args.seed, args.seed + args.episodes))
    with ProcessPoolExecutor(args.workers) as pool:
        episodes = list(pool.map(one_episode, [args.tree] * len(seeds), seeds))
    by_phase: dict[str, list[float]] = defaultdict(list)
    episodes_with: dict[str, set[int]] = defaultdict(set)
    for run in episodes:
        for slip in run["slips"]:
            by_phase[slip["phase"]].append(slip["travel_mm"])
            episodes_with[slip["phase"]].add(run["seed"])
    success = {run["seed"]: run["success"] for run in episodes}
    phases = {phase: {"slips": len(travel), "episodes": len(episodes_with[phase]),
                      "median_travel_mm": round(statistics.median(travel), 2),
                      "max_travel_mm": round(max(travel), 2),
                      "episodes_succeeded": sum(success[s] for s in episodes_with[phase])}
              for phase, travel in sorted(by_phase.items())}
    without = [s for s in success if not any(s in e for e in episodes_with.values())]
    result = {"tree": Path(args.tree).name, "seeds": [seeds[0], seeds[-1]],
              "episodes": len(episodes), "succeeded": sum(success.values()),
              "unguarded_slips": sum(run["unguarded_slips"] for run in episodes),
              "recorded_slips": sum(len(run["slips"]) for run in episodes),
              "phases": phases, "episodes_without_unguarded_slips": len(without),
              "wall_s": round(time.perf_counter() - started, 1), "per_episode": episodes}
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1) + "\n")
    print(f"{result['tree']}, seeds {seeds[0]}-{seeds[-1]}: {result['succeeded']} / "
          f"{len(episodes)} succeeded, {result['unguarded_slips']} unguarded slips")
    print(f"{'phase':14} {'slips':>6} {'episodes':>9} {'succeeded':>10} {'median mm':>10} "
          f"{'max mm':>8}")
    for phase, row in phases.items():
        print(f"{phase:14} {row['slips']:6d} {row['episodes']:9d} "
              f"{row['episodes_succeeded']:10d} {row['median_travel_mm']:10.2f} "
              f"{row['max_travel_mm']:8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
