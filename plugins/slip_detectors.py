"""Built-in slip detectors: ``heuristic`` (the paper's gradient threshold, Table I), the
classical ``svm`` (linear) and ``random_forest``, the neural ``lstm`` (the paper's), ``rnn``
and ``cnn``, and the ``ensemble`` that combines several of them; the slip-flag aggregators
``vote`` (the paper's 7 of 10) and ``cusum``; and the ``slip_guard`` node that runs them in a
tree."""

from bt_assembly import hookimpl
from bt_assembly.behaviours import slip_guard
from bt_assembly.slip.aggregators import AGGREGATORS
from bt_assembly.slip.classical import RandomForestDetector, SvmDetector
from bt_assembly.slip.ensemble import EnsembleDetector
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
    register("ensemble", EnsembleDetector)


@hookimpl
def bt_assembly_register_slip_aggregators(register):
    for name, factory in AGGREGATORS.items():  # vote, cusum
        register(name, factory)


@hookimpl
def bt_assembly_register_nodes(register):
    for name, node_type in slip_guard.NODE_TYPES:
        register(name, node_type)
