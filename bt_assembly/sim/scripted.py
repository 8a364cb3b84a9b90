"""The assembly task as a plain script (no behaviour tree): pick, mate, push, slip, recover.

This is the world's end-to-end check and a worked example of its API: each step starts a
move and steps the world until the move is done. The behaviours of the task tree do the same
things one tick at a time; this module does them blocking.

The sequence (the paper's section II, with the corrective action of section IV):

1. pick the black block with the *gentle* grip (position command ``gentle_closure_m`` past
   contact) and lift it;
2. carry it to the blue block and slide its connector onto blue's until the magnets latch;
3. turn the assembly on the table so that it points at the heavy object, blue leading;
4. push: with the gentle grip the block slips in the fingers and the heavy object barely moves;
5. release, back off 8 cm opposite the push, regrip with the *firm* grip, push again: the
   heavy object moves.

Ground truth is used for the block poses (the vision stage is a separate plugin); the task's
dimensions come from :mod:`.task_geometry`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from .rotations import top_down_rotation, wrap_angle
from .task_geometry import BACK_OFF_M, BLOCK_HALF_LENGTH_M, BLOCK_WIDTH_M, HOLD_HEIGHT_M
from .trajectory import CartesianMove
from .world import HEAVY_KEEP_OUT, AssemblyWorld


class ScriptError(RuntimeError):
    """A step of the script did not achieve what it needs (a move timed out, no latch)."""


@dataclass
class ScriptedResult:
    """What the scripted sequence measured.

    Attributes:
        gentle_grip_n: load-cell reading (20 Hz) while holding with the gentle grip.
        firm_grip_n: load-cell reading after the firm regrip.
        latched: black and blue were latched at the end.
        gentle_slip_m: slip of the block in the fingers during the gentle push.
        gentle_heavy_m: heavy-object displacement during the gentle push.
        firm_slip_m: slip in the fingers during the firm push.
        firm_heavy_m: heavy-object displacement during the firm push.
        simulated_s: simulated time of the whole sequence.
    """

    gentle_grip_n: float
    firm_grip_n: float
    latched: bool
    gentle_slip_m: float
    gentle_heavy_m: float
    firm_slip_m: float
    firm_heavy_m: float
    simulated_s: float

    def to_dict(self) -> dict[str, float | bool]:
        return asdict(self)


class Script:
    """Blocking helpers over a world: each returns when the motion has finished and settled.

    Args:
        world: the world to drive.
        period_s: the control period.
        on_period: called after every control period (a recorder, a logger).
    """

    def __init__(self, world: AssemblyWorld, period_s: float = 0.05,
                 on_period: Callable[[AssemblyWorld], None] | None = None):
        self.world = world
        self.period_s = period_s
        self.on_period = on_period

    def step(self) -> None:
        self.world.step(self.period_s)
        if self.on_period is not None:
            self.on_period(self.world)

    def settle(self, seconds: float) -> None:
        for _ in range(round(seconds / self.period_s)):
            self.step()

    def move(self, position_m, yaw_rad: float, speed_m_s: float = 0.1,
             timeout_s: float = 20.0) -> None:
        world = self.world
        world.arm.start(CartesianMove(world.kinematics, position_m, top_down_rotation(yaw_rad),
                                      speed_m_s=speed_m_s))
        waited = 0.0
        while world.arm.busy:
            self.step()
            waited += self.period_s
            if waited > timeout_s:
                raise ScriptError(f"move to {tuple(position_m)} did not finish in {timeout_s} s")
        if world.arm.move is not None and getattr(world.arm.move, "failed", False):
            raise ScriptError(f"move to {tuple(position_m)} stopped: IK failed on the way")
        self.settle(0.2)

    def grip(self, closure_m: float) -> float:
        """Close ``closure_m`` past the block's faces; returns the settled load-cell reading."""
        self.world.gripper.command_closure(BLOCK_WIDTH_M, closure_m)
        self.settle(1.0)
        return self.world.load_cell_n()

    def release(self) -> None:
        self.world.gripper.open()
        self.settle(0.6)

    def connector(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """A connector's position and its horizontal outward axis."""
        model, data = self.world.model, self.world.data
        site = model.site(name).id
        axis = data.site_xmat[site].reshape(3, 3)[:, 0].copy()
        axis[2] = 0.0
        return data.site_xpos[site].copy(), axis / np.linalg.norm(axis)


def run_scripted_assembly(seed: int = 1, *, gentle_closure_m: float = 0.0085,
                          firm_closure_m: float = 0.018, randomize: bool = False,
                          world: AssemblyWorld | None = None,
                          on_period: Callable[[AssemblyWorld], None] | None = None
                          ) -> ScriptedResult:
    """Run the whole sequence on a fresh episode and return the measurements.

    Args:
        seed: the episode seed (block layout; physics when ``randomize``).
        gentle_closure_m: the gentle grip's closure past contact, per jaw.
        firm_closure_m: the firm grip's closure past contact, per jaw.
        randomize: randomize friction and mass (off: the documented midpoints).
        world: reuse a world instead of building one.
        on_period: called after every control period (``bt-assembly scene record`` uses it).

    Raises:
        ScriptError: when a step fails (a move, the latch).
    """
    world = world or AssemblyWorld(randomize=randomize)
    world.reset(seed)
    script = Script(world, on_period=on_period)
    black = world.block_pose("black")
    x, y, _ = black.position_m
    yaw = black.yaw_rad

    # 1. pick black with the gentle grip
    script.move((x, y, 0.12), yaw)
    script.move((x, y, HOLD_HEIGHT_M), yaw, 0.05)
    gentle_n = script.grip(gentle_closure_m)
    script.move((x, y, 0.10), yaw, 0.05)

    # 2. mate: black's connector onto the nearer connector of blue
    here = np.array(world.block_pose("black").position_m[:2])
    face, outward = min((script.connector(f"blue_conn_{end}") for end in "ab"),
                        key=lambda c: float(np.linalg.norm(c[0][:2] - here)))
    axis_yaw = math.atan2(outward[1], outward[0])
    yaw = min((axis_yaw + k * math.pi for k in range(-2, 3)), key=lambda c: abs(c - yaw))
    for gap_m, height_m, speed in ((0.04, 0.03, 0.1), (-0.003, HOLD_HEIGHT_M, 0.02)):
        center = face[:2] + (BLOCK_HALF_LENGTH_M + gap_m) * outward[:2]
        script.move((center[0], center[1], height_m), yaw, speed)
    if not world.latched("black", "blue"):
        raise ScriptError("the black block's connector did not latch onto the blue one")

    # 3. turn the assembly on the table: black -> blue along +y, towards the heavy object
    black_xy = np.array(world.block_pose("black").position_m[:2])
    blue_xy = np.array(world.block_pose("blue").position_m[:2])
    direction = blue_xy - black_xy
    turn = wrap_angle(math.pi / 2 - math.atan2(direction[1], direction[0]))
    tcp, _ = world.tcp_pose()
    steps = max(1, math.ceil(abs(turn) / math.radians(15)))
    for _ in range(steps):
        yaw += turn / steps
        script.move((tcp[0], tcp[1], HOLD_HEIGHT_M), yaw, 0.05)

    # 4. the gentle push
    heavy_x, heavy_y, _, heavy_half_y, _ = HEAVY_KEEP_OUT
    face_y = heavy_y - heavy_half_y
    lead_m = BLOCK_HALF_LENGTH_M + 2 * BLOCK_HALF_LENGTH_M  # black center to blue's far end
    offset = np.array(world.block_pose("black").position_m[:2]) - world.tcp_pose()[0][:2]
    for lead_y, speed in ((face_y - 0.03, 0.1), (face_y + 0.08, 0.03)):
        target = np.array([heavy_x, lead_y - lead_m]) - offset
        before_slip, before_heavy = world.block_in_tcp("black"), world.heavy_displacement_m()
        script.move((target[0], target[1], HOLD_HEIGHT_M), yaw, speed)
    gentle_slip = float(np.linalg.norm(world.block_in_tcp("black") - before_slip))
    gentle_heavy = world.heavy_displacement_m() - before_heavy

    # 5. corrective action: release, back off 8 cm, regrip firm, finish the push
    script.release()
    tcp, _ = world.tcp_pose()
    script.move((tcp[0], tcp[1] - BACK_OFF_M, HOLD_HEIGHT_M), yaw, 0.05)
    firm_n = script.grip(firm_closure_m)
    before_slip, before_heavy = world.block_in_tcp("black"), world.heavy_displacement_m()
    tcp, _ = world.tcp_pose()
    script.move((tcp[0], tcp[1] + 0.12, HOLD_HEIGHT_M), yaw, 0.03)
    return ScriptedResult(
        gentle_grip_n=gentle_n,
        firm_grip_n=firm_n,
        latched=world.latched("black", "blue"),
        gentle_slip_m=gentle_slip,
        gentle_heavy_m=gentle_heavy,
        firm_slip_m=float(np.linalg.norm(world.block_in_tcp("black") - before_slip)),
        firm_heavy_m=world.heavy_displacement_m() - before_heavy,
        simulated_s=world.time_s,
    )
