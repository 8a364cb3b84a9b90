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
the push, so some go to the CNN here that the live guard gives to the pair). Each domain is
scored twice: with the shipped envelope, and with its level-and-noise box alone (no
``resolution_n``), which is what the load cell's grid adds. On the grasps that box gives the
pair (``on_box_grasps``), the same grasps are also scored by the held-out CNN alone (under the
tree's vote and checks) and by the guard with a ``second_opinion`` of 0.8 and 0.9: who is the
better judge of another gripper's grasps that read like the task's.

    python bench/slip_routed_guard.py [--data data] [--traces 200] [--windows 10000]

Writes ``bench/results/slip_routed_guard.json``; about 6 min on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

from bt_assembly.slip_study.events import EventScore, run_decider, score_trace, score_traces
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
        decider = shipped.make_decider()
        decider.detector.elsewhere = [general.streaming()]
        decider.detector.elsewhere_threshold = general.threshold
        envelope = decider.detector.envelope
        on_box: list = []
        for key, box in (("domains", envelope),
                         ("box_only", replace(envelope, resolution_n=None))):
            decider.detector.envelope = box
            total, inside, pair = EventScore(), 0, EventScore()
            for trace in traces:
                score = score_trace(run_decider(decider, trace), trace)
                total += score
                if decider.detector.judging == "members":
                    inside += 1
                    if key == "box_only":
                        on_box.append(trace)
                        pair += score
            summary = total.summary()
            summary.update(judged_by_task_pair=int(inside),
                           threshold=round(general.threshold, 3))
            results.setdefault(key, {})[held_out] = summary
            label = held_out if key == "domains" else "  (box only)"
            print(f"{label:15} {event_cell(summary)}  (the task pair judged {inside} of "
                  f"{len(traces)} grasps)", flush=True)
        # the grasps the box gives the pair: the pair, the CNN alone, a second opinion
        cnn_alone = shipped.make_decider()  # the tree's vote and checks, the CNN alone
        cnn_alone.detector = general.streaming()
        judges = {"pair": pair.summary(),
                  "cnn": score_traces(lambda d=cnn_alone: d, on_box).summary()}
        decider.detector.envelope = replace(envelope, resolution_n=None)
        for opinion in (0.8, 0.9):
            decider.detector.second_opinion = max(opinion, general.threshold)
            judges[f"second_opinion_{opinion}"] = score_traces(lambda d=decider: d,
                                                               on_box).summary()
        decider.detector.second_opinion = None
        results.setdefault("on_box_grasps", {})[held_out] = judges
        for name, summary in judges.items():
            print(f"  on the box's {len(on_box)} grasps, {name:18} {event_cell(summary)}",
                  flush=True)
    results["wall_s"] = round(time.perf_counter() - started)
    out = Path(__file__).parent / "results" / "slip_routed_guard.json"
    out.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {out} ({results['wall_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
