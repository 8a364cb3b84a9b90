"""Run a tree tick by tick against its world, with observers watching every tick.

One tick is one control period (``tick_period_s``, 50 ms by default: the load cell's 20 Hz):

1. the tree is ticked once (behaviours read sensors and set arm and gripper targets);
2. the world, if the tree has a scene, advances by one period;
3. the clock advances and a tick record (status changes, blackboard changes, events) is sent
   to every observer.

The run ends when the root reaches SUCCESS or FAILURE, or at the tick limit. An exception in
a node or a plugin it calls is that node's FAILURE (a ``fault`` event with the node's path,
:func:`bt_assembly.tree.builder`); one in the world's step ends the run with FAILURE (a
``fault`` event on :data:`WORLD_PATH`); either way the observers see the end and the log is
complete. A tree file's ``faults:`` are injected through :mod:`bt_assembly.faults`.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import py_trees
from py_trees.common import Status

from ._version import __version__
from .context import RunContext, SimClock
from .errors import PluginError, UsageError, print_traceback
from .plugins import Registry, nested_params
from .runlog import FORMAT, json_safe
from .tree.builder import BuiltTree, Substitution, build_tree
from .tree.spec import PluginChoice, TreeSpec
from .vocabulary.params import MAX_TICK_PERIOD_S, MIN_TICK_PERIOD_S

logger = logging.getLogger("bt_assembly.runner")

#: The node path of faults raised by the world itself (its ``step``), in events.
WORLD_PATH = "<world>"
#: Outcome names, and the exit codes ``bt-assembly run`` uses for them.
EXIT_CODES = {"SUCCESS": 0, "FAILURE": 1, "TICK_LIMIT": 3}


@dataclass
class RunResult:
    """How a run ended.

    Attributes:
        outcome: ``SUCCESS``, ``FAILURE`` or ``TICK_LIMIT``.
        ticks: ticks executed.
        time_s: simulated time at the end.
        faults: the fault events (exceptions contained in nodes).
    """

    outcome: str
    ticks: int
    time_s: float
    faults: list[dict[str, Any]] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return EXIT_CODES[self.outcome]


def instantiate_plugin(registry: Registry, choice: PluginChoice) -> Any:
    """A new instance of the plugin a tree file chose (an ensemble gets its members built).

    Raises:
        PluginError: the plugin failed to start (one line naming the tree file's place).
    """
    factory = registry.get(choice.kind, choice.name).factory
    params = choice.params
    try:
        for nested in nested_params(factory):  # a composite (an ensemble) gets members built
            params = {**params, nested: [
                registry.get(choice.kind, member["name"]).factory(**member["params"])
                for member in params.get(nested) or []]}
        return factory(**params)
    except Exception as error:
        plugin = registry.get(choice.kind, choice.name).plugin
        print_traceback(error, f"{choice.role} '{choice.name}' (plugin '{plugin}')")
        raise PluginError(
            f"{choice.location}: {choice.role} '{choice.name}' (plugin '{plugin}') failed to "
            f"start: {type(error).__name__}: {error}".splitlines()[0]
        ) from None


class Runner:
    """Runs one episode of a tree.

    Args:
        spec: the validated tree.
        registry: the loaded plugins.
        seed: the episode's seed (world randomization, behaviours' ``context.rng``).
        substitutions: nodes to replace by scripted leaves.
        observers: extra tick observers (console, log file), beside the tree file's own.
        record_blackboard: include blackboard changes in tick records.

    Example:
        .. code-block:: python

            runner = Runner(load_tree("trees/demo.yaml", registry), registry, seed=1)
            result = runner.run(max_ticks=1000)
    """

    def __init__(
        self,
        spec: TreeSpec,
        registry: Registry,
        *,
        seed: int = 0,
        substitutions: Iterable[Substitution] = (),
        observers: Iterable[Any] = (),
        record_blackboard: bool = True,
    ):
        period = spec.tick_period_s
        if (isinstance(period, bool) or not isinstance(period, int | float)
                or not MIN_TICK_PERIOD_S <= period <= MAX_TICK_PERIOD_S):
            # the loader refuses such a tree file; a TreeSpec built in code is checked here
            raise UsageError(f"tree '{spec.name}': tick_period_s must be from "
                             f"{MIN_TICK_PERIOD_S:g} to {MAX_TICK_PERIOD_S:g} s, got {period!r}")
        self.spec = spec
        self.registry = registry
        self.seed = seed
        self.substitutions = list(substitutions)
        self.record_blackboard = record_blackboard
        self.context = RunContext(clock=SimClock(period_s=spec.tick_period_s), seed=seed,
                                  rng=np.random.default_rng(seed), registry=registry)
        self.observers = list(observers)
        self.tree: BuiltTree | None = None
        self._statuses: dict[str, str] = {}
        self._feedback: dict[str, str] = {}
        self._blackboard: dict[str, str] = {}
        self._faults: list[dict[str, Any]] = []
        self._started = False
        self.fault_injector: Any = None

    # -- lifecycle -----------------------------------------------------------------------

    def start(self) -> dict[str, Any]:
        """Create the world and plugins, build the tree and notify observers. Returns the header.

        Raises:
            PluginError: when a chosen plugin or the scene fails to start.
            UsageError: when a substitution matches no node.

        When it raises, the world it created is closed again.
        """
        try:
            return self._start()
        except BaseException:
            self.close()
            raise

    def _start(self) -> dict[str, Any]:
        py_trees.blackboard.Blackboard.clear()
        for role, choices in self.spec.plugins.items():
            instances = [instantiate_plugin(self.registry, c) for c in choices]
            if role == "observers":
                self.observers.extend(instances)
            else:
                self.context.services[role] = instances[0]
        if self.spec.scene is not None:
            world = instantiate_plugin(self.registry, self.spec.scene)
            self.context.world = world  # first: a reset that raises still closes it
            world.reset(self.seed)
        if self.spec.faults:
            self._inject_faults()
        for key, value in self.spec.blackboard.items():
            py_trees.blackboard.Blackboard.set(f"/{key}", value)
        self.tree = build_tree(self.spec, self.registry, self.context, self.substitutions)
        self._statuses = {path: "INVALID" for path in self.tree.nodes}
        self._blackboard = self._encoded_blackboard() if self.record_blackboard else {}
        header = {
            "type": "header",
            "format": FORMAT,
            "version": __version__,
            "seed": self.seed,
            "substitutions": [{"pattern": s.pattern, "script": s.script,
                               **({"writes": sorted(s.writes)} if s.writes else {})}
                              for s in self.substitutions],
            "tree": self.spec.to_dict(),
            "skeleton": self.tree.skeleton(),
            "blackboard": {k: json.loads(v) for k, v in self._blackboard.items()},
        }
        self._started = True
        self._notify("on_start", header)
        return header

    def _inject_faults(self) -> None:
        """Hand the tree the world and plugins as the tree file's faults make them look."""
        from .faults import FaultInjector

        injector = FaultInjector(self.spec.faults, self.registry, self.seed, self.context)
        if self.context.world is not None:
            self.context.world = injector.wrap_world(self.context.world)
        for role, service in list(self.context.services.items()):
            self.context.services[role] = injector.wrap_service(role, service)
        self.fault_injector = injector

    def close(self) -> None:
        """Release the world."""
        world = self.context.world
        if world is not None:
            world.close()
            self.context.world = None

    # -- ticking -------------------------------------------------------------------------

    def tick(self) -> dict[str, Any]:
        """Tick the tree once, step the world, and return the tick record."""
        assert self.tree is not None, "call start() first"
        clock = self.context.clock
        self.context.events.clear()
        self.tree.root.tick_once()
        world_failed = False
        if self.context.world is not None:
            try:
                self.context.world.step(clock.period_s)
            except Exception as error:  # the physics gave up: end the run, log written
                world_failed = True
                message = f"{type(error).__name__}: {error}".splitlines()[0]
                logger.error("world: exception in step: %s", message)
                self.context.record(WORLD_PATH, "fault", f"exception in step: {message}",
                                    phase="step", error=type(error).__name__)
                self.tree.root.stop(Status.INVALID)
        changed, feedback = {}, {}
        for path, node in self.tree.nodes.items():
            status = node.status.name
            if self._statuses[path] != status:
                self._statuses[path] = status
                changed[path] = status
            message = node.feedback_message or ""
            if self._feedback.get(path, "") != message:
                self._feedback[path] = message
                feedback[path] = message
        events = [json_safe(e) for e in self.context.events]
        self._faults.extend(e for e in events if e["kind"] == "fault")
        record = {
            "type": "tick",
            "tick": clock.tick,
            "time_s": round(clock.time_s, 9),
            "status": Status.FAILURE.name if world_failed else self.tree.root.status.name,
            "changed": changed,
            "feedback": feedback,
            "blackboard": self._blackboard_changes() if self.record_blackboard else {},
            "events": events,
        }
        telemetry = getattr(self.context.world, "telemetry", None)
        if telemetry is not None:
            record["world"] = json_safe(telemetry())
        clock.tick += 1
        self._notify("on_tick", record)
        return record

    def run(self, max_ticks: int = 10_000, *, step: Any = None) -> RunResult:
        """Tick until SUCCESS, FAILURE or ``max_ticks``; the world is closed at the end.

        Args:
            max_ticks: the tick limit.
            step: called with each tick record before the next tick (``--step`` waits there).

        The world is closed also when :meth:`start` fails (a ``--substitute`` that matches no
        node, a plugin that fails to start).
        """
        outcome = "TICK_LIMIT"
        try:
            if not self._started:
                self.start()
            for _ in range(max_ticks):
                record = self.tick()
                if record["status"] in (Status.SUCCESS.name, Status.FAILURE.name):
                    outcome = record["status"]
                    break
                if step is not None:
                    step(record)
        finally:
            self.close()
        result = RunResult(outcome, self.context.clock.tick, self.context.clock.time_s,
                           list(self._faults))
        self._notify("on_end", self.end_record(result.outcome))
        return result

    def end_record(self, outcome: str) -> dict[str, Any]:
        """The run log's last record for a run that ended with ``outcome`` now (``run`` sends
        it to the observers; a caller that ticks the runner itself, as an episode of a
        campaign does, sends it to its own)."""
        return {"type": "end", "outcome": outcome, "ticks": self.context.clock.tick,
                "time_s": round(self.context.clock.time_s, 9), "faults": len(self._faults)}

    # -- helpers -------------------------------------------------------------------------

    def _encoded_blackboard(self) -> dict[str, str]:
        storage = py_trees.blackboard.Blackboard.storage
        return {key.lstrip("/"): json.dumps(json_safe(value), sort_keys=True)
                for key, value in storage.items()}

    def _blackboard_changes(self) -> dict[str, Any]:
        current = self._encoded_blackboard()
        changes = {key: json.loads(text) for key, text in current.items()
                   if self._blackboard.get(key) != text}
        self._blackboard = current
        return changes

    def _notify(self, method: str, payload: dict[str, Any]) -> None:
        for observer in list(self.observers):
            try:
                getattr(observer, method)(payload)
            except Exception as error:  # an observer's bug must not stop the run
                logger.error("observer %r raised in %s and was detached: %s",
                             observer, method, error)
                self.observers.remove(observer)
