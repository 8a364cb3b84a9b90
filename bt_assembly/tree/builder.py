"""Build the py_trees tree from a validated :class:`~bt_assembly.tree.spec.TreeSpec`.

Two things happen on the way, both at build time:

- *Substitution* (``--substitute PATTERN=SCRIPT``, like BehaviorTree.CPP's substitution rules):
  a node whose path matches the glob is replaced, subtree and all, by a
  :class:`~bt_assembly.tree.scripted.Scripted` leaf that plays the given statuses, so a
  tree's logic can be tested without the simulator.
- *Fault containment*: every node's ``initialise``, ``update`` and ``terminate`` are guarded, so
  an exception inside a behaviour (a plugin's included) makes that node FAILURE, records the
  node path and the error as a ``fault`` event, and never crashes the runner.
"""

from __future__ import annotations

import fnmatch
import logging
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import py_trees
from py_trees.common import Status

from ..context import RunContext
from ..errors import UsageError
from ..plugins import Registry
from ..vocabulary.catalogue import BuildRequest
from .scripted import Scripted, parse_script
from .spec import NodeSpec, TreeSpec

logger = logging.getLogger("bt_assembly.tree")


@dataclass
class Substitution:
    """Replace nodes whose path matches ``pattern`` (a glob) by a scripted leaf."""

    pattern: str
    script: str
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


def _guard(behaviour: py_trees.behaviour.Behaviour, path: str, context: RunContext) -> None:
    """Turn exceptions in ``behaviour``'s lifecycle methods into FAILURE and a fault event."""
    initialise, update, terminate = behaviour.initialise, behaviour.update, behaviour.terminate
    faulted = [False]

    def record(phase: str, error: Exception) -> None:
        message = f"{type(error).__name__}: {error}".splitlines()[0]
        behaviour.feedback_message = f"fault in {phase}: {message}"
        logger.error("%s: exception in %s: %s", path, phase, message)
        context.record(path, "fault", f"exception in {phase}: {message}", phase=phase,
                       error=type(error).__name__)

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

    def build(node: NodeSpec, depth: int) -> py_trees.behaviour.Behaviour:
        substitute = next((s for s in substitutions if s.matches(node.path)), None)
        nodes[node.path] = None  # reserve the depth-first position
        if substitute is not None:
            substitute.matched.append(node.path)
            behaviour = Scripted(name=node.name, params={"script": substitute.script},
                                 context=context, path=node.path)
        else:
            child_params = {param: [build(child, depth + 1) for child in group]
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
        _guard(behaviour, node.path, context)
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
