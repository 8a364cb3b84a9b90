"""``bt-assembly slip generate|train|report|transfer|envelope|train-zoo``: slip datasets,
detector training, the paper's Tables I-III, the leave-one-domain-out event scores and the
envelope of a set's grasps. Every action imports its
study module when it runs, so the other commands never load torch."""

from __future__ import annotations

import argparse
import os

from ..errors import UsageError
from .args import chosen_registry, non_negative_int, positive_int


def cmd_slip_generate(args: argparse.Namespace) -> int:
    from ..slip_study.datasets import generate_rig_dataset
    from ..slip_study.experimental import generate_experimental_dataset
    from ..workers import ProgressBar

    progress = None if args.quiet else ProgressBar(
        unit="episodes" if args.kind == "task" else "cases")
    if args.kind == "task":
        from ..slip_study.task_data import generate_task_dataset, load_task_dataset

        seed = args.seed or 10000
        generate_task_dataset(args.out, seed, args.episodes, workers=args.workers or
                              (os.cpu_count() or 1), tugs=args.tugs, progress=progress)
        kept = load_task_dataset(args.out).manifest["kept"]
        total = (4 if args.tugs else 2) * args.episodes
        variants = "gentle and firm, each also tugged" if args.tugs else "gentle and firm"
        print(f"{args.out}: {len(kept)} of {total} episodes reached their push (seeds "
              f"{seed}-{seed + total // 2 - 1}, {variants})")
        return 0
    if args.kind in _domain_names():
        from ..slip_study.domains.domain_set import generate_domain_set

        summary = generate_domain_set(args.kind, args.out, args.seed, cases=args.cases,
                                      workers=args.workers or None, overwrite=args.overwrite,
                                      progress=progress)
    elif args.kind == "rig":
        summary = generate_rig_dataset(args.out, args.seed, workers=args.workers or None,
                                       forces=args.forces, frictions=args.frictions,
                                       overwrite=args.overwrite, progress=progress)
    else:
        summary = generate_experimental_dataset(args.out, args.seed, instances=args.instances,
                                                workers=args.workers or None,
                                                overwrite=args.overwrite, progress=progress)
    print(f"{args.out}: {summary.generated_cases} cases generated in {summary.wall_s:.1f} s "
          f"({summary.cases_per_s:.1f} cases/s, {summary.workers} workers)")
    return 0


def _domains():
    """The slip zoo's domains (:data:`bt_assembly.slip_study.domains.DOMAINS`)."""
    from ..slip_study.domains import DOMAINS

    return DOMAINS


def _domain_names() -> list[str]:
    return list(_domains())


def cmd_slip_train(args: argparse.Namespace) -> int:
    from ..slip_study.training import NO_AUGMENTATION, train_detector

    registry = chosen_registry(args)
    factory = registry.get("slip_detectors", args.detector).factory
    meta = train_detector(factory, args.detector, data=args.data, out=args.out,
                          feature=args.input, tagging=args.tagging, split=args.split,
                          epochs=args.epochs, seed=args.seed, experimental=args.experimental,
                          train_on=args.train_on,
                          augmentation=NO_AUGMENTATION if args.no_augment else None)
    for name, result in meta["metrics"].items():
        print(f"{args.detector} ({args.input}, {args.tagging}, split by {meta['split']}) on "
              f"{result['windows']} {name} windows: sensitivity "
              f"{100 * result['sensitivity']:.1f} % (95 % CI "
              f"{100 * result['sensitivity_ci95'][0]:.1f}-"
              f"{100 * result['sensitivity_ci95'][1]:.1f}), specificity "
              f"{100 * result['specificity']:.1f} % (95 % CI "
              f"{100 * result['specificity_ci95'][0]:.1f}-"
              f"{100 * result['specificity_ci95'][1]:.1f})")
    print(f"trained on {meta['train_windows']} windows in {meta['train_wall_s']:.1f} s; wrote "
          f"{args.out} and {meta['metadata_file']}")
    return 0


def cmd_slip_report(args: argparse.Namespace) -> int:
    from ..slip_study.report import build_report

    build_report(args.rig, args.experimental, args.out, seed=args.seed, epochs=args.epochs,
                 quick=args.quick, progress=None if args.quiet else print,
                 registry=chosen_registry(args))
    print(f"wrote {args.out}/report.md, report.json, fig6.png and fig6_lstm.png")
    if args.zoo is not None:
        from ..slip_study.transfer_report import SHIPPED_TREES, build_transfer_report

        build_transfer_report(args.zoo, args.out, trees=SHIPPED_TREES, seed=args.seed,
                              guard="task_guard", epochs=3,
                              progress=None if args.quiet else print)
        print(f"wrote {args.out}/transfer.md and transfer.json (leave one domain out)")
    return 0


