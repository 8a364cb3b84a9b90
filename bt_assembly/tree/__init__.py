"""Tree files, processed: YAML source with positions, the loader and validator, the spec, the
builder (with substitution and the scripted leaf), the JSON Schema and the README's reference.

What the trees are checked against (parameter declarations, node types) is the vocabulary,
:mod:`bt_assembly.vocabulary`; the registry of loaded plugins is :mod:`bt_assembly.plugins`.
"""
