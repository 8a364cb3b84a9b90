"""Draw a tree with its statuses, in py_trees' text style and symbols.

The drawing is made from the tree's *skeleton* (path, name, depth, shape) and a status and
feedback per path, not from live behaviours, so ``bt-assembly replay`` draws exactly what
``bt-assembly run`` drew.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import py_trees
from py_trees.common import Status

_ESCAPE = re.compile(r"\x1b\[[0-9;]*m")


def symbols(*, unicode: bool, color: bool) -> dict[Any, str]:
    """py_trees' unicode or ascii symbol table, with colors stripped when ``color`` is off."""
    table = dict(py_trees.display.unicode_symbols if unicode else py_trees.display.ascii_symbols)
    if not color:
        table = {key: _ESCAPE.sub("", value) for key, value in table.items()}
    return table


def render(
    skeleton: list[dict[str, Any]],
    statuses: Mapping[str, str],
    feedback: Mapping[str, str] | None = None,
    *,
    unicode: bool = True,
    color: bool = False,
) -> str:
    """The tree as text, one node a line, with status and feedback.

    Args:
        skeleton: ``[{path, name, depth, shape}]`` in depth-first order.
        statuses: path -> status name (``SUCCESS``, ``FAILURE``, ``RUNNING``, ``INVALID``).
        feedback: path -> feedback message.
        unicode: use py_trees' unicode symbols (else ascii).
        color: keep the ANSI colors of the status symbols.
    """
    table = symbols(unicode=unicode, color=color)
    feedback = feedback or {}
    lines = []
    for node in skeleton:
        status = Status[statuses.get(node["path"], "INVALID")]
        message = feedback.get(node["path"], "")
        suffix = f" -- {message}" if message else ""
        name = node["name"].replace("\n", " ")
        lines.append(f"{'    ' * node['depth']}{table[node['shape']]} {name} [{table[status]}]"
                     f"{suffix}")
    return "\n".join(lines)
