"""Built-in slip detectors: ``heuristic`` (the paper's gradient threshold, Table I), the
classical ``svm`` (linear) and ``random_forest``, and the neural ``lstm`` (the paper's), ``rnn``
and ``cnn``."""

from bt_assembly import hookimpl
from bt_assembly.slip.classical import RandomForestDetector, SvmDetector
from bt_assembly.slip.heuristic import GradientHeuristic
from bt_assembly.slip.neural import CnnDetector, LstmDetector, RnnDetector


@hookimpl
def bt_assembly_register_slip_detectors(register):
    register("heuristic", GradientHeuristic)
    register("lstm", LstmDetector)
    register("rnn", RnnDetector)
    register("cnn", CnnDetector)
    register("svm", SvmDetector)
    register("random_forest", RandomForestDetector)