def cmd_slip_transfer(args: argparse.Namespace) -> int:
    from ..slip_study.transfer_report import CONFIGS, SHIPPED_TREES, build_transfer_report

    configs = list(CONFIGS) if args.configs is None else \
        [name for name in args.configs.split(",") if name and name != "none"]
    unknown = [name for name in configs if name not in CONFIGS]
    if unknown:
        raise UsageError(f"unknown configuration(s) {', '.join(unknown)}; known: "
                         f"{', '.join(CONFIGS)}")
    trees = [] if args.no_trees else list(args.tree or SHIPPED_TREES)
    build_transfer_report(args.data, args.out, configs=configs, trees=trees, guard=args.guard,
                          seed=args.seed, max_traces=args.max_traces or None,
                          windows_per_domain=args.windows, epochs=args.epochs,
                          progress=None if args.quiet else print)
    print(f"wrote {args.out}/transfer.md and transfer.json")
    return 0


def cmd_slip_train_zoo(args: argparse.Namespace) -> int:
    from ..slip_study.zoo_training import train_zoo_detector

    meta = train_zoo_detector(args.config, args.data, args.out, seed=args.seed,
                              windows_per_domain=args.windows, epochs=args.epochs)
    print(f"{args.config} trained on {', '.join(meta['data'])} in {meta['train_wall_s']:.0f} s "
          f"(flag threshold {meta['threshold']:.3f}, calibrated on stable stretches: set it "
          f"in the tree file); wrote {args.out} and {meta['metadata_file']}")
    return 0


def cmd_slip_envelope(args: argparse.Namespace) -> int:
    import json

    from ..slip_study.zoo import load_domain, traces_envelope

    traces = load_domain(args.domain, args.data)
    envelope = traces_envelope(traces).as_dict()
    if args.json:
        print(json.dumps(envelope))
        return 0
    resolution = envelope.pop("resolution_n", None)
    print(f"# the grasps of {args.data} ({args.domain}, {len(traces)} traces): the level and "
          f"noise of the window a guard calibrates on, all of them, widened x1.25"
          + ("; every reading on the load cell's grid" if resolution else
             "; the readings share no quantization step"))
    print("envelope: {" + ", ".join([f"{key}: [{low:g}, {high:g}]"
                                     for key, (low, high) in envelope.items()]
                                    + ([f"resolution_n: {resolution:g}"] if resolution else []))
          + "}")
    return 0


