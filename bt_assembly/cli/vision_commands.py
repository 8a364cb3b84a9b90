"""``bt-assembly vision generate|train|eval|draw``: the vision stage's command line.

:func:`add_parsers` adds the ``vision`` command to the main parser's subparsers; each action's
handler returns the exit status, and errors caused by the user are raised as
:class:`~bt_assembly.errors.UsageError` (printed as one line by the main command). The module
also runs on its own: :func:`main` takes the words after ``vision`` (from a shell,
``python -m bt_assembly.cli vision ...`` is the same). The parser class and the argument types
are the other groups' (:mod:`.args`), so the errors read the same.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from ..errors import BtAssemblyError, UsageError, one_line
from .args import (
    ArgumentParser,
    fraction,
    non_negative_int,
    positive_float,
    positive_int,
    probability,
    write_text,
)


def _words(args: argparse.Namespace) -> list[str]:
    """The command-line words after ``vision`` (for the record in the weights' metadata)."""
    words = getattr(args, "argv", None)
    if words is None:  # called from the main command
        words = sys.argv[sys.argv.index("vision") + 1:] if "vision" in sys.argv else []
    return list(words)


def cmd_vision_generate(args: argparse.Namespace) -> int:
    from ..vision.dataset import draw_labels, generate
    from ..workers import ProgressBar

    progress = None if args.quiet else ProgressBar()
    manifest = generate(args.out, args.images, args.seed, val_fraction=args.val_fraction,
                        progress=progress)
    drawn = draw_labels(args.out, Path(args.out) / "check", count=args.draw)
    print(f"{args.out}: {manifest['train_images']} train + {manifest['val_images']} val images "
          f"({manifest['render_s_per_image'] * 1000:.0f} ms each); labels drawn on "
          f"{len(drawn)} in {Path(args.out) / 'check'}")
    return 0


def cmd_vision_train(args: argparse.Namespace) -> int:
    from ..vision.training import print_progress, train

    command = "bt-assembly vision " + " ".join(shlex.quote(a) for a in _words(args))
    metadata = train(args.data, args.out, hours=args.hours, seed=args.seed, imgsz=args.imgsz,
                     batch=args.batch, command=command, runs_dir=args.runs,
                     progress=None if args.quiet else print_progress)
    info = metadata["training"]
    print(f"{args.out}: {info['epochs_run']} epochs in {info['training_s']:.0f} s, best epoch "
          f"{info['best_epoch']}: val mAP50 {info['val_mAP50']:.3f}, mAP50-95 "
          f"{info['val_mAP50_95']:.3f}")
    return 0


def cmd_vision_eval(args: argparse.Namespace) -> int:
    from ..vision.evaluate import evaluate, format_report

    if args.record and args.detector != "yolo_obb":
        raise UsageError("vision eval: --record stores yolo_obb results in its weights' metadata")
    report = evaluate(args.weights, args.images, args.seed, detector=args.detector,
                      confidence=args.confidence)
    print(format_report(report))
    if args.record:
        from ..vision.weights_file import DEFAULT_WEIGHTS, metadata_path, read_metadata

        weights = args.weights or DEFAULT_WEIGHTS
        target = metadata_path(weights)
        metadata = read_metadata(weights)  # bounded, strict, checked: the file evaluate loaded
        metadata["evaluation"] = {"command": "bt-assembly vision " + " ".join(
            shlex.quote(a) for a in _words(args)), **report}
        write_text(target, json.dumps(metadata, indent=1) + "\n")
        print(f"recorded in {target}")
    if args.json:
        write_text(args.json, json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0


def cmd_vision_draw(args: argparse.Namespace) -> int:
    from ..vision.dataset import draw_labels

    drawn = draw_labels(args.data, args.out, count=args.count)
    print(f"labels drawn on {len(drawn)} images in {args.out}")
    return 0


def add_parsers(subparsers) -> argparse.ArgumentParser:
    """Add ``vision`` and its actions to the main command's ``subparsers``."""
    p = subparsers.add_parser("vision", help="block-detection datasets, training, evaluation")
    vision = p.add_subparsers(dest="vision_command", required=True, metavar="ACTION")
    q = vision.add_parser("generate", help="render a YOLO-OBB dataset of wrist-camera images")
    q.add_argument("--out", required=True, metavar="DIR")
    q.add_argument("--images", type=positive_int, default=480, metavar="N")
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="S")
    q.add_argument("--val-fraction", type=fraction, default=1 / 6, metavar="F",
                   help="share of the images kept for validation (1/6)")
    q.add_argument("--draw", type=non_negative_int, default=8, metavar="K",
                   help="images to draw the labels on, in DIR/check (8)")
    q.add_argument("--quiet", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_vision_generate)
    q = vision.add_parser("train", help="train the YOLO-OBB block detector on a dataset")
    q.add_argument("--data", required=True, metavar="DIR", help="a 'vision generate' folder")
    q.add_argument("--out", required=True, metavar="FILE.pt",
                   help="weights to write (tensors only; metadata in FILE.json)")
    q.add_argument("--hours", type=positive_float, default=0.2,
                   help="wall-clock training budget in hours (0.2)")
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="S")
    q.add_argument("--imgsz", type=positive_int, default=320)
    q.add_argument("--batch", type=positive_int, default=16)
    q.add_argument("--runs", metavar="DIR", help="keep ultralytics' logs here (default: "
                   "a temporary folder)")
    q.add_argument("--quiet", action="store_true", help="no per-epoch lines")
    q.set_defaults(func=cmd_vision_train)
    q = vision.add_parser("eval", help="evaluate a block detector on fresh rendered scenes")
    q.add_argument("--weights", metavar="FILE.pt", help="yolo_obb weights (default: shipped)")
    q.add_argument("--detector", default="yolo_obb", choices=["yolo_obb", "oracle"])
    q.add_argument("--images", type=positive_int, default=200, metavar="N")
    q.add_argument("--seed", type=non_negative_int, default=1000, metavar="S",
                   help="scene seed; use one the training data did not (1000)")
    q.add_argument("--confidence", type=probability, default=0.25,
                   help="the detector's confidence threshold, 0 to 1 (0.25)")
    q.add_argument("--json", metavar="FILE", help="also write the report as JSON")
    q.add_argument("--record", action="store_true",
                   help="also store the report in the weights' metadata JSON")
    q.set_defaults(func=cmd_vision_eval)
    q = vision.add_parser("draw", help="draw a dataset's labels on some of its images")
    q.add_argument("--data", required=True, metavar="DIR")
    q.add_argument("--out", required=True, metavar="DIR")
    q.add_argument("--count", type=positive_int, default=8)
    q.set_defaults(func=cmd_vision_draw)
    return p


def run(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """Run a parsed ``vision`` action (``argv``: the words after ``vision``, for the record)."""
    args.argv = list(argv)
    return args.func(args)


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry point: ``main(["ACTION", ...])`` runs ``bt-assembly vision ACTION ...``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = ArgumentParser(prog="bt-assembly")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parsers(sub)
    args = parser.parse_args(["vision", *argv])
    try:
        return run(args, argv)
    except BtAssemblyError as error:
        print(one_line(f"bt-assembly: error: {error}"), file=sys.stderr)
        return error.exit_code

