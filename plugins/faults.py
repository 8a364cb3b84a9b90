"""Built-in fault types for a tree file's ``faults:`` section: load-cell dropout, stuck value,
spikes, drift and extra noise; black or missing camera frames and depth holes; a tug on the
held block and a heavier object; a plugin that raises (see :mod:`bt_assembly.faults`)."""

from bt_assembly import hookimpl
from bt_assembly.faults import camera, physical, plugin_errors, sensor


@hookimpl
def bt_assembly_register_faults(register):
    for module in (sensor, camera, physical, plugin_errors):
        for name, factory in module.FAULT_TYPES:
            register(name, factory)
