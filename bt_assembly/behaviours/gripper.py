"""Gripper leaves of the assembly task: ``pick``, ``release``, ``regrip``.

Grip levels. The gripper is position-controlled: the squeeze comes from how far the command
closes past contact with the block's faces, per jaw (about 750 N/m times the closure, see
:class:`bt_assembly.sim.gripper_device.Gripper`). The named levels are those of the scripted task
(:mod:`bt_assembly.sim.scripted`):

- ``gentle``: 8.5 mm past contact (about 5-6 N on the load cell): enough to carry a block,
  not enough to push the heavy object without slipping;
- ``firm``: 18 mm past contact (about 13 N): pushes the heavy object.

A node's ``closure_m`` parameter, when given, overrides its named level.

Blackboard keys shared with the slip guard:

- ``grasp_settled`` (bool): True once a grasp has settled after closing (``pick`` and
  ``regrip``, after ``settle_s``); False from the moment the jaws start closing or opening
  and after ``release``. A slip guard stays inactive while it is False, so grasp and release
  transients cannot trigger it.
- ``grip_level`` (str): ``gentle``, ``firm``, ``custom`` (an explicit ``closure_m``) or
  ``open`` after ``release``.
- ``grip_closure_m`` (float): the active closure past contact (0 when open).
- ``grip_force_n`` (float): the load cell's reading when the grasp settled.
- ``grasp_settled_at_s`` (float): the simulated time the grasp settled (a slip guard that
  starts later reads the load cell's samples since then to fill its first window).
- ``held_block`` (str): the block last picked (``regrip`` closes on it again).
"""

from __future__ import annotations

import math

from ..sim.task_geometry import BLOCK_WIDTH_M, HOLD_HEIGHT_M
from ..vocabulary.params import Key, Param
from .task_behaviour import (
    Gripper,
    Move,
    Plan,
    StepFailed,
    TaskBehaviour,
    Wait,
    block_pose_from,
    nearest_equivalent,
)

#: Closure past contact per jaw (m) of the named grip levels.
GRIP_LEVELS: dict[str, float] = {"gentle": 0.0085, "firm": 0.018}

#: Per-jaw grip stiffness (N/m): the 1000 N/m servo in series with the 3000 N/m pad spring.
GRIP_STIFFNESS_N_M = 750.0

_GRASP_KEYS = (
    Key("grasp_settled", "True once the grasp has settled after closing; False while closing, "
        "opening or released."),
    Key("grip_level", "The active grip level: gentle, firm, custom or open."),
    Key("grip_closure_m", "The active closure past contact per jaw (m); 0 when open."),
    Key("grip_force_n", "The load cell's reading (N) when the grasp settled."),
    Key("grasp_settled_at_s", "The simulated time (s) the grasp settled."),
)


def _grip_params(default: str) -> tuple[Param, ...]:
    return (
        Param("grip", "str", "Named grip level.", default=default, choices=tuple(GRIP_LEVELS)),
        Param("closure_m", "float", "Closure past contact per jaw; overrides 'grip'.",
              default=None, minimum=0.0, maximum=0.02),
        Param("settle_s", "float", "Time from the close command until the grasp counts as "
              "settled.", default=1.0, minimum=0.0, maximum=10.0),
    )


class _Grasping(TaskBehaviour):
    """Shared grip-level handling of pick and regrip."""

    def grip_choice(self) -> tuple[str, float]:
        closure = self.param("closure_m")
        if closure is not None:
            return "custom", float(closure)
        level = self.param("grip")
        return level, GRIP_LEVELS[level]

    def close(self, level: str, closure_m: float) -> Plan:
        """Close on the block at ``closure_m`` past contact and let the grasp settle."""
        self.write("grasp_settled", False)
        self.write("grip_level", level)
        self.write("grip_closure_m", closure_m)
        yield Gripper(BLOCK_WIDTH_M / 2 - closure_m, settle_s=self.param("settle_s"),
                      label=f"close ({level} grip, {closure_m * 1000:.1f} mm)")

    def settled(self, force_n: float) -> None:
        self.write("grip_force_n", round(force_n, 4))
        self.write("grasp_settled_at_s", round(float(self.now_s), 6))
        self.write("grasp_settled", True)


