"""The validated, fully expanded form of a tree file, ready to build.

Subtree references and includes are already expanded, defaults filled in and parameters
checked; ``"{key}"`` references are :class:`~bt_assembly.vocabulary.params.BlackboardRef` objects.
:meth:`TreeSpec.to_dict` is what the run log stores, so a run can be replayed.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from ..vocabulary.params import BlackboardRef


@dataclass(frozen=True)
class Location:
    """Where something was written: file, 1-based line and column."""

    file: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


@dataclass
class NodeSpec:
    """One node of the tree.

    Attributes:
        type: the node type's name.
        name: the display name (``name`` parameter, or the type).
        params: parameter values, defaults filled in, child-holding parameters excluded.
        children: child-holding parameter -> child specs, in declaration order.
        location: where the node was written.
        path: slash-separated names from the root, e.g. ``assembly/recover/back_off``.
        explicit_name: whether the name was written in the file (not defaulted).
        conditions: its pre- and post-conditions, key -> text
            (:data:`bt_assembly.tree.conditions.CONDITIONS`), checked by the loader.
        remap: fixed blackboard keys of its type -> the keys it uses instead (``remap:``).
    """

    type: str
    name: str
    params: dict[str, Any]
    children: dict[str, list[NodeSpec]]
    location: Location
    path: str = ""
    explicit_name: bool = False
    conditions: dict[str, str] = field(default_factory=dict)
    remap: dict[str, str] = field(default_factory=dict)

    def all_children(self) -> list[NodeSpec]:
        return [child for group in self.children.values() for child in group]

    def walk(self) -> Iterator[NodeSpec]:
        """This node and all its descendants, depth first."""
        yield self
        for child in self.all_children():
            yield from child.walk()

    def assign_paths(self, parent: str = "") -> None:
        """Give every node a unique path; a repeated sibling name gets ``#2``, ``#3``..."""
        self.path = parent or self.name
        seen: dict[str, int] = {}
        for child in self.all_children():
            segment = child.name.replace("/", "_")
            seen[segment] = seen.get(segment, 0) + 1
            if seen[segment] > 1:
                segment = f"{segment}#{seen[segment]}"
            child.assign_paths(f"{self.path}/{segment}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "type": self.type,
            "name": self.name,
            "path": self.path,
            "params": {k: _plain(v) for k, v in self.params.items()},
            "children": {k: [c.to_dict() for c in v] for k, v in self.children.items()},
            "location": str(self.location),
            **({"conditions": dict(self.conditions)} if self.conditions else {}),
            **({"remap": dict(self.remap)} if self.remap else {}),
        }


def _plain(value: Any) -> Any:
    if isinstance(value, BlackboardRef):
        return str(value)
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


@dataclass
class PluginChoice:
    """A plugin chosen by the tree file for a role (or the scene)."""

    role: str
    kind: str
    name: str
    params: dict[str, Any]
    location: Location

    def to_dict(self) -> dict[str, Any]:
        return {"role": self.role, "name": self.name, "params": _plain(self.params)}


@dataclass
class TreeSpec:
    """A validated tree file.

    Attributes:
        name: the tree's name.
        file: the file it came from.
        description: free text.
        tick_period_s: simulated seconds per tick (the control period).
        scene: the chosen scene, or None for a simulator-free tree.
        plugins: role -> chosen plugins (a list for list roles such as ``observers``).
        blackboard: initial blackboard values (included files' defaults merged in).
        faults: the faults to inject (:mod:`bt_assembly.faults`), in file order.
        root: the root node.
        files: every file read (the tree file and its includes).
        written: the blackboard keys some node of the tree writes.
    """

    name: str
    file: str
    root: NodeSpec
    description: str = ""
    tick_period_s: float = 0.05
    scene: PluginChoice | None = None
    plugins: dict[str, list[PluginChoice]] = field(default_factory=dict)
    faults: list[PluginChoice] = field(default_factory=list)
    blackboard: dict[str, Any] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    written: frozenset[str] = frozenset()

    def nodes(self) -> Iterator[NodeSpec]:
        return self.root.walk()

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "file": self.file,
            "description": self.description,
            "tick_period_s": self.tick_period_s,
            "scene": self.scene.to_dict() if self.scene else None,
            "plugins": {role: [c.to_dict() for c in cs] for role, cs in self.plugins.items()},
            "blackboard": _plain(self.blackboard),
            "faults": [{c.name: _plain(c.params)} for c in self.faults],
            "root": self.root.to_dict(),
        }
