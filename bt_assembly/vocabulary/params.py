"""Typed parameter and blackboard-key declarations of node types.

A node type declares its parameters once, in code, with :class:`Param`; the loader validates
tree files against them, the catalogue prints them, the JSON Schema is generated from them and
behaviours read their values through them. A parameter given as ``"{key}"`` is a
:class:`BlackboardRef`, resolved when the behaviour runs (BehaviorTree.CPP's port remapping).
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Any

#: The parameter types a node can declare.
PARAM_TYPES = ("int", "float", "bool", "str", "list", "dict", "any", "node", "nodes")

#: The longest simulated duration a node parameter may ask for (``wait``'s and ``timeout``'s
#: ``seconds``), one day: a run at the default 50 ms tick and the command line's default
#: 10,000-tick limit lasts 500 s, and a duration past any run's end is a mistake, while one of
#: 1e308 s overflowed the tick arithmetic at run time.
MAX_DURATION_S = 86_400.0
#: The shortest tick period a tree may declare: a scene's physics step is 0.25-4 ms, and with
#: :data:`MAX_DURATION_S` a wait stays below 10^8 ticks.
MIN_TICK_PERIOD_S = 0.001
#: The longest tick period a tree may declare: one tick is one control period, in which the
#: tree reacts once while the scene advances unwatched (the slip guard calls a sample older
#: than 0.15 s a dropout), so a longer period controls nothing; it also bounds a tick's
#: physics (``tick_period_s: 3000`` ran 1.5 million physics steps in one tick).
MAX_TICK_PERIOD_S = 1.0

_KEY = r"[A-Za-z_][A-Za-z0-9_]*(?:/[A-Za-z_][A-Za-z0-9_]*)*"
KEY_PATTERN = re.compile(rf"^{_KEY}$")
_REFERENCE = re.compile(rf"^\{{({_KEY})\}}$")
#: ``{key}`` or ``{key:spec}`` (a Python format spec: ``{grip_n:.1f}``) inside a template
_PLACEHOLDER = re.compile(rf"\{{({_KEY})(?::([^{{}}]*))?\}}")


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: Marks a parameter without default.
REQUIRED: Any = _Required()


@dataclass(frozen=True)
class BlackboardRef:
    """A parameter value that names a blackboard key, written ``"{key}"`` in a tree file."""

    key: str

    def __str__(self) -> str:
        return "{" + self.key + "}"


def parse_reference(value: Any) -> BlackboardRef | None:
    """Return the :class:`BlackboardRef` that ``value`` spells, or None."""
    if isinstance(value, str):
        match = _REFERENCE.match(value)
        if match:
            return BlackboardRef(match.group(1))
    return None


def template_keys(text: str) -> list[str]:
    """The blackboard keys named by ``{key}`` (or ``{key:spec}``) placeholders inside a
    template string."""
    return [match.group(1) for match in _PLACEHOLDER.finditer(text)]


def template_problem(text: str) -> str | None:
    """Why a template's format specs cannot work, or None: a ``{key:spec}`` whose spec formats
    no number and no string (``{grip_n:.1q}``)."""
    for match in _PLACEHOLDER.finditer(text):
        spec = match.group(2)
        if spec is None:
            continue
        for sample in (0.5, 1, "text"):
            try:
                format(sample, spec)
                break
            except (ValueError, TypeError):
                continue
        else:
            return f"placeholder '{match.group(0)}' has a format spec that formats nothing"
    return None


def _rendered(value: Any, spec: str | None) -> str:
    if spec is not None:
        try:
            return format(value, spec)
        except (ValueError, TypeError):
            return f"{value}"  # a spec for numbers met a string (or None): shown as it is
    if isinstance(value, float) and math.isfinite(value):
        return repr(float(f"{value:.12g}"))  # 5.685, not 5.6850000000000005; 14.0 stays
    return str(value)


def bind_ports(value: Any, ports: dict[str, Any], used: set[str]) -> Any:
    """``value`` (a subtree's plain YAML data) with its ports bound: a string that is exactly
    ``"{port}"`` becomes the port's value (of any type, or another ``"{key}"``: a remap), and
    a ``{port}`` (or ``{port:spec}``) placeholder inside a string becomes the value's text (a
    remap stays a placeholder of the other key). Mapping keys are left alone; the names of the
    ports met are added to ``used``."""
    if isinstance(value, str):
        reference = parse_reference(value)
        if reference is not None and reference.key in ports:
            used.add(reference.key)
            return ports[reference.key]

        def bound(match: re.Match[str]) -> str:
            key, spec = match.group(1), match.group(2)
            if key not in ports:
                return match.group(0)
            used.add(key)
            remap = parse_reference(ports[key])
            if remap is not None:
                return "{" + remap.key + (f":{spec}" if spec is not None else "") + "}"
            return _rendered(ports[key], spec)

        return _PLACEHOLDER.sub(bound, value)
    if isinstance(value, list):
        return [bind_ports(item, ports, used) for item in value]
    if isinstance(value, dict):
        return {key: bind_ports(item, ports, used) for key, item in value.items()}
    return value


def render_template(text: str, values: dict[str, Any]) -> str:
    """Replace each ``{key}`` placeholder by ``values[key]`` (a float to 12 significant
    digits, so that binary rounding does not show) and each ``{key:spec}`` by
    ``format(values[key], spec)``."""
    return _PLACEHOLDER.sub(lambda m: _rendered(values[m.group(1)], m.group(2)), text)


@dataclass(frozen=True)
class Param:
    """One declared parameter of a node type (or of a plugin factory).

    Args:
        name: the key in the tree file.
        type: one of :data:`PARAM_TYPES`; ``node``/``nodes`` hold child nodes.
        description: one sentence, shown in the catalogue, the schema and the README.
        default: the value when the parameter is absent; :data:`REQUIRED` when it must be given.
        choices: the allowed values, if restricted.
        minimum: inclusive lower bound for ``int``/``float``.
        maximum: inclusive upper bound for ``int``/``float``.
        items: element type for a ``list`` (one of :data:`PARAM_TYPES` except node types).
        blackboard: whether the value may be a ``"{key}"`` blackboard reference.
        template: whether a ``str`` may contain ``{key}`` placeholders filled in at run time.
        code: ``"script"`` or ``"expression"`` when a ``str`` is code of the condition language
            (:mod:`bt_assembly.tree.conditions`): the loader parses it, checks the keys it
            reads and counts a script's assignments as written.
    """

    name: str
    type: str
    description: str
    default: Any = REQUIRED
    choices: tuple[Any, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None
    items: str | None = None
    blackboard: bool = True
    template: bool = False
    code: str | None = None

    def __post_init__(self) -> None:
        if self.type not in PARAM_TYPES:
            raise ValueError(f"parameter '{self.name}': unknown type '{self.type}'")
        if self.type in ("node", "nodes"):
            object.__setattr__(self, "blackboard", False)

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    @property
    def is_child(self) -> bool:
        """Whether the parameter holds child nodes rather than a value."""
        return self.type in ("node", "nodes")

    def check(self, value: Any) -> str | None:
        """Return why ``value`` is not acceptable for this parameter, or None when it is
        (``null`` is, where the default is None: the schema allows it there too)."""
        if value is None and self.default is None:
            return None
        problem = type_problem(self.type, value, self.items)
        if problem:
            return problem
        if self.choices is not None and value not in self.choices:
            options = ", ".join(repr(c) for c in self.choices)
            return f"must be one of {options}, got {value!r}"
        if self.type in ("int", "float"):
            if self.minimum is not None and value < self.minimum:
                return f"must be >= {self.minimum}, got {value!r}"
            if self.maximum is not None and value > self.maximum:
                return f"must be <= {self.maximum}, got {value!r}"
        return None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (``bt-assembly nodes --json``)."""
        return {"name": self.name, "type": self.describe_type(), "required": self.required,
                "default": None if self.required else self.default,
                "description": self.description, "blackboard": self.blackboard}

    def describe(self) -> str:
        """One line for the catalogue: ``name: type, default D -- description``."""
        default = "required" if self.required else f"default {json.dumps(self.default)}"
        return f"{self.name}: {self.describe_type()}, {default} -- {self.description}"

    def describe_type(self) -> str:
        """The type as shown to users, e.g. ``list[str]`` or ``str (one of 'a', 'b')``."""
        shown = f"list[{self.items}]" if self.type == "list" and self.items else self.type
        if self.choices is not None:
            shown += " (one of " + ", ".join(repr(c) for c in self.choices) + ")"
        return shown


