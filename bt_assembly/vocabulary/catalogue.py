"""Node types: what a tree file may name, with parameters and blackboard keys declared once.

The :class:`Catalogue` is the set of node types that the loaded plugins registered. The loader
validates tree files against it, the builder instantiates from it, ``bt-assembly nodes`` prints
it, and the JSON Schema and the README's tree-file reference are generated from it.
"""

from __future__ import annotations

import enum
import inspect
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import py_trees

from ..context import RunContext
from .params import Key, Param


class NodeKind(enum.Enum):
    """Where a node type sits in a tree."""

    LEAF = "leaf"
    DECORATOR = "decorator"
    COMPOSITE = "composite"


#: The parameter every node accepts.
NAME_PARAM = Param("name", "str", "Display name of the node; defaults to its type.", default=None,
                   blackboard=False)


@dataclass
class BuildRequest:
    """Everything a node type's builder receives.

    Attributes:
        name: the node's display name.
        path: the node's path in the tree (``root/guarded_push/push``).
        params: validated parameter values, child parameters removed.
        children: built children, in order (one for a decorator).
        child_params: for each child-holding parameter, the built behaviours it holds.
        context: the run's shared services.
    """

    name: str
    path: str
    params: dict[str, Any]
    children: list[py_trees.behaviour.Behaviour]
    child_params: dict[str, list[py_trees.behaviour.Behaviour]]
    context: RunContext


@dataclass(frozen=True)
class NodeType:
    """A registered node type.

    Args:
        name: the key that names the node in a tree file.
        kind: leaf, decorator or composite.
        build: makes the py_trees behaviour from a :class:`BuildRequest`.
        params: declared parameters (``name`` is implicit).
        reads: blackboard keys read.
        writes: blackboard keys written.
        description: the semantics, as in the docstring of the behaviour.
        check: extra validation over the whole parameter mapping, returning messages.
        plugin: the plugin that registered it (filled in by the registry).
    """

    name: str
    kind: NodeKind
    build: Callable[[BuildRequest], py_trees.behaviour.Behaviour]
    params: tuple[Param, ...] = ()
    reads: tuple[Key, ...] = ()
    writes: tuple[Key, ...] = ()
    description: str = ""
    check: Callable[[dict[str, Any]], list[str]] | None = None
    plugin: str = ""

    @property
    def summary(self) -> str:
        """The first line of the description."""
        return self.description.strip().splitlines()[0] if self.description.strip() else ""

    def all_params(self) -> tuple[Param, ...]:
        return (NAME_PARAM, *self.params)

    def fixed_keys(self) -> list[str]:
        """The blackboard keys the type reads or writes under fixed names, sorted: what a
        node's ``remap`` may rename (keys named by a parameter are that parameter's to set)."""
        return sorted({key.name for key in (*self.reads, *self.writes) if key.name})

    def param(self, name: str) -> Param | None:
        return next((p for p in self.all_params() if p.name == name), None)

    def child_params(self) -> tuple[Param, ...]:
        return tuple(p for p in self.params if p.is_child)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (``bt-assembly nodes --json``)."""
        return {
            "name": self.name,
            "kind": self.kind.value,
            "plugin": self.plugin,
            "summary": self.summary,
            "description": inspect.cleandoc(self.description),
            "params": [p.to_dict() for p in self.params],
            "reads": [{"key": k.describe(), "description": k.description} for k in self.reads],
            "writes": [{"key": k.describe(), "description": k.description} for k in self.writes],
        }


def leaf_type(name: str, behaviour: type, *, plugin: str = "") -> NodeType:
    """The :class:`NodeType` of a :class:`bt_assembly.behaviour.Behaviour` subclass.

    The class's ``PARAMS``, ``READS`` and ``WRITES`` become the declarations and its docstring
    the description. An optional ``check(params) -> list[str]`` static method adds validation.
    """

    def build(request: BuildRequest) -> py_trees.behaviour.Behaviour:
        return behaviour(
            name=request.name, params=request.params, context=request.context, path=request.path
        )

    return NodeType(
        name=name,
        kind=NodeKind.LEAF,
        build=build,
        params=tuple(getattr(behaviour, "PARAMS", ())),
        reads=tuple(getattr(behaviour, "READS", ())),
        writes=tuple(getattr(behaviour, "WRITES", ())),
        description=inspect.cleandoc(behaviour.__doc__ or ""),
        check=getattr(behaviour, "check", None),
        plugin=plugin,
    )


@dataclass
class Catalogue:
    """The node types available to tree files, by name."""

    types: dict[str, NodeType] = field(default_factory=dict)

    def __contains__(self, name: object) -> bool:
        return name in self.types

    def __getitem__(self, name: str) -> NodeType:
        return self.types[name]

    def __iter__(self) -> Iterator[NodeType]:
        return iter(sorted(self.types.values(), key=lambda t: (t.kind.value, t.name)))

    def names(self) -> list[str]:
        return sorted(self.types)