class Pick(_Grasping):
    """Pick a block: approach above it, descend, close at a grip level, lift.

    The block's pose comes from ``blocks`` (``detect_blocks``). The tool turns to the block's
    yaw (of the two equivalent ones, the nearer the current tool yaw), moves to
    ``approach_height_m`` above the block's centre, descends to ``grasp_height_m``, closes
    ``closure_m`` (or the named ``grip`` level's closure) past the block's faces, waits
    ``settle_s`` and lifts to ``lift_height_m``.

    - RUNNING while moving and closing.
    - SUCCESS when the block is lifted between the pads (checked on the world).
    - FAILURE when the pose is missing, a move fails, the load cell reads less than
      ``min_force_n`` after closing ("no contact"), or the block is not between the pads
      after closing or after the lift.

    ``grasp_settled`` turns False when the jaws start closing and True when the grasp has
    settled (before the lift).

    .. code-block:: yaml

        - pick: {block: black, grip: gentle}
    """

    PARAMS = (
        Param("block", "str", "The block to pick.", default="black"),
        *_grip_params("gentle"),
        Param("approach_height_m", "float", "TCP height above the block before descending.",
              default=0.12, minimum=0.03, maximum=0.4),
        Param("grasp_height_m", "float", "TCP height when closing.", default=HOLD_HEIGHT_M,
              minimum=0.005, maximum=0.1),
        Param("lift_height_m", "float", "TCP height after the lift.", default=0.10,
              minimum=0.02, maximum=0.4),
        Param("speed_m_s", "float", "Peak TCP speed of the approach.", default=0.1,
              minimum=0.005, maximum=0.5),
        Param("descend_speed_m_s", "float", "Peak TCP speed of the descent and the lift.",
              default=0.05, minimum=0.005, maximum=0.5),
        Param("min_force_n", "float", "Least settled load-cell reading that counts as a grasp.",
              default=1.0, minimum=0.0, maximum=100.0),
    )
    READS = (Key("blocks", "Block poses from detect_blocks: {color: {x, y, z, yaw, "
                 "confidence}}."),)
    WRITES = (Key("held_block", "The block picked."), *_GRASP_KEYS)

    def initialise(self) -> None:
        super().initialise()
        if self.context.world is not None:
            self.write("grasp_settled", False)

    def plan(self) -> Plan:
        world = self.world
        block = self.param("block")
        pose = block_pose_from(self.read("blocks", "detect_blocks writes it"), block)
        level, closure = self.grip_choice()
        _, yaw_now = self.tcp()
        yaw = nearest_equivalent(pose["yaw"], yaw_now, math.pi)
        x, y = pose["x"], pose["y"]
        gripper = world.gripper
        if gripper.target_opening_m < gripper.max_opening_m - 1e-9:
            yield Gripper(gripper.max_opening_m, settle_s=0.6, label="open the gripper")
        yield Move((x, y, self.param("approach_height_m")), yaw, speed_m_s=self.param(
            "speed_m_s"), label=f"approach above the {block} block")
        clear_m = BLOCK_WIDTH_M / 2 + 0.005
        if gripper.opening_m(world.data) < clear_m:  # still opening (e.g. just after a reset)
            yield Wait(2.0, until=lambda node: gripper.opening_m(node.world.data) >= clear_m,
                       label="wait for the jaws to open")
            if gripper.opening_m(world.data) < clear_m:
                raise StepFailed(f"the jaws did not open wide enough for the {block} block")
        yield Move((x, y, self.param("grasp_height_m")), yaw,
                   speed_m_s=self.param("descend_speed_m_s"), label=f"descend onto {block}")
        self.write("held_block", block)
        yield from self.close(level, closure)
        force = world.load_cell_n()
        if not force >= self.param("min_force_n"):
            raise StepFailed(f"no contact: the load cell reads {force:.2f} N after closing on "
                             f"the {block} block (minimum {self.param('min_force_n'):g} N)",
                             block=block, force_n=force)
        if block not in world.blocks_between_pads():
            raise StepFailed(f"the {block} block is not between the pads after closing",
                             block=block)
        self.settled(force)
        yield Move((x, y, self.param("lift_height_m")), yaw,
                   speed_m_s=self.param("descend_speed_m_s"), label=f"lift {block}")
        z = world.block_pose(block).position_m[2]
        if block not in world.blocks_between_pads() or z < pose["z"] + 0.5 * (
                self.param("lift_height_m") - self.param("grasp_height_m")):
            raise StepFailed(f"the {block} block was dropped during the lift", block=block,
                             block_z_m=z)
        self.feedback_message = f"holding {block} ({level} grip, {force:.1f} N)"


