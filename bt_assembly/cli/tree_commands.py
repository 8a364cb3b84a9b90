"""``bt-assembly validate|nodes|schema|plugins|run``: the commands on trees and the plugins
that declare their vocabulary.

``validate`` also runs each chosen plugin's own ``check(params)`` (:func:`plugin_problems`);
``run`` ticks a tree with the console printer, an optional run log, video and plot.
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import threading
from pathlib import Path
from typing import Any

from ..console import ConsolePrinter
from ..errors import BtAssemblyError, Diagnostic, TreeError, UsageError, available
from ..plugins import KINDS, Registry, nested_params
from ..resources import builtin_trees, resolve_tree
from ..runlog import JsonlLog
from ..runner import Runner
from ..tree.builder import Substitution, load_substitutions
from ..tree.loader import load_tree
from ..tree.reference import markdown
from ..tree.schema import tree_schema
from .args import (
    chosen_registry,
    display_options,
    non_negative_int,
    port_number,
    positive_float,
    print_error,
    write_text,
    writing,
)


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
        checks = [(f"{choice.role} {'member' if nested == 'members' else nested} {i} "
                   f"'{m['name']}'", registry.get(choice.kind, m["name"]).factory, m["params"])
                  for nested in nested_params(factory)
                  for i, m in enumerate(choice.params.get(nested) or [])]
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
    registry = chosen_registry(args)
    failed = 0
    for argument in args.files:
        try:
            spec = load_tree(resolve_tree(argument), registry)
            problems = plugin_problems(spec, registry)
            if problems:
                raise TreeError(problems)
        except BtAssemblyError as error:
            failed += 1
            print_error(error, argument)
            continue
        if not args.quiet:
            count = sum(1 for _ in spec.nodes())
            print(f"{argument}: ok ({count} nodes)")
    return 2 if failed else 0


def cmd_nodes(args: argparse.Namespace) -> int:
    registry = chosen_registry(args)
    if args.kind != "nodes":
        return _print_plugins_of(registry, args.kind, args.json or args.markdown)
    catalogue = registry.catalogue
    if args.json:
        print(json.dumps([t.to_dict() for t in catalogue], indent=2))
    elif args.markdown:
        print(markdown(catalogue), end="")
    else:
        for node_type in catalogue:
            print(f"{node_type.name}  [{node_type.kind.value}, {node_type.plugin}]  "
                  f"{node_type.summary}")
            for p in node_type.params:
                print(f"    {p.describe()}")
            for label, keys in (("reads", node_type.reads), ("writes", node_type.writes)):
                for key in keys:
                    print(f"    {label} {key.describe()} -- {key.description}")
    return 0


def _print_plugins_of(registry: Registry, kind: str, as_json: bool) -> int:
    """``nodes --kind KIND``: each plugin of ``kind`` with the parameters a tree file may give
    it (``params:`` of its choice in ``plugins:``, ``scene:`` or ``faults:``)."""
    entries = [registry.get(kind, name) for name in registry.names(kind)]
    if as_json:
        print(json.dumps([{"name": e.name, "kind": kind, "plugin": e.plugin,
                           "summary": e.summary,
                           "params": None if e.params is None else [p.to_dict()
                                                                    for p in e.params]}
                          for e in entries], indent=2))
        return 0
    for entry in entries:
        print(f"{entry.name}  [{kind}, {entry.plugin}]  {entry.summary}")
        if entry.params is None:
            print("    (declares no parameters: they are not checked before it starts)")
        for p in entry.params or ():
            print(f"    {p.describe()}")
    return 0


def cmd_trees(args: argparse.Namespace) -> int:
    """``trees [list]``: the built-in trees with their descriptions; ``trees show NAME``: one
    tree file's text (to copy and change: ``include: builtin:NAME`` uses it as it is)."""
    import yaml

    trees = builtin_trees()
    if args.action == "show":
        if not args.name:
            raise UsageError(f"trees show needs a tree name; {available(trees)}")
        print(resolve_tree(f"builtin:{args.name}").read_text(encoding="utf-8"), end="")
        return 0
    width = max((len(name) for name in trees), default=0)
    for name, path in trees.items():
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        description = data.get("description", "") if isinstance(data, dict) else ""
        print(f"{name:<{width}}  {description}")
    return 0


def cmd_draw(args: argparse.Namespace) -> int:
    """``draw TREE --out FILE``: the tree as DOT (``.dot``), or rendered by Graphviz (``.svg``,
    ``.png``, ``.pdf``) when its ``dot`` program is installed."""
    import shutil
    import subprocess

    from ..tree.drawing import tree_dot

    registry = chosen_registry(args)
    spec = load_tree(resolve_tree(args.tree), registry)
    text = tree_dot(spec, registry.catalogue)
    suffix = Path(args.out).suffix.lower() if args.out else ".dot"
    if suffix in ("", ".dot", ".gv"):
        return _write_or_print(args.out, text)
    if suffix not in (".svg", ".png", ".pdf"):
        raise UsageError(f"draw: cannot write '{suffix}' files; use .dot, .svg, .png or .pdf")
    dot = shutil.which("dot")
    if dot is None:
        raise UsageError(f"draw: rendering {suffix} needs Graphviz's 'dot' program, which is not "
                         f"installed; write the DOT text instead (--out "
                         f"{Path(args.out).with_suffix('.dot')})")
    with writing(args.out):
        rendered = subprocess.run([dot, f"-T{suffix[1:]}", "-o", str(args.out)], input=text,
                                  text=True, capture_output=True, timeout=60, check=False)
    if rendered.returncode != 0:
        raise UsageError(f"draw: dot failed: {rendered.stderr.strip()[:200]}")
    print(f"wrote {args.out}")
    return 0


