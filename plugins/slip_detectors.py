"""Built-in slip detectors: ``heuristic``, the paper's gradient threshold (Table I)."""

from bt_assembly import hookimpl
from bt_assembly.slip.heuristic import GradientHeuristic


@hookimpl
def bt_assembly_register_slip_detectors(register):
    register("heuristic", GradientHeuristic)
