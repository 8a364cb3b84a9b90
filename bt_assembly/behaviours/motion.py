"""Arm motion leaves of the assembly task: ``mate``, ``orient``, ``push``, ``back_off``.

Also the machinery that every task leaf (here, in :mod:`.gripper` and in :mod:`.perception`)
shares: :class:`TaskBehaviour` runs a behaviour's *plan*, a generator that yields one
:class:`Action` at a time (a Cartesian move, a gripper command, a wait). The plan is written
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
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Generator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from py_trees.common import Status

from ..behaviour import Behaviour
from ..sim.kinematics import UnreachableTarget
from ..sim.layout import rectangles_gap
from ..sim.rotations import top_down_rotation
from ..sim.scripted import BACK_OFF_M, BLOCK_HALF_LENGTH_M, BLOCK_WIDTH_M, HOLD_HEIGHT_M
from ..sim.trajectory import CartesianMove
from ..sim.world import BLOCKS as BLOCKS_IN_SCENE
from ..sim.world import HEAVY_KEEP_OUT
from ..vocabulary.params import Key, Param

#: Extra simulated time a move may take beyond its planned duration and settling.
MOVE_TIMEOUT_MARGIN_S = 2.0

#: Block length (m): the blocks are 0.15 x 0.04 x 0.04 m.
BLOCK_LENGTH_M = 2 * BLOCK_HALF_LENGTH_M


class StepFailed(Exception):
    """A step of a plan cannot go on; the message is the one-line reason shown to users."""

    def __init__(self, reason: str, **data: Any):
        super().__init__(reason)
        self.reason = reason
        self.data = data


@dataclass(frozen=True)
class KeyWhen(Key):
    """A blackboard key that a node reads only when one of its parameters has a given value.

    The loader's check that every read key is written somewhere then applies only to nodes
    that really read it (``back_off`` with an explicit ``direction`` needs no push before it).

    Args:
        param: the parameter tested.
        equals: the value that makes the node read the key.
    """

    param: str = ""
    equals: Any = None

    def resolve(self, params: dict[str, Any]) -> str | None:
        return super().resolve(params) if params.get(self.param) == self.equals else None

    def describe(self) -> str:
        shown = "null" if self.equals is None else repr(self.equals)
        return f"{super().describe()} (when {self.param} is {shown})"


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


def wrap(angle_rad: float) -> float:
    """An angle wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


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


def _check_direction(params: dict[str, Any], name: str) -> list[str]:
    value = params.get(name)
    if not isinstance(value, list):
        return []
    if len(value) not in (2, 3):
        return [f"'{name}' needs 2 or 3 components [x, y] or [x, y, z], got {len(value)}"]
    if math.hypot(value[0], value[1]) < 1e-9:
        return [f"'{name}' {value} has no horizontal component"]
    return []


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


#: Approach angles tried by mate, off the connector axis (rad): the magnets capture within
#: 12 degrees, so a skewed approach can pass a block that lies in the square corridor.
MATE_SKEWS_RAD = (0.0, math.radians(8.0), -math.radians(8.0))

#: Largest gap (m) between the faces at which mate lowers the held block, when the square
#: corridor in front of the target's connector has another block in it.
MATE_MAX_GAP_M = 0.16

#: Clearance (m) kept between a planned footprint and the other blocks or the heavy object.
CLEARANCE_M = 0.005


def obstacles(blocks: Any, exclude: Sequence[str]) -> list[tuple[float, ...]]:
    """Footprints (cx, cy, half length, half width, yaw) of the blocks on the blackboard other
    than ``exclude``, and the heavy object's (the scene's nominal layout)."""
    out = [HEAVY_KEEP_OUT]
    if isinstance(blocks, dict):
        for color, pose in blocks.items():
            if color in exclude:
                continue
            try:
                out.append((float(pose["x"]), float(pose["y"]), BLOCK_HALF_LENGTH_M,
                            BLOCK_WIDTH_M / 2, float(pose["yaw"])))
            except (KeyError, TypeError, ValueError):
                continue
    return out


