"""Grip calibration: the load-cell force for a sweep of gripper position commands.

The real gripper is position-controlled, so the paper verified with its load cell which
closing command gives which grip force. This does the same in the simulator: the arm takes
the black block between its pads on the table, and for each closure past contact the gripper
is commanded, allowed to settle, and the 20 Hz load cell is averaged over half a second.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .scripted import Script
from .task_geometry import BLOCK_WIDTH_M, HOLD_HEIGHT_M
from .world import AssemblyWorld

DEFAULT_CLOSURES_MM = (0.0, 2.0, 4.0, 6.0, 8.5, 10.0, 12.0, 15.0, 18.0, 20.0)


@dataclass(frozen=True)
class GripPoint:
    """One row of the calibration table."""

    command_opening_mm: float
    closure_mm: float
    force_n: float
    force_std_n: float

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def calibrate_grip(seed: int = 0, closures_mm=DEFAULT_CLOSURES_MM, *, settle_s: float = 1.0,
                   average_s: float = 0.5) -> list[GripPoint]:
    """Measure the grip force for each closure (mm past the block's faces, per jaw).

    Raises:
        ValueError: for a closure outside 0..21 mm (the jaws cannot close further on a 40 mm
            block).
    """
    for closure in closures_mm:
        if not 0.0 <= closure <= BLOCK_WIDTH_M * 500 + 1.0:  # half the width, in mm, + 1 mm
            raise ValueError(f"closure {closure} mm is outside 0..21 mm for a 40 mm block")
    world = AssemblyWorld(randomize=False)
    world.reset(seed)
    script = Script(world)
    block = world.block_pose("black")
    x, y, _ = block.position_m
    script.move((x, y, 0.12), block.yaw_rad)
    script.move((x, y, HOLD_HEIGHT_M), block.yaw_rad, 0.05)
    table = []
    for closure_mm in closures_mm:
        world.gripper.command_closure(BLOCK_WIDTH_M, closure_mm / 1000)
        script.settle(settle_s)
        readings = []
        for _ in range(round(average_s / script.period_s)):
            world.step(script.period_s)
            readings.append(world.load_cell_n())
        table.append(GripPoint(world.gripper.target_opening_m * 1000, closure_mm,
                               float(np.mean(readings)), float(np.std(readings))))
    world.close()
    return table
