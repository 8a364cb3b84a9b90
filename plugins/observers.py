"""Built-in tick observers: ``jsonl`` writes the run log (what ``bt-assembly run --log`` uses)."""

from bt_assembly import hookimpl
from bt_assembly.runlog import JsonlLog


@hookimpl
def bt_assembly_register_observers(register):
    register("jsonl", JsonlLog)
