"""The slip guard a tree file ships, built for offline scoring: its detector and aggregator
plugins as the tree chooses them and its ``slip_guard`` node's direct checks.

:func:`tree_guard` reads a tree file the way ``bt-assembly run`` does (the plugin registry, the
loader) and returns a factory of :class:`~bt_assembly.slip.decision.GuardDecision` objects, so
the event-level scores of a shipped tree (:func:`bt_assembly.slip_study.events.score_traces`)
are those of the very objects its guard would run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..behaviours.slip_guard import SlipGuard
from ..errors import UsageError
from ..plugins import load_registry
from ..resources import resolve_tree
from ..runner import instantiate_plugin
from ..slip.decision import GuardDecision
from ..tree.loader import load_tree
from ..tree.spec import NodeSpec


@dataclass(frozen=True)
class TreeGuard:
    """A tree file's guard.

    Attributes:
        tree: the tree file.
        detector: the chosen ``slip_detector`` as written (name and parameters).
        aggregator: the chosen ``slip_aggregator`` as written (the registry's default when the
            tree chooses none).
        guard_params: the first ``slip_guard`` node's parameters, defaults filled in.
        make_decider: a new decision object of this guard per call.
    """

    tree: str
    detector: dict[str, Any]
    aggregator: dict[str, Any]
    guard_params: dict[str, Any]
    make_decider: Callable[[], GuardDecision]


def _nodes(node: NodeSpec) -> Iterator[NodeSpec]:
    yield node
    for children in node.children.values():
        for child in children:
            yield from _nodes(child)


def tree_guard(path: str | Path) -> TreeGuard:
    """The guard of the tree file ``path`` (or of the built-in tree of that name).

    Raises:
        UsageError: the tree chooses no slip detector or has no ``slip_guard`` node (and the
            loader's errors for a bad tree file).
    """
    registry = load_registry()
    spec = load_tree(resolve_tree(str(path)), registry)
    detectors = spec.plugins.get("slip_detector")
    if not detectors:
        raise UsageError(f"{path}: the tree chooses no slip_detector")
    guards = [n for n in _nodes(spec.root) if n.type == "slip_guard"]
    if not guards:
        raise UsageError(f"{path}: the tree has no slip_guard node")
    params = {p.name: guards[0].params.get(p.name, p.default) for p in SlipGuard.PARAMS}
    aggregators = spec.plugins.get("slip_aggregator")
    choice = detectors[0]

    def make_aggregator() -> Any:
        if aggregators:
            return instantiate_plugin(registry, aggregators[0])
        return registry.default_instance("slip_aggregator")

    def make_decider() -> GuardDecision:
        return GuardDecision(instantiate_plugin(registry, choice), make_aggregator(),
                             lost_fraction=params["lost_fraction"],
                             step_fraction=params["step_fraction"],
                             step_samples=params["step_samples"],
                             noise_multiple=params["noise_multiple"])

    shown = make_aggregator()
    return TreeGuard(
        tree=str(path), detector={"name": choice.name, "params": choice.params},
        aggregator=({"name": aggregators[0].name, "params": aggregators[0].params}
                    if aggregators else {"name": type(shown).__name__, "params": {}}),
        guard_params=params, make_decider=make_decider)
