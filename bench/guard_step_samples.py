"""The force step measured over several samples: what ``slip_guard``'s ``step_samples`` buys in
slips declared and costs in false declarations, on every slip domain.

The guard of ``trees/assembly.yaml`` as it ships (:func:`bt_assembly.slip_study.tree_guards.
tree_guard`: its routed detector, its vote, its direct checks), with only ``step_samples`` and
``step_fraction`` changed, scored event by event on 200 traces per domain (seed 0, the transfer
report's subsample). The question it answers: the short slips the task's campaigns leave
undeclared re-stick before the vote fills and spread their fall over several samples, each
under the 22 % one-sample step; does a step measured over a few samples catch them, and at
what price on stable grasps?

Run ``python bench/guard_step_samples.py --data data`` (about 5 minutes on 2 cores, with the
zoo's sets made by ``make slip-data``); writes ``bench/results/guard_step_samples.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from bt_assembly.slip_study.events import score_traces
from bt_assembly.slip_study.transfer_report import subsample
from bt_assembly.slip_study.tree_guards import tree_guard
from bt_assembly.slip_study.zoo import load_zoo

#: (step_samples, step_fraction) variants; the first is the shipped tree's.
VARIANTS = ((1, 0.22), (2, 0.22), (4, 0.22), (6, 0.22), (10, 0.22), (10, 0.27))
#: The event scores kept per domain.
FIELDS = ("declared_pct", "within_0_5s_pct", "median_latency_s", "false_per_min_quiet",
          "false_per_min_disturbed")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data", help="the folder of the zoo's sets")
    parser.add_argument("--tree", default="trees/assembly.yaml", help="the guard's tree file")
    args = parser.parse_args()
    zoo = subsample(load_zoo(args.data, missing_ok=True), 200, 0)
    if not zoo:
        print(f"{args.data}: no slip domain set (make slip-data)")
        return 1
    results: dict[str, object] = {"tree": args.tree, "traces_per_domain": 200, "variants": {}}
    started = time.perf_counter()
    for samples, fraction in VARIANTS:
        guard = tree_guard(args.tree)
        guard.guard_params.update(step_samples=samples, step_fraction=fraction)
        scores = {}
        for domain, traces in zoo.items():
            summary = score_traces(guard.make_decider, traces).summary()
            scores[domain] = {key: summary.get(key) for key in FIELDS}
        results["variants"][f"{samples} x {fraction:g}"] = scores
        print(f"step over {samples:2d} samples, {fraction:.0%}: " + ", ".join(
            f"{d} {s['declared_pct'] or 0:.0f} % / {s['false_per_min_quiet']:.1f}"
            + (f" / {s['false_per_min_disturbed']:.1f}" if s["false_per_min_disturbed"]
               is not None else "") for d, s in scores.items()), flush=True)
    results["seconds"] = round(time.perf_counter() - started)
    out = Path(__file__).parent / "results" / "guard_step_samples.json"
    out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {out} ({results['seconds']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
