"""The base class of bt-assembly leaf behaviours, and how a leaf declares its node type.

A leaf is a :class:`py_trees.behaviour.Behaviour` that also declares, as class attributes,
the parameters it takes (:attr:`Behaviour.PARAMS`) and the blackboard keys it reads and writes
(:attr:`Behaviour.READS`, :attr:`Behaviour.WRITES`). Its docstring is its catalogue entry.
Registering the class through the ``bt_assembly_register_nodes`` hook makes it a node type
usable from tree files; nothing else is needed.

Example:
    .. code-block:: python

        class Beep(Behaviour):
            \"\"\"Say something once and succeed.\"\"\"

            PARAMS = (Param("text", "str", "What to say.", default="beep"),)

            def update(self):
                self.context.record(self.path, "log", self.param("text"))
                return py_trees.common.Status.SUCCESS
"""

from __future__ import annotations

from typing import Any, ClassVar

import py_trees

from .context import RunContext
from .vocabulary.params import (
    BlackboardRef,
    Key,
    Param,
    render_template,
    template_keys,
    type_problem,
)


class ParameterValueError(RuntimeError):
    """A blackboard value read through a ``"{key}"`` reference has the wrong type at run time."""


class Behaviour(py_trees.behaviour.Behaviour):
    """A leaf node with declared parameters and blackboard keys.

    Args:
        name: the node's name in the tree.
        params: validated parameter values; a value may be a :class:`BlackboardRef`.
        context: the run's shared services (clock, world, plugins).
        path: the node's path in the tree, used in messages and the run log.

    Attributes:
        PARAMS: the declared parameters.
        READS: blackboard keys the node reads.
        WRITES: blackboard keys the node writes.
    """

    PARAMS: ClassVar[tuple[Param, ...]] = ()
    READS: ClassVar[tuple[Key, ...]] = ()
    WRITES: ClassVar[tuple[Key, ...]] = ()

    def __init__(self, name: str, params: dict[str, Any], context: RunContext, path: str = ""):
        super().__init__(name=name)
        self.params = params
        self.context = context
        self.path = path or name
        self._declared = {p.name: p for p in self.PARAMS}
        self.blackboard = self.attach_blackboard_client(name=self.path)
        written = {k.resolve(params) for k in self.WRITES} - {None}
        read = {k.resolve(params) for k in self.READS} - {None}
        for value in params.values():
            if isinstance(value, BlackboardRef):
                read.add(value.key)
            elif isinstance(value, list):
                read.update(item.key for item in value if isinstance(item, BlackboardRef))
        for param in self.PARAMS:
            value = params.get(param.name)
            if param.template and isinstance(value, str):
                read.update(template_keys(value))
        for key in sorted(written):
            self.blackboard.register_key(key=key, access=py_trees.common.Access.WRITE)
        for key in sorted(read - written):
            self.blackboard.register_key(key=key, access=py_trees.common.Access.READ)

    def _list_item(self, name: str, index: int, item: Any) -> Any:
        """One item of a list parameter, a ``"{key}"`` item read from the blackboard."""
        if not isinstance(item, BlackboardRef):
            return item
        value = self.blackboard.get(item.key)
        declared = self._declared.get(name)
        problem = type_problem(declared.items, value) if declared and declared.items else None
        if problem:
            raise ParameterValueError(f"parameter '{name}' item {index} read from blackboard "
                                      f"key '{item.key}' {problem}")
        return value

    def param(self, name: str) -> Any:
        """The value of parameter ``name``, with a ``"{key}"`` reference (also an item of a list)
        read from the blackboard.

        Raises:
            ParameterValueError: when the referenced blackboard value has the wrong type.
        """
        value = self.params[name]
        declared = self._declared.get(name)
        if isinstance(value, BlackboardRef):
            value = self.blackboard.get(value.key)
            if declared is not None:
                problem = declared.check(value)
                if problem:
                    raise ParameterValueError(
                        f"parameter '{name}' read from blackboard key '{self.params[name].key}' "
                        f"{problem}"
                    )
        elif isinstance(value, list) and any(isinstance(v, BlackboardRef) for v in value):
            value = [self._list_item(name, index, item) for index, item in enumerate(value)]
        elif declared is not None and declared.template and isinstance(value, str):
            keys = template_keys(value)
            value = render_template(value, {k: self.blackboard.get(k) for k in keys})
        return value
