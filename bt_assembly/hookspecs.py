"""The plugin contract: the hooks a bt-assembly plugin may implement.

A plugin is a module (or object) found through the ``bt_assembly.plugins`` entry-point group;
the built-in plugins in ``plugins/`` are found the same way. Each hook is called once per plugin
at start-up with a ``register`` callback; the plugin calls ``register(name, factory)`` for each
thing it provides. The host checks every registration (name syntax, duplicates across plugins,
the factory's protocol) and, when something is wrong, marks that plugin *broken* with the reason,
drops everything it registered, and carries on with the others.

Example:
    .. code-block:: python

        # my_plugin.py, with an entry point:  [project.entry-points."bt_assembly.plugins"]
        #                                      my_plugin = "my_plugin"
        from bt_assembly import hookimpl

        @hookimpl
        def bt_assembly_register_nodes(register):
            register("beep", Beep)           # a bt_assembly.Behaviour subclass

Hooks return nothing; what counts is what they register. No hook is ``firstresult``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pluggy

PROJECT = "bt_assembly"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

Register = Callable[[str, Any], None]


@hookspec
def bt_assembly_register_nodes(register: Register) -> None:
    """Register node types usable in tree files.

    Called once per plugin at start-up.

    Args:
        register: ``register(name, factory)``; ``factory`` is a
            :class:`bt_assembly.Behaviour` subclass (a leaf, declared through its ``PARAMS``,
            ``READS``, ``WRITES`` and docstring) or a
            :class:`bt_assembly.vocabulary.catalogue.NodeType` (for decorators and composites).
    """


@hookspec
def bt_assembly_register_slip_detectors(register: Register) -> None:
    """Register slip detectors, chosen in a tree file with ``plugins: {slip_detector: NAME}``.

    Args:
        register: ``register(name, factory)``; ``factory(**params)`` returns an object that
            implements :class:`bt_assembly.protocols.StreamingSlipDetector` (what the slip
            guard calls) and, to be trained with ``bt-assembly slip train``, also
            :class:`bt_assembly.protocols.TrainableSlipDetector` (a factory with any of
            ``fit``, ``save``, ``load`` must have all four methods). An optional ``PARAMS``
            attribute (a tuple of :class:`bt_assembly.Param`) lets the loader validate the
            parameters given in the tree file. A factory that combines other detectors (as
            :class:`bt_assembly.slip.ensemble.EnsembleDetector` does) names the parameters
            holding them in a ``MEMBERS`` attribute (a name or a tuple of names): the loader
            validates each entry there as a slip-detector choice, and the runner passes the
            built members.
    """


@hookspec
def bt_assembly_register_slip_aggregators(register: Register) -> None:
    """Register slip-flag aggregators, chosen with ``plugins: {slip_aggregator: NAME}``.

    An aggregator turns the detector's per-tick output into the slip guard's decision (the
    paper's "more than six of the last ten flags").

    Args:
        register: ``register(name, factory)``; ``factory(**params)`` returns an object with
            ``update(value) -> bool`` (fed the tick's flag or probability, see the factory's
            ``INPUT``: ``"flag"`` or ``"probability"``) and ``reset()``. Optional ``PARAMS``.
    """


@hookspec
def bt_assembly_register_block_detectors(register: Register) -> None:
    """Register block detectors (vision), chosen with ``plugins: {vision: NAME}``.

    Args:
        register: ``register(name, factory)``; ``factory(**params)`` returns an object that
            implements :class:`bt_assembly.protocols.BlockDetector`. Optional ``PARAMS`` as for
            slip detectors.
    """


@hookspec
def bt_assembly_register_scenes(register: Register) -> None:
    """Register simulated scenes, chosen with ``scene: NAME`` or ``scene: {name: NAME, params}``.

    Args:
        register: ``register(name, factory)``; ``factory(**params)`` returns an object that
            implements :class:`bt_assembly.protocols.World`. Optional ``PARAMS``.
    """


@hookspec
def bt_assembly_register_observers(register: Register) -> None:
    """Register tick observers (loggers), chosen with ``plugins: {observers: [NAME, ...]}``.

    Args:
        register: ``register(name, factory)``; ``factory(**params)`` returns an object that
            implements :class:`bt_assembly.protocols.TickObserver`. Optional ``PARAMS``.
    """


@hookspec
def bt_assembly_register_faults(register: Register) -> None:
    """Register fault types, injected from a tree file's ``faults:`` section.

    Args:
        register: ``register(name, factory)``; ``factory(**params)`` returns a
            :class:`bt_assembly.faults.Fault` (its ``PARAMS`` start with
            :data:`bt_assembly.faults.SCHEDULE_PARAMS`; its docstring is the catalogue entry).
    """