def _write_or_print(out: str | None, text: str) -> int:
    """Write ``text`` to ``out`` (and say so), or print it when no file is named."""
    if out:
        write_text(out, text)
        print(f"wrote {out}")
    else:
        print(text, end="")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    return _write_or_print(args.out, json.dumps(tree_schema(chosen_registry(args)),
                                                indent=2) + "\n")


def cmd_plugins(args: argparse.Namespace) -> int:
    registry = chosen_registry(args)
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


#: Longest value text ``--step`` prints for one blackboard key.
MAX_SHOWN_VALUE = 100


def _shown(value: Any) -> str:
    text = json.dumps(value, default=str) if not isinstance(value, str) else value
    return text if len(text) <= MAX_SHOWN_VALUE else text[:MAX_SHOWN_VALUE - 3] + "..."


def _stepper(printer: ConsolePrinter, initial: dict[str, Any], watch: list[str],
             answers: queue.Queue[str] | None = None):
    """``--step``: after each tick a header (tick, time, the root's status), the blackboard
    keys the tick changed (or the ``--watch`` keys, every tick), then a prompt: Enter for the
    next tick, ``b`` for the whole blackboard, ``c`` (or Ctrl-D) to run to the end. With
    ``answers`` (``--view``), the answers come from that queue: the terminal's lines (a thread
    reads them) and the page's "next tick" button."""
    state = {"on": True}
    board = dict(initial)
    if answers is not None:
        def read_terminal() -> None:
            for line in sys.stdin:
                answers.put(line.strip())
            answers.put("c")

        threading.Thread(target=read_terminal, daemon=True, name="step-answers").start()

    def ask() -> str:
        prompt = "[Enter] next tick, b: blackboard, c: run to the end "
        if answers is None:
            return input(prompt).strip()
        print(prompt + "(or the page's next tick)", flush=True)
        return answers.get()

    def step(record: dict[str, Any]) -> None:
        changed = record.get("blackboard", {})
        board.update(changed)
        if not state["on"]:
            return
        print(f"-- tick {record.get('tick')}  t = {record.get('time_s', 0.0):.2f} s  "
              f"root: {record.get('status')}")
        for key in watch or sorted(changed):
            print(f"   {key} = {_shown(board[key]) if key in board else '(not set)'}")
        while True:
            try:
                answer = ask()
            except EOFError:
                answer = "c"
                printer.print()
            if answer == "b":
                for key in sorted(board):
                    print(f"   {key} = {_shown(board[key])}")
                continue
            if answer == "c":
                state["on"] = False
            return

    return step


def cmd_run(args: argparse.Namespace) -> int:
    if args.plot and not args.log:
        raise UsageError("--plot needs --log (the plot is drawn from the run log)")
    registry = chosen_registry(args)
    spec = load_tree(resolve_tree(args.tree), registry)
    substitutions = [*(load_substitutions(args.substitutions) if args.substitutions else []),
                     *(Substitution.parse(s) for s in args.substitute)]
    printer = ConsolePrinter(verbose=args.verbose, quiet=args.quiet, unicode=not args.ascii,
                             color=sys.stdout.isatty())
    log = JsonlLog(args.log) if args.log else None
    observers: list[Any] = [printer, *([log] if log else [])]
    runner = Runner(spec, registry, seed=args.seed, substitutions=substitutions,
                    observers=observers)
    if args.watch and not args.step:
        raise UsageError("--watch needs --step (it prints the keys at each paused tick)")
    watch = [k.strip() for k in (args.watch or "").split(",") if k.strip()]
    answers: queue.Queue[str] | None = queue.Queue() if args.view and args.step else None
    step = _stepper(printer, spec.blackboard, watch, answers) if args.step else None
    recorder = None
    if args.video:
        from ..video import GifRecorder

        if spec.scene is None:
            raise UsageError("--video needs a tree with a scene")
        recorder = GifRecorder(every=10)
        pause = step

        def step(record: dict[str, Any]) -> None:
            recorder.capture(runner.context.world)
            if pause is not None:
                pause(record)

    frames = None
    if args.frames is not None:
        from ..video import FrameRecorder

        if not args.log or spec.scene is None:
            raise UsageError("--frames needs --log and a tree with a scene (the frames are "
                             "saved beside the log)")
        with writing(args.log):
            frames = FrameRecorder(args.log, every=max(1, round(args.frames /
                                                                spec.tick_period_s)))
        before_frames = step

        def step(record: dict[str, Any]) -> None:
            frames.capture(runner.context.world, record["tick"])
            if before_frames is not None:
                before_frames(record)

    if log is not None:
        log.open()  # an unwritable --log fails now, not after the run
    viewer = _live_viewer(runner, args.view_port, answers) if args.view else None
    try:
        result = runner.run(args.max_ticks, step=step)
    except BaseException:
        if viewer is not None:
            viewer.stop()
        raise
    if recorder is not None and recorder.frames:
        with writing(args.video):
            video = recorder.save(args.video, speed=8.0)
        print(f"video: {video} ({len(recorder.frames)} frames, 8x real time)")
    if args.log:
        print(f"run log: {args.log}")
        if frames is not None:
            print(f"frames: {frames.saved} in {frames.folder}")
        if args.plot:
            from ..runplot import plot_run

            try:
                print(f"plot: {plot_run(args.log, args.plot)}")
            except ValueError as error:
                raise UsageError(str(error)) from None
    if viewer is not None:
        print(f"the run ended ({result.outcome}); the viewer stays at {viewer.url} until Ctrl-C",
              flush=True)
        viewer.wait()
    return result.exit_code