class Release(TaskBehaviour):
    """Open the gripper, wait for the jaws to settle and check that the jaws hold nothing.

    - RUNNING while opening.
    - SUCCESS when no block touches both pads (checked on the world; a neighbouring block
      that the push left against the outside of a jaw does not count).
    - FAILURE when a block is still held between the pads after ``settle_s``.

    ``grasp_settled`` turns False as soon as the jaws start opening; ``grip_level`` becomes
    ``open``.

    .. code-block:: yaml

        - release: {}
    """

    PARAMS = (
        Param("opening_m", "float", "Jaw opening to command (per jaw); null: fully open.",
              default=None, minimum=0.0, maximum=0.0425),
        Param("settle_s", "float", "Wait after the open command.", default=0.6, minimum=0.0,
              maximum=10.0),
    )
    WRITES = (_GRASP_KEYS[0], _GRASP_KEYS[1], _GRASP_KEYS[2])

    def plan(self) -> Plan:
        world = self.world
        self.write("grasp_settled", False)
        self.write("grip_level", "open")
        self.write("grip_closure_m", 0.0)
        opening = self.param("opening_m")
        yield Gripper(world.gripper.max_opening_m if opening is None else opening,
                      settle_s=self.param("settle_s"), label="open the gripper")
        held = world.blocks_gripped()
        if held:
            raise StepFailed(f"the jaws still hold {', '.join(sorted(held))} after opening",
                             blocks=sorted(held))
        self.feedback_message = "released; jaws clear"


class Regrip(_Grasping):
    """Close on the held block again at a firmer grip level, verified by the load cell.

    Used after ``release`` and ``back_off`` in the slip recovery: the jaws close, where they
    are, ``closure_m`` (or the named ``grip`` level's closure) past the block's faces, and after
    ``settle_s`` the load cell must read at least ``min_force_n`` (null: 60 % of the level's
    nominal force, 750 N/m times the closure).

    - RUNNING while closing.
    - SUCCESS when the settled force is at least the minimum.
    - FAILURE "grip force below the minimum" otherwise.

    ``grasp_settled`` turns False when the jaws start closing and True once verified.

    .. code-block:: yaml

        - regrip: {grip: firm}
    """

    PARAMS = (
        *_grip_params("firm"),
        Param("min_force_n", "float", "Least settled load-cell reading; null: 60 % of nominal.",
              default=None, minimum=0.0, maximum=100.0),
    )
    WRITES = _GRASP_KEYS

    def initialise(self) -> None:
        super().initialise()
        if self.context.world is not None:
            self.write("grasp_settled", False)

    def minimum_force_n(self, closure_m: float) -> float:
        given = self.param("min_force_n")
        return float(given) if given is not None else 0.6 * GRIP_STIFFNESS_N_M * closure_m

    def plan(self) -> Plan:
        level, closure = self.grip_choice()
        yield from self.close(level, closure)
        # the 20 Hz reading lags the settle by one sample at most; give it a period
        yield Wait(0.05, label="read the load cell")
        force = self.world.load_cell_n()
        minimum = self.minimum_force_n(closure)
        if not force >= minimum:
            raise StepFailed(f"grip force below the minimum: {force:.2f} N < {minimum:.2f} N "
                             f"after closing at the {level} level", force_n=force,
                             min_force_n=minimum)
        self.settled(force)
        self.feedback_message = f"regripped ({level}, {force:.1f} N)"


NODE_TYPES = (("pick", Pick), ("release", Release), ("regrip", Regrip))
