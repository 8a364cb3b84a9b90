"""The finishing push's lag jitter against what the push achieved: the measurement behind
``trees/assembly.yaml``'s ``max_lag_jitter_m``.

Each episode runs ``trees/assembly.yaml`` with the push's lag-jitter check recording instead of
failing, so every finishing push runs to its end as it would without the check. Per episode it
keeps the jitter the push measured (the RMS of the lag's change per sample after contact,
:class:`bt_assembly.behaviours.motion.Push`) and the heavy object's true displacement at the end
of the episode. The campaign's judgement counts the push done at 4 cm: a bound on the jitter
that fails every push short of it and none beyond is what the check needs.

The default seeds: the nominal world's 0-19, and the wide world's heaviest objects from its
1,000-episode campaign before the check (the 25 seeds of 0-552 whose push fell short of 4 cm,
and 44 successes of seeds 60-331 whose heavy object's friction came closest to the firm grip's
hold). Run ``python bench/push_lag_jitter.py`` (about 10 minutes on 2 cores); writes
``bench/results/push_lag_jitter.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

#: (world, seeds) measured by default.
WIDE_SHORT = (60, 75, 85, 103, 129, 132, 142, 184, 237, 239, 265, 273, 301, 306, 354, 359, 380,
              385, 391, 395, 406, 411, 425, 436, 552)
WIDE_HEAVY_PUSHED = (65, 68, 70, 88, 99, 111, 113, 116, 130, 136, 138, 149, 150, 152, 165, 166,
                     167, 168, 171, 176, 177, 181, 182, 187, 188, 190, 195, 207, 214, 222, 227,
                     230, 235, 238, 246, 248, 257, 262, 303, 315, 326, 328, 329, 331)
DEFAULT_RUNS = (("nominal", tuple(range(20))), ("wide", WIDE_SHORT + WIDE_HEAVY_PUSHED))
#: The heavy object's displacement the campaign counts as pushed (m).
PUSHED_M = 0.04


def measure(job: tuple[str, str, int]) -> dict[str, object]:
    """One episode: the finishing push's jitter (None without one) and the heavy object's
    displacement."""
    tree, world, seed = job
    logging.disable(logging.WARNING)
    from bt_assembly.behaviours.motion import Push, lag_jitter_m
    from bt_assembly.episode import run_episode

    seen: list[float] = []

    def record(self: Push, lags: list[float]) -> None:
        jitter = lag_jitter_m(lags)
        if jitter is not None:
            seen.append(jitter)

    Push._check_jitter = record  # measure every push to its end
    result = run_episode(tree, seed, randomization=world)
    return {"world": world, "seed": seed, "heavy_m": result.heavy_displacement_m,
            "jitter_m": seen[-1] if seen else None, "outcome": result.failure_reason}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", default="trees/assembly.yaml")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(args.tree, world, seed) for world, seeds in DEFAULT_RUNS for seed in seeds]
    started = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(measure, jobs))
    pushed = [r for r in rows if r["jitter_m"] is not None and r["heavy_m"] >= PUSHED_M]
    short = [r for r in rows if r["jitter_m"] is not None and r["heavy_m"] < PUSHED_M]
    summary: dict[str, object] = {}
    for world in ("nominal", "wide"):
        ok = [r["jitter_m"] for r in pushed if r["world"] == world]
        bad = [r["jitter_m"] for r in short if r["world"] == world]
        summary[world] = {
            "pushed": len(ok), "pushed_max_jitter_m": max(ok, default=None),
            "short": len(bad), "short_min_jitter_m": min(bad, default=None),
            "short_max_jitter_m": max(bad, default=None)}
        print(f"{world}: {len(ok)} pushes moved the heavy object 4 cm (jitter at most "
              f"{1000 * max(ok, default=float('nan')):.3f} mm), {len(bad)} fell short "
              f"({1000 * min(bad, default=float('nan')):.3f}-"
              f"{1000 * max(bad, default=float('nan')):.3f} mm)")
    out = Path(__file__).parent / "results" / "push_lag_jitter.json"
    out.write_text(json.dumps({"tree": args.tree, "summary": summary, "episodes": rows,
                               "seconds": round(time.perf_counter() - started)}, indent=1)
                   + "\n")
    print(f"wrote {out} ({time.perf_counter() - started:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
