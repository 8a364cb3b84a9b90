"""Composite node types: ``sequence``, ``selector`` and ``parallel`` (py_trees' composites).

As in py_trees 2.x, ``memory`` is explicit for sequences and selectors: with memory a running
child is resumed on the next tick; without, every tick starts again from the first child (so
earlier conditions are re-checked, the reactive pattern).
"""

from __future__ import annotations

from typing import Any

import py_trees

from ..vocabulary.catalogue import BuildRequest, NodeKind, NodeType
from ..vocabulary.params import Param

_MEMORY = Param(
    "memory", "bool",
    "True: resume the running child on the next tick. False: restart from the first child "
    "every tick, re-checking earlier children.",
    blackboard=False,
)
_CHILDREN = Param("children", "nodes", "The child nodes, ticked in order.")


def _non_empty(params: dict[str, Any]) -> list[str]:
    return [] if params.get("children") else ["a composite needs at least one child, has none"]


def _sequence(request: BuildRequest) -> py_trees.behaviour.Behaviour:
    return py_trees.composites.Sequence(
        name=request.name, memory=request.params["memory"], children=request.children
    )


def _selector(request: BuildRequest) -> py_trees.behaviour.Behaviour:
    return py_trees.composites.Selector(
        name=request.name, memory=request.params["memory"], children=request.children
    )


_POLICIES = ("success_on_all", "success_on_one", "success_on_selected")


def _selected_children(request: BuildRequest) -> list[py_trees.behaviour.Behaviour]:
    by_name = {child.name: child for child in request.children}
    chosen = []
    for item in request.params["selected"]:
        chosen.append(request.children[item] if isinstance(item, int) else by_name[item])
    return chosen


def _parallel(request: BuildRequest) -> py_trees.behaviour.Behaviour:
    policy_name = request.params["policy"]
    synchronise = request.params["synchronise"]
    if policy_name == "success_on_all":
        policy = py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=synchronise)
    elif policy_name == "success_on_one":
        policy = py_trees.common.ParallelPolicy.SuccessOnOne()
    else:
        policy = py_trees.common.ParallelPolicy.SuccessOnSelected(
            children=_selected_children(request), synchronise=synchronise
        )
    return py_trees.composites.Parallel(
        name=request.name, policy=policy, children=request.children
    )


def _check_parallel(params: dict[str, Any]) -> list[str]:
    problems = _non_empty(params)
    children = params.get("children") or []
    selected = params.get("selected") or []
    if params.get("policy") == "success_on_selected":
        if not selected:
            problems.append("policy 'success_on_selected' needs 'selected' (names or indices)")
        names = [getattr(child, "name", None) for child in children]
        for item in selected:
            if isinstance(item, bool) or not isinstance(item, int | str):
                problems.append(f"'selected' items are child names or indices, got {item!r}")
            elif isinstance(item, int) and not 0 <= item < len(children):
                problems.append(f"'selected' index {item} is out of range (0..{len(children) - 1})")
            elif isinstance(item, str) and item not in names:
                problems.append(f"'selected' names no child '{item}'; children: {', '.join(names)}")
    elif selected:
        problems.append("'selected' is only used with policy 'success_on_selected'")
    return problems


SEQUENCE = NodeType(
    name="sequence",
    kind=NodeKind.COMPOSITE,
    build=_sequence,
    params=(_MEMORY, _CHILDREN),
    check=_non_empty,
    description="""Tick children in order until one does not succeed.

    - SUCCESS when every child has succeeded.
    - FAILURE as soon as a child fails (later children are not ticked).
    - RUNNING while the current child runs.

    .. code-block:: yaml

        - sequence:
            memory: true
            children: [pick, mate, push]
    """,
)

SELECTOR = NodeType(
    name="selector",
    kind=NodeKind.COMPOSITE,
    build=_selector,
    params=(_MEMORY, _CHILDREN),
    check=_non_empty,
    description="""Tick children in order until one does not fail (a fallback).

    - SUCCESS as soon as a child succeeds.
    - FAILURE when every child has failed.
    - RUNNING while the current child runs. Without memory, a higher-priority child that
      stops failing preempts a running lower one.

    .. code-block:: yaml

        - selector:
            memory: false
            children: [guarded_push, recover]
    """,
)

PARALLEL = NodeType(
    name="parallel",
    kind=NodeKind.COMPOSITE,
    build=_parallel,
    params=(
        Param("policy", "str", "When the parallel succeeds.", default="success_on_all",
              choices=_POLICIES, blackboard=False),
        Param("synchronise", "bool",
              "Do not re-tick children that already succeeded (success_on_all/selected).",
              default=True, blackboard=False),
        Param("selected", "list",
              "Child names or indices that must succeed, for policy success_on_selected.",
              default=[], blackboard=False),
        _CHILDREN,
    ),
    check=_check_parallel,
    description="""Tick every child on every tick.

    - FAILURE as soon as any child fails.
    - success_on_all: SUCCESS when all children have succeeded.
    - success_on_one: SUCCESS when any child succeeds.
    - success_on_selected: SUCCESS when the ``selected`` children have succeeded.
    - RUNNING otherwise; when it finishes, still-running children are stopped.

    .. code-block:: yaml

        - parallel:
            policy: success_on_one
            children: [push, slip_guard]
    """,
)

#: The node types of this module, ``(name, node type)`` pairs as every behaviours module has
#: them (a plugin registers each pair).
NODE_TYPES = tuple((t.name, t) for t in (SEQUENCE, SELECTOR, PARALLEL))
