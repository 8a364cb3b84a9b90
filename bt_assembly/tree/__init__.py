"""Tree files: YAML source with positions, parameter declarations, the node catalogue, the
loader and validator, the builder, and the JSON Schema."""
