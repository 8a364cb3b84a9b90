"""Generate a JSON Schema of the tree-file format from the node catalogue.

Editors use it for completion and checking, for example with the YAML language server::

    # yaml-language-server: $schema=bt-assembly.schema.json

The schema is built from the same declarations the loader validates against, so it cannot
drift from the code. It checks structure and types; cross-references (blackboard keys,
subtree names, include cycles) need ``bt-assembly validate``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from ..plugins import ROLES, Registry
from ..vocabulary.catalogue import NodeType
from ..vocabulary.params import KEY_PATTERN, MAX_TICK_PERIOD_S, MIN_TICK_PERIOD_S, Param
from .conditions import CONDITIONS, MAX_EXPRESSION_CHARS
from .loader import FORMAT_VERSION

_JSON_TYPES = {
    "int": {"type": "integer"},
    "float": {"type": "number"},
    "bool": {"type": "boolean"},
    "str": {"type": "string"},
    "list": {"type": "array"},
    "dict": {"type": "object"},
    "any": {},
}
_REFERENCE = {"type": "string", "pattern": r"^\{" + KEY_PATTERN.pattern[1:-1] + r"\}$",
              "description": "A blackboard reference: {key}."}


def param_schema(param: Param) -> dict[str, Any]:
    """The schema of one parameter's value."""
    if param.type == "node":
        return {"$ref": "#/definitions/node", "description": param.description}
    if param.type == "nodes":
        return {"type": "array", "items": {"$ref": "#/definitions/node"}, "minItems": 1,
                "description": param.description}
    schema: dict[str, Any] = dict(_JSON_TYPES[param.type])
    if param.type == "list" and param.items:
        schema["items"] = dict(_JSON_TYPES[param.items])
    if param.choices is not None:
        schema["enum"] = list(param.choices)
    if param.minimum is not None:
        schema["minimum"] = param.minimum
    if param.maximum is not None:
        schema["maximum"] = param.maximum
    if not param.required:
        schema["default"] = param.default
        if param.default is None:
            schema = {"anyOf": [schema, {"type": "null"}]}
    if param.blackboard:
        schema = {"anyOf": [schema, _REFERENCE]}
    schema["description"] = param.description
    return schema


def node_schema(node_type: NodeType) -> dict[str, Any]:
    """The schema of ``{type: {params}}`` for one node type."""
    params = {p.name: param_schema(p) for p in node_type.all_params()}
    for key, holds in CONDITIONS.items():
        params.setdefault(key, {"type": "string", "maxLength": MAX_EXPRESSION_CHARS,
                                "description": f"A condition ({holds} over blackboard keys)."})
    fixed = node_type.fixed_keys()
    if fixed:
        key = KEY_PATTERN.pattern[1:-1]
        params["remap"] = {"type": "object", "minProperties": 1,
                           "propertyNames": {"enum": fixed},
                           "additionalProperties": {"type": "string",
                                                    "pattern": rf"^(\{{{key}\}}|{key})$"},
                           "description": "Its blackboard keys -> the keys to use instead."}
    required = [p.name for p in node_type.params if p.required]
    body: dict[str, Any] = {"type": "object", "properties": params, "additionalProperties": False}
    if required:
        body["required"] = required
    else:
        body = {"anyOf": [body, {"type": "null"}]}
    return {
        "type": "object",
        "properties": {node_type.name: body},
        "required": [node_type.name],
        "additionalProperties": False,
        "description": node_type.summary,
    }


def _plugin_params(declared: tuple[Param, ...] | None) -> dict[str, Any]:
    """The schema of a plugin's ``params``: its declared parameters (no blackboard references:
    a plugin is built before the tree runs), or any mapping when it declares none."""
    if declared is None:
        return {"type": ["object", "null"]}
    body: dict[str, Any] = {
        "type": "object", "additionalProperties": False,
        "properties": {p.name: param_schema(replace(p, blackboard=False)) for p in declared}}
    required = [p.name for p in declared if p.required]
    if required:
        body["required"] = required
        return body
    return {"anyOf": [body, {"type": "null"}]}


def _choice(registry: Registry, kind: str) -> dict[str, Any]:
    """A plugin choice of ``kind``: a name, or ``{name, params}`` with that plugin's own
    parameters."""
    names = registry.names(kind)
    # by name alone only the plugins that need no parameter
    bare = [n for n in names if not any(p.required for p in registry.get(kind, n).params or ())]
    variants: list[dict[str, Any]] = [{"type": "string", "enum": bare}] if bare else \
        [] if names else [{"type": "string"}]
    for name in names:
        variants.append({"type": "object", "properties": {
            "name": {"const": name},
            "params": _plugin_params(registry.get(kind, name).params)},
            "required": ["name"], "additionalProperties": False})
    return {"anyOf": variants}


