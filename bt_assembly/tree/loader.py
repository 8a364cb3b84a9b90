"""Load a tree file: parse, expand subtrees and includes, and validate against the catalogue.

Every problem is collected with its file, line and column and raised together as one
:class:`~bt_assembly.errors.TreeError`, so a user fixes a file in one pass. Nothing in a tree
file can execute code: YAML is read with the safe loader and only declared parameters are
accepted.

Tree file format (version 1)::

    version: 1
    name: assembly
    scene: none                       # or NAME, or {name: NAME, params: {...}}
    tick_period_s: 0.05
    plugins:                          # role -> NAME or {name: NAME, params: {...}}
      slip_detector: {name: lstm, params: {}}
    blackboard: {grip_mm: 5.0}        # initial values
    subtrees:                         # reusable, referenced with `subtree: NAME`
      recover: {sequence: {memory: true, children: [...]}}
    root:
      sequence:
        memory: true
        children:
          - log: {message: "grip {grip_mm} mm"}
          - subtree: recover
          - include: {file: other.yaml, subtree: NAME}

Files are untrusted input. The tree file and every included file are read as regular files
only, at most :data:`~bt_assembly.files.MAX_TREE_BYTES` (``/dev/zero``, a FIFO or a folder is a
one-line diagnostic at 1:1, never a hang). An include must resolve, symlinks followed, inside
the folder of the tree file being loaded (or below it) or inside the built-in trees folder,
unless the user sets :data:`INCLUDE_ANYWHERE_ENV` (or passes ``include_anywhere=True``): a tree
cannot make bt-assembly read, and quote in its messages, any file its user can read. A
file that is not a tree document (not a YAML mapping with at least one of
:data:`TOP_LEVEL_KEYS`) is reported as such without quoting any of its keys or lines.

Size: one pass over the tree language (top-level sections, nodes, subtrees, includes,
references, the blackboard keys they read and write), kept in one ``_Loader`` because every
check reports into the same list of diagnostics with the same source locations; the reading
of YAML with locations is :mod:`.yaml_source`, the result's types :mod:`.spec`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import Diagnostic, TreeError, UsageError, available, did_you_mean
from ..files import MAX_TREE_BYTES, FileRefused, read_bounded
from ..plugins import ROLES, Registry, nested_params
from ..resources import trees_dir
from ..vocabulary.catalogue import NodeKind, NodeType
from ..vocabulary.params import (
    KEY_PATTERN,
    MAX_TICK_PERIOD_S,
    MIN_TICK_PERIOD_S,
    BlackboardRef,
    Param,
    bind_ports,
    parse_reference,
    template_keys,
    template_problem,
    type_name,
    type_problem,
)
from .conditions import (
    CONDITIONS,
    ConditionError,
    Expression,
    Script,
    parse_condition,
    parse_expression,
    parse_script,
)
from .spec import Location, NodeSpec, PluginChoice, TreeSpec
from .yaml_source import Path as YamlPath
from .yaml_source import YamlDocument, parse_yaml

FORMAT_VERSION = 1
TOP_LEVEL_KEYS = (
    "version", "name", "description", "tick_period_s", "scene", "plugins", "blackboard",
    "subtrees", "faults", "root",
)
#: The deepest tree accepted, counted after subtrees and includes are expanded.
MAX_TREE_DEPTH = 150
#: The most nodes a tree may expand to (subtrees referenced twice double their subtree).
MAX_TREE_NODES = 20_000
#: Loader directives: node-like entries expanded at load time, not node types.
DIRECTIVES = ("subtree", "include")
#: The parameters of a ``subtree:`` instance.
SUBTREE_PARAMS = ("ref", "name", "ports")
#: The node key that renames the fixed blackboard keys a node type reads or writes.
REMAP_KEY = "remap"
#: Set to 1 (or ``true``/``yes``) to let includes reach files outside the tree's folder and the
#: built-in trees: an environment variable, not an option, so that one setting reaches every
#: command that loads trees and the campaign's worker processes, which load the tree again.
INCLUDE_ANYWHERE_ENV = "BT_ASSEMBLY_INCLUDE_ANYWHERE"
#: An include naming a built-in tree (``include: builtin:assembly``) rather than a file.
BUILTIN_PREFIX = "builtin:"


@dataclass
class _Reference:
    """A blackboard key a node reads, checked once every writer is known."""

    key: str
    document: YamlDocument
    path: YamlPath
    param: Param | None
    node_type: str


@dataclass
class _Scope:
    """The file a node comes from, with that file's named subtrees."""

    document: YamlDocument
    subtrees: dict[str, Any]
    directory: Path


