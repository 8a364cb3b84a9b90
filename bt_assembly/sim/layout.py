"""Seeded random layouts of the assembly blocks on the table.

A layout places each block (a 0.15 x 0.04 m footprint) at a random position and yaw inside the
reachable block area, so that no two footprints come closer than ``clearance_m`` (the gripper's
fingers need room beside a block, and both connector ends must stay free for mating), and no
block comes near the heavy object's keep-out rectangle. Layouts are drawn by rejection sampling
from ``numpy.random.default_rng(seed)``: the same seed always gives the same layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: center x, center y, half length, half width, yaw
Rectangle = tuple[float, float, float, float, float]


@dataclass(frozen=True)
class LayoutConfig:
    """Where and how blocks may be placed (world frame, metres and radians).

    Attributes:
        x_range_m: x bounds of the block area; whole footprints stay inside it (it is what the
            wrist camera sees from the observation pose, well inside top-down reach).
        y_range_m: y bounds of the block area.
        block_length_m: the block's long side.
        block_width_m: the block's short side.
        clearance_m: minimum gap between any two footprints (finger room).
        keep_out: rectangles (cx, cy, half length, half width, yaw) blocks must stay clear of.
        corridor_block: a block that must keep a free mating corridor in front of at least one
            of its ends (None: no such rule).
        corridor_m: the corridor's length along the block's axis and its width: room for the
            held block's approach and final slide onto the connector.
        max_attempts: whole-layout attempts before giving up (each block gets 200 tries per
            attempt; a layout that paints itself into a corner starts again).
    """

    x_range_m: tuple[float, float] = (0.30, 0.58)
    y_range_m: tuple[float, float] = (-0.20, 0.20)
    block_length_m: float = 0.15
    block_width_m: float = 0.04
    clearance_m: float = 0.035
    keep_out: tuple[Rectangle, ...] = ()
    corridor_block: str | None = "blue"
    corridor_m: tuple[float, float] = (0.2, 0.05)
    max_attempts: int = 200


@dataclass(frozen=True)
class BlockPlacement:
    """A block's planar pose: center (x, y) in metres and yaw in radians, in [-pi, pi)."""

    name: str
    x_m: float
    y_m: float
    yaw_rad: float

    def rectangle(self, length_m: float, width_m: float) -> Rectangle:
        return (self.x_m, self.y_m, length_m / 2, width_m / 2, self.yaw_rad)


def _corners(rect: Rectangle) -> np.ndarray:
    cx, cy, hl, hw, yaw = rect
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
    return local @ np.array([[c, s], [-s, c]]) + (cx, cy)


def rectangles_gap(a: Rectangle, b: Rectangle) -> float:
    """A lower bound on the distance between two rectangles; <= 0 when they overlap.

    Separating-axis test: the largest separation of the two projected intervals over the four
    edge normals. It is exact for overlap and a lower bound on the true gap otherwise, which
    is the safe direction for a clearance check.
    """
    ca, cb = _corners(a), _corners(b)
    best = -math.inf
    for yaw in (a[4], b[4]):
        for axis in ((math.cos(yaw), math.sin(yaw)), (-math.sin(yaw), math.cos(yaw))):
            pa, pb = ca @ axis, cb @ axis
            best = max(best, pb.min() - pa.max(), pa.min() - pb.max())
    return best


def sample_layout(names: list[str], seed: int, config: LayoutConfig | None = None
                  ) -> list[BlockPlacement]:
    """Place ``names`` (one block each) at random, non-overlapping, reachable poses.

    Raises:
        RuntimeError: when no layout is found within ``max_attempts`` (an impossible config).
    """
    config = config or LayoutConfig()
    rng = np.random.default_rng(seed)
    for _ in range(config.max_attempts):
        placed = _try_layout(names, rng, config)
        if placed is not None:
            return placed
    raise RuntimeError(f"no layout of {len(names)} blocks found in {config.max_attempts} "
                       "attempts; widen the block area or reduce the clearance")


def _try_layout(names: list[str], rng: np.random.Generator, config: LayoutConfig
                ) -> list[BlockPlacement] | None:
    placed: list[BlockPlacement] = []
    rects: list[Rectangle] = list(config.keep_out)
    for name in names:
        for _ in range(200):
            candidate = BlockPlacement(name, float(rng.uniform(*config.x_range_m)),
                                       float(rng.uniform(*config.y_range_m)),
                                       float(rng.uniform(-math.pi, math.pi)))
            rect = candidate.rectangle(config.block_length_m, config.block_width_m)
            if _inside(rect, config) and all(rectangles_gap(rect, other) >= config.clearance_m
                                             for other in rects):
                placed.append(candidate)
                rects.append(rect)
                break
        else:
            return None
    if not _has_corridor(placed, config):
        return None
    return placed


def _has_corridor(placed: list[BlockPlacement], config: LayoutConfig) -> bool:
    """Whether ``corridor_block`` has a free corridor in front of one of its ends."""
    target = next((p for p in placed if p.name == config.corridor_block), None)
    if target is None:
        return True
    length, width = config.corridor_m
    others = [p.rectangle(config.block_length_m, config.block_width_m)
              for p in placed if p is not target] + list(config.keep_out)
    axis = (math.cos(target.yaw_rad), math.sin(target.yaw_rad))
    reach = config.block_length_m / 2 + length / 2
    for sign in (1.0, -1.0):
        corridor = (target.x_m + sign * reach * axis[0], target.y_m + sign * reach * axis[1],
                    length / 2, width / 2, target.yaw_rad)
        if all(rectangles_gap(corridor, other) > 0 for other in others):
            return True
    return False


def _inside(rect: Rectangle, config: LayoutConfig) -> bool:
    """The whole footprint, not only its center, lies in the block area."""
    corners = _corners(rect)
    (x0, x1), (y0, y1) = config.x_range_m, config.y_range_m
    return bool(corners[:, 0].min() >= x0 and corners[:, 0].max() <= x1
                and corners[:, 1].min() >= y0 and corners[:, 1].max() <= y1)
