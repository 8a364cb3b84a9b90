"""The core node types: composites, decorators and basic leaves."""

from bt_assembly import hookimpl
from bt_assembly.behaviours import basic, blackboard, composites, decorators


@hookimpl
def bt_assembly_register_nodes(register):
    for module in (composites, decorators, basic, blackboard):
        for name, node_type in module.NODE_TYPES:
            register(name, node_type)
