"""The assembly task as a ``dm_env`` environment: an agent drives the world the trees run against.

:class:`AssemblyEnvironment` wraps :class:`~bt_assembly.sim.world.AssemblyWorld` (the same
class, the same physics of a seed, held by a ``dm_control.mujoco.Physics``) behind the
``dm_env.Environment`` interface, so an agent written for dm_control (a random agent, a learned
policy, :class:`ScriptedAssemblyPolicy`) and a behaviour tree drive one world::

    env = AssemblyEnvironment(seed=0)
    policy = ScriptedAssemblyPolicy()
    timestep = env.reset()
    while not timestep.last():
        timestep = env.step(policy(timestep))
    print(env.judgement())            # {'latched': True, 'pushed': True, 'not_dropped': True}

One ``step`` is one control period (50 ms, the trees' tick).

Actions (:meth:`~AssemblyEnvironment.action_spec`, a dict):
    ``tcp_position`` (m, world frame) and ``tcp_yaw`` (rad, the tool pointing down): the TCP
    target; a new target starts a straight minimum-jerk move to it at ``tcp_speed`` (m/s), as
    the trees' motion nodes do, and the same target again lets the move run on. A target out
    of the arm's reach is refused (the arm holds) and ``target_refused`` reads 1.
    ``gripper_opening``: one jaw's opening (m); commanding less than half an object's width
    squeezes it, the force limited by the scene's ``max_grip_force_n``.

Observations (:meth:`~AssemblyEnvironment.observation_spec`, a dict): ``joint_positions`` and
``joint_velocities`` (the seven arm joints), ``tcp_position``, ``tcp_quaternion`` (w, x, y, z),
``gripper_opening``, ``load_cell`` (the latest 20 Hz fingertip normal force, N; 0 before the
first sample), ``arm_moving`` (1 while a move runs), ``target_refused``; with
``block_poses=True`` (the default) the true ``block_poses`` (x, y, z, yaw per block, in
:data:`~bt_assembly.sim.world.BLOCKS` order: ground truth, as dm_control's manipulation tasks
observe their props; a vision-based agent turns it off); with ``images=True`` the wrist
camera's ``wrist_rgb`` and ``wrist_depth``.

Reward: progress of the task, as the campaign judges it from ground truth
(:mod:`bt_assembly.episode`): ``0.2`` once the black block has been lifted in the fingers,
``0.3`` while black and blue are latched, and ``0.5`` times the heavy object's displacement
over ``push_target_m`` (capped at 1) while they are; each step's reward is the change of that
progress, so an episode's return is its final progress (1.0: done).

Termination: the episode ends (discount 0) when the task is done (latched and pushed, nothing
dropped) or when the black block is dropped (it left the fingers while lifted, without the
jaws being commanded open); it is truncated (discount 1) at ``time_limit_s``.
"""

from __future__ import annotations

import math
from typing import Any

import dm_env
import mujoco
import numpy as np
from dm_env import specs

from .episode import LIFTED_Z_M
from .sim.rotations import top_down_rotation
from .sim.task_geometry import BACK_OFF_M, BLOCK_HALF_LENGTH_M, BLOCK_WIDTH_M, HOLD_HEIGHT_M
from .sim.trajectory import CartesianMove, UnreachableTarget
from .sim.world import BLOCKS, HEAVY_KEEP_OUT, AssemblyWorld

#: The TCP targets an action may name (m, world frame): the table area the arm reaches.
TCP_MIN_M = (0.15, -0.55, 0.005)
TCP_MAX_M = (0.80, 0.60, 0.50)
#: Slowest and fastest TCP speed an action may ask for (m/s).
TCP_SPEED_RANGE_M_S = (0.005, 0.25)
#: Progress weights: lifted, latched, pushed (they sum to 1).
PROGRESS_WEIGHTS = (0.2, 0.3, 0.5)