@dataclass
class _Loader:
    registry: Registry
    diagnostics: list[Diagnostic] = field(default_factory=list)
    references: list[_Reference] = field(default_factory=list)
    written: set[str] = field(default_factory=set)
    blackboard: dict[str, Any] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    include_stack: list[Path] = field(default_factory=list)
    subtree_stack: list[tuple[str, str]] = field(default_factory=list)
    scopes: dict[Path, _Scope] = field(default_factory=dict)
    #: the folders an include may resolve into; None: anywhere
    include_roots: tuple[Path, ...] | None = None
    depth: int = 0
    count: int = 0
    #: the subtrees expanded so far, ``(file, name)``
    expanded: set[tuple[str, str]] = field(default_factory=set)
    #: where the nodes that could not be read are (what they write is unknown: a key nobody
    #: writes may be theirs, and the message says so)
    unresolved: list[Location] = field(default_factory=list)
    #: whether a subtree or an include could not be read: a named part of the tree is
    #: missing, so keys nobody writes are not reported at all (cut at the first cause)
    missing_part: bool = False

    # -- reporting ---------------------------------------------------------------------

    def error(self, document: YamlDocument, path: YamlPath, message: str, *, key: bool = False):
        self.diagnostics.append(document.diagnostic(path, message, key=key))

    def location(self, document: YamlDocument, path: YamlPath) -> Location:
        line, column = document.mark(path)
        return Location(document.file, line, column)

    # -- files ---------------------------------------------------------------------------

    def load_file(self, text: str, file: str, directory: Path, *, main: bool) -> _Scope | None:
        try:
            document = parse_yaml(text, file)
        except TreeError as error:
            self.diagnostics.extend(error.diagnostics)
            return None
        self.files.append(file)
        data = document.data
        # a file that is no tree document (/etc/shadow parses as a mapping of its lines) is
        # reported without its keys, values or the reader's problems, which would quote them
        if not isinstance(data, dict):
            self.error(document, (), f"not a bt-assembly tree file: a tree file is a mapping "
                       f"with {', '.join(TOP_LEVEL_KEYS)}; got {type_name(data)}")
            return None
        if not any(key in TOP_LEVEL_KEYS for key in data):
            self.diagnostics.append(Diagnostic(file, 1, 1, (
                f"not a bt-assembly tree file: a tree file is a mapping with "
                f"{', '.join(TOP_LEVEL_KEYS)}; none of its {len(data)} keys is one of them")))
            return None
        self.diagnostics.extend(document.problems)
        for key in data:
            if key not in TOP_LEVEL_KEYS:
                self.error(document, (key,), f"unknown top-level key '{key}'"
                           f"{did_you_mean(key, TOP_LEVEL_KEYS)}", key=True)
        version = data.get("version")
        if "version" not in data:
            self.error(document, (), f"missing 'version' (this loader reads version "
                       f"{FORMAT_VERSION})")
        elif version != FORMAT_VERSION or isinstance(version, bool):
            self.error(document, ("version",), f"unsupported version {version!r}; this loader "
                       f"reads version {FORMAT_VERSION}")
        for key in ("name", "description"):
            if key in data and not isinstance(data[key], str):
                self.error(document, (key,), f"'{key}' expects str, got {type_name(data[key])}")
        self.read_blackboard(document, data.get("blackboard"), main=main)
        subtrees = data.get("subtrees", {})
        if subtrees is None:
            subtrees = {}
        if not isinstance(subtrees, dict):
            self.error(document, ("subtrees",), "'subtrees' maps names to nodes, got "
                       f"{type_name(subtrees)}")
            subtrees = {}
        for name in subtrees:
            if not KEY_PATTERN.match(name) or "/" in name:
                self.error(document, ("subtrees", name), f"invalid subtree name '{name}'",
                           key=True)
            if name in DIRECTIVES or name in self.registry.catalogue:
                self.error(document, ("subtrees", name),
                           f"subtree name '{name}' hides a node type; choose another", key=True)
        return _Scope(document, subtrees, directory)

    def read_blackboard(self, document: YamlDocument, values: Any, *, main: bool) -> None:
        if values is None:
            return
        if not isinstance(values, dict):
            self.error(document, ("blackboard",),
                       f"'blackboard' maps keys to initial values, got {type_name(values)}")
            return
        for key, value in values.items():
            if not KEY_PATTERN.match(key):
                self.error(document, ("blackboard", key), f"invalid blackboard key '{key}': use "
                           "letters, digits, '_' and '/' namespaces", key=True)
                continue
            if main or key not in self.blackboard:
                self.blackboard[key] = value

    def include(self, scope: _Scope, raw: Any, path: YamlPath) -> NodeSpec | None:
        document = scope.document
        params = {"file": raw} if isinstance(raw, str) else raw
        if not isinstance(params, dict) or not isinstance(params.get("file"), str):
            self.error(document, path, "include expects a file name or "
                       "{file: FILE, subtree: NAME, name: NAME}")
            return None
        for key in params:
            if key not in ("file", "subtree", "name"):
                self.error(document, (*path, key), f"unknown include parameter '{key}'"
                           f"{did_you_mean(key, ('file', 'subtree', 'name'))}", key=True)
        if "\0" in params["file"]:
            self.error(document, path, "include file name contains a NUL character")
            return None
        name = params["file"]
        # ``builtin:NAME``: a built-in tree by name, from anywhere (as the command line takes it)
        relative = f"{name.removeprefix(BUILTIN_PREFIX)}.yaml" if name.startswith(BUILTIN_PREFIX) \
            else name
        base = trees_dir() if name.startswith(BUILTIN_PREFIX) else scope.directory
        try:
            target = (base / relative).resolve()
        except (OSError, RuntimeError) as error:  # RuntimeError: a symlink loop (3.11)
            self.error(document, path, f"cannot include '{params['file']}': "
                       f"{getattr(error, 'strerror', None) or error}")
            return None
        if not self.may_include(target):
            roots = " or ".join(f"'{root}'" for root in self.include_roots or ())
            self.error(document, path, f"cannot include '{params['file']}': it is outside "
                       f"{roots} (the tree's folder and the built-in trees); set "
                       f"{INCLUDE_ANYWHERE_ENV}=1 to allow it")
            return None
        if target in self.include_stack:
            chain = " -> ".join(p.name for p in [*self.include_stack, target])
            self.error(document, path, f"include cycle: {chain}")
            return None
        if target not in self.scopes:
            text = self.read_include(document, path, params["file"], target)
            if text is None:
                return None
            included = self.load_file(text, _display(target), target.parent, main=False)
            if included is None:
                return None
            self.scopes[target] = included
        included = self.scopes[target]
        self.include_stack.append(target)
        try:
            subtree = params.get("subtree")
            if subtree is None:
                if "root" not in included.document.data:
                    self.error(included.document, (), "included file has no 'root'")
                    return None
                node = self.node(included, included.document.data["root"], ("root",))
            else:
                node = self.expand_subtree(included, str(subtree), document, path)
        finally:
            self.include_stack.pop()
        if node is not None and "name" in params:
            self.rename(node, params["name"], document, (*path, "name"))
        return node

    def rename(self, node: NodeSpec, name: Any, document: YamlDocument, path: YamlPath) -> None:
        if isinstance(name, str) and name:
            node.name = name
        else:
            self.error(document, path, f"'name' expects a non-empty str, got {type_name(name)}")

    def may_include(self, target: Path) -> bool:
        """Whether ``target`` (resolved) lies inside one of the include roots."""
        if self.include_roots is None:
            return True
        return any(target.is_relative_to(root) for root in self.include_roots)

    def read_include(self, document: YamlDocument, path: YamlPath, shown: str,
                     target: Path) -> str | None:
        """The text of an included file, read as the tree file is (:func:`_read_tree_text`)."""
        try:
            return _read_tree_text(target, "include")
        except FileRefused as error:
            stem = Path(shown).stem
            hint = (f" (the built-in tree is 'include: builtin:{stem}')"
                    if error.reason == "no such file" and Path(shown).name == f"{stem}.yaml"
                    and (trees_dir() / f"{stem}.yaml").is_file() else "")
            self.error(document, path, f"cannot include '{shown}': {error.reason}{hint}")
            return None

    # -- nodes ---------------------------------------------------------------------------

    def ports_ok(self, document: YamlDocument, ports: Any, path: YamlPath) -> bool:
        """Whether a subtree instance's ``ports`` is a mapping of port names (reported if
        not)."""
        if not isinstance(ports, dict):
            self.error(document, (*path, "ports"), "'ports' maps the subtree's port names to "
                       f"values or to '{{key}}' remaps, got {type_name(ports)}")
            return False
        bad = [k for k in ports if not KEY_PATTERN.match(k) or "/" in k]
        for key in bad:
            self.error(document, (*path, "ports", key), f"invalid port name '{key}'", key=True)
        return not bad

    def expand_subtree(self, scope: _Scope, name: str, document: YamlDocument,
                       path: YamlPath, ports: dict[str, Any] | None = None) -> NodeSpec | None:
        if name not in scope.subtrees:
            self.error(document, path, f"unknown subtree '{name}'"
                       f"{did_you_mean(name, scope.subtrees)}; {available(scope.subtrees)}")
            return None
        marker = (scope.document.file, name)
        if marker in self.subtree_stack:
            chain = " -> ".join(n for _, n in [*self.subtree_stack, marker])
            self.error(document, path, f"subtree cycle: {chain}")
            return None
        self.subtree_stack.append(marker)
        self.expanded.add(marker)
        raw = scope.subtrees[name]
        if ports:
            used: set[str] = set()
            raw = bind_ports(raw, ports, used)
            for port in ports:
                if port not in used:
                    self.error(document, (*path, "ports", port), f"subtree '{name}' has no "
                               f"port '{port}' (no '{{{port}}}' in it)"
                               f"{did_you_mean(port, _placeholders(scope.subtrees[name]))}",
                               key=True)
        try:
            node = self.node(scope, raw, ("subtrees", name))
        finally:
            self.subtree_stack.pop()
        if node is not None and not node.explicit_name:
            node.name = name
        return node

    def node(self, scope: _Scope, raw: Any, path: YamlPath) -> NodeSpec | None:
        self.count += 1
        if self.count > MAX_TREE_NODES:
            if self.count == MAX_TREE_NODES + 1:
                self.error(scope.document, path, f"tree expands to more than {MAX_TREE_NODES} "
                           "nodes (subtrees and includes expanded)")
            return None
        if self.depth >= MAX_TREE_DEPTH:
            self.error(scope.document, path, f"tree deeper than {MAX_TREE_DEPTH} levels "
                       "(subtrees and includes expanded)")
            return None
        self.depth += 1
        try:
            node = self._node(scope, raw, path)
        finally:
            self.depth -= 1
        if node is None:
            self.unresolved.append(self.location(scope.document, path))
        return node

    def _node(self, scope: _Scope, raw: Any, path: YamlPath) -> NodeSpec | None:
        document = scope.document
        if isinstance(raw, str):
            node_type, params, params_path = raw, {}, path
        elif isinstance(raw, dict) and len(raw) == 1:
            node_type, params = next(iter(raw.items()))
            params_path = (*path, node_type)
            if params is None:
                params = {}
        elif isinstance(raw, dict) and len(raw) > 1:
            keys = list(raw)
            shown = ", ".join(f"'{k}'" for k in keys[:4]) + (", ..." if len(keys) > 4 else "")
            first, second = keys[0], keys[1]
            hint = ""
            if first in self.registry.catalogue:
                if any(p.name == second for p in self.registry.catalogue[first].params):
                    hint = f": '{second}' is a parameter of '{first}': indent it under '{first}'"
                elif second in self.registry.catalogue or second in DIRECTIVES:
                    hint = (f": '{second}' is a node of its own: start a new list item with "
                            f"'- {second}'")
            self.error(document, path, "a node is a one-key mapping 'type: {parameters}' or a "
                       f"type name, got a mapping with {len(keys)} keys ({shown}){hint}")
            return None
        else:
            self.error(document, path, "a node is a one-key mapping 'type: {parameters}' or a "
                       f"type name, got {type_name(raw)}")
            return None
        if node_type == "subtree":
            if isinstance(params, dict):
                for key in params:
                    if key not in SUBTREE_PARAMS:
                        self.error(document, (*params_path, key), f"unknown subtree parameter "
                                   f"'{key}'{did_you_mean(key, SUBTREE_PARAMS)}", key=True)
            ref = params.get("ref") if isinstance(params, dict) else params
            if not isinstance(ref, str):
                self.error(document, params_path, "subtree expects a name or {ref: NAME}")
                return None
            ports = params.get("ports") if isinstance(params, dict) else None
            if ports is not None and not self.ports_ok(document, ports, params_path):
                return None
            node = self.expand_subtree(scope, ref, document, params_path, ports or {})
            self.missing_part |= node is None
            if node is not None and isinstance(params, dict) and "name" in params:
                self.rename(node, params["name"], document, (*params_path, "name"))
            return node
        if node_type == "include":
            node = self.include(scope, params, params_path)
            self.missing_part |= node is None
            return node
        if node_type not in self.registry.catalogue:
            names = [*self.registry.catalogue.names(), *DIRECTIVES]
            where = (*path, node_type) if isinstance(raw, dict) else path
            self.error(document, where, f"unknown node type '{node_type}'"
                       f"{did_you_mean(node_type, names)}{self.registry.broken_note()}",
                       key=isinstance(raw, dict))
            return None
        spec_type = self.registry.catalogue[node_type]
        if not isinstance(params, dict):
            children = next((p.name for p in spec_type.params if p.type == "nodes"), None)
            hint = ""
            if children and isinstance(params, list):
                shown = "".join(f"{p.name}: ..., " for p in spec_type.params
                                if p.required and not p.is_child)
                hint = (f" (its children go under '{children}': '{node_type}: {{{shown}"
                        f"{children}: [...]}}')")
            self.error(document, params_path, f"parameters of '{node_type}' must be a mapping, "
                       f"got {type_name(params)}{hint}")
            return None
        return self.typed_node(scope, spec_type, params, path, params_path)

    def typed_node(self, scope: _Scope, spec_type: NodeType, given: dict[str, Any],
                   path: YamlPath, params_path: YamlPath) -> NodeSpec:
        document = scope.document
        declared = {p.name: p for p in spec_type.all_params()}
        label = f"'{spec_type.name}'"
        errors_before = len(self.diagnostics)
        conditions: dict[str, str] = {}
        remap: dict[str, str] = {}
        for key in given:
            if key in declared:
                continue
            if key == REMAP_KEY:
                remap = self.remapping(document, (*params_path, key), given[key], spec_type)
                continue
            if key in CONDITIONS:
                if self.condition(document, (*params_path, key), key, given[key],
                                  spec_type.name):
                    conditions[key] = given[key]
                continue
            if key == "children" and spec_type.kind == NodeKind.DECORATOR:
                count = len(given[key]) if isinstance(given[key], list) else 1
                self.error(document, (*params_path, key), f"decorator {label} takes exactly one "
                           f"child, in 'child'; got 'children' with {count}", key=True)
            else:
                self.error(document, (*params_path, key), f"unknown parameter '{key}' for "
                           f"{label}{did_you_mean(key, [*declared, *CONDITIONS, REMAP_KEY])}",
                           key=True)
        values: dict[str, Any] = {}
        children: dict[str, list[NodeSpec]] = {}
        for param in spec_type.all_params():
            where = (*params_path, param.name)
            if param.name not in given:
                if param.is_child and "children" in given and spec_type.kind == \
                        NodeKind.DECORATOR:
                    continue  # already reported: 'children' given to a decorator
                if param.required:
                    if param.is_child and spec_type.kind == NodeKind.DECORATOR:
                        message = f"decorator {label} needs exactly one child in '{param.name}'"
                    else:
                        message = f"missing required parameter '{param.name}' for {label}"
                    self.error(document, params_path if given else path, message)
                elif not param.is_child:
                    values[param.name] = param.default
                continue
            value = given[param.name]
            if param.is_child:
                children[param.name] = self.child_nodes(scope, param, value, where, label)
                continue
            values[param.name] = self.value(document, param, value, where, label, spec_type)
        name = values.pop("name", None)
        # the node-level check needs sound parameters: skip it when they already have errors
        if spec_type.check is not None and len(self.diagnostics) == errors_before:
            try:
                problems = spec_type.check({**values, **children})
            except Exception as error:  # a plugin's checker must not crash the loader
                problems = [f"parameter check failed: {type(error).__name__}: {error}"]
            for problem in problems:
                self.error(document, params_path if given else path, f"{label}: {problem}")
        for key_decl in spec_type.writes:
            written = key_decl.resolve(values)
            if written:
                self.written.add(remap.get(written, written))
        for key_decl in spec_type.reads:
            read = key_decl.resolve(values)
            if read:
                read = remap.get(read, read)
                where = (*params_path, key_decl.from_param) if key_decl.from_param else path
                self.references.append(_Reference(read, document, where, None, spec_type.name))
        node = NodeSpec(
            type=spec_type.name,
            name=name if isinstance(name, str) else spec_type.name,
            params=values,
            children=children,
            location=self.location(document, path),
            explicit_name=isinstance(name, str),
            conditions=conditions,
            remap=remap,
        )
        return node

    def remapping(self, document: YamlDocument, where: YamlPath, raw: Any,
                  spec_type: NodeType) -> dict[str, str]:
        """A node's ``remap``: each fixed key its type reads or writes -> the blackboard key to
        use instead (a plain name or ``"{key}"``, so that a subtree port can supply it)."""
        fixed = spec_type.fixed_keys()
        label = f"'{spec_type.name}'"
        if not fixed:
            self.error(document, where, f"{label} reads and writes no fixed blackboard key: "
                       f"there is nothing to remap", key=True)
            return {}
        if not isinstance(raw, dict) or not raw:
            self.error(document, where, f"'remap' of {label} maps the keys it reads or writes "
                       f"({', '.join(fixed)}) to other keys, got {type_name(raw)}")
            return {}
        remap: dict[str, str] = {}
        for key, target in raw.items():
            if key not in fixed:
                self.error(document, (*where, key), f"{label} reads or writes no key '{key}'"
                           f"{did_you_mean(str(key), fixed)}; its keys: {', '.join(fixed)}",
                           key=True)
                continue
            reference = parse_reference(target)
            name = reference.key if reference is not None else target
            if not isinstance(name, str) or not KEY_PATTERN.match(name):
                self.error(document, (*where, key), f"'remap' of {label}: '{key}' must name a "
                           f"blackboard key, got {target!r}")
                continue
            remap[key] = name
        return remap

    def condition(self, document: YamlDocument, where: YamlPath, key: str, text: Any,
                  node_type: str) -> bool:
        """Parse a node's condition ``key``; its keys read are references, a script's
        assignments are writes. Whether it parsed (reported if not)."""
        try:
            parsed = parse_condition(key, text)
        except ConditionError as error:
            self.error(document, where, f"'{key}' of '{node_type}': {error}")
            return False
        self.code_keys(document, where, parsed, node_type)
        return True

    def code_keys(self, document: YamlDocument, where: YamlPath, parsed: Expression | Script,
                  node_type: str) -> None:
        """Count the keys ``parsed`` reads as references (those a script assigned before are
        its own) and the keys it assigns as written."""
        assigned: set[str] = set()
        steps = parsed.assignments if isinstance(parsed, Script) else (("", parsed),)
        for target, expression in steps:
            for read in expression.reads:
                if read not in assigned:
                    self.references.append(_Reference(read, document, where, None, node_type))
            if target:
                assigned.add(target)
                self.written.add(target)

    def child_nodes(self, scope: _Scope, param: Param, value: Any, where: YamlPath,
                    label: str) -> list[NodeSpec]:
        if param.type == "node":
            if isinstance(value, list):
                self.error(scope.document, where, f"'{param.name}' of {label} takes exactly one "
                           f"node, got a list of {len(value)}")
                return []
            node = self.node(scope, value, where)
            return [node] if node is not None else []
        if not isinstance(value, list):
            self.error(scope.document, where, f"'{param.name}' of {label} expects a list of "
                       f"nodes, got {type_name(value)}")
            return []
        nodes = [self.node(scope, item, (*where, i)) for i, item in enumerate(value)]
        return [n for n in nodes if n is not None]

    def value(self, document: YamlDocument, param: Param, value: Any, where: YamlPath,
              label: str, spec_type: NodeType) -> Any:
        reference = parse_reference(value)
        if reference is not None:
            if not param.blackboard:
                self.error(document, where, f"parameter '{param.name}' of {label} cannot be a "
                           "blackboard reference")
                return param.default if not param.required else None
            self.references.append(_Reference(reference.key, document, where, param,
                                              spec_type.name))
            return reference
        if param.default is None and value is None:
            return None
        if param.type in ("list", "any") and param.blackboard and isinstance(value, list):
            value = self.list_references(document, param, value, where, label, spec_type)
            if value is None:
                return param.default if not param.required else None
            if any(isinstance(item, BlackboardRef) for item in value):
                return value
        problem = param.check(value)
        if problem:
            self.error(document, where, f"parameter '{param.name}' of {label} {problem}")
            return param.default if not param.required else None
        if param.template and isinstance(value, str):
            problem = template_problem(value)
            if problem:
                self.error(document, where, f"parameter '{param.name}' of {label}: {problem}")
            for key in template_keys(value):
                self.references.append(_Reference(key, document, where, None, spec_type.name))
        if param.code is not None and isinstance(value, str):
            try:
                parsed = (parse_script(value) if param.code == "script"
                          else parse_expression(value))
            except ConditionError as error:
                self.error(document, where, f"parameter '{param.name}' of {label}: {error}")
                return None
            self.code_keys(document, where, parsed, spec_type.name)
        return value

    def list_references(self, document: YamlDocument, param: Param, value: list[Any],
                        where: YamlPath, label: str, spec_type: NodeType) -> list[Any] | None:
        """A list parameter's items with each ``"{key}"`` item read as a reference (the
        behaviour reads the key when it runs); the other items are checked here. None when
        one of them is wrong (reported)."""
        items: list[Any] = []
        for index, item in enumerate(value):
            reference = parse_reference(item)
            if reference is None:
                items.append(item)
                continue
            self.references.append(_Reference(reference.key, document, (*where, index), None,
                                              spec_type.name))
            items.append(reference)
        if not any(isinstance(item, BlackboardRef) for item in items):
            return items  # checked whole by the caller
        for index, item in enumerate(items):
            problem = None if isinstance(item, BlackboardRef) or param.items is None \
                else type_problem(param.items, item)
            if problem:
                self.error(document, (*where, index), f"parameter '{param.name}' of {label}: "
                           f"item {index} {problem}")
                return None
        return items

    # -- plugins and scene ---------------------------------------------------------------

    def choice(self, document: YamlDocument, role: str, kind: str, raw: Any,
               path: YamlPath) -> PluginChoice | None:
        if isinstance(raw, str):
            name, params = raw, {}
        elif isinstance(raw, dict) and isinstance(raw.get("name"), str):
            name, params = raw["name"], raw.get("params") or {}
            for key in raw:
                if key not in ("name", "params"):
                    self.error(document, (*path, key), f"unknown key '{key}' in the {role} "
                               "choice (expected 'name' and 'params')", key=True)
            if not isinstance(params, dict):
                self.error(document, (*path, "params"), f"'params' expects a mapping, got "
                           f"{type_name(params)}")
                params = {}
        else:
            self.error(document, path, f"{role} expects a plugin name or "
                       "{name: NAME, params: {...}}")
            return None
        return self.validated_choice(document, role, kind, name, params,
                                     path if isinstance(raw, str) else (*path, "name"),
                                     path if isinstance(raw, str) else (*path, "params"))

    def validated_choice(self, document: YamlDocument, role: str, kind: str, name: str,
                         params: dict[str, Any], name_path: YamlPath,
                         params_path: YamlPath, *, name_is_key: bool = False
                         ) -> PluginChoice | None:
        """Check a plugin's name and parameters against its registration; defaults filled.
        ``name_is_key``: the name is the mapping key at ``name_path`` (``{TYPE: {...}}``)."""
        try:
            registration = self.registry.get(kind, name)
        except UsageError as error:
            self.error(document, name_path, f"{role}: {error}", key=name_is_key)
            return None
        declared = registration.params
        if declared is not None:
            by_name = {p.name: p for p in declared}
            for key, value in params.items():
                where = (*params_path, key)
                if key not in by_name:
                    self.error(document, where, f"unknown parameter '{key}' for {role} '{name}'"
                               f"{did_you_mean(key, by_name)}; its parameters: "
                               f"{', '.join(by_name) or 'none'}", key=True)
                    continue
                problem = by_name[key].check(value)
                if problem:
                    self.error(document, where, f"parameter '{key}' of {role} '{name}' {problem}")
            for param in declared:
                if param.required and param.name not in params:
                    self.error(document, name_path, f"missing required parameter "
                               f"'{param.name}' for {role} '{name}'")
            params = {**{p.name: p.default for p in declared if not p.required}, **params}
        required = {p.name for p in declared or () if p.required}
        for nested in nested_params(registration.factory):
            if isinstance(params.get(nested), list):
                params = {**params, nested: self.members(
                    document, role, kind, params[nested], (*params_path, nested),
                    required=nested in required)}
        return PluginChoice(role, kind, name, params, self.location(document, name_path))

    def members(self, document: YamlDocument, role: str, kind: str, raw: list[Any],
                path: YamlPath, required: bool = True) -> list[dict[str, Any]]:
        """The member choices of a composite plugin (an ensemble), each validated as a
        choice of ``kind``, as ``{name, params}`` with defaults filled in (at least one where
        the parameter is ``required``). A member cannot be a composite itself (which also
        keeps a self-referencing YAML alias finite)."""
        if not raw and required:
            self.error(document, path, f"{role}: needs at least one member")
        members = []
        for index, item in enumerate(raw):
            where: YamlPath = (*path, index)
            name = item.get("name") if isinstance(item, dict) else item
            if isinstance(name, str) and name in self.registry.entries[kind] and nested_params(
                    self.registry.get(kind, name).factory):
                self.error(document, where, f"{role}: a '{name}' cannot be a member")
                continue
            choice = self.choice(document, f"{role} member", kind, item, where)
            if choice is not None:
                members.append({"name": choice.name, "params": choice.params})
        return members

    def faults(self, document: YamlDocument, raw: Any,
               base: YamlPath = ("faults",)) -> list[PluginChoice]:
        """A ``faults:`` section (at ``base``): a list of ``{TYPE: {params}}`` (or ``TYPE``)
        entries. Their ``when`` keys join the blackboard references checked at the end."""
        if raw is None:
            return []
        if not isinstance(raw, list):
            self.error(document, base, f"'faults' is a list of {{TYPE: {{params}}}} "
                       f"entries, got {type_name(raw)}")
            return []
        chosen = []
        for index, item in enumerate(raw):
            path: YamlPath = (*base, index)
            if isinstance(item, str):
                name, params = item, {}
            elif (isinstance(item, dict) and len(item) == 1
                  and isinstance(next(iter(item)), str)):
                name, params = next(iter(item.items()))
                params = {} if params is None else params
                if not isinstance(params, dict):
                    self.error(document, (*path, name), f"fault '{name}' expects a mapping of "
                               f"parameters, got {type_name(params)}")
                    continue
            else:
                self.error(document, path, "a fault is one {TYPE: {params}} mapping, e.g. "
                           "{load_cell_stuck: {at_s: 10.0}}")
                continue
            choice = self.validated_choice(document, "fault", "faults", name, params,
                                           path if isinstance(item, str) else (*path, name),
                                           (*path, name), name_is_key=isinstance(item, dict))
            if choice is None:
                continue
            check = getattr(self.registry.get("faults", name).factory, "check", None)
            for problem in check(choice.params) if check else ():
                self.error(document, (*path, name), f"fault '{name}': {problem}")
            when = choice.params.get("when")
            if isinstance(when, str):
                self.references.append(_Reference(when, document, (*path, name, "when"), None,
                                                  f"fault {name}"))
            chosen.append(choice)
        return chosen

    def plugins(self, document: YamlDocument, raw: Any) -> dict[str, list[PluginChoice]]:
        if raw is None:
            return {}
        if not isinstance(raw, dict):
            self.error(document, ("plugins",), f"'plugins' maps roles to plugins, got "
                       f"{type_name(raw)}")
            return {}
        chosen: dict[str, list[PluginChoice]] = {}
        for role, value in raw.items():
            path = ("plugins", role)
            if role not in ROLES:
                self.error(document, path, f"unknown plugin role '{role}'"
                           f"{did_you_mean(role, ROLES)}; {available(ROLES)}", key=True)
                continue
            kind, many = ROLES[role]
            items = value if many and isinstance(value, list) else [value]
            if not many and isinstance(value, list):
                self.error(document, path, f"role '{role}' takes one plugin, got a list")
                continue
            choices = [self.choice(document, role, kind, item, (*path, i) if many and
                                   isinstance(value, list) else path)
                       for i, item in enumerate(items)]
            chosen[role] = [c for c in choices if c is not None]
        return chosen

    def scene(self, document: YamlDocument, raw: Any) -> PluginChoice | None:
        if raw is None or raw == "none":
            return None
        return self.choice(document, "scene", "scenes", raw, ("scene",))

    def period(self, document: YamlDocument, raw: Any) -> float:
        """The tick period, from :data:`MIN_TICK_PERIOD_S` to :data:`MAX_TICK_PERIOD_S` (see
        there why)."""
        if raw is None:
            return 0.05
        if (isinstance(raw, bool) or not isinstance(raw, int | float)
                or not MIN_TICK_PERIOD_S <= raw <= MAX_TICK_PERIOD_S):  # NaN fails too
            self.error(document, ("tick_period_s",), f"'tick_period_s' expects a positive float "
                       f"from {MIN_TICK_PERIOD_S:g} to {MAX_TICK_PERIOD_S:g} s, got "
                       f"{repr(raw)[:40]}")
            return 0.05
        return float(raw)

    # -- references ----------------------------------------------------------------------

    def check_unused_subtrees(self, scope: _Scope) -> None:
        """Validate the subtrees of ``scope`` that the tree never expanded, as if they were: a
        typo in a subtree kept for later is reported now. What they read and write is left
        out of the tree's blackboard check (they do not run). Only those that are a node of a
        known type (a one-key mapping): an entry of another shape may be a YAML anchor's
        holder that other nodes merge (``base: &base {memory: true, children: [...]}``)."""
        for name, raw in scope.subtrees.items():
            if (scope.document.file, name) in self.expanded:
                continue
            if not (isinstance(raw, dict) and len(raw) == 1 and (
                    next(iter(raw)) in self.registry.catalogue or next(iter(raw)) in DIRECTIVES)):
                continue
            saved = self.references, self.written, self.unresolved, self.missing_part
            self.references, self.written, self.unresolved = [], set(self.written), []
            try:
                self.expand_subtree(scope, name, scope.document, ("subtrees", name))
            finally:
                self.references, self.written, self.unresolved, self.missing_part = saved

    def check_references(self) -> None:
        known = set(self.blackboard) | self.written
        for ref in self.references:
            if ref.key not in known and self.missing_part:
                continue  # cut at the first cause: the missing part may be its writer
            if ref.key not in known and self.unresolved:
                where = ", ".join(f"{u.line}:{u.column}" for u in self.unresolved[:3])
                self.error(ref.document, ref.path, f"unknown blackboard key '{ref.key}': no "
                           f"initial value in 'blackboard' and no node read here writes it "
                           f"(the node{'s' if len(self.unresolved) > 1 else ''} at {where} "
                           f"could not be read: the writer may be there)")
            elif ref.key not in known:
                self.error(ref.document, ref.path, f"unknown blackboard key '{ref.key}'"
                           f"{did_you_mean(ref.key, known)}: no initial value in 'blackboard' "
                           "and no node writes it")
            elif ref.param is not None and ref.key in self.blackboard:
                if ref.key in self.written:
                    continue  # a node may overwrite it with a value of another type
                problem = ref.param.check(self.blackboard[ref.key])
                if problem:
                    self.error(ref.document, ref.path, f"parameter '{ref.param.name}' of "
                               f"'{ref.node_type}': blackboard key '{ref.key}' {problem}")


