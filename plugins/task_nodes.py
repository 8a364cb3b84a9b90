"""Built-in node types of the assembly task (perception, motion, gripper, slip guard)."""

from bt_assembly import hookimpl
from bt_assembly.behaviours import gripper, motion, perception


@hookimpl
def bt_assembly_register_nodes(register):
    for module in (perception, gripper, motion):
        for name, node_type in module.NODE_TYPES:
            register(name, node_type)