def collisions(footprint: tuple[float, ...], others: Sequence[tuple[float, ...]]) -> int:
    """How many of ``others`` come closer than :data:`CLEARANCE_M` to ``footprint``."""
    return sum(rectangles_gap(footprint, other) < CLEARANCE_M for other in others)


def _held_footprint(face: np.ndarray, outward: np.ndarray, gap_m: float, angle: float
                    ) -> tuple[float, ...]:
    center = face + (BLOCK_HALF_LENGTH_M + gap_m) * outward
    return (center[0], center[1], BLOCK_HALF_LENGTH_M, BLOCK_WIDTH_M / 2, angle)


def reachable(world: Any, position_m: Sequence[float], yaw_rad: float) -> bool:
    """Whether the IK finds a top-down pose at ``position_m`` (from the held reference)."""
    return reachable_in_turn(world, [(position_m, yaw_rad)])


def reachable_in_turn(world: Any, poses: Sequence[tuple[Sequence[float], float]]) -> bool:
    """Whether the arm can go through top-down ``(position_m, yaw_rad)`` poses one after the
    other: each IK is seeded with the previous solution, as the arm will be when it gets
    there (a long turn winds the wrist up, and a yaw reachable from the held reference may
    not be from the pose before it)."""
    q = world.arm.q_ref
    for position_m, yaw_rad in poses:
        result = world.kinematics.solve_ik(position_m, top_down_rotation(yaw_rad), q)
        if not result.converged:
            return False
        q = result.q
    return True


# ----------------------------------------------------------------------------- mate


