"""A tree file drawn as a Graphviz graph (DOT), in py_trees' own shapes and colours.

``bt-assembly draw TREE --out tree.dot`` writes it; ``--out tree.svg`` or ``.png`` renders it
with Graphviz's ``dot`` when that program is installed. Drawn from the loaded tree (subtrees
and includes expanded, defaults filled in), so it needs no scene and no plugin instance:
a sequence is an orange box, a selector a cyan octagon, a parallel a gold parallelogram, a
decorator an ellipse and a leaf a grey ellipse, as ``py_trees.display`` draws them; each node
shows its name, its type when the name is another, the parameters the file gave it, its
conditions and its remapped keys.
"""

from __future__ import annotations

import json
from typing import Any

from ..vocabulary.catalogue import Catalogue, NodeKind
from .spec import NodeSpec, TreeSpec

#: Shape and fill per composite type (py_trees.display's), then per node kind.
_COMPOSITES = {"sequence": ("box", "orange"), "selector": ("octagon", "cyan"),
               "parallel": ("parallelogram", "gold")}
_KINDS = {NodeKind.DECORATOR: ("ellipse", "ghostwhite"), NodeKind.LEAF: ("ellipse", "gray")}
#: Longest parameter text shown in a node's label.
MAX_LABEL_CHARS = 60


def _label(node: NodeSpec, defaults: dict[str, Any]) -> str:
    lines = [node.name if node.name == node.type else f"{node.name}\n({node.type})"]
    for key, value in node.params.items():
        if defaults.get(key, object()) == value:
            continue
        text = f"{key}: {json.dumps(value, default=str)}"
        lines.append(_clipped(text))
    lines += [_clipped(f"{key}: {text}") for key, text in node.conditions.items()]
    if node.remap:
        lines.append(_clipped("remap: " + ", ".join(f"{k}->{v}" for k, v in node.remap.items())))
    return "\n".join(lines)


def _clipped(text: str) -> str:
    return text if len(text) <= MAX_LABEL_CHARS else text[:MAX_LABEL_CHARS - 3] + "..."


def tree_dot(spec: TreeSpec, catalogue: Catalogue) -> str:
    """The DOT text of ``spec``'s tree (nodes named by their paths)."""
    import pydot

    graph = pydot.Dot(graph_type="digraph", ordering="out", rankdir="TB")
    graph.set_node_defaults(fontname="times-roman", style="filled")
    for node in spec.root.walk():
        node_type = catalogue[node.type] if node.type in catalogue else None  # noqa: SIM401
        kind = node_type.kind if node_type is not None else NodeKind.LEAF
        shape, colour = _COMPOSITES.get(node.type, _KINDS.get(kind, ("ellipse", "gray")))
        defaults = {p.name: p.default for p in node_type.params if not p.required} \
            if node_type is not None else {}
        graph.add_node(pydot.Node(json.dumps(node.path), label=json.dumps(_label(node, defaults)),
                                  shape=shape, fillcolor=colour))
        for child in node.all_children():
            graph.add_edge(pydot.Edge(json.dumps(node.path), json.dumps(child.path)))
    return graph.to_string()
