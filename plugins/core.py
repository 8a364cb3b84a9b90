"""The core node types: composites, decorators and basic leaves."""

from bt_assembly import hookimpl
from bt_assembly.behaviours import basic, blackboard, composites, decorators
from bt_assembly.tree.scripted import Scripted


@hookimpl
def bt_assembly_register_nodes(register):
    for node_type in (*composites.NODE_TYPES, *decorators.NODE_TYPES):
        register(node_type.name, node_type)
    register("success", basic.Success)
    register("failure", basic.Failure)
    register("running", basic.Running)
    register("wait", basic.Wait)
    register("log", basic.Log)
    register("scripted", Scripted)
    register("set_blackboard", blackboard.SetBlackboard)
    register("check_blackboard", blackboard.CheckBlackboard)
