"""Build the py_trees tree from a validated :class:`~bt_assembly.tree.spec.TreeSpec`.

Two things happen on the way, both at build time:

- *Substitution* (``--substitute PATTERN=SCRIPT``, like BehaviorTree.CPP's substitution rules):
  a node whose path matches the glob is replaced, subtree and all, by a
  :class:`~bt_assembly.tree.scripted.Scripted` leaf that plays the given statuses, so a
  tree's logic can be tested without the simulator; rules from a file
  (``--substitutions FILE``, :func:`load_substitutions`) may also write the blackboard keys
  the replaced node would have written.
- *Remapping*: a node's ``remap`` (fixed key -> other key) re-registers those keys on the
  node's blackboard clients with py_trees' own ``remap_to``, so the node's code still says
  ``blocks`` while the value lives under ``red_blocks``.
- *Fault containment*: every node's ``initialise``, ``update`` and ``terminate`` are guarded, so
  an exception inside a behaviour (a plugin's included) makes that node FAILURE, records the
  node path and the error as a ``fault`` event, and never crashes the runner.
"""

from __future__ import annotations

import fnmatch
import logging
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import py_trees
from py_trees.common import Status

from ..context import RunContext
from ..errors import UsageError, print_traceback
from ..plugins import Registry
from ..vocabulary.catalogue import BuildRequest
from ..vocabulary.params import KEY_PATTERN
from .conditioned import attach_conditions
from .scripted import Scripted, parse_script
from .spec import NodeSpec, TreeSpec

logger = logging.getLogger("bt_assembly.tree")

#: The largest substitutions file read, in bytes.
MAX_SUBSTITUTIONS_BYTES = 1_000_000


@dataclass
class Substitution:
    """Replace nodes whose path matches ``pattern`` (a glob) by a scripted leaf that plays
    ``script`` and, each time it returns SUCCESS, writes ``writes`` to the blackboard (what
    the node it stands in for would have written: ``find_blocks`` writes ``blocks``)."""

    pattern: str
    script: str
    writes: dict[str, Any] = field(default_factory=dict)
    matched: list[str] = field(default_factory=list)

    @classmethod
    def parse(cls, text: str) -> Substitution:
        """Parse ``PATTERN=SCRIPT``, e.g. ``*/push=failure,success``.

        Raises:
            UsageError: when the text is malformed or the script invalid.
        """
        pattern, sep, script = text.rpartition("=")
        if not sep or not pattern or not script:
            raise UsageError(f"--substitute expects PATTERN=STATUS, got {text!r}")
        try:
            parse_script(script)
        except ValueError as error:
            raise UsageError(f"--substitute {text!r}: {error}") from None
        return cls(pattern, script)

    def matches(self, path: str) -> bool:
        return fnmatch.fnmatchcase(path, self.pattern)


#: The top-level key of a substitutions file (``--substitutions FILE``).
SUBSTITUTIONS_KEY = "substitutions"
#: The keys of one rule in it.
RULE_KEYS = ("pattern", "script", "writes")


def load_substitutions(path: str | Path) -> list[Substitution]:
    """The rules of a substitutions file (YAML, BehaviorTree.CPP's substitution rules as a
    file)::

        substitutions:
          - {pattern: "*/find_blocks", script: success, writes: {blocks: {...}}}
          - {pattern: "*/push", script: "running*2,failure"}

    Raises:
        UsageError: one line naming the file and the rule (unreadable, not YAML, a rule
            without a pattern or with a bad script, an invalid blackboard key).
    """
    import yaml

    from ..files import FileRefused, read_bounded

    try:
        text = read_bounded(Path(path), MAX_SUBSTITUTIONS_BYTES, "substitutions file")
        data = yaml.safe_load(text.decode("utf-8"))
    except FileRefused as error:
        raise UsageError(f"{path}: cannot read the substitutions file: {error.reason}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise UsageError(f"{path}: not a YAML substitutions file: "
                         f"{str(error).splitlines()[0]}") from None
    rules = data.get(SUBSTITUTIONS_KEY) if isinstance(data, dict) else None
    if not isinstance(rules, list):
        raise UsageError(f"{path}: a substitutions file is a mapping with "
                         f"'{SUBSTITUTIONS_KEY}:', a list of rules ({', '.join(RULE_KEYS)})")
    out = []
    for index, rule in enumerate(rules):
        where = f"{path}: substitution {index + 1}"
        if not isinstance(rule, dict) or not isinstance(rule.get("pattern"), str) \
                or not isinstance(rule.get("script"), str):
            raise UsageError(f"{where}: a rule is a mapping with a 'pattern' and a 'script' "
                             f"(strings)")
        unknown = [k for k in rule if k not in RULE_KEYS]
        if unknown:
            raise UsageError(f"{where}: unknown key '{unknown[0]}'; a rule has "
                             f"{', '.join(RULE_KEYS)}")
        writes = rule.get("writes") or {}
        if not isinstance(writes, dict):
            raise UsageError(f"{where}: 'writes' maps blackboard keys to values")
        problems = Scripted.check({"script": rule["script"]})
        bad = [k for k in writes if not isinstance(k, str) or not KEY_PATTERN.match(k)]
        if problems or bad:
            raise UsageError(f"{where}: "
                             + (problems[0] if problems else f"invalid blackboard key {bad[0]!r}"
                                " in 'writes'"))
        out.append(Substitution(rule["pattern"], rule["script"], writes))
    return out


