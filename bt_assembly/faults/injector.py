"""Runs a tree file's faults: their schedule, and the wrappers through which they act.

The runner (:class:`~bt_assembly.runner.Runner`) builds a :class:`FaultInjector` when the tree
declares faults, and hands the tree a :class:`FaultyWorld` and faulty plugins in place of the
real ones (:class:`FaultyWorld` implements :mod:`bt_assembly.world_contract` member by
member). Every control period, before the physics steps, the injector starts the faults
whose time or trigger has come and ends those whose duration is over (a ``fault_start`` or
``fault_end`` event on the node path ``faults/<index>:<type>``); after the steps it passes the
new load-cell sample through the active faults. Ground truth (block poses, latches, the
heavy object's displacement, :attr:`~bt_assembly.sim.world.AssemblyWorld.peak_grip_force_n`)
is read through the wrapper unchanged.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
import py_trees

from ..errors import PluginError
from ..sim.world import HISTORY_SAMPLES
from ..tree.spec import PluginChoice
from ..world_contract import (
    ArmWorld,
    Clocked,
    Disturbances,
    GripperWorld,
    GroundTruth,
    SceneChecks,
    World,
)
from .base import Fault


@dataclass
class _Scheduled:
    """One fault of the tree file and where it is in its schedule."""

    path: str
    fault: Fault
    state: str = "pending"  # pending -> active -> done
    triggered_s: float | None = None
    started_s: float | None = None

    def due(self, now_s: float, blackboard: Any) -> bool:
        params = self.fault.params
        if self.triggered_s is None:
            if params["at_s"] is not None:
                self.triggered_s = params["at_s"]
            elif blackboard.get(params["when"]):
                self.triggered_s = now_s
            else:
                return False
        return now_s >= self.triggered_s + params["after_s"] - 1e-9

    def over(self, now_s: float) -> bool:
        duration = self.fault.params["duration_s"]
        return duration is not None and now_s >= self.started_s + duration - 1e-9


class _BlackboardView:
    """Read access to the run's blackboard by key, without copying it every control period."""

    def get(self, key: str, default: Any = None) -> Any:
        return py_trees.blackboard.Blackboard.storage.get(f"/{key}", default)


class FaultInjector:
    """The faults of one run.

    Args:
        choices: the tree file's ``faults:`` entries (validated by the loader).
        registry: the loaded plugins (the ``faults`` kind).
        seed: the run's seed; fault ``i`` draws from ``rng([seed, i])``.
        context: the run's context (events are recorded there).

    Raises:
        PluginError: when a fault type fails to start (the message names the file and line).
    """

    def __init__(self, choices: list[PluginChoice], registry: Any, seed: int, context: Any):
        self.context = context
        self.faults: list[_Scheduled] = []
        for index, choice in enumerate(choices):
            factory = registry.get("faults", choice.name).factory
            try:
                fault = factory(**choice.params)
            except Exception as error:
                raise PluginError(f"{choice.location}: fault '{choice.name}' failed to start: "
                                  f"{type(error).__name__}: {error}".splitlines()[0]) from None
            fault.rng = np.random.default_rng([seed, index])
            self.faults.append(_Scheduled(f"faults/{index}:{choice.name}", fault))

    @property
    def active(self) -> list[_Scheduled]:
        return [f for f in self.faults if f.state == "active"]

    def update(self, world: Any) -> None:
        """Start and end faults at the world's current time (before the physics steps)."""
        now = float(world.time_s)
        blackboard = _BlackboardView()
        for item in self.faults:
            if item.state == "pending" and item.due(now, blackboard):
                item.state, item.started_s = "active", now
                message = item.fault.start(world, blackboard)
                self.context.record(item.path, "fault_start", message,
                                    fault=item.path.split(":", 1)[1])
            if item.state == "active" and (item.over(now) or item.fault.finished(world)):
                item.state = "done"
                item.fault.stop(world)
                self.context.record(item.path, "fault_end", "ended",
                                    fault=item.path.split(":", 1)[1])

    def sample(self, t_s: float, value_n: float) -> tuple[float, float] | None:
        """A new load-cell sample through the active faults (None: lost)."""
        result: tuple[float, float] | None = (t_s, value_n)
        for item in self.active:
            result = item.fault.sample(*result)
            if result is None:
                return None
        return result

    def frame(self, frame: Any) -> Any:
        for item in self.active:
            frame = item.fault.frame(frame)
        return frame

    def plugin_call(self, role: str, method: str) -> None:
        for item in self.active:
            item.fault.plugin_call(role, method)

    def targets(self, role: str) -> set[str]:
        """The methods of the ``role`` plugin that some fault may break."""
        return {method for item in self.faults
                if (method := item.fault.breaks(role)) is not None}

    def wrap_world(self, world: Any) -> FaultyWorld:
        return FaultyWorld(world, self)

    def wrap_service(self, role: str, service: Any) -> Any:
        """``service`` itself, or a wrapper whose targeted methods consult the faults."""
        methods = self.targets(role)
        return FaultyPlugin(service, role, methods, self) if methods else service


#: The world members a :class:`FaultyWorld` passes through the active faults.
INTERCEPTED = ("step", "load_cell_n", "load_cell_sample", "load_cell_history", "camera",
               "telemetry")


def _delegated(name: str, protocol: type) -> property:
    """A read-only attribute of :class:`FaultyWorld` that is the real world's ``name``
    (an AttributeError when the real world has none, as the real world would raise)."""
    declared = protocol.__dict__[name]
    doc = getattr(declared, "__doc__", None) or ""

    def get(self: FaultyWorld) -> Any:
        return getattr(self._world, name)

    return property(get, doc=f"The real world's ``{name}`` (not faulted). {doc}".strip())


