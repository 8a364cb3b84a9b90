"""Slip detection at run time: what a tree's slip guard uses.

The detectors implement the contracts of :mod:`bt_assembly.protocols` (with every other plugin
contract): :class:`~bt_assembly.protocols.StreamingSlipDetector`, what the guard calls every
tick, and :class:`~bt_assembly.protocols.TrainableSlipDetector`, what ``slip train`` fits and
saves; the aggregators :class:`~bt_assembly.protocols.SlipAggregator`. Here: the shared
detector machinery and weights checks (:mod:`.detector`), the detectors (:mod:`.heuristic`,
:mod:`.classical`, :mod:`.neural`, :mod:`.ensemble`), the aggregators that turn flags into a
declaration (:mod:`.aggregators`), the streaming windows and features (:mod:`.windows`), and
the shipped weights (``weights/``, :func:`~.detector.shipped_weights_dir`).

The study that trains and evaluates them (datasets, labels, training, metrics, the report) is
:mod:`bt_assembly.slip_study`; it imports this package, never the other way round.
"""