@dataclass
class BuiltTree:
    """A built tree and how to find its nodes.

    Attributes:
        root: the py_trees root behaviour.
        nodes: path -> behaviour, in depth-first order.
        shapes: path -> display shape (see :mod:`bt_assembly.display`).
        depths: path -> depth below the root.
    """

    root: py_trees.behaviour.Behaviour
    nodes: dict[str, py_trees.behaviour.Behaviour]
    shapes: dict[str, str]
    depths: dict[str, int]

    def skeleton(self) -> list[dict[str, Any]]:
        """The tree's shape for the run log (enough to draw the tree again in a replay)."""
        return [
            {"path": path, "name": node.name, "depth": self.depths[path],
             "shape": self.shapes[path]}
            for path, node in self.nodes.items()
        ]


def shape_of(behaviour: py_trees.behaviour.Behaviour) -> str:
    """The py_trees display symbol key of a behaviour (``sequence_with_memory``, ...)."""
    if isinstance(behaviour, py_trees.composites.Parallel):
        return "parallel"
    if isinstance(behaviour, py_trees.decorators.Decorator):
        return "decorator"
    if isinstance(behaviour, py_trees.composites.Sequence):
        return "sequence_with_memory" if behaviour.memory else "sequence_without_memory"
    if isinstance(behaviour, py_trees.composites.Selector):
        return "selector_with_memory" if behaviour.memory else "selector_without_memory"
    return "behaviour"


def raised_in(error: BaseException, services: dict[str, Any]) -> str:
    """The role of the plugin instance (``slip_detector``, ``vision``...) whose module raised
    ``error`` deepest in its traceback, or "" when none of them did."""
    modules = {type(service).__module__: role for role, service in services.items()}
    role, tb = "", error.__traceback__
    while tb is not None:
        role = modules.get(tb.tb_frame.f_globals.get("__name__", ""), role)
        tb = tb.tb_next
    return role


def _guard(behaviour: py_trees.behaviour.Behaviour, path: str, context: RunContext,
           plugin: str = "") -> None:
    """Turn exceptions in ``behaviour``'s lifecycle methods into FAILURE and a fault event,
    which names the plugin of the node type and, when the exception came from a plugin the
    node uses (a slip detector, the vision), that plugin's role."""
    initialise, update, terminate = behaviour.initialise, behaviour.update, behaviour.terminate
    faulted = [False]

    def record(phase: str, error: Exception) -> None:
        print_traceback(error, f"{path}: exception in {phase}")
        message = f"{type(error).__name__}: {error}".splitlines()[0]
        role = raised_in(error, context.services)
        culprit = f" (raised in the {role} plugin)" if role else ""
        behaviour.feedback_message = f"fault in {phase}: {message}{culprit}"
        logger.error("%s: exception in %s: %s%s", path, phase, message, culprit)
        context.record(path, "fault", f"exception in {phase}: {message}{culprit}", phase=phase,
                       error=type(error).__name__, plugin=plugin,
                       **({"raised_in": role} if role else {}))

    def guarded_initialise() -> None:
        faulted[0] = False
        try:
            initialise()
        except Exception as error:
            faulted[0] = True
            record("initialise", error)

    def guarded_update() -> Status:
        if faulted[0]:
            return Status.FAILURE
        try:
            status = update()
        except Exception as error:
            faulted[0] = True
            record("update", error)
            return Status.FAILURE
        if not isinstance(status, Status):
            record("update", TypeError(f"update() returned {status!r}, not a Status"))
            return Status.FAILURE
        return status

    def guarded_terminate(new_status: Status) -> None:
        try:
            terminate(new_status)
        except Exception as error:
            record("terminate", error)

    behaviour.initialise = guarded_initialise
    behaviour.update = guarded_update
    behaviour.terminate = guarded_terminate