class AssemblyEnvironment(dm_env.Environment):
    """The assembly task through ``dm_env`` (module docstring: actions, observations, reward).

    Args:
        seed: the seed of the episode seeds: episode ``k`` (from 0) runs world seed
            ``seed + k``, the seeds ``bt-assembly eval --seed`` gives its episodes.
        scene_params: :class:`AssemblyWorld` parameters (as a tree's ``scene: {params}``).
        period_s: seconds per step (the control period).
        time_limit_s: simulated seconds before the episode is truncated.
        push_target_m: the heavy-object displacement that completes the push.
        block_poses: observe the blocks' true poses.
        images: observe the wrist camera (``image_size`` = (height, width) px).
    """

    def __init__(self, seed: int = 0, *, scene_params: dict[str, Any] | None = None,
                 period_s: float = 0.05, time_limit_s: float = 120.0,
                 push_target_m: float = 0.04, block_poses: bool = True, images: bool = False,
                 image_size: tuple[int, int] = (120, 160)):
        self.world = AssemblyWorld(**(scene_params or {}))
        self.seed = seed
        self.period_s = period_s
        self.time_limit_s = time_limit_s
        self.push_target_m = push_target_m
        self.block_poses = block_poses
        self.images = images
        self.image_size = image_size
        self.episodes = 0
        self._reset_next = True
        self._target: tuple[float, ...] | None = None
        self._refused = False
        self._progress = 0.0
        self._lifted = False
        self._held_lifted = False
        self._dropped = False

    # -- the dm_env interface --------------------------------------------------------------

    def reset(self) -> dm_env.TimeStep:
        """Start the next episode (world seed ``seed + episodes``)."""
        self.world.reset(self.seed + self.episodes)
        self.episodes += 1
        self._reset_next = False
        self._target, self._refused = None, False
        self._progress, self._lifted, self._held_lifted, self._dropped = 0.0, False, False, False
        return dm_env.restart(self._observation())

    def step(self, action: dict[str, Any]) -> dm_env.TimeStep:
        """Apply ``action`` for one control period."""
        if self._reset_next:
            return self.reset()
        opening_commanded = self._act(action)
        self.world.step(self.period_s)
        reward = self._update_progress(opening_commanded)
        observation = self._observation()
        if self._dropped or self.done():
            self._reset_next = True
            return dm_env.termination(reward, observation)
        if self.world.time_s >= self.time_limit_s - 1e-9:
            self._reset_next = True
            return dm_env.truncation(reward, observation)
        return dm_env.transition(reward, observation)

    def action_spec(self) -> dict[str, specs.BoundedArray]:
        opening = self.world.gripper.max_opening_m
        return {
            "tcp_position": specs.BoundedArray((3,), np.float64, TCP_MIN_M, TCP_MAX_M,
                                               name="tcp_position"),
            "tcp_yaw": specs.BoundedArray((), np.float64, -math.pi, math.pi, name="tcp_yaw"),
            "tcp_speed": specs.BoundedArray((), np.float64, *TCP_SPEED_RANGE_M_S,
                                            name="tcp_speed"),
            "gripper_opening": specs.BoundedArray((), np.float64, 0.0, opening,
                                                  name="gripper_opening"),
        }

    def observation_spec(self) -> dict[str, specs.Array]:
        spec = {
            "joint_positions": specs.Array((7,), np.float64, "joint_positions"),
            "joint_velocities": specs.Array((7,), np.float64, "joint_velocities"),
            "tcp_position": specs.Array((3,), np.float64, "tcp_position"),
            "tcp_quaternion": specs.Array((4,), np.float64, "tcp_quaternion"),
            "gripper_opening": specs.Array((), np.float64, "gripper_opening"),
            "load_cell": specs.Array((), np.float64, "load_cell"),
            "arm_moving": specs.Array((), np.float64, "arm_moving"),
            "target_refused": specs.Array((), np.float64, "target_refused"),
        }
        if self.block_poses:
            spec["block_poses"] = specs.Array((len(BLOCKS), 4), np.float64, "block_poses")
        if self.images:
            height, width = self.image_size
            spec["wrist_rgb"] = specs.Array((height, width, 3), np.uint8, "wrist_rgb")
            spec["wrist_depth"] = specs.Array((height, width), np.float32, "wrist_depth")
        return spec

    def close(self) -> None:
        self.world.close()

    # -- the judgement -----------------------------------------------------------------------

    def judgement(self) -> dict[str, bool]:
        """The campaign's ground-truth criteria now (:mod:`bt_assembly.episode`)."""
        return {"latched": bool(self.world.latched("black", "blue")),
                "pushed": self.world.heavy_displacement_m() >= self.push_target_m,
                "not_dropped": not self._dropped}

    def done(self) -> bool:
        """Whether the task is complete: every criterion of :meth:`judgement` holds."""
        return all(self.judgement().values())

    # -- internals -----------------------------------------------------------------------

    def _act(self, action: dict[str, Any]) -> bool:
        """Command the arm and the gripper; whether the jaws were commanded to open wider."""
        world = self.world
        position = np.clip(np.asarray(action["tcp_position"], dtype=float), TCP_MIN_M,
                           TCP_MAX_M)
        yaw = float(action["tcp_yaw"])
        speed = float(np.clip(action.get("tcp_speed", 0.1), *TCP_SPEED_RANGE_M_S))
        target = (*position.tolist(), yaw)
        if target != self._target:
            self._target = target
            try:
                world.arm.start(CartesianMove(world.kinematics, position,
                                              top_down_rotation(yaw), speed_m_s=speed))
                self._refused = False
            except UnreachableTarget:
                self._refused = True
        before = world.gripper.target_opening_m
        world.gripper.command_opening_m(float(action["gripper_opening"]))
        return world.gripper.target_opening_m > before + 1e-6

    def _update_progress(self, opening_commanded: bool) -> float:
        world = self.world
        held = "black" in world.blocks_gripped()
        above = world.block_pose("black").position_m[2] > LIFTED_Z_M
        lifted = held and above
        releasing = opening_commanded or world.gripper.target_opening_m >= BLOCK_WIDTH_M / 2
        if self._held_lifted and not held and not releasing and above:
            self._dropped = True
        self._held_lifted = lifted
        self._lifted = self._lifted or lifted
        latched = world.latched("black", "blue")
        pushed = min(1.0, world.heavy_displacement_m() / self.push_target_m) if latched else 0.0
        w_lift, w_latch, w_push = PROGRESS_WEIGHTS
        progress = w_lift * self._lifted + w_latch * latched + w_push * pushed
        reward, self._progress = progress - self._progress, progress
        return float(reward)

    def _observation(self) -> dict[str, np.ndarray]:
        world = self.world
        position, rotation = world.tcp_pose()
        quaternion = np.zeros(4)
        mujoco.mju_mat2Quat(quaternion, np.ascontiguousarray(rotation).ravel())
        reading = world.load_cell_n()
        observation = {
            "joint_positions": world.kinematics.arm_q(world.data),
            "joint_velocities": world.kinematics.arm_qdot(world.data),
            "tcp_position": np.asarray(position, dtype=float).copy(),
            "tcp_quaternion": quaternion,
            "gripper_opening": np.float64(world.gripper.opening_m(world.data)),
            "load_cell": np.float64(reading if math.isfinite(reading) else 0.0),
            "arm_moving": np.float64(world.arm.busy),
            "target_refused": np.float64(self._refused),
        }
        if self.block_poses:
            poses = [world.block_pose(b) for b in BLOCKS]
            observation["block_poses"] = np.array(
                [[*pose.position_m, pose.yaw_rad] for pose in poses], dtype=float)
        if self.images:
            height, width = self.image_size
            frame = world.camera("wrist", width, height)
            observation["wrist_rgb"] = np.asarray(frame.rgb, dtype=np.uint8)
            observation["wrist_depth"] = np.asarray(frame.depth_m, dtype=np.float32)
        return observation


