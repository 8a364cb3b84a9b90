"""An example bt-assembly plugin: the ``count_up`` leaf node.

The whole plugin is this module. ``pyproject.toml`` names it in the ``bt_assembly.plugins``
entry-point group; at start-up bt-assembly imports it and calls its
``bt_assembly_register_nodes`` hook, which registers the node type. From then on tree files can
use ``count_up`` like any built-in node, and ``bt-assembly nodes`` documents it from the class's
docstring, ``PARAMS``, ``READS`` and ``WRITES``.
"""

from __future__ import annotations

from py_trees.common import Status

import bt_assembly
from bt_assembly import Behaviour, Key, Param

__version__ = "0.1.0"


class CountUp(Behaviour):
    """Add one to a blackboard counter on every tick; succeed once it reaches ``target``.

    - RUNNING while the counter, after this tick's increment, is below ``target``.
    - SUCCESS on the tick the counter reaches ``target`` (or when it is already past it).
    - FAILURE when the key holds something other than an integer.

    The counter starts from the key's current value (0 when the key is unset) and is not reset
    when the node restarts: reset it with ``set_blackboard`` to count again.

    .. code-block:: yaml

        blackboard: {attempts: 0}
        root:
          count_up: {key: attempts, target: 3}
    """

    PARAMS = (
        Param("key", "str", "The blackboard key holding the counter.", blackboard=False),
        Param("target", "int", "The count at which the node succeeds.", default=3, minimum=1),
    )
    READS = (Key.named_by("key", "The counter's current value (0 when unset)."),)
    WRITES = (Key.named_by("key", "The counter, incremented on every tick."),)

    def update(self) -> Status:
        key = self.params["key"]
        target = self.param("target")  # may be a "{key}" blackboard reference
        count = self.blackboard.get(key) if self.blackboard.exists(key) else 0
        if isinstance(count, bool) or not isinstance(count, int):
            self.feedback_message = f"'{key}' holds {count!r}, not an integer"
            return Status.FAILURE
        count += 1
        self.blackboard.set(key, count, overwrite=True)
        self.feedback_message = f"{key}={count}/{target}"
        return Status.SUCCESS if count >= target else Status.RUNNING


@bt_assembly.hookimpl
def bt_assembly_register_nodes(register):
    register("count_up", CountUp)