def remap_keys(behaviour: py_trees.behaviour.Behaviour, remap: dict[str, str],
                path: str) -> None:
    """Make ``behaviour`` keep each key of ``remap`` under the key it maps to.

    Raises:
        UsageError: when the node's blackboard clients register no such key (a node type that
            declares a key it never registers).
    """
    clients = list(getattr(behaviour, "blackboards", ()))
    for key, target in remap.items():
        name = "/" + key
        found = False
        for client in clients:
            accesses = [access for access, keys in ((py_trees.common.Access.WRITE, client.write),
                                                    (py_trees.common.Access.READ, client.read))
                        if name in keys]
            if not accesses:
                continue
            found = True
            client.unregister_key(name, clear=False)
            client.register_key(name, access=accesses[0], remap_to="/" + target)
        if not found:
            raise UsageError(f"{path}: remap of '{key}': the node registers no blackboard key "
                             f"'{key}' (its type declares one it does not use)")


def build_tree(
    spec: TreeSpec,
    registry: Registry,
    context: RunContext,
    substitutions: Iterable[Substitution] = (),
) -> BuiltTree:
    """Instantiate ``spec`` as a py_trees tree.

    Args:
        spec: the validated tree.
        registry: the plugins whose node types the tree uses.
        context: the run's shared services, handed to every behaviour.
        substitutions: nodes to replace by scripted leaves.

    Raises:
        UsageError: when a substitution matches no node (a typo would otherwise test nothing).
    """
    substitutions = list(substitutions)
    nodes: dict[str, py_trees.behaviour.Behaviour] = {}
    shapes: dict[str, str] = {}
    depths: dict[str, int] = {}

    def build(node: NodeSpec, depth: int, parent: str = "") -> py_trees.behaviour.Behaviour:
        substitute = next((s for s in substitutions if s.matches(node.path)), None)
        nodes[node.path] = None  # reserve the depth-first position
        if substitute is not None:
            substitute.matched.append(node.path)
            behaviour = Scripted(name=node.name, params={"script": substitute.script},
                                 context=context, path=node.path,
                                 writes={node.remap.get(k, k): v
                                         for k, v in substitute.writes.items()})
        else:
            child_params = {param: [build(child, depth + 1, node.type) for child in group]
                            for param, group in node.children.items()}
            request = BuildRequest(
                name=node.name,
                path=node.path,
                params=dict(node.params),
                children=[b for group in child_params.values() for b in group],
                child_params=child_params,
                context=context,
            )
            behaviour = registry.catalogue[node.type].build(request)
        if node.remap and substitute is None:
            remap_keys(behaviour, node.remap, node.path)
        _guard(behaviour, node.path, context,
               "" if substitute is not None else registry.catalogue[node.type].plugin)
        if node.conditions and substitute is None:
            # skipped: the parent goes on as if the node were not there (a selector to its
            # next child)
            attach_conditions(behaviour, node.conditions, node.path, context,
                              Status.FAILURE if parent == "selector" else Status.SUCCESS)
        nodes[node.path] = behaviour
        shapes[node.path] = shape_of(behaviour)
        depths[node.path] = depth
        return behaviour

    root = build(spec.root, 0)
    for substitution in substitutions:
        if not substitution.matched:
            paths = ", ".join(n.path for n in spec.nodes())
            raise UsageError(f"--substitute pattern '{substitution.pattern}' matches no node; "
                             f"node paths: {paths}")
    return BuiltTree(root=root, nodes=nodes, shapes=shapes, depths=depths)