def type_name(value: Any) -> str:
    """The tree-format name of a value's type, for messages."""
    if value is None:
        return "null"
    return {bool: "bool", int: "int", float: "float", str: "str", list: "list", dict: "dict"}.get(
        type(value), type(value).__name__
    )


def _finite(value: int | float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an int too large for a float
        return False


def type_problem(expected: str, value: Any, items: str | None = None) -> str | None:
    """Return a message when ``value`` does not have the tree-format type ``expected``."""
    ok = {
        "int": isinstance(value, int) and not isinstance(value, bool),
        "float": isinstance(value, int | float) and not isinstance(value, bool),
        "bool": isinstance(value, bool),
        "str": isinstance(value, str),
        "list": isinstance(value, list),
        "dict": isinstance(value, dict),
        "any": True,
        "node": True,
        "nodes": True,
    }[expected]
    if not ok:
        return f"expects {expected}, got {type_name(value)} {value!r}"
    if expected in ("int", "float") and not _finite(value):
        return f"expects a finite {expected}, got {value!r}"[:120]
    if expected == "list" and items:
        for index, item in enumerate(value):
            problem = type_problem(items, item)
            if problem:
                return f"item {index} {problem}"
    return None


@dataclass(frozen=True)
class Key:
    """A blackboard key that a node type reads or writes.

    Either a fixed ``name`` or, with ``from_param``, the key named by one of the node's
    parameters (``set_blackboard``'s ``key``).

    Args:
        name: the fixed key name, or None.
        description: what the key holds.
        from_param: the parameter whose value is the key name.
    """

    name: str | None
    description: str
    from_param: str | None = None

    @classmethod
    def named_by(cls, param: str, description: str) -> Key:
        """The key whose name is the value of parameter ``param``."""
        return cls(name=None, description=description, from_param=param)

    def resolve(self, params: dict[str, Any]) -> str | None:
        """The key's name for a node with these parameters (None when not known statically)."""
        if self.name is not None:
            return self.name
        value = params.get(self.from_param) if self.from_param else None
        return value if isinstance(value, str) and KEY_PATTERN.match(value) else None

    def describe(self) -> str:
        return self.name if self.name is not None else f"<value of '{self.from_param}'>"