def _placeholders(value: Any) -> set[str]:
    """The ``{key}`` names a subtree's data holds (its possible ports)."""
    if isinstance(value, str):
        return set(template_keys(value))
    if isinstance(value, list):
        return set().union(*(_placeholders(v) for v in value)) if value else set()
    if isinstance(value, dict):
        return set().union(*(_placeholders(v) for v in value.values())) if value else set()
    return set()


def _display(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _read_tree_text(path: Path, what: str) -> str:
    """The UTF-8 text of a tree file or an included file: a regular file (checked on the open
    descriptor, opened without blocking) of at most :data:`MAX_TREE_BYTES`.

    Raises:
        FileRefused: with a one-line ``reason`` (no such file, not a regular file, too large,
            not UTF-8 text).
    """
    data = read_bounded(path, MAX_TREE_BYTES, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise FileRefused(path, "not UTF-8 text", what) from None


def include_anywhere_from_env() -> bool:
    """Whether :data:`INCLUDE_ANYWHERE_ENV` asks for includes outside the tree's folder."""
    return os.environ.get(INCLUDE_ANYWHERE_ENV, "").strip().lower() in ("1", "true", "yes")


def _include_roots(base: Path, include_anywhere: bool | None) -> tuple[Path, ...] | None:
    """The folders includes may resolve into: the tree's own (``base``) and the built-in
    trees; None (anywhere) when ``include_anywhere``, or when it is None and the environment
    says so."""
    if include_anywhere is None:
        include_anywhere = include_anywhere_from_env()
    if include_anywhere:
        return None
    return tuple(dict.fromkeys((base.resolve(), trees_dir().resolve())))


def load_tree_text(text: str, registry: Registry, *, file: str = "<string>",
                   directory: str | Path | None = None,
                   include_anywhere: bool | None = None) -> TreeSpec:
    """Validate tree-file text and return the expanded :class:`TreeSpec`.

    Args:
        text: the YAML source.
        registry: the loaded plugins (node types, plugin names).
        file: the name used in messages.
        directory: where relative ``include`` paths start (default: the current directory);
            includes must resolve inside it or the built-in trees folder.
        include_anywhere: let includes resolve anywhere; None: as
            :data:`INCLUDE_ANYWHERE_ENV` says (default: no).

    Raises:
        TreeError: with every problem found.
    """
    base = Path(directory) if directory is not None else Path.cwd()
    loader = _Loader(registry, include_roots=_include_roots(base, include_anywhere))
    scope = loader.load_file(text, file, base, main=True)
    if scope is None:
        raise TreeError(loader.diagnostics)
    document = scope.document
    data = document.data
    tree_file = Path(file).resolve() if file != "<string>" else None
    if tree_file is not None:
        loader.scopes[tree_file] = scope
        loader.include_stack.append(tree_file)
    root = None
    if "root" not in data:
        loader.error(document, (), "missing 'root' (the tree's top node)")
    else:
        root = loader.node(scope, data["root"], ("root",))
    for checked in {id(s): s for s in (scope, *loader.scopes.values())}.values():
        loader.check_unused_subtrees(checked)
    plugins = loader.plugins(document, data.get("plugins"))
    scene = loader.scene(document, data.get("scene"))
    period = loader.period(document, data.get("tick_period_s"))
    faults = loader.faults(document, data.get("faults"))
    loader.check_references()
    if loader.diagnostics or root is None:
        raise TreeError(loader.diagnostics)
    root.assign_paths()
    return TreeSpec(
        name=data.get("name") or (Path(file).stem if file != "<string>" else "tree"),
        file=file,
        description=data.get("description", ""),
        tick_period_s=period,
        scene=scene,
        plugins=plugins,
        faults=faults,
        blackboard=loader.blackboard,
        written=frozenset(loader.written),
        root=root,
        files=loader.files,
    )


def load_tree(path: str | Path, registry: Registry, *,
              include_anywhere: bool | None = None) -> TreeSpec:
    """Read and validate the tree file at ``path`` (a regular file of at most
    :data:`MAX_TREE_BYTES`; its includes confined as :func:`load_tree_text` says).

    Raises:
        TreeError: with every problem found, including an unreadable file (missing, not a
            regular file, too large, not UTF-8: a diagnostic at 1:1).
    """
    path = Path(path)
    shown = str(path)
    try:
        text = _read_tree_text(path, "tree file")
    except FileRefused as error:
        message = ("tree file is not UTF-8 text" if error.reason == "not UTF-8 text"
                   else f"cannot read tree file: {error.reason}")
        raise TreeError([Diagnostic(shown, 1, 1, message)]) from None
    try:
        directory = path.resolve().parent
    except (OSError, RuntimeError) as error:  # RuntimeError: a symlink loop (3.11)
        raise TreeError([Diagnostic(shown, 1, 1, f"cannot read tree file: {error}")]) from None
    return load_tree_text(text, registry, file=shown, directory=directory,
                          include_anywhere=include_anywhere)


def load_fault_section(registry: Registry, document: YamlDocument, raw: Any,
                       base: tuple[Any, ...], known_keys: set[str] | None = None
                       ) -> tuple[list[PluginChoice], list[Diagnostic]]:
    """Validate a list of fault entries found at ``base`` in another file (a campaign's fault
    matrix, :mod:`bt_assembly.faults.matrix`) as a tree file's ``faults:`` would be.

    Args:
        known_keys: blackboard keys a ``when`` may name (the tree's); None skips that check.

    Returns:
        The validated entries and the problems found (located in ``document``).
    """
    loader = _Loader(registry)
    choices = loader.faults(document, raw, base)
    if known_keys is not None:
        loader.written = set(known_keys)
        loader.check_references()
    return choices, loader.diagnostics
