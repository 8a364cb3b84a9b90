"""The engine of the task leaves: :class:`TaskBehaviour` runs a *plan*, one action a tick.

Every node of the assembly task (:mod:`.motion`, :mod:`.gripper`, :mod:`.perception`) is a
:class:`TaskBehaviour`: its plan is a generator that yields one :class:`Action` at a time (a
Cartesian :class:`Move`, a :class:`Gripper` command, a :class:`Wait`). The plan is written
like the blocking script of :mod:`bt_assembly.sim.scripted`, but it runs one tick at a time:

- ``initialise`` starts the plan; the first action starts on the same tick;
- ``update`` returns RUNNING while an action runs, starts the next one as soon as one is done
  and returns SUCCESS when the plan is exhausted;
- a failure (out of reach, IK failure on the way, timeout, unmet postcondition) returns
  FAILURE with the reason in ``feedback_message`` and a ``failure`` event in the run log;
- ``terminate(INVALID)`` (preemption by a parallel guard or a higher-priority branch) stops
  the running action cleanly: the arm holds the pose its reference has reached, the gripper
  holds the opening its ramp has reached, and a ``preempted`` event is recorded.

The runner ticks the tree and then steps the world by one control period, so a behaviour
sets targets and the physics moves between two of its ticks.

Also here: the small helpers plans share (:func:`tool_yaw`, :func:`nearest_equivalent`,
:func:`unit_xy`, :func:`block_pose_from`). The geometry of where a move may go is in
:mod:`.clearance`; the node types built on this engine are in :mod:`.motion`, :mod:`.gripper`
and :mod:`.perception`.
"""

from __future__ import annotations

import math
from collections.abc import Generator, Sequence
from typing import Any

import numpy as np
from py_trees.common import Status

from ..behaviour import Behaviour
from ..sim.kinematics import UnreachableTarget
from ..sim.rotations import top_down_rotation
from ..sim.trajectory import CartesianMove

#: Extra simulated time a move may take beyond its planned duration and settling.
MOVE_TIMEOUT_MARGIN_S = 2.0


class StepFailed(Exception):
    """A step of a plan cannot go on; the message is the one-line reason shown to users."""

    def __init__(self, reason: str, **data: Any):
        super().__init__(reason)
        self.reason = reason
        self.data = data



# ----------------------------------------------------------------------------- actions


class Action:
    """One step of a plan. ``poll`` returns True once the step is done, or raises StepFailed."""

    label = "action"

    def start(self, node: TaskBehaviour) -> None:
        """Begin the step (called on the tick the previous step finished)."""

    def poll(self, node: TaskBehaviour) -> bool:
        """Whether the step is done; raises :class:`StepFailed` when it cannot be done."""
        return True

    def stop(self, node: TaskBehaviour) -> None:
        """Stop the step where it is (preemption)."""


