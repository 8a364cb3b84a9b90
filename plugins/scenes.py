"""Built-in scenes: ``assembly``, the xArm-7 assembly world (``bt_assembly.sim.world``)."""

from bt_assembly import hookimpl
from bt_assembly.sim.world import AssemblyWorld


@hookimpl
def bt_assembly_register_scenes(register):
    register("assembly", AssemblyWorld)