class Mate(TaskBehaviour):
    """Mate the held block with a target block: align the connectors, slide in, verify the latch.

    The target's two connectors sit on its end faces, half a block length from its centre along
    its yaw (from ``blocks``). Of the two, the node takes a reachable one whose approach
    corridor (the held block's footprint in front of the face, ``gap_m`` included) is clear of
    the other blocks on ``blocks`` and of the heavy object, the nearer one on a tie; when both
    corridors are blocked, an approach up to 8 degrees off the axis (the magnets capture within
    12) may be clear. The tool
    turns so that the held block lies on the connector axis (the turn of least rotation),
    carries it at its current height to above a point ``gap_m`` short of the face, lowers it to
    ``approach_height_m``, slides in at ``approach_speed_m_s`` at the holding height to
    ``overshoot_m`` past contact, and waits up to ``latch_timeout_s`` for the latch.
    The held block is taken to be centred on the TCP (it was picked at its centre).

    - RUNNING while moving.
    - SUCCESS when the two blocks are latched (checked on the world's magnets).
    - FAILURE "magnets did not latch" when they are not; on a missing pose, an unreachable
      target or a move timeout, with the reason.

    .. code-block:: yaml

        - mate: {target: blue}
    """

    PARAMS = (
        Param("target", "str", "The block to mate with.", default="blue"),
        Param("gap_m", "float", "Gap before the final slide, between the faces.",
              default=0.04, minimum=0.0, maximum=0.2),
        Param("approach_height_m", "float", "TCP height of the pre-approach.", default=0.03,
              minimum=0.015, maximum=0.3),
        Param("hold_height_m", "float", "TCP height of the final slide.",
              default=HOLD_HEIGHT_M, minimum=0.015, maximum=0.1),
        Param("overshoot_m", "float", "How far past contact the slide aims.", default=0.003,
              minimum=0.0, maximum=0.02),
        Param("speed_m_s", "float", "Peak TCP speed to the pre-approach.", default=0.1,
              minimum=0.005, maximum=0.5),
        Param("approach_speed_m_s", "float", "Peak TCP speed of the final slide.", default=0.02,
              minimum=0.002, maximum=0.2),
        Param("latch_timeout_s", "float", "How long to wait for the latch after the slide.",
              default=0.5, minimum=0.0, maximum=10.0),
    )
    READS = (
        Key("blocks", "Block poses from detect_blocks: {color: {x, y, z, yaw, confidence}}."),
        Key("held_block", "The block in the gripper (written by pick)."),
    )
    WRITES = (
        Key("assembly", "The latched pair: {held, target, axis_in_tool: [x, y] (unit vector "
            "from the held block's centre towards the target in the tool frame), lead_m "
            "(TCP to the far end of the target)}."),
    )

    def plan(self) -> Plan:
        world = self.world
        held = str(self.read("held_block", "pick writes it"))
        target = self.param("target")
        if held == target:
            raise StepFailed(f"cannot mate the {held} block with itself")
        blocks = self.read("blocks", "detect_blocks writes it")
        pose = block_pose_from(blocks, target)
        here, yaw_now = self.tcp()
        axis = np.array([math.cos(pose["yaw"]), math.sin(pose["yaw"])])
        center = np.array([pose["x"], pose["y"]])
        others = obstacles(blocks, (held, target))
        gap_m = self.param("gap_m")
        options = []
        for sign in (1.0, -1.0):
            face = center + sign * BLOCK_HALF_LENGTH_M * axis
            for skew in MATE_SKEWS_RAD:
                angle = math.atan2(sign * axis[1], sign * axis[0]) + skew
                outward = np.array([math.cos(angle), math.sin(angle)])
                yaw = nearest_equivalent(angle, yaw_now, math.pi)
                reach = face + (BLOCK_HALF_LENGTH_M + gap_m / 2) * outward
                corridor = (reach[0], reach[1], BLOCK_HALF_LENGTH_M + gap_m / 2,
                            BLOCK_WIDTH_M / 2, angle)
                # where to lower the block: the first gap whose footprint is clear
                descent = next((g for g in np.arange(gap_m, MATE_MAX_GAP_M + 1e-9, 0.02)
                                if collisions(_held_footprint(face, outward, g, angle),
                                              others) == 0), None)
                options.append([descent is None, collisions(corridor, others[:1]) > 0,
                                collisions(corridor, others[1:]), abs(skew),
                                float(np.linalg.norm(face - here[:2])), face, outward, yaw,
                                gap_m if descent is None else float(descent)])
        # a clear place to lower the block first, then a corridor clear of the heavy object,
        # then of the blocks (the slide pushes them aside), then square to the face, then
        # nearer; reachability (an IK solve) only as far down the list as needed
        options.sort(key=lambda o: o[:5])
        for option in options:
            pre = option[5] + (BLOCK_HALF_LENGTH_M + option[8]) * option[6]
            if reachable(world, (pre[0], pre[1], self.param("approach_height_m")), option[7]):
                break
        else:
            raise StepFailed(f"neither connector of the {target} block can be reached",
                             target=target)
        face, outward, yaw, descent_gap = option[5], option[6], option[7], option[8]
        pre = face + (BLOCK_HALF_LENGTH_M + descent_gap) * outward
        carry_z = max(here[2], self.param("approach_height_m"))
        stages = [
            (pre, carry_z, self.param("speed_m_s"), f"carry above the {target} block"),
            (pre, self.param("approach_height_m"), self.param("speed_m_s"),
             f"approach the {target} block"),
        ]
        if descent_gap > gap_m + 1e-9:
            stages.append((face + (BLOCK_HALF_LENGTH_M + gap_m) * outward,
                           self.param("approach_height_m"), 2.5 * self.param(
                               "approach_speed_m_s"), f"close in on the {target} block"))
        stages.append((face + (BLOCK_HALF_LENGTH_M - self.param("overshoot_m")) * outward,
                       self.param("hold_height_m"), self.param("approach_speed_m_s"),
                       f"slide onto the {target} connector"))
        for xy, height_m, speed, label in stages:
            yield Move((xy[0], xy[1], height_m), yaw, speed_m_s=speed, label=label)
        yield Wait(self.param("latch_timeout_s"),
                   until=lambda node: node.world.latched(held, target), label="wait for latch")
        if not world.latched(held, target):
            raise StepFailed(f"magnets did not latch: {held} and {target} are not connected",
                             held=held, target=target)
        _, rotation = world.tcp_pose()
        axis_in_tool = rotation.T @ np.array([-outward[0], -outward[1], 0.0])
        self.write("assembly", {
            "held": held, "target": target,
            "axis_in_tool": [round(float(axis_in_tool[0]), 6), round(float(axis_in_tool[1]), 6)],
            "lead_m": BLOCK_HALF_LENGTH_M + BLOCK_LENGTH_M,
        })
        self.feedback_message = f"{held} latched onto {target}"