class Move(Action):
    """A straight-line TCP move (minimum-jerk), then ``settle_s`` of rest.

    Args:
        position_m: the TCP target (world frame).
        yaw_rad: the tool's yaw, pointing straight down; None keeps the current orientation.
        speed_m_s: peak TCP speed.
        settle_s: rest after the motion ends, before the step is done.
        label: what the move does, for messages ("descend onto black").
        until: ``until(node)``, checked every tick of the motion: once it holds, the arm
            stops where it is and the step is done (``stopped_early`` tells which way it
            ended).
    """

    def __init__(self, position_m: Sequence[float], yaw_rad: float | None = None, *,
                 speed_m_s: float = 0.1, settle_s: float = 0.2, label: str = "move",
                 until: Any = None):
        self.position_m = np.asarray(position_m, dtype=float)
        self.yaw_rad = yaw_rad
        self.speed_m_s = speed_m_s
        self.settle_s = settle_s
        self.label = label
        self.until = until
        self.stopped_early = False
        self.move: CartesianMove | None = None

    def _where(self) -> str:
        x, y, z = self.position_m
        return f"({x:.3f}, {y:.3f}, {z:.3f}) m"

    def start(self, node: TaskBehaviour) -> None:
        world = node.world
        rotation = None if self.yaw_rad is None else top_down_rotation(self.yaw_rad)
        self.move = CartesianMove(world.kinematics, self.position_m, rotation,
                                  speed_m_s=self.speed_m_s)
        try:
            world.arm.start(self.move)
        except UnreachableTarget:
            self.move = None
            raise StepFailed(f"{self.label}: target {self._where()} is out of reach",
                             target_m=self.position_m.tolist()) from None
        self.started_s = node.now_s
        self.deadline_s = (self.started_s + self.move.duration_s + self.settle_s
                           + MOVE_TIMEOUT_MARGIN_S)
        self.settled_at_s: float | None = None

    def poll(self, node: TaskBehaviour) -> bool:
        world = node.world
        now = node.now_s
        if self.move.failed:
            raise StepFailed(f"{self.label}: IK failed on the way to {self._where()}",
                             target_m=self.position_m.tolist())
        if world.arm.move is not self.move:
            raise StepFailed(f"{self.label}: the move was replaced by another one")
        if world.arm.busy and self.until is not None and self.until(node):
            world.arm.preempt()
            self.stopped_early = True
            return True
        if world.arm.busy:
            if now > self.deadline_s:
                raise StepFailed(f"{self.label}: timeout, the move to {self._where()} did not "
                                 f"finish in {self.deadline_s - self.started_s:.1f} s")
            return False
        if self.settled_at_s is None:
            self.settled_at_s = now + self.settle_s
        return now >= self.settled_at_s - 1e-9

    def stop(self, node: TaskBehaviour) -> None:
        arm = node.world.arm
        if self.move is not None and arm.move is self.move:
            arm.preempt()


class Gripper(Action):
    """Command one jaw's opening (m) and wait until the ramp has got there and ``settle_s``
    has passed since the command."""

    def __init__(self, opening_m: float, *, settle_s: float, label: str):
        self.opening_m = opening_m
        self.settle_s = settle_s
        self.label = label

    def start(self, node: TaskBehaviour) -> None:
        gripper = node.world.gripper
        gripper.command_opening_m(self.opening_m)
        self.target_m = gripper.target_opening_m  # clipped to the jaws' range
        self.done_at_s = node.now_s + self.settle_s

    def poll(self, node: TaskBehaviour) -> bool:
        commanded = node.world.gripper.commanded_opening_m
        at_target = commanded is not None and abs(commanded - self.target_m) < 1e-9
        return at_target and node.now_s >= self.done_at_s - 1e-9

    def stop(self, node: TaskBehaviour) -> None:
        gripper = node.world.gripper
        here = gripper.commanded_opening_m
        gripper.command_opening_m(here if here is not None else gripper.opening_m(
            node.world.data))


class Wait(Action):
    """Let ``seconds`` of simulated time pass, or until ``until(node)`` holds, whichever is
    first when ``until`` is given."""

    def __init__(self, seconds: float, *, until: Any = None, label: str = "wait"):
        self.seconds = seconds
        self.until = until
        self.label = label

    def start(self, node: TaskBehaviour) -> None:
        self.done_at_s = node.now_s + self.seconds

    def poll(self, node: TaskBehaviour) -> bool:
        if self.until is not None and self.until(node):
            return True
        return node.now_s >= self.done_at_s - 1e-9


Plan = Generator[Action, None, None]


# ----------------------------------------------------------------------------- base class


