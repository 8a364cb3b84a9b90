"""Fault injection: declared in a tree file's ``faults:`` section, applied while the tree runs.

A robot framework is trusted when it fails safe and says why. Faults make that testable: each
entry of a tree file's ``faults:`` list names a fault type (a plugin kind, ``faults``; the
built-in ones are in :mod:`plugins.faults`) with its parameters and a schedule:

.. code-block:: yaml

    faults:
      - load_cell_stuck: {when: slip_guard_active, after_s: 1.0, duration_s: 2.0}
      - tug: {when: slip_guard_active, after_s: 2.0, force_n: 6.0}
      - camera_black: {at_s: 0.0, duration_s: 3.0}

Schedule (every fault type takes it, :data:`~bt_assembly.faults.base.SCHEDULE_PARAMS`): the
fault starts at simulated time ``at_s``, or ``after_s`` after the blackboard key ``when``
first reads true, and lasts ``duration_s`` (to the end of the run when null). Faults act on
what the tree *perceives* (the 20 Hz load-cell stream, camera frames, plugin calls) or on the
*physics* (a tug on the held block, a heavier object); the simulator's ground truth, which the
campaign judges from, is never faulted.

Modules: :mod:`.base` (the fault protocol and schedule), :mod:`.sensor` (load-cell faults),
:mod:`.camera` (camera faults), :mod:`.physical` (disturbances), :mod:`.plugin_errors` (a
plugin that raises) and :mod:`.injector` (runs the schedule and wraps the world and plugins).
"""

from .base import SCHEDULE_PARAMS, Fault, InjectedFault
from .injector import FaultInjector

__all__ = ["SCHEDULE_PARAMS", "Fault", "FaultInjector", "InjectedFault"]