# ----------------------------------------------------------------------------- orient


def heavy_face_point(direction: np.ndarray) -> np.ndarray:
    """Where a push along ``direction`` through the heavy object's centre meets its near face
    (from the scene's nominal layout, :data:`HEAVY_KEEP_OUT`)."""
    cx, cy, half_x, half_y, yaw = HEAVY_KEEP_OUT
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([c * direction[0] + s * direction[1], -s * direction[0] + c * direction[1]])
    reach = min(half_x / abs(local[0]) if abs(local[0]) > 1e-9 else math.inf,
                half_y / abs(local[1]) if abs(local[1]) > 1e-9 else math.inf)
    return np.array([cx, cy]) - reach * direction


class Orient(TaskBehaviour):
    """Turn the latched assembly to point along a direction and line it up with the heavy object.

    The assembly ends up pointing along ``direction`` with the target block leading.

    The turn is about the TCP's vertical axis, at the holding height, in steps of at most
    ``step_deg`` (the assembly drags on the table). Of the two ways round, the node takes the
    one whose swept footprint keeps clear of the heavy object and of the other blocks on
    ``blocks``; when every turn from where the assembly is would hit the heavy object, it
    first backs away from it (against ``direction``, up to 0.2 m). It turns only where the arm
    can follow every move of the turn from the one before (a long turn winds the wrist up, so
    a yaw reachable at the start may not be at the end). With ``line_up`` it then moves
    so that its axis passes through the heavy object's centre and its leading end stops
    ``standoff_m`` before the heavy object's face (the scene's nominal layout). The geometry of
    the assembly comes from ``mate``'s ``assembly`` key (the held block stays put in the
    fingers).

    - RUNNING while turning and moving.
    - SUCCESS when done and settled with the two blocks still latched (checked on the world).
    - FAILURE "the assembly came apart while turning" when they are not; when ``assembly`` is
      missing, no turn is reachable or a move times out, with the reason.

    .. code-block:: yaml

        - orient: {direction: [0, 1], standoff_m: 0.03}
    """

    PARAMS = (
        Param("direction", "list", "World-frame [x, y] the assembly should point along.",
              default=[0.0, 1.0], items="float"),
        Param("step_deg", "float", "Largest turn per move.", default=15.0, minimum=1.0,
              maximum=180.0),
        Param("hold_height_m", "float", "TCP height while turning.", default=HOLD_HEIGHT_M,
              minimum=0.015, maximum=0.1),
        Param("turn_speed_m_s", "float", "Peak TCP speed of each turning move.", default=0.05,
              minimum=0.005, maximum=0.5),
        Param("line_up", "bool", "Line up in front of the heavy object after turning.",
              default=True),
        Param("standoff_m", "float", "Gap left between the leading end and the heavy object.",
              default=0.03, minimum=0.0, maximum=0.3),
        Param("speed_m_s", "float", "Peak TCP speed of the line-up move.", default=0.1,
              minimum=0.005, maximum=0.5),
    )
    READS = (
        Key("assembly", "The latched pair and its geometry (written by mate)."),
        Key("blocks", "Block poses from detect_blocks: the obstacles the turn avoids."),
    )

    @staticmethod
    def check(params: dict[str, Any]) -> list[str]:
        return _check_direction(params, "direction")

    def plan(self) -> Plan:
        assembly = self.read("assembly", "mate writes it")
        try:
            axis_in_tool = np.array([float(v) for v in assembly["axis_in_tool"]][:2])
            lead_m = float(assembly["lead_m"])
        except (KeyError, TypeError, ValueError):
            raise StepFailed(f"the blackboard key 'assembly' is malformed: {assembly!r}"[:160]
                             ) from None
        direction = unit_xy(self.param("direction"), "direction")
        height = self.param("hold_height_m")
        position, rotation = self.reference()
        yaw = tool_yaw(rotation)
        axis = rotation[:2, :2] @ axis_in_tool  # the assembly's axis now (tool stays top-down)
        blocks = self.blackboard.get("blocks") if self.blackboard.exists("blocks") else None
        others = obstacles(blocks, (str(assembly.get("held")), str(assembly.get("target"))))
        lineup = None
        if self.param("line_up"):
            lineup = heavy_face_point(direction) - (self.param("standoff_m") + lead_m) * direction
        step_rad = math.radians(self.param("step_deg"))
        route = plan_orientation(self.world, position[:2], math.atan2(axis[1], axis[0]),
                                 direction, lead_m, yaw, height, others, lineup, step_rad)
        if route is None:
            raise StepFailed("no reachable way to turn the assembly")
        spot, turn, waypoints = route
        speed = self.param("turn_speed_m_s")
        if float(np.linalg.norm(spot - position[:2])) > 1e-4:
            yield Move((spot[0], spot[1], height), yaw, speed_m_s=speed,
                       label="move to a clear spot to turn")
        steps = turn_steps(turn, step_rad)
        for i, step_yaw in enumerate(steps, start=1):
            yield Move((spot[0], spot[1], height), yaw + step_yaw, speed_m_s=speed,
                       label=f"turn the assembly ({i}/{len(steps)})")
        for xy in waypoints:
            yield Move((xy[0], xy[1], height), yaw + turn, speed_m_s=self.param("speed_m_s"),
                       label="line up with the heavy object")
        held, target = str(assembly.get("held")), str(assembly.get("target"))
        if held in BLOCKS_IN_SCENE and target in BLOCKS_IN_SCENE and \
                not self.world.latched(held, target):
            raise StepFailed(f"the assembly came apart while turning: {held} and {target} are "
                             "no longer latched", held=held, target=target)


