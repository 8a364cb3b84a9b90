"""The guard of ``trees/assembly.yaml`` on every slip domain, its general detector held out.

``trees/assembly.yaml``'s guard lets the task-trained LSTM pair judge the grasps inside their
envelope and the CNN trained on every slip domain (``weights: "shipped:zoo"``) every other
grasp. Scored as it ships (``bt-assembly slip transfer``'s tree rows), the CNN has seen every
domain of the zoo. Here, for each domain in turn, the CNN is trained again on all the other
domains exactly as ``shipped:zoo`` was (the ``grasp_cnn`` configuration, its flag threshold
calibrated on their quiet stable stretches), put in the shipped tree's place, and the whole
guard (envelope, vote of 6 in 10, force-step and lost-grasp checks) is scored on the domain
held out: the guard's figure for a gripper it has never seen. Also counts how many of each
domain's grasps the envelope gives to the task pair (on a task trace, fed from 2 s before
its push, the first window is the grasp's ringing second, not the live guard's second before
the push, so some go to the CNN here that the live guard gives to the pair).

    python bench/slip_routed_guard.py [--data data] [--traces 200] [--windows 10000]

Writes ``bench/results/slip_routed_guard.json``; about 5 min on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

from bt_assembly.slip_study.events import EventScore, run_decider, score_trace
from bt_assembly.slip_study.transfer import train_guard
from bt_assembly.slip_study.transfer_report import CONFIGS, event_cell, subsample
from bt_assembly.slip_study.tree_guards import tree_guard
from bt_assembly.slip_study.zoo import load_zoo

TREE = "trees/assembly.yaml"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data", help="the folder of the zoo's sets")
    parser.add_argument("--traces", type=int, default=200, help="traces per domain (200)")
    parser.add_argument("--windows", type=int, default=10_000,
                        help="training windows per domain (10,000, as slip transfer)")
    parser.add_argument("--epochs", type=int, default=3, help="epochs (3, as slip transfer)")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    zoo = subsample(load_zoo(args.data, missing_ok=True), args.traces, 0)
    if len(zoo) < 2:
        print(f"{args.data}: fewer than two slip domain sets (make slip-data)")
        return 1
    shipped = tree_guard(TREE)
    config = replace(CONFIGS["grasp_cnn"], epochs=args.epochs)
    results: dict[str, object] = {"tree": TREE, "traces": args.traces,
                                  "windows_per_domain": args.windows, "epochs": args.epochs,
                                  "domains": {}}
    started = time.perf_counter()
    for held_out, traces in zoo.items():
        others = {name: t for name, t in zoo.items() if name != held_out}
        general = train_guard(config, others, seed=0, windows_per_domain=args.windows)

        # the tree's own guard, its elsewhere member swapped for the CNN trained here
        decider, total, inside = shipped.make_decider(), EventScore(), 0
        decider.detector.elsewhere = [general.streaming()]
        decider.detector.elsewhere_threshold = general.threshold
        for trace in traces:
            total += score_trace(run_decider(decider, trace), trace)
            inside += decider.detector.judging == "members"
        summary = total.summary()
        summary.update(judged_by_task_pair=int(inside), threshold=round(general.threshold, 3))
        results["domains"][held_out] = summary
        print(f"{held_out:15} {event_cell(summary)}  (the task pair judged {inside} of "
              f"{len(traces)} grasps)", flush=True)
    results["wall_s"] = round(time.perf_counter() - started)
    out = Path(__file__).parent / "results" / "slip_routed_guard.json"
    out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {out} ({results['wall_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