class FaultyWorld:
    """The world as the tree perceives it under the active faults.

    Implements the world contract (:mod:`bt_assembly.world_contract`, every protocol of
    :class:`~bt_assembly.world_contract.AssemblyScene`) member by member: ``step`` runs the
    fault schedule, the load-cell stream (``load_cell_n``, ``load_cell_sample``,
    ``load_cell_history``), ``camera`` and ``telemetry`` pass through the active faults, and
    every other member is the real world's, unchanged (ground truth included). There is no
    catch-all: a member the contract does not declare is not reachable through this view, so a
    new sensor cannot bypass the faults unnoticed (:data:`INTERCEPTED` lists the faulted ones;
    ``tests/test_world_contract.py`` checks that every declared member is here).

    Args:
        world: the real world.
        injector: the run's faults.

    Attributes:
        unfaulted: the real world (for code that must see the physics itself, never nodes).
    """

    def __init__(self, world: Any, injector: FaultInjector):
        self._world = world
        self._injector = injector
        self._true_t_s = math.nan
        self._sample = self._read_true()
        self._history: deque[tuple[float, float]] = deque(maxlen=HISTORY_SAMPLES)

    @property
    def unfaulted(self) -> Any:
        return self._world

    # -- members passed through unchanged (World, Clocked, ArmWorld, GripperWorld,
    #    SceneChecks, GroundTruth, Disturbances)
    reset = _delegated("reset", World)
    close = _delegated("close", World)
    time_s = _delegated("time_s", Clocked)
    kinematics = _delegated("kinematics", ArmWorld)
    arm = _delegated("arm", ArmWorld)
    tcp_pose = _delegated("tcp_pose", ArmWorld)
    gripper = _delegated("gripper", GripperWorld)
    data = _delegated("data", GripperWorld)
    block_pose = _delegated("block_pose", SceneChecks)
    blocks_between_pads = _delegated("blocks_between_pads", SceneChecks)
    blocks_gripped = _delegated("blocks_gripped", SceneChecks)
    latched = _delegated("latched", SceneChecks)
    heavy_displacement_m = _delegated("heavy_displacement_m", SceneChecks)
    params = _delegated("params", GroundTruth)
    peak_grip_force_n = _delegated("peak_grip_force_n", GroundTruth)
    block_in_tcp = _delegated("block_in_tcp", GroundTruth)
    friction_utilization = _delegated("friction_utilization", GroundTruth)
    heavy_mass_kg = _delegated("heavy_mass_kg", Disturbances)
    set_heavy_mass_kg = _delegated("set_heavy_mass_kg", Disturbances)
    apply_external_force = _delegated("apply_external_force", Disturbances)

    # -- members the faults intercept (World.step, LoadCellWorld, CameraWorld, Telemetry)

    def _read_true(self) -> tuple[float, float]:
        reader = getattr(self._world, "load_cell_sample", None)
        if reader is not None:
            return tuple(float(v) for v in reader())
        return float(self._world.time_s), float(self._world.load_cell_n())

    def step(self, period_s: float) -> None:
        """Start and end faults, step the real world, and pass a new load-cell sample through
        the active faults."""
        self._injector.update(self._world)
        self._world.step(period_s)
        t_s, value_n = self._read_true()
        if t_s != self._true_t_s:  # a new 20 Hz sample
            self._true_t_s = t_s
            faulted = self._injector.sample(t_s, value_n)
            if faulted is not None:
                self._sample = faulted
                self._history.append(faulted)

    def load_cell_n(self) -> float:
        """The latest load-cell reading the tree sees (N)."""
        return self._sample[1]

    def load_cell_sample(self) -> tuple[float, float]:
        """The latest load-cell sample the tree sees: (time stamp in s, reading in N)."""
        return self._sample

    def load_cell_history(self, since_s: float) -> list[tuple[float, float]]:
        """The samples the tree saw time-stamped after ``since_s``, faults included (a dropout
        leaves a gap), oldest first."""
        return [sample for sample in self._history if sample[0] > since_s]

    def camera(self, *args: Any, **kwargs: Any) -> Any:
        """A frame of the real world's camera through the active camera faults."""
        return self._injector.frame(self._world.camera(*args, **kwargs))

    @property
    def telemetry(self) -> Any:
        """The world's telemetry (None when it has none) with the reading the tree sees and
        the active faults (``faults``)."""
        inner = getattr(self._world, "telemetry", None)
        if inner is None:
            return None

        def telemetry() -> dict[str, Any]:
            record = dict(inner())
            reading = self._sample[1]
            record["load_cell_n"] = round(reading, 5) if math.isfinite(reading) else reading
            active = [item.path for item in self._injector.active]
            if active:
                record["faults"] = active
            return record
        return telemetry


class FaultyPlugin:
    """A plugin whose ``methods`` consult the faults before each call."""

    def __init__(self, plugin: Any, role: str, methods: set[str], injector: FaultInjector):
        self._plugin = plugin
        self._role = role
        self._methods = methods
        self._injector = injector

    def __getattr__(self, name: str) -> Any:
        attribute = getattr(self._plugin, name)
        if name not in self._methods or not callable(attribute):
            return attribute
        injector, role = self._injector, self._role

        def call(*args: Any, **kwargs: Any) -> Any:
            injector.plugin_call(role, name)
            return attribute(*args, **kwargs)
        return call