class TaskBehaviour(Behaviour):
    """Runs :meth:`plan` one action at a time (see the module docstring). Not a node type."""

    def plan(self) -> Plan:
        """Yield the actions of one execution; raise :class:`StepFailed` to fail."""
        yield from ()

    @property
    def world(self) -> Any:
        """The scene (:class:`bt_assembly.world_contract.TaskWorld`; under faults, the view
        :class:`~bt_assembly.faults.injector.FaultyWorld` gives)."""
        return self.context.world

    @property
    def now_s(self) -> float:
        """The simulated time of this tick: the run's clock, which every node and event reads
        (the world's own ``time_s`` is the physics', kept equal to it by the runner; see
        :mod:`bt_assembly.world_contract`)."""
        return self.context.clock.time_s

    def initialise(self) -> None:
        self._plan: Plan | None = None
        self._action: Action | None = None
        self._failed: StepFailed | None = None
        self.feedback_message = ""
        if self.context.world is None:
            self._failed = StepFailed(f"{self.name} needs a simulated world: add 'scene: "
                                      "assembly' to the tree file")
            return
        self._plan = self.plan()

    def update(self) -> Status:
        if self._failed is not None:
            return self._fail(self._failed)
        try:
            while True:
                if self._action is None:
                    self._action = next(self._plan)
                    self._action.start(self)
                if not self._action.poll(self):
                    self.feedback_message = self._action.label
                    return Status.RUNNING
                self._action = None
        except StopIteration:
            self._action = None
            self._plan = None
            return Status.SUCCESS
        except StepFailed as failure:
            return self._fail(failure)

    def _fail(self, failure: StepFailed) -> Status:
        if self._action is not None:
            self._action.stop(self)
            self._action = None
        self._plan = None
        self._failed = None
        self.feedback_message = failure.reason
        self.context.record(self.path, "failure", failure.reason, node_type=type(self).__name__,
                            **failure.data)
        return Status.FAILURE

    def terminate(self, new_status: Status) -> None:
        action = getattr(self, "_action", None)
        if action is not None:
            action.stop(self)
            if new_status == Status.INVALID:
                self.feedback_message = f"preempted during: {action.label}"
                self.context.record(self.path, "preempted", f"preempted during: {action.label}",
                                    action=action.label)
        self._action = None
        plan = getattr(self, "_plan", None)
        if plan is not None:
            plan.close()
        self._plan = None
        self.on_stop(new_status)

    def on_stop(self, new_status: Status) -> None:
        """Called at the end of every execution (success, failure or preemption)."""

    # -- helpers for plans ---------------------------------------------------------------

    def tcp(self) -> tuple[np.ndarray, float]:
        """The measured TCP position (m) and the tool's yaw (rad) for a top-down tool."""
        position, rotation = self.world.tcp_pose()
        return position, tool_yaw(rotation)

    def reference(self) -> tuple[np.ndarray, np.ndarray]:
        """The TCP pose the arm controller holds (position (m), rotation): where the next move
        starts from, free of the servos' tracking error under load."""
        world = self.world
        return world.kinematics.forward(world.arm.q_ref)

    def write(self, key: str, value: Any) -> None:
        self.blackboard.set(key, value, overwrite=True)

    def read(self, key: str, what: str) -> Any:
        """A blackboard value, or StepFailed naming the key and who should have written it."""
        if not self.blackboard.exists(key):
            raise StepFailed(f"blackboard key '{key}' is not set ({what})")
        return self.blackboard.get(key)


def tool_yaw(rotation: np.ndarray) -> float:
    """The yaw of a top-down tool: its jaw (tool y) axis is ``(-sin yaw, cos yaw, 0)``."""
    return math.atan2(-rotation[0, 1], rotation[1, 1])



def nearest_equivalent(angle_rad: float, reference_rad: float, period_rad: float) -> float:
    """The angle ``angle_rad + k * period_rad`` closest to ``reference_rad``."""
    k = round((reference_rad - angle_rad) / period_rad)
    return angle_rad + k * period_rad


def unit_xy(direction: Sequence[float], what: str) -> np.ndarray:
    """A horizontal unit vector from a 2- or 3-element direction (z is ignored)."""
    values = [float(v) for v in direction]
    if len(values) not in (2, 3):
        raise StepFailed(f"{what} needs 2 or 3 components, got {len(values)}")
    vector = np.array(values[:2])
    norm = float(np.linalg.norm(vector))
    if not math.isfinite(norm) or norm < 1e-9:
        raise StepFailed(f"{what} {values} has no horizontal component")
    return vector / norm


def block_pose_from(blocks: Any, color: str) -> dict[str, float]:
    """The pose of ``color`` from the ``blocks`` blackboard value, or StepFailed."""
    if not isinstance(blocks, dict) or color not in blocks:
        seen = ", ".join(sorted(blocks)) if isinstance(blocks, dict) else "none"
        raise StepFailed(f"no pose for the {color} block on the blackboard (blocks: {seen}); "
                         "run detect_blocks first", block=color)
    pose = blocks[color]
    try:
        return {k: float(pose[k]) for k in ("x", "y", "z", "yaw")}
    except (KeyError, TypeError, ValueError):
        raise StepFailed(f"the blackboard pose of the {color} block is malformed: "
                         f"{pose!r}"[:160], block=color) from None
