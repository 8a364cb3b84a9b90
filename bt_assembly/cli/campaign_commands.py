"""``bt-assembly eval``: a seeded campaign of episodes, or with ``--faults`` a fault matrix
run on the same seeds; what a campaign needs (workers, output folder, ``--json``) is checked
before its first episode.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from ..errors import UsageError
from ..plugins import Registry
from ..resources import resolve_tree
from ..sim.randomization import PROFILES
from ..tree.loader import load_tree
from .args import chosen_registry, non_negative_int, positive_float, positive_int, write_text


def cmd_eval(args: argparse.Namespace) -> int:
    from ..campaign import Campaign, run_campaign
    from ..workers import ProgressBar

    tree = resolve_tree(args.tree)
    registry = chosen_registry(args)
    spec = load_tree(tree, registry)  # a broken tree fails here, once, with its diagnostics
    if args.faults:
        if args.logs:
            raise UsageError("--logs writes a plain campaign's episode logs; it does not go "
                             "with --faults")
        if args.randomization:
            raise UsageError("--randomization runs a plain campaign; it does not go with "
                             "--faults (the fault matrix's scenarios run on the tree's world)")
        return _eval_faults(args, tree, registry, spec)
    if args.randomization:
        from ..episode import with_randomization

        with_randomization(spec, args.randomization)  # refused here, before any episode
    campaign = Campaign(str(tree), args.seed, args.episodes, args.push_target_m,
                        randomization=args.randomization)
    out, workers = _campaign_outputs(
        args, f"runs/eval-{Path(tree).stem}-s{args.seed}-n{args.episodes}")
    progress = None if args.quiet else ProgressBar(unit="episodes")
    summary = run_campaign(campaign, out, workers=workers,
                           engine=args.engine, address=args.address,
                           overwrite=args.overwrite, plugins=args.plugins, progress=progress,
                           logs=args.logs)
    low, high = summary["success_ci95"]
    print(f"{tree}: {summary['successes']}/{summary['episodes']} episodes succeeded "
          f"({100 * summary['success_rate']:.1f} %, Wilson 95 % CI {100 * low:.1f}-"
          f"{100 * high:.1f}); slips {summary['slips_detected']}/{summary['true_slips']} "
          f"detected, {summary['false_declarations']} false declarations, mean grip "
          f"{summary['mean_grip_n']} N")
    for reason, count in summary["failures"].items():
        print(f"  {count} x {reason}")
    kept = summary["kept_outside"]
    if kept:
        print(f"  {out}/episodes.jsonl also keeps {kept['records']} records of seeds "
              f"{kept['first_seed']}-{kept['last_seed']} from a longer run (not in this summary)")
    print(f"episodes: {out}/episodes.jsonl, summary: {out}/summary.json")
    if args.json:
        write_text(args.json, json.dumps(summary, indent=1) + "\n")
    return 0


def _campaign_outputs(args: argparse.Namespace, default_out: str) -> tuple[Path, int]:
    """Check what a campaign needs before its first episode, so that none fails after hours
    of work: the worker count (more than the usable cores is refused, fewer when memory is
    short: :func:`bt_assembly.campaign.local_workers`), ``--json`` writable (its folder takes
    a file), and the ``--out`` folder created and writable. Returns the folder and the
    workers."""
    from ..campaign import _warn, local_workers
    from ..records import check_file_writable, check_folder_writable

    workers = local_workers(args.workers, _warn) if args.engine == "local" else args.workers
    if args.json:
        check_file_writable(args.json)
    return check_folder_writable(args.out or default_out), workers


def _eval_faults(args: argparse.Namespace, tree: Path, registry: Registry, spec: Any) -> int:
    from ..fault_campaign import markdown_table, run_fault_campaign
    from ..faults.matrix import load_fault_matrix
    from ..workers import ProgressBar

    matrix = load_fault_matrix(args.faults, registry, spec)  # fails before any work
    out, workers = _campaign_outputs(args, f"runs/faults-{Path(tree).stem}-s{args.seed}-"
                                     f"n{args.episodes}")

    def progress(scenario: str):
        if args.quiet:
            return None
        print(f"scenario {scenario}:", file=sys.stderr)
        return ProgressBar(unit="episodes")

    report = run_fault_campaign(
        tree, matrix, out, seed=args.seed, episodes=args.episodes,
        push_target_m=args.push_target_m, plugins=args.plugins, progress=progress,
        workers=workers, engine=args.engine,
        address=args.address, overwrite=args.overwrite)
    print(markdown_table(report), end="")
    totals = report["totals"]
    print(f"{totals['succeeded']}/{totals['episodes']} succeeded, {totals['failed_safe']} "
          f"failed safe, {totals['failed_unsafe']} failed unsafe; report: "
          f"{out}/faults_summary.json")
    if args.json:
        write_text(args.json, json.dumps(report, indent=1) + "\n")
    return 0


def add_parsers(sub) -> None:
    """Add ``eval`` to ``sub``, the main command's subparsers."""
    p = sub.add_parser("eval", help="run a seeded campaign of episodes and judge each one")
    p.add_argument("tree", metavar="TREE", help="a tree file or a built-in tree name")
    p.add_argument("--episodes", type=positive_int, default=10, metavar="N")
    p.add_argument("--seed", type=non_negative_int, default=0, metavar="S",
                   help="first episode's seed (episodes use S, S+1, ...)")
    p.add_argument("--workers", type=non_negative_int, default=0, metavar="K",
                   help="local processes (default 0: one per usable core); more than the "
                   "usable cores is refused, and fewer run, with a warning, when the "
                   "available memory holds fewer (about 1.1 GiB each)")
    p.add_argument("--engine", choices=["local", "ray"], default="local")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster address (--engine ray)")
    p.add_argument("--push-target-m", type=positive_float, default=0.04, metavar="M",
                   help="heavy-object displacement an episode must reach (0.04)")
    p.add_argument("--faults", metavar="MATRIX",
                   help="a fault matrix: run every scenario on the same seeds and report "
                   "succeeded / failed safe / failed unsafe (trees/faults/matrix.yaml)")
    p.add_argument("--randomization", choices=PROFILES, metavar="PROFILE",
                   help="what each episode's reset draws, instead of the tree's scene "
                   "setting: nominal, or wide (wider friction, the heavy object 1-5 kg and "
                   "moved, block masses, lighting, camera mounting error, load-cell noise, "
                   "offset and a late reading; bt_assembly/sim/randomization.py)")
    p.add_argument("--out", metavar="DIR", help="campaign folder (resumable; locked while a "
                   "campaign runs in it; records are never deleted)")
    p.add_argument("--overwrite", action="store_true",
                   help="start the campaign again (deletes the folder's records)")
    p.add_argument("--json", metavar="FILE", help="also write the summary here")
    p.add_argument("--logs", action="store_true", help="also write each episode's run log "
                   "(OUT/logs/seed_N.jsonl): bt-assembly view OUT lists and opens them")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_eval)