def _corners(rect: tuple[float, ...]) -> list[tuple[float, float]]:
    cx, cy, hl, hw, yaw = rect
    c, s = math.cos(yaw), math.sin(yaw)
    return [(cx + a * c - b * s, cy + a * s + b * c)
            for a, b in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))]


def _gap(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    """:func:`bt_assembly.sim.layout.rectangles_gap` in plain Python (it runs thousands of
    times per plan)."""
    ca, cb = _corners(a), _corners(b)
    best = -math.inf
    for yaw in (a[4], b[4]):
        for ux, uy in ((math.cos(yaw), math.sin(yaw)), (-math.sin(yaw), math.cos(yaw))):
            pa = [x * ux + y * uy for x, y in ca]
            pb = [x * ux + y * uy for x, y in cb]
            best = max(best, min(pb) - max(pa), min(pa) - max(pb))
    return best


#: Clearance (m) orient keeps from the other blocks: more than the magnets' 12 mm capture
#: distance, so the assembly's free end cannot latch onto a block it passes.
ORIENT_CLEARANCE_M = 0.015


def _hits(footprints: list[tuple[float, ...]], others: Sequence[tuple[float, ...]]
          ) -> tuple[int, int]:
    """(footprints hitting the heavy object (``others[0]``), hits on the other blocks)."""
    heavy = blocks = 0
    for footprint in footprints:
        heavy += _gap(footprint, others[0]) < CLEARANCE_M
        blocks += sum(_gap(footprint, other) < ORIENT_CLEARANCE_M for other in others[1:])
    return heavy, blocks


def _assembly_footprint(xy: np.ndarray, angle: float, lead_m: float) -> tuple[float, ...]:
    """The assembly's footprint with the TCP at ``xy`` pointing along ``angle``: from the held
    block's rear end (half a block behind the TCP) to ``lead_m`` ahead."""
    half = (lead_m + BLOCK_HALF_LENGTH_M) / 2
    offset = half - BLOCK_HALF_LENGTH_M
    return (xy[0] + offset * math.cos(angle), xy[1] + offset * math.sin(angle), half,
            BLOCK_WIDTH_M / 2, angle)


def _line(a: np.ndarray, b: np.ndarray, angle: float, lead_m: float) -> list[tuple[float, ...]]:
    count = max(2, math.ceil(float(np.linalg.norm(b - a)) / 0.02) + 1)
    return [_assembly_footprint(a + t * (b - a), angle, lead_m)
            for t in np.linspace(0.0, 1.0, count)]


def turn_steps(turn_rad: float, step_rad: float) -> list[float]:
    """The yaw offsets (rad) after each move of a turn by ``turn_rad`` in moves of at most
    ``step_rad``; the last one is ``turn_rad``."""
    steps = max(1, math.ceil(abs(turn_rad) / step_rad - 1e-9))
    return [turn_rad * (i + 1) / steps for i in range(steps)]


#: Where orient may turn the assembly: a grid over the block area (m).
TURN_SPOTS_X_M = np.arange(0.30, 0.6001, 0.04)
TURN_SPOTS_Y_M = np.arange(-0.20, 0.1201, 0.04)


def plan_orientation(world: Any, here: np.ndarray, axis_rad: float, direction: np.ndarray,
                     lead_m: float, yaw: float, height_m: float,
                     others: Sequence[tuple[float, ...]], lineup: np.ndarray | None,
                     step_rad: float = math.radians(15.0)
                     ) -> tuple[np.ndarray, float, list[np.ndarray]] | None:
    """Where to turn the assembly, by how much (rad, signed) and the waypoints to the line-up.

    Candidates: turning where the assembly is, or at a spot of a grid over the block area
    (reached by a straight move), either way round; then, with ``lineup``, moving back
    along ``direction`` (or sideways first) so that the leading end never crosses the line-up
    line in front of the heavy object. Every candidate's swept footprint is checked against
    the heavy object and the other blocks; the best is the one that keeps clear of the heavy
    object, hits the fewest blocks and travels least, and is reachable: at the spot, after
    each of the turn's moves of at most ``step_rad`` (the wrist's joint limits can make an
    intermediate yaw unreachable where both ends are not) and at each waypoint.
    """
    final = math.atan2(direction[1], direction[0])
    short = wrap(final - axis_rad)
    turns = [short] if abs(short) < 1e-6 else [short, short - math.copysign(2 * math.pi, short)]
    spots = [here] + [np.array([x, y]) for x in TURN_SPOTS_X_M for y in TURN_SPOTS_Y_M]
    candidates = []
    for spot in spots:
        to_spot = _hits(_line(here, spot, axis_rad, lead_m), others)
        waypoints: list[np.ndarray] = []
        to_lineup = (0, 0)
        if lineup is not None:
            along = float(np.dot(spot - lineup, direction))
            corner = spot - along * direction if along > 0 else lineup + along * direction
            waypoints = [corner, lineup]
            path = _line(spot, corner, final, lead_m) + _line(corner, lineup, final, lead_m)
            to_lineup = _hits(path, others)
        legs = [spot, *waypoints]
        travel = float(np.linalg.norm(spot - here)) + sum(
            float(np.linalg.norm(legs[i + 1] - legs[i])) for i in range(len(waypoints)))
        for turn in turns:
            samples = np.linspace(0.0, turn, max(2, math.ceil(abs(turn) / 0.1) + 1))
            turning = _hits([_assembly_footprint(spot, axis_rad + t, lead_m) for t in samples],
                            others)
            heavy = to_spot[0] + turning[0] + to_lineup[0]
            hits = to_spot[1] + turning[1] + to_lineup[1]
            candidates.append(((heavy > 0, hits, travel + 0.05 * abs(turn)), spot, turn,
                               [w for w in waypoints if float(np.linalg.norm(w - spot)) > 1e-4]))
    candidates.sort(key=lambda c: c[0])
    for _, spot, turn, waypoints in candidates[:20]:
        poses = [(spot, yaw), *((spot, yaw + step) for step in turn_steps(turn, step_rad)),
                 *((w, yaw + turn) for w in waypoints)]
        if reachable_in_turn(world, [((xy[0], xy[1], height_m), y) for xy, y in poses]):
            return spot, turn, waypoints
    return None


# ----------------------------------------------------------------------------- push


class Push(TaskBehaviour):
    """Push the held assembly into the heavy object, straight along a direction for a distance.

    The TCP keeps its height and orientation. With ``start: here`` the push ends
    ``distance_m`` from where the TCP is; with ``start: last_goal`` it ends ``distance_m``
    beyond the goal of the previous push (``push_goal``), so a push interrupted by a slip and
    resumed after ``back_off`` and ``regrip`` completes the original push (``distance_m: 0``)
    or goes a little further to make up for the slip. The node is meant to be preempted: a
    parallel ``slip_guard`` interrupts it and the arm then holds where it is.

    With ``contact_drop`` the push feels for the object first: it moves along the direction
    (at most ``max_approach_m``) until the fingertip load cell reads ``contact_drop`` below
    the largest of its last 40 readings (2 s) for two samples in a row, then pushes
    ``distance_m`` from there.
    The load cell reads the normal force less a share of the fingertip's shear, so the
    object's resistance shows as a drop (about 10 % on the firm grip against the heavy
    object). A push after a long slip, whose block was pulled back in the fingers, then
    still reaches the object instead of ending short of it unnoticed.

    - RUNNING while moving; SUCCESS when the motion is done and settled.
    - FAILURE when the goal is out of reach, the move times out, or (with ``contact_drop``)
      no contact was felt within ``max_approach_m`` or there is no valid reading to feel with.

    .. code-block:: yaml

        - push: {direction: [0, 1], distance_m: 0.11, speed_m_s: 0.03}
        - push: {direction: [0, 1], contact_drop: 0.05, distance_m: 0.1}
    """

    PARAMS = (
        Param("direction", "list", "World-frame [x, y] push direction.", default=[0.0, 1.0],
              items="float"),
        Param("distance_m", "float", "TCP travel (start: here) or distance beyond the last "
              "goal (start: last_goal).", default=0.11, minimum=0.0, maximum=0.5),
        Param("speed_m_s", "float", "Peak TCP speed.", default=0.03, minimum=0.002,
              maximum=0.3),
        Param("start", "str", "Where the distance is counted from.", default="here",
              choices=("here", "last_goal")),
        Param("settle_s", "float", "Rest after the motion before SUCCESS.", default=0.2,
              minimum=0.0, maximum=5.0),
        Param("contact_drop", "float", "Feel for the object first: push until the load cell "
              "falls this share within 2 s, then distance_m from there (0: no).",
              default=0.0, minimum=0.0, maximum=0.9),
        Param("max_approach_m", "float", "The longest travel while feeling for contact.",
              default=0.2, minimum=0.005, maximum=0.5),
    )
    READS = (KeyWhen("push_goal", "The previous push's goal.", param="start",
                     equals="last_goal"),)
    WRITES = (
        Key("push_direction", "Unit push direction [x, y, 0] (back_off retreats against it)."),
        Key("push_goal", "The TCP goal of this push, [x, y, z] (m)."),
    )

    @staticmethod
    def check(params: dict[str, Any]) -> list[str]:
        problems = _check_direction(params, "direction")
        if params.get("contact_drop") and params.get("start") == "last_goal":
            problems.append("'contact_drop' counts distance_m from the contact, so it cannot "
                            "be combined with start: last_goal")
        return problems

    def plan(self) -> Plan:
        direction = unit_xy(self.param("direction"), "direction")
        along = np.array([direction[0], direction[1], 0.0])
        here, _ = self.reference()
        if self.param("contact_drop") > 0:
            contact, origin = self._contact_test(), here
        else:
            contact, origin = None, self._start_point(here)
        self.write("push_direction", [float(direction[0]), float(direction[1]), 0.0])
        self._heavy_before = self.world.heavy_displacement_m()
        felt = ""
        if contact is not None:
            approach = self.param("max_approach_m")
            feel = Move(here + approach * along, None, speed_m_s=self.param("speed_m_s"),
                        settle_s=0.0, label="feel for contact", until=contact)
            yield feel
            if not feel.stopped_early:
                raise StepFailed(f"no contact felt within {approach:.2f} m: the load cell "
                                 f"never fell {self.param('contact_drop'):.0%} within 2 s")
            origin, _ = self.reference()
            felt = f"contact after {float(np.dot(origin - here, along)) * 1000:.0f} mm, "
        target = origin + self.param("distance_m") * along
        self.write("push_goal", [round(float(v), 6) for v in target])
        yield Move(target, None, speed_m_s=self.param("speed_m_s"),
                   settle_s=self.param("settle_s"), label="push")
        moved = self.world.heavy_displacement_m() - self._heavy_before
        self.feedback_message = f"pushed; {felt}heavy object moved {moved * 1000:.0f} mm"

    def _start_point(self, here: np.ndarray) -> np.ndarray:
        """Where ``distance_m`` counts from: the TCP, or the last push's goal at its height."""
        if self.param("start") != "last_goal":
            return here
        goal = self.read("push_goal", "a push with start: here writes it")
        try:
            origin = np.array([float(v) for v in goal], dtype=float)[:3]
        except (TypeError, ValueError):
            raise StepFailed(f"the blackboard key 'push_goal' is malformed: {goal!r}"[:160]
                             ) from None
        if origin.shape != (3,):
            raise StepFailed(f"the blackboard key 'push_goal' is malformed: {goal!r}")
        origin[2] = here[2]
        return origin

    def _contact_test(self) -> Any:
        """``until`` for the feeling move: the reading ``contact_drop`` below the largest of
        its last 40 (2 s) for two samples in a row. A grip's slow relaxation in free motion is
        not a contact, the resistance building up as the push meets the object is."""
        start_n = float(self.world.load_cell_n())
        if not (math.isfinite(start_n) and start_n > 0):
            raise StepFailed(f"no valid load-cell reading to feel for contact with "
                             f"({start_n!r} N)")
        drop, recent, low = self.param("contact_drop"), deque([start_n], maxlen=40), [0]

        def contact(node: TaskBehaviour) -> bool:
            reading = float(node.world.load_cell_n())
            low[0] = low[0] + 1 if reading < (1.0 - drop) * max(recent) else 0
            recent.append(reading)
            return low[0] >= 2

        return contact


# ----------------------------------------------------------------------------- back_off


class BackOff(TaskBehaviour):
    """Retreat in a straight line, by default 8 cm opposite the last push.

    This is the paper's corrective back-off; the TCP keeps its height and orientation.

    - RUNNING while moving; SUCCESS when the motion is done and settled.
    - FAILURE when the target is out of reach or the move times out.

    Without ``direction``, the node reads ``push_direction`` (written by ``push``) and moves
    against it; with ``direction`` it moves along that world-frame direction instead.

    .. code-block:: yaml

        - back_off: {distance_m: 0.08}
    """

    PARAMS = (
        Param("distance_m", "float", "How far to retreat.", default=BACK_OFF_M, minimum=0.0,
              maximum=0.5),
        Param("direction", "list", "World-frame [x, y] to move along; null: against the last "
              "push.", default=None, items="float"),
        Param("speed_m_s", "float", "Peak TCP speed.", default=0.05, minimum=0.002,
              maximum=0.5),
    )
    READS = (KeyWhen("push_direction", "The last push's direction.", param="direction",
                     equals=None),)

    @staticmethod
    def check(params: dict[str, Any]) -> list[str]:
        return _check_direction(params, "direction")

    def plan(self) -> Plan:
        if self.param("direction") is None:
            pushed = self.read("push_direction", "push writes it; or give 'direction'")
            if not isinstance(pushed, list | tuple):
                raise StepFailed(f"the blackboard key 'push_direction' is malformed: {pushed!r}")
            direction = -unit_xy(pushed, "push_direction")
        else:
            direction = unit_xy(self.param("direction"), "direction")
        # the distance counts from where the TCP is (measured), at the height it is held at
        here, _ = self.tcp()
        here[2] = self.reference()[0][2]
        target = here + self.param("distance_m") * np.array([direction[0], direction[1], 0.0])
        yield Move(target, None, speed_m_s=self.param("speed_m_s"), label="back off")


NODE_TYPES = (("mate", Mate), ("orient", Orient), ("push", Push), ("back_off", BackOff))