def _fault_problems(registry: Registry, name: str) -> list[str]:
    """What fault type ``name``'s own ``check`` says of its default parameters."""
    registration = registry.get("faults", name)
    check = getattr(registration.factory, "check", None)
    defaults = {p.name: p.default for p in registration.params or () if not p.required}
    try:
        return list(check(defaults)) if check is not None else []
    except Exception as error:  # a plugin's checker: whatever it raises is a problem
        return [str(error)]


def _faults(registry: Registry) -> dict[str, Any]:
    """A ``faults:`` entry: a fault type's name, or ``{type: {params}}``."""
    names = registry.names("faults")
    # by name alone only the fault types whose own check accepts their defaults (the
    # built-in ones need a start, 'at_s' or 'when')
    bare = [n for n in names if not _fault_problems(registry, n)]
    variants: list[dict[str, Any]] = [{"enum": bare}] if bare else []
    for name in names:
        params = _plugin_params(registry.get("faults", name).params)
        variants.append({"type": "object", "properties": {name: params}, "required": [name],
                         "additionalProperties": False})
    return {"anyOf": variants}


def tree_schema(registry: Registry) -> dict[str, Any]:
    """The JSON Schema (draft-07) of a tree file for the loaded plugins."""
    catalogue = registry.catalogue
    bare = [t.name for t in catalogue if not any(p.required for p in t.params)]
    directives: dict[str, dict[str, Any]] = {
        "subtree": {"type": "object", "properties": {"subtree": {"anyOf": [
            {"type": "string"},
            {"type": "object", "properties": {
                "ref": {"type": "string"}, "name": {"type": "string"},
                "ports": {"type": "object", "propertyNames": {"pattern": r"^[A-Za-z_]\w*$"},
                          "description": "Port name -> value, or '{key}' to remap it."}},
             "required": ["ref"], "additionalProperties": False}]}},
            "required": ["subtree"], "additionalProperties": False,
            "description": "Insert a named subtree of this file."},
        "include": {"type": "object", "properties": {"include": {"anyOf": [
            {"type": "string"},
            {"type": "object", "properties": {"file": {"type": "string"},
                                              "subtree": {"type": "string"},
                                              "name": {"type": "string"}},
             "required": ["file"], "additionalProperties": False}]}},
            "required": ["include"], "additionalProperties": False,
            "description": "Insert another tree file's root, or one of its subtrees."},
    }
    shapes = {t.name: {"$ref": f"#/definitions/nodes/{t.name}"} for t in catalogue}
    shapes.update({name: {"$ref": f"#/definitions/directives/{name}"} for name in directives})
    # if/then on the one key rather than anyOf over every node type: a validator then reports
    # the unknown type by name, or the problems of the one type named, not 200 mismatches
    node = {
        "if": {"type": "string"},
        "then": {"enum": sorted(bare), "description": "A node type with no required "
                                                      "parameter, by name."},
        "else": {"type": "object", "minProperties": 1, "maxProperties": 1,
                 "propertyNames": {"enum": sorted(shapes)},
                 "allOf": [{"if": {"required": [name]}, "then": shape}
                           for name, shape in sorted(shapes.items())]},
    }
    plugin_roles = {}
    for role, (kind, many) in ROLES.items():
        choice = _choice(registry, kind)
        plugin_roles[role] = {"type": "array", "items": choice} if many else choice
    return {
        "$schema": "http://json-schema.org/draft-07/schema#",
        "$id": "https://bt-assembly.invalid/tree-file.schema.json",
        "title": "bt-assembly tree file",
        "type": "object",
        "properties": {
            "version": {"const": FORMAT_VERSION},
            "name": {"type": "string"},
            "description": {"type": "string"},
            "tick_period_s": {"type": "number", "minimum": MIN_TICK_PERIOD_S,
                              "maximum": MAX_TICK_PERIOD_S},
            "scene": {"anyOf": [{"const": "none"}, {"type": "null"},
                                _choice(registry, "scenes")]},
            "plugins": {"type": "object", "properties": plugin_roles,
                        "additionalProperties": False},
            "blackboard": {"type": "object",
                           "propertyNames": {"pattern": KEY_PATTERN.pattern}},
            "subtrees": {"type": "object", "additionalProperties": {"$ref": "#/definitions/node"},
                         "propertyNames": {"not": {"enum": sorted(shapes)}},
                         "description": "Named subtrees; a name may not be a node type's."},
            "faults": {"type": "array", "items": _faults(registry),
                       "description": "Faults to inject while the tree runs "
                                      "(bt_assembly.faults)."},
            "root": {"$ref": "#/definitions/node"},
        },
        "required": ["version", "root"],
        "additionalProperties": False,
        "definitions": {
            "node": node,
            "nodes": {t.name: node_schema(t) for t in catalogue},
            "directives": directives,
        },
    }
