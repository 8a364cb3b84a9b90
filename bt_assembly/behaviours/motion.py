"""Arm motion leaves of the assembly task: ``mate``, ``orient``, ``push``, ``back_off``.

Each is a :class:`~.task_behaviour.TaskBehaviour` (the engine that runs a plan one action a
tick, preemptible); the footprints, clearances and reachability they plan with are in
:mod:`.clearance`, the task's dimensions in :mod:`bt_assembly.sim.task_geometry`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..sim.task_geometry import (
    BACK_OFF_M,
    BLOCK_HALF_LENGTH_M,
    BLOCK_LENGTH_M,
    BLOCK_WIDTH_M,
    HOLD_HEIGHT_M,
)
from ..sim.world import BLOCKS as BLOCKS_IN_SCENE
from ..vocabulary.params import Key, Param
from .clearance import (
    collisions,
    heavy_face_point,
    held_footprint,
    obstacles,
    plan_orientation,
    reachable,
    turn_steps,
)
from .task_behaviour import (
    Move,
    Plan,
    StepFailed,
    TaskBehaviour,
    Wait,
    block_pose_from,
    nearest_equivalent,
    tool_yaw,
    unit_xy,
)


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


def _check_direction(params: dict[str, Any], name: str) -> list[str]:
    value = params.get(name)
    if not isinstance(value, list):
        return []
    if len(value) not in (2, 3):
        return [f"'{name}' needs 2 or 3 components [x, y] or [x, y, z], got {len(value)}"]
    if math.hypot(value[0], value[1]) < 1e-9:
        return [f"'{name}' {value} has no horizontal component"]
    return []


#: Approach angles tried by mate, off the connector axis (rad): the magnets capture within
#: 12 degrees, so a skewed approach can pass a block that lies in the square corridor.
MATE_SKEWS_RAD = (0.0, math.radians(8.0), -math.radians(8.0))

#: Largest gap (m) between the faces at which mate lowers the held block, when the square
#: corridor in front of the target's connector has another block in it.
MATE_MAX_GAP_M = 0.16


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
                                if collisions(held_footprint(face, outward, g, angle),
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


# ----------------------------------------------------------------------------- push


def lag_jitter_m(lags: Sequence[float]) -> float | None:
    """The RMS of a lag's change from one sample to the next (m); None for fewer than three
    samples (``push``'s ``max_lag_jitter_m``)."""
    if len(lags) < 3:
        return None
    return float(np.sqrt(np.mean(np.square(np.diff(lags)))))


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

    With ``contact_lag_m`` it feels for the object by stall instead, without the load cell:
    it moves along the direction (at most ``max_approach_m``) until the measured TCP (the
    joint encoders' forward kinematics) lags the arm's commanded reference along the
    direction by ``contact_lag_m`` more than it did at the start (a lead at the start counts
    as none) for two samples in a row, then pushes ``distance_m`` from there. The servos are
    stiff but not rigid: in free motion the TCP trails its command by at most about 1 mm
    (the assembly dragging on the table), against the heavy object by about 4 mm (the grip
    and the arm give until the object slides). The cue does not read the load cell, so a
    drifting, stuck or missing reading cannot hide the contact (a drift of +1 N/s outruns
    the firm grip's drop of about 1 N over 1.5 s at contact). Give one of ``contact_drop``
    and ``contact_lag_m``.

    With ``max_lag_jitter_m`` (and a contact cue) the push also tells pushing the object from
    sliding along the block: after contact it follows the same lag, sample by sample, and
    fails when the RMS of its change from one sample to the next exceeds
    ``max_lag_jitter_m``. A block that pushes the object loads the arm steadily and the lag
    holds still (at most 0.09 mm a sample over 20 finishing pushes of the nominal world, at
    most 0.22 mm over 44 of the wide world's heaviest objects that it moved 4 cm, where a
    heavy one moves in jerks too); a block that slides through the fingers sticks and slips
    on the pads, and the arm's load, and so its lag, jerks with every slip (0.19-0.32 mm over
    25 wide-world pushes that left the heavy object short of 4 cm, 18 of them above 0.23 mm;
    ``bench/push_lag_jitter.py``). A heavy object beyond the grip then fails the push with
    that reason instead of ending it as if pushed. Like the stall, the cue reads only the
    arm's encoders and command.

    - RUNNING while moving; SUCCESS when the motion is done and settled.
    - FAILURE when the goal is out of reach, the move times out, or (with ``contact_drop``
      or ``contact_lag_m``) no contact was felt within ``max_approach_m`` (the message gives
      the cue and, for the stall, the largest lag seen), or (``contact_drop``) there is no
      valid reading to feel with, or (``max_lag_jitter_m``) the lag jittered beyond it after
      contact (the block slid in the fingers).

    .. code-block:: yaml

        - push: {direction: [0, 1], distance_m: 0.11, speed_m_s: 0.03}
        - push: {direction: [0, 1], contact_drop: 0.05, distance_m: 0.1}
        - push: {direction: [0, 1], contact_lag_m: 0.002, distance_m: 0.11}
        - push: {direction: [0, 1], contact_lag_m: 0.002, max_lag_jitter_m: 0.00023}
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
        Param("contact_lag_m", "float", "Feel for the object first by stall: push until the "
              "measured TCP lags its command along the direction by this much more than at "
              "the start, then distance_m from there (0: no).", default=0.0, minimum=0.0,
              maximum=0.05),
        Param("max_approach_m", "float", "The longest travel while feeling for contact.",
              default=0.2, minimum=0.005, maximum=0.5),
        Param("max_lag_jitter_m", "float", "Fail when, after contact, the RMS change per "
              "sample of the TCP's lag behind its command exceeds this: the block slid in the "
              "fingers instead of pushing (0: no check).", default=0.0, minimum=0.0,
              maximum=0.01),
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
        cues = [name for name in ("contact_drop", "contact_lag_m") if params.get(name)]
        if len(cues) > 1:
            problems.append("give one of 'contact_drop' and 'contact_lag_m', not both")
        if params.get("max_lag_jitter_m") and not cues:
            problems.append("'max_lag_jitter_m' watches the push after contact: give "
                            "'contact_lag_m' or 'contact_drop' too")
        if cues and params.get("start") == "last_goal":
            problems.append(f"'{cues[0]}' counts distance_m from the contact, so it cannot "
                            "be combined with start: last_goal")
        return problems

    def plan(self) -> Plan:
        direction = unit_xy(self.param("direction"), "direction")
        along = np.array([direction[0], direction[1], 0.0])
        here, _ = self.reference()
        if self.param("contact_lag_m") > 0:
            contact, origin = self._stall_test(along), here
        elif self.param("contact_drop") > 0:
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
                raise StepFailed(f"no contact felt within {approach:.2f} m: "
                                 f"{self._not_felt()}")
            origin, _ = self.reference()
            felt = f"contact after {float(np.dot(origin - here, along)) * 1000:.0f} mm, "
        target = origin + self.param("distance_m") * along
        self.write("push_goal", [round(float(v), 6) for v in target])
        lags: list[float] = []
        watch = self._lag_watch(along, lags) if self.param("max_lag_jitter_m") > 0 else None
        yield Move(target, None, speed_m_s=self.param("speed_m_s"),
                   settle_s=self.param("settle_s"), label="push", until=watch)
        if watch is not None:
            self._check_jitter(lags)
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

    def _not_felt(self) -> str:
        """Why no contact was felt, for the failure message."""
        if self.param("contact_lag_m") > 0:
            return (f"the TCP never lagged its command by {self.param('contact_lag_m') * 1000:.1f}"
                    f" mm (at most {self._most_lag_m * 1000:.1f} mm)")
        return f"the load cell never fell {self.param('contact_drop'):.0%} within 2 s"

    def _stall_test(self, along: np.ndarray) -> Any:
        """``until`` for the feeling move, by stall: the measured TCP lagging the commanded
        reference along ``along`` by ``contact_lag_m`` more than at the start, for two samples
        in a row. Uses only what the arm knows: its joint encoders and its own command."""
        # a TCP ahead of its command at the start (the arm just came the other way) is no
        # credit: that lead relaxes as soon as the push moves
        threshold, start_m, count = self.param("contact_lag_m"), max(self._lag_m(along), 0.0), [0]
        self._most_lag_m = 0.0

        def contact(node: TaskBehaviour) -> bool:
            lag = self._lag_m(along) - start_m
            self._most_lag_m = max(self._most_lag_m, lag)
            count[0] = count[0] + 1 if lag >= threshold else 0
            return count[0] >= 2

        return contact

    def _lag_m(self, along: np.ndarray) -> float:
        """How far the measured TCP trails the arm's commanded reference along ``along``."""
        return float(np.dot(self.reference()[0] - self.world.tcp_pose()[0], along))

    def _lag_watch(self, along: np.ndarray, lags: list[float]) -> Any:
        """``until`` for the push after contact that never stops it: it records the lag of
        every tick of the motion into ``lags``."""
        def watch(node: TaskBehaviour) -> bool:
            lags.append(self._lag_m(along))
            return False

        return watch

    def _check_jitter(self, lags: list[float]) -> None:
        """Fail when the lag's change per sample, RMS over the push, exceeds
        ``max_lag_jitter_m`` (the block slid in the fingers; the class docstring)."""
        jitter = lag_jitter_m(lags)
        limit = self.param("max_lag_jitter_m")
        if jitter is not None and jitter > limit:
            raise StepFailed(
                f"the block slid in the fingers instead of pushing: the arm's lag jittered "
                f"{jitter * 1000:.2f} mm a sample (RMS over {len(lags)} samples), more than "
                f"{limit * 1000:.2f} mm; the heavy object needs a firmer grip than this one",
                lag_jitter_m=round(jitter, 6))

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