class ScriptedAssemblyPolicy:
    """The assembly as a ``dm_env`` policy: pick black with the firm grip, mate it with blue,
    turn the pair towards the heavy object and push it (what ``bt-assembly scene record`` and
    :func:`bt_assembly.sim.scripted.run_scripted_assembly` do by calling the world, here through
    actions only, reading the observations' block poses).

    Call it with each time step; it returns the next action. Each waypoint is held until the
    arm's move is over (``arm_moving`` 0) and a settle time has passed.

    Args:
        closure_m: the grip's closure past the block's faces, per jaw.
    """

    def __init__(self, closure_m: float = 0.018):
        self.closure_m = closure_m
        self._plan: Any = None
        self._observation: dict[str, np.ndarray] = {}
        self._hold: dict[str, Any] = {}

    def __call__(self, timestep: dm_env.TimeStep) -> dict[str, Any]:
        self._observation = timestep.observation
        if timestep.first() or self._plan is None:
            self._plan = self._actions()
        return next(self._plan, self._hold)

    def _pose(self, block: str) -> tuple[float, ...]:
        return tuple(float(v) for v in self._observation["block_poses"][BLOCKS.index(block)])

    def _action(self, position, yaw: float, speed: float, opening: float) -> dict[str, Any]:
        action = {"tcp_position": np.asarray(position, dtype=float),
                  "tcp_yaw": float(yaw), "tcp_speed": float(speed),
                  "gripper_opening": float(opening)}
        self._hold = action
        return action

    def _move(self, position, yaw: float, speed: float, opening: float, settle_steps: int = 4):
        action = self._action(position, yaw, speed, opening)
        yield action
        while self._observation["arm_moving"] > 0:
            yield action
        for _ in range(settle_steps):
            yield action

    def _actions(self):
        open_m, closed_m = 0.04, BLOCK_WIDTH_M / 2 - self.closure_m
        x, y, _, yaw = self._pose("black")
        yield from self._move((x, y, 0.12), yaw, 0.1, open_m)
        yield from self._move((x, y, HOLD_HEIGHT_M), yaw, 0.05, open_m)
        yield from self._move((x, y, HOLD_HEIGHT_M), yaw, 0.05, closed_m, settle_steps=20)
        yield from self._move((x, y, 0.10), yaw, 0.05, closed_m)
        # mate: black's connector onto blue's nearer end, sliding in along blue's axis
        bx, by, _, blue_yaw = self._pose("blue")
        here = np.array(self._observation["tcp_position"][:2])
        ends = [np.array([bx, by]) + sign * BLOCK_HALF_LENGTH_M *
                np.array([math.cos(blue_yaw), math.sin(blue_yaw)]) for sign in (1, -1)]
        face = min(ends, key=lambda e: float(np.linalg.norm(e - here)))
        outward = (face - np.array([bx, by])) / BLOCK_HALF_LENGTH_M
        axis_yaw = math.atan2(outward[1], outward[0])
        yaw = min((axis_yaw + k * math.pi for k in range(-2, 3)), key=lambda c: abs(c - yaw))
        for gap_m, height_m, speed in ((0.04, 0.03, 0.1), (-0.003, HOLD_HEIGHT_M, 0.02)):
            center = face + (BLOCK_HALF_LENGTH_M + gap_m) * outward
            yield from self._move((center[0], center[1], height_m), yaw, speed, closed_m)
        # turn the pair so that blue leads towards the heavy object (+y), 15 degrees a move
        black, blue = np.array(self._pose("black")[:2]), np.array(self._pose("blue")[:2])
        direction = blue - black
        turn = math.remainder(math.pi / 2 - math.atan2(direction[1], direction[0]), 2 * math.pi)
        tcp = np.array(self._observation["tcp_position"])
        steps = max(1, math.ceil(abs(turn) / math.radians(15)))
        for _ in range(steps):
            yaw += turn / steps
            yield from self._move((tcp[0], tcp[1], HOLD_HEIGHT_M), yaw, 0.05, closed_m)
        # push: line up with the heavy object's face, then drive blue's far end into it
        heavy_x, heavy_y, _, heavy_half_y, _ = HEAVY_KEEP_OUT
        lead_m = 3 * BLOCK_HALF_LENGTH_M  # black's center to blue's far end
        offset = np.array(self._pose("black")[:2]) - np.array(self._observation["tcp_position"][:2])
        for lead_y, speed in ((heavy_y - heavy_half_y - 0.03, 0.1),
                              (heavy_y - heavy_half_y + 0.08 + BACK_OFF_M / 2, 0.03)):
            target = np.array([heavy_x, lead_y - lead_m]) - offset
            yield from self._move((target[0], target[1], HOLD_HEIGHT_M), yaw, speed, closed_m)
