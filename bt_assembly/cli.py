"""The ``bt-assembly`` command line.

Every user error (invalid tree file, unknown plugin, bad argument) prints one line per problem
to stderr and exits non-zero without a traceback. Exit codes: 0 success, 1 the tree failed,
2 invalid input, 3 the tick limit was reached.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn

from . import __version__
from .console import ConsolePrinter
from .errors import BtAssemblyError, Diagnostic, TreeError, UsageError, one_line
from .plugins import KINDS, Registry, load_registry
from .resources import resolve_tree
from .runlog import JsonlLog, replay_log
from .runner import EXIT_CODES, Runner
from .tree.builder import Substitution
from .tree.loader import load_tree
from .tree.reference import markdown
from .tree.schema import tree_schema


def _registry(args: argparse.Namespace) -> Registry:
    return load_registry(args.plugins)


def _print_error(error: BtAssemblyError, who: str) -> None:
    """Print ``error`` to stderr, a line per problem: a tree's diagnostics (each names its file,
    line and column), else ``WHO: MESSAGE``."""
    if isinstance(error, TreeError):
        for diagnostic in error.diagnostics:
            print(diagnostic, file=sys.stderr)
    else:
        print(one_line(f"{who}: {error}"), file=sys.stderr)


@contextlib.contextmanager
def _writing(path: str | Path) -> Iterator[None]:
    """Turn a failure to write the user's output file ``path`` into a UsageError naming it: a
    missing folder, a folder, a name too long, no permission, a format the writer does not know
    (ValueError: PIL's unknown file extension, or a NUL in the name)."""
    try:
        yield
    except (OSError, ValueError) as error:
        reason = error.strerror if isinstance(error, OSError) and error.strerror else error
        raise UsageError(f"{path}: cannot write: {reason}") from None


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to the user's output file ``path`` (UsageError when it cannot)."""
    with _writing(path):
        Path(path).write_text(text, encoding="utf-8")


def output_folder(path: str | Path) -> Path:
    """Create the user's output folder ``path`` before any work starts (UsageError when it
    cannot be), so a long campaign never fails at its first write."""
    with _writing(path):
        Path(path).mkdir(parents=True, exist_ok=True)
    return Path(path)


def plugin_problems(spec: Any, registry: Registry) -> list[Diagnostic]:
    """What the chosen plugins' own ``check(params)`` finds in a validated tree (a slip
    detector's weights file: missing, not a regular file, too large, of another detector, a
    value out of range), located at each choice in the tree file. A plugin factory opts in
    with a ``check(params) -> list[str]`` attribute, as fault types do (the loader calls
    theirs); the members of a composite (an ensemble's) are checked with their own factory's.
    """
    problems = []
    choices = [c for cs in spec.plugins.values() for c in cs]
    for choice in [*choices, *([spec.scene] if spec.scene is not None else [])]:
        factory = registry.get(choice.kind, choice.name).factory
        nested = getattr(factory, "MEMBERS", None)
        checks = [(f"{choice.role} member {i} '{m['name']}'",
                   registry.get(choice.kind, m["name"]).factory, m["params"])
                  for i, m in enumerate(choice.params.get(nested) or [] if nested else [])]
        checks.append((f"{choice.role} '{choice.name}'", factory, choice.params))
        for label, member_factory, params in checks:
            check = getattr(member_factory, "check", None)
            if not callable(check):
                continue
            try:
                found = list(check(params))
            except Exception as error:  # a plugin's check must not crash validate
                found = [f"its check failed: {type(error).__name__}: {error}"]
            location = choice.location
            problems += [Diagnostic(location.file, location.line, location.column,
                                    f"{label}: {problem}") for problem in found]
    return problems


def cmd_validate(args: argparse.Namespace) -> int:
    registry = _registry(args)
    failed = 0
    for argument in args.files:
        try:
            spec = load_tree(resolve_tree(argument), registry)
            problems = plugin_problems(spec, registry)
            if problems:
                raise TreeError(problems)
        except BtAssemblyError as error:
            failed += 1
            _print_error(error, argument)
            continue
        if not args.quiet:
            count = sum(1 for _ in spec.nodes())
            print(f"{argument}: ok ({count} nodes)")
    return 2 if failed else 0


def cmd_nodes(args: argparse.Namespace) -> int:
    catalogue = _registry(args).catalogue
    if args.json:
        print(json.dumps([t.to_dict() for t in catalogue], indent=2))
    elif args.markdown:
        print(markdown(catalogue), end="")
    else:
        for node_type in catalogue:
            print(f"{node_type.name}  [{node_type.kind.value}, {node_type.plugin}]  "
                  f"{node_type.summary}")
            for p in node_type.params:
                default = "required" if p.required else f"default {json.dumps(p.default)}"
                print(f"    {p.name}: {p.describe_type()}, {default} -- {p.description}")
            for label, keys in (("reads", node_type.reads), ("writes", node_type.writes)):
                for key in keys:
                    print(f"    {label} {key.describe()} -- {key.description}")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    text = json.dumps(tree_schema(_registry(args)), indent=2) + "\n"
    if args.out:
        write_text(args.out, text)
        print(f"wrote {args.out}")
    else:
        print(text, end="")
    return 0


def cmd_plugins(args: argparse.Namespace) -> int:
    registry = _registry(args)
    infos = sorted(registry.plugins.values(), key=lambda i: i.name)
    if args.json:
        print(json.dumps([i.to_dict() for i in infos], indent=2))
        return 0
    for info in infos:
        origin = f"{info.distribution} {info.version}".strip() or "in-process"
        print(f"{info.name}  ({origin})  {info.status}")
        if info.error:
            print(f"    error: {info.error}")
        for kind in KINDS:
            if info.provides.get(kind):
                print(f"    {kind}: {', '.join(sorted(info.provides[kind]))}")
    return 0


def _stepper(printer: ConsolePrinter):
    state = {"on": True}

    def step(record: dict[str, Any]) -> None:
        if not state["on"]:
            return
        try:
            input("[Enter] next tick, Ctrl-D to run to the end ")
        except EOFError:
            state["on"] = False
            printer.print()

    return step


def cmd_run(args: argparse.Namespace) -> int:
    if args.plot and not args.log:
        raise UsageError("--plot needs --log (the plot is drawn from the run log)")
    registry = _registry(args)
    spec = load_tree(resolve_tree(args.tree), registry)
    substitutions = [Substitution.parse(s) for s in args.substitute]
    printer = ConsolePrinter(verbose=args.verbose, quiet=args.quiet, unicode=not args.ascii,
                             color=sys.stdout.isatty())
    log = JsonlLog(args.log) if args.log else None
    observers: list[Any] = [printer, *([log] if log else [])]
    runner = Runner(spec, registry, seed=args.seed, substitutions=substitutions,
                    observers=observers)
    step = _stepper(printer) if args.step else None
    recorder = None
    if args.video:
        from .video import GifRecorder

        if spec.scene is None:
            raise UsageError("--video needs a tree with a scene")
        recorder = GifRecorder(every=10)
        pause = step

        def step(record: dict[str, Any]) -> None:
            recorder.capture(runner.context.world)
            if pause is not None:
                pause(record)

    if log is not None:
        log.open()  # an unwritable --log fails now, not after the run
    result = runner.run(args.max_ticks, step=step)
    if recorder is not None and recorder.frames:
        with _writing(args.video):
            video = recorder.save(args.video, speed=8.0)
        print(f"video: {video} ({len(recorder.frames)} frames, 8x real time)")
    if args.log:
        print(f"run log: {args.log}")
        if args.plot:
            from .runplot import plot_run

            try:
                print(f"plot: {plot_run(args.log, args.plot)}")
            except ValueError as error:
                raise UsageError(str(error)) from None
    return result.exit_code


def cmd_eval(args: argparse.Namespace) -> int:
    from .campaign import Campaign, run_campaign
    from .slip.datasets import ProgressBar

    tree = resolve_tree(args.tree)
    registry = _registry(args)
    spec = load_tree(tree, registry)  # a broken tree fails here, once, with its diagnostics
    if args.faults:
        return _eval_faults(args, tree, registry, spec)
    campaign = Campaign(str(tree), args.seed, args.episodes, args.push_target_m)
    out, workers = _campaign_outputs(
        args, f"runs/eval-{Path(tree).stem}-s{args.seed}-n{args.episodes}")
    progress = None if args.quiet else ProgressBar(unit="episodes")
    summary = run_campaign(campaign, out, workers=workers,
                           engine=args.engine, address=args.address,
                           overwrite=args.overwrite, plugins=args.plugins, progress=progress)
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
    from .campaign import _warn, local_workers
    from .records import check_file_writable, check_folder_writable

    workers = local_workers(args.workers, _warn) if args.engine == "local" else args.workers
    if args.json:
        check_file_writable(args.json)
    return check_folder_writable(args.out or default_out), workers


def _eval_faults(args: argparse.Namespace, tree: Path, registry: Registry, spec: Any) -> int:
    from .fault_campaign import markdown_table, run_fault_campaign
    from .faults.matrix import load_fault_matrix
    from .slip.datasets import ProgressBar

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


def cmd_plot(args: argparse.Namespace) -> int:
    from .runplot import plot_run

    try:
        print(f"wrote {plot_run(args.log, args.out)}")
    except ValueError as error:
        raise UsageError(str(error)) from None
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    """Print a run log again, bounded (:func:`~bt_assembly.runlog.replay_log`); exit with the
    run's exit code, or 2 for a log that is empty, a header alone or without its end record."""
    def printer(stream: Any) -> ConsolePrinter:
        return ConsolePrinter(stream, verbose=args.verbose, quiet=args.quiet,
                              unicode=not args.ascii, color=sys.stdout.isatty())

    return replay_log(args.log, printer, sys.stdout, EXIT_CODES)


def cmd_scene_list(args: argparse.Namespace) -> int:
    registry = _registry(args)
    for name in registry.names("scenes"):
        entry = registry.get("scenes", name)
        print(f"{name}  ({entry.plugin})  {entry.summary}")
        for param in entry.params or ():
            default = "required" if param.required else f"default {json.dumps(param.default)}"
            print(f"    {param.name}: {param.describe_type()}, {default} -- {param.description}")
    return 0


def _world(args: argparse.Namespace, name: str):
    entry = _registry(args).get("scenes", name)
    return entry.factory()


def cmd_scene_render(args: argparse.Namespace) -> int:
    from PIL import Image

    world = _world(args, args.name)
    try:
        world.reset(args.seed)
        image = Image.fromarray(world.camera(args.camera, args.width, args.height).rgb)
        out = Path(args.out)
        with _writing(out):
            out.parent.mkdir(parents=True, exist_ok=True)
            image.save(out)
    finally:
        world.close()
    print(f"wrote {out} ({args.width}x{args.height}, camera {args.camera}, seed {args.seed})")
    return 0


def cmd_scene_record(args: argparse.Namespace) -> int:
    from .sim.scripted import run_scripted_assembly
    from .sim.world import AssemblyWorld
    from .video import GifRecorder

    recorder = GifRecorder(args.camera, args.every, args.width, args.height)
    world = AssemblyWorld(randomize=False)
    try:
        result = run_scripted_assembly(args.seed, world=world, on_period=recorder.capture)
    finally:
        world.close()
    with _writing(args.out):
        out = recorder.save(args.out, args.speed)
    print(f"wrote {out}: {len(recorder.frames)} frames of the scripted task, {args.speed:g}x "
          f"real time; gentle push slipped {result.gentle_slip_m * 1000:.0f} mm, firm push "
          f"moved the heavy object {result.firm_heavy_m * 1000:.0f} mm")
    return 0


def cmd_scene_calibrate_grip(args: argparse.Namespace) -> int:
    from .sim.calibration import calibrate_grip

    table = calibrate_grip(args.seed)
    print(f"{'command opening (mm)':>21} {'closure past contact (mm)':>26} {'grip force (N)':>15}")
    for row in table:
        print(f"{row.command_opening_mm:21.1f} {row.closure_mm:26.1f} "
              f"{row.force_n:9.2f} ± {row.force_std_n:.2f}")
    if args.json:
        write_text(args.json, json.dumps([r.to_dict() for r in table], indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0


def cmd_slip_generate(args: argparse.Namespace) -> int:
    from .slip.datasets import ProgressBar, generate_rig_dataset
    from .slip.experimental import generate_experimental_dataset

    progress = None if args.quiet else ProgressBar(
        unit="episodes" if args.kind == "task" else "cases")
    if args.kind == "task":
        from .slip.task_data import generate_task_dataset, load_task_dataset

        seed = args.seed or 10000
        generate_task_dataset(args.out, seed, args.episodes, workers=args.workers or
                              (os.cpu_count() or 1), tugs=args.tugs, progress=progress)
        kept = load_task_dataset(args.out).manifest["kept"]
        total = (4 if args.tugs else 2) * args.episodes
        variants = "gentle and firm, each also tugged" if args.tugs else "gentle and firm"
        print(f"{args.out}: {len(kept)} of {total} episodes reached their push (seeds "
              f"{seed}-{seed + total // 2 - 1}, {variants})")
        return 0
    if args.kind == "rig":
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


def cmd_slip_train(args: argparse.Namespace) -> int:
    from .slip.training import NO_AUGMENTATION, train_detector

    registry = _registry(args)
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
    from .slip.report import build_report

    build_report(args.rig, args.experimental, args.out, seed=args.seed, epochs=args.epochs,
                 quick=args.quick, progress=None if args.quiet else print)
    print(f"wrote {args.out}/report.md, report.json and fig6_lstm.png")
    return 0


def _display_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--verbose", action="store_true",
                        help="draw the tree on every tick, not only when a status changed")
    parser.add_argument("--quiet", action="store_true", help="print events and the outcome only")
    parser.add_argument("--ascii", action="store_true", help="ascii symbols instead of unicode")


# -- argument types: each rejects what its options cannot mean, with argparse's one-line error --


def non_negative_int(text: str) -> int:
    """An integer >= 0 (seeds, counts, ``--workers``' 0 = every core)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {value}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (sizes, episodes, epochs)."""
    value = non_negative_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError("expected a positive integer, got 0")
    return value


def _finite_float(text: str) -> float:
    """A finite number: argparse's ``float`` would also take nan, inf and 1e309."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (a speed-up, a distance, a time budget)."""
    value = _finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def fraction(text: str) -> float:
    """A share strictly between 0 and 1 (``--val-fraction``: both parts must keep images)."""
    value = _finite_float(text)
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"expected a number between 0 and 1 (exclusive), "
                                         f"got {text!r}")
    return value


def probability(text: str) -> float:
    """A number from 0 to 1 (``--confidence``)."""
    value = _finite_float(text)
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"expected a number from 0 to 1, got {text!r}")
    return value


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser with its error kept on one line, and ``--`` refused as an option's value.

    Subparsers are of the same class (``add_subparsers`` makes them of its parser's class), the
    ``vision`` ones included.
    """

    def error(self, message: str) -> NoReturn:
        # argparse quotes argv words as given ("unrecognized arguments: ...", types' messages)
        super().error(one_line(message))

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> Any:
        # CPython < 3.11.8 (gh-109475) drops the explicit value "--" of "--seed=--" and keeps an
        # unconverted [] ("--plugins=--" then crashed); refused on every version alike
        if action.option_strings and "--" in arg_strings:
            raise argparse.ArgumentError(action, "expected a value, got '--'")
        return super()._get_values(action, arg_strings)


def make_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(
        prog="bt-assembly",
        description="Behavior trees for autonomous robot assembly with slip-aware grasping.",
    )
    parser.add_argument("--version", action="version", version=f"bt-assembly {__version__}")
    parser.add_argument("--plugins", metavar="NAMES", default=None,
                        help="comma-separated plugins to load ('builtin' = bt-assembly's own); "
                        "default: $BT_ASSEMBLY_PLUGINS, else all installed")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("validate", help="check tree files; exit 2 if any is invalid")
    p.add_argument("files", nargs="+", metavar="FILE", help="tree files or built-in tree names")
    p.add_argument("--quiet", action="store_true", help="print problems only")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("nodes", help="list the node types with their parameters")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--json", action="store_true", help="machine-readable")
    group.add_argument("--markdown", action="store_true", help="the README's reference section")
    p.set_defaults(func=cmd_nodes)

    p = sub.add_parser("schema", help="write the JSON Schema of tree files")
    p.add_argument("--out", metavar="FILE", help="write here instead of stdout")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("plugins", help="list plugins, what they provide, and broken ones")
    p.add_argument("--json", action="store_true", help="machine-readable")
    p.set_defaults(func=cmd_plugins)

    p = sub.add_parser("run", help="run a tree tick by tick")
    p.add_argument("tree", metavar="TREE", help="a tree file or a built-in tree name")
    p.add_argument("--max-ticks", type=non_negative_int, default=10_000, metavar="N",
                   help="stop with exit code 3 after N ticks (default 10000)")
    p.add_argument("--seed", type=non_negative_int, default=0, metavar="N", help="episode seed")
    p.add_argument("--step", action="store_true", help="wait for Enter between ticks")
    p.add_argument("--log", metavar="PATH", help="write the JSONL run log here")
    p.add_argument("--video", metavar="FILE.gif",
                   help="film the run from the overview camera (a frame every 0.5 s)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="with --log: draw the paper's Fig. 9 (force, TCP y, slip flag, phases)")
    p.add_argument("--substitute", action="append", default=[], metavar="PATTERN=STATUS",
                   help="replace nodes whose path matches the glob by scripted statuses, "
                   "e.g. '*/push=failure,success' (repeatable)")
    _display_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("scene", help="list, render and calibrate the simulated scenes")
    scene = p.add_subparsers(dest="scene_command", required=True, metavar="ACTION")
    q = scene.add_parser("list", help="the registered scenes and their parameters")
    q.set_defaults(func=cmd_scene_list)
    q = scene.add_parser("render", help="render a camera of a freshly reset scene to PNG")
    q.add_argument("name", metavar="NAME", help="a scene name (see 'scene list')")
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="N")
    q.add_argument("--camera", default="overview", help="overview, wrist, or a camera name")
    q.add_argument("--width", type=positive_int, default=640)
    q.add_argument("--height", type=positive_int, default=480)
    q.add_argument("--out", required=True, metavar="FILE.png")
    q.set_defaults(func=cmd_scene_render)
    q = scene.add_parser("record", help="record the scripted assembly task to an animated GIF")
    q.add_argument("--seed", type=non_negative_int, default=1, metavar="N")
    q.add_argument("--camera", default="overview", help="overview, wrist, or a camera name")
    q.add_argument("--every", type=positive_int, default=4, metavar="K",
                   help="one frame every K control periods (default 4: 5 frames/s simulated)")
    q.add_argument("--speed", type=positive_float, default=4.0,
                   help="playback speed-up (default 4)")
    q.add_argument("--width", type=positive_int, default=320)
    q.add_argument("--height", type=positive_int, default=240)
    q.add_argument("--out", required=True, metavar="FILE.gif")
    q.set_defaults(func=cmd_scene_record)
    q = scene.add_parser("calibrate-grip",
                         help="measure grip force against the gripper's position command")
    q.add_argument("--seed", type=non_negative_int, default=0, metavar="N")
    q.add_argument("--json", metavar="FILE", help="also write the table as JSON")
    q.set_defaults(func=cmd_scene_calibrate_grip)

    p = sub.add_parser("slip", help="slip datasets and detector training")
    slip = p.add_subparsers(dest="slip_command", required=True, metavar="ACTION")
    q = slip.add_parser("generate", help="generate a slip dataset")
    q.add_argument("kind", choices=["rig", "xarm", "task"],
                   help="rig: the paper's 3000-case simulated grid; xarm: the 'experimental' "
                   "set (100 slip instances on the xArm scene); task: the push phase of "
                   "recorded gentle- and firm-grip task episodes, with the 2 s before it")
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
                   help="rig, xarm: replace a dataset of other parameters found in --out")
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
    q.set_defaults(func=cmd_slip_report)

    from .vision.cli import add_parser as add_vision_parser

    add_vision_parser(sub)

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
    p.add_argument("--out", metavar="DIR", help="campaign folder (resumable; locked while a "
                   "campaign runs in it; records are never deleted)")
    p.add_argument("--overwrite", action="store_true",
                   help="start the campaign again (deletes the folder's records)")
    p.add_argument("--json", metavar="FILE", help="also write the summary here")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("plot", help="draw the paper's Fig. 9 from a run log")
    p.add_argument("log", metavar="LOG", help="a run log written by 'run --log'")
    p.add_argument("--out", required=True, metavar="FILE.png")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("replay", help="print a run again from its JSONL log")
    p.add_argument("log", metavar="LOG", help="a run log written by 'run --log'")
    _display_options(p)
    p.set_defaults(func=cmd_replay)
    return parser


def _print_anything() -> None:
    """Let stdout and stderr print any text. A strict encoder (stdout in most UTF-8 locales)
    raises UnicodeEncodeError on the surrogate escapes that undecodable bytes in a file name
    become, or on a lone surrogate from a log's JSON, after the work is done; they are written
    backslash-escaped instead, as Python's stderr writes them."""
    for stream in (sys.stdout, sys.stderr):
        if getattr(stream, "errors", None) == "strict" and hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``bt-assembly`` command."""
    _print_anything()
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except BtAssemblyError as error:
        _print_error(error, "bt-assembly: error")
        return error.exit_code
    except KeyboardInterrupt:
        print("bt-assembly: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