def add_parsers(sub) -> None:
    """Add ``slip`` and its actions to ``sub``, the main command's subparsers."""
    p = sub.add_parser("slip", help="slip datasets and detector training")
    slip = p.add_subparsers(dest="slip_command", required=True, metavar="ACTION")
    q = slip.add_parser("generate", help="generate a slip dataset")
    q.add_argument("kind", choices=["rig", "xarm", "task", *_domain_names()],
                   help="rig: the paper's 3000-case simulated grid; xarm: the 'experimental' "
                   "set (100 slip instances on the xArm scene); task: the push phase of "
                   "recorded gentle- and firm-grip task episodes, with the 2 s before it; "
                   + "; ".join(f"{name}: {d.description} ({d.default_cases} cases)"
                               for name, d in _domains().items()))
    q.add_argument("--cases", type=positive_int, default=None, metavar="N",
                   help="a slip domain's cases (default: the domain's default)")
    q.add_argument("--out", required=True, metavar="DIR")
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="N")
    q.add_argument("--workers", type=non_negative_int, default=0, metavar="K",
                   help="processes (default: every core)")
    q.add_argument("--forces", type=non_negative_int, default=150, help="force steps (150)")
    q.add_argument("--frictions", type=non_negative_int, default=20, help="friction steps (20)")
    q.add_argument("--episodes", type=positive_int, default=40,
                   help="task: episodes per grip (40)")
    q.add_argument("--tugs", action="store_true",
                   help="task: also record each grip with a random tug during the push")
    q.add_argument("--instances", type=positive_int, default=100,
                   help="xarm: slip instances, a multiple of the 4 grip levels (100)")
    q.add_argument("--overwrite", action="store_true",
                   help="rig, xarm, slip domains: replace a dataset of other parameters "
                        "found in --out")
    q.add_argument("--quiet", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_slip_generate)
    q = slip.add_parser("train", help="train a slip detector on a dataset and evaluate it")
    q.add_argument("--detector", required=True, metavar="NAME", help="a slip-detector plugin")
    q.add_argument("--input", default="force",
                   choices=["force", "normalized_force", "gradient", "normalized_gradient"])
    q.add_argument("--tagging", default="rel_motion_10",
                   choices=["rel_motion_10", "rel_motion_5", "incipient_2"])
    q.add_argument("--split", default="condition", choices=["case", "condition"],
                   help="70/30 by case, or held-out friction and force bands (default)")
    q.add_argument("--data", required=True, metavar="DIR")
    q.add_argument("--epochs", type=non_negative_int, default=20)
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="N")
    q.add_argument("--train-on", choices=["rig", "task"], default="rig",
                   help="what --data holds: a rig set (default) or a task set")
    q.add_argument("--experimental", metavar="DIR",
                   help="also evaluate on an xarm dataset (never trained on)")
    q.add_argument("--no-augment", action="store_true",
                   help="rig data: train on the windows as they are, without the sensor "
                        "augmentation (random gain up to x4, noise up to 0.05 N)")
    q.add_argument("--out", required=True, metavar="FILE",
                   help="the weights file; its metadata goes to FILE's stem + .meta.json")
    q.set_defaults(func=cmd_slip_train)
    q = slip.add_parser("report", help="regenerate the paper's Tables I-III from the datasets")
    q.add_argument("--rig", required=True, metavar="DIR", help="a rig dataset")
    q.add_argument("--experimental", required=True, metavar="DIR", help="an xarm dataset")
    q.add_argument("--out", required=True, metavar="DIR")
    q.add_argument("--epochs", type=positive_int, default=10)
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="N")
    q.add_argument("--quick", action="store_true",
                   help="1 epoch on subsampled windows: a smoke run in about 10 s")
    q.add_argument("--quiet", action="store_true", help="no per-model progress lines")
    q.add_argument("--zoo", metavar="DIR", help="also the leave-one-domain-out event scores "
                   "(slip transfer) of the domain sets in DIR (data/NAME)")
    q.set_defaults(func=cmd_slip_report)

    q = slip.add_parser("transfer", help="leave-one-domain-out event scores of the guard "
                        "configurations, and the shipped trees' guards on every domain")
    q.add_argument("--data", default="data", metavar="DIR",
                   help="the folder with one set per domain (data/rig, data/xarm, ...)")
    q.add_argument("--out", required=True, metavar="DIR")
    q.add_argument("--configs", metavar="A,B", help="configurations to run (default: all; "
                   "'none': only score the trees, keeping the other rows of the report "
                   "already in --out)")
    q.add_argument("--tree", action="append", metavar="FILE",
                   help="a tree whose guard is scored as it ships (default: the shipped ones)")
    q.add_argument("--no-trees", action="store_true", help="score no shipped tree")
    q.add_argument("--guard", default="task_guard", metavar="NAME",
                   help="the configuration checked against the targets (default task_guard, "
                   "the configuration of trees/assembly.yaml's guard)")
    q.add_argument("--max-traces", type=non_negative_int, default=200, metavar="N",
                   help="traces per domain (0: all; default 200)")
    q.add_argument("--windows", type=positive_int, default=10_000, metavar="N",
                   help="training windows per domain (default 10,000)")
    q.add_argument("--epochs", type=positive_int, metavar="N",
                   help="epochs of the neural members (default: each configuration's)")
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="N")
    q.add_argument("--quiet", action="store_true", help="no progress lines")
    q.set_defaults(func=cmd_slip_transfer)

    q = slip.add_parser("envelope", help="the grip level and load-cell noise of a slip set's "
                        "grasps: an ensemble's envelope for the detectors trained on it")
    q.add_argument("domain", choices=["rig", "xarm", "task", *_domain_names()],
                   help="the set's domain (rig, xarm, task or a slip domain)")
    q.add_argument("data", metavar="DIR", help="the set's folder (bt-assembly slip generate)")
    q.add_argument("--json", action="store_true", help="print the envelope as JSON")
    q.set_defaults(func=cmd_slip_envelope)

    q = slip.add_parser("train-zoo", help="train a guard configuration on every slip domain "
                        "and save its detector")
    q.add_argument("--config", default="grasp_cnn", metavar="NAME",
                   help="a configuration of slip transfer (default grasp_cnn)")
    q.add_argument("--data", default="data", metavar="DIR",
                   help="the folder with one set per domain")
    q.add_argument("--out", required=True, metavar="FILE", help="the weights file to write")
    q.add_argument("--windows", type=positive_int, default=30_000, metavar="N",
                   help="training windows per domain")
    q.add_argument("--epochs", type=positive_int, metavar="N",
                   help="epochs (default: the configuration's)")
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="N")
    q.set_defaults(func=cmd_slip_train_zoo)