def _live_viewer(runner: Any, port: int, answers: queue.Queue[str] | None) -> Any:
    """``run --view``: the viewer of this run, serving while it goes on (with ``answers``, the
    page's "next tick" button answers ``--step``'s prompt)."""
    from ..viewer.server import LiveRun, ViewerServer

    live = LiveRun(answers)
    runner.observers.append(live)
    try:
        server = ViewerServer(live=live, port=port).start()
    except OSError as error:
        raise UsageError(f"--view: cannot serve on 127.0.0.1:{port}: {error.strerror}") \
            from None
    print(f"bt-assembly viewer: {server.url} (follows the run)", flush=True)
    return server


def add_parsers(sub) -> None:
    """Add ``validate``, ``nodes``, ``schema``, ``plugins`` and ``run`` to ``sub``, the main
    command's subparsers."""
    p = sub.add_parser("validate", help="check tree files; exit 2 if any is invalid")
    p.add_argument("files", nargs="+", metavar="FILE", help="tree files or built-in tree names")
    p.add_argument("--quiet", action="store_true", help="print problems only")
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser("nodes", help="list the node types (or another plugin kind) with their "
                                     "parameters")
    p.add_argument("--kind", choices=KINDS, default="nodes",
                   help="what to list: node types (default), or the plugins of another kind "
                        "(slip_detectors, slip_aggregators, block_detectors for vision, scenes, "
                        "observers, faults) with the parameters a tree file may give them")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--json", action="store_true", help="machine-readable")
    group.add_argument("--markdown", action="store_true", help="the README's reference section")
    p.set_defaults(func=cmd_nodes)

    p = sub.add_parser("trees", help="list the built-in trees, or show one's file")
    p.add_argument("action", nargs="?", choices=("list", "show"), default="list")
    p.add_argument("name", nargs="?", help="the tree to show")
    p.set_defaults(func=cmd_trees)

    p = sub.add_parser("draw", help="draw a tree as a graph (DOT, or SVG/PNG with Graphviz)")
    p.add_argument("tree", metavar="TREE", help="a tree file or a built-in tree name")
    p.add_argument("--out", metavar="FILE", help="tree.dot (default: DOT on stdout), or "
                   ".svg/.png/.pdf rendered by Graphviz's dot")
    p.set_defaults(func=cmd_draw)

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
    p.add_argument("--step", action="store_true",
                   help="pause after every tick: its time, status and changed blackboard keys; "
                        "Enter: next tick, b: the whole blackboard, c: run to the end")
    p.add_argument("--watch", metavar="KEYS",
                   help="with --step: comma-separated blackboard keys printed at every tick")
    p.add_argument("--log", metavar="PATH", help="write the JSONL run log here")
    p.add_argument("--view", action="store_true",
                   help="show the run in a local web page while it goes on (bt-assembly view); "
                   "after the run the page stays up until Ctrl-C")
    p.add_argument("--view-port", type=port_number, default=0, metavar="N",
                   help="with --view: the port on 127.0.0.1 (default: a free one)")
    p.add_argument("--frames", type=positive_float, default=None, metavar="SECONDS",
                   help="with --log: save the overview and wrist frames every SECONDS of "
                   "simulated time beside the log (LOG.frames/), where bt-assembly view shows "
                   "them")
    p.add_argument("--video", metavar="FILE.gif",
                   help="film the run from the overview camera (a frame every 0.5 s)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="with --log: draw the paper's Fig. 9 (force, TCP y, slip flag, phases)")
    p.add_argument("--substitutions", metavar="FILE",
                   help="substitution rules from a YAML file (substitutions: [{pattern, "
                        "script, writes}]); a rule's writes are set on the blackboard each time "
                        "its scripted leaf succeeds")
    p.add_argument("--substitute", action="append", default=[], metavar="PATTERN=STATUS",
                   help="replace nodes whose path matches the glob by scripted statuses, "
                   "e.g. '*/push=failure,success' (repeatable)")
    display_options(p)
    p.set_defaults(func=cmd_run)

