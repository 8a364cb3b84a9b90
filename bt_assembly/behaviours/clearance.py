"""Where a planned move may go: footprints, their gaps to obstacles, and IK reachability.

The task nodes of :mod:`.motion` plan on footprints, rectangles ``(cx, cy, half length, half
width, yaw)`` on the table: the held block's or the latched assembly's, the other blocks' on
the blackboard, and the heavy object's from the scene's nominal layout
(:data:`~bt_assembly.sim.world.HEAVY_KEEP_OUT`). Here are the clearances they keep
(:data:`CLEARANCE_M`, :data:`ORIENT_CLEARANCE_M`), the obstacles and collision counts
``mate`` picks its corridor with, the reachability checks (an IK solve per pose, seeded like
the arm will be), and ``orient``'s route planner :func:`plan_orientation` (where to turn the
assembly, which way round, and the waypoints to the line-up in front of the heavy object).
No node types and no blackboard here: plain geometry over a world's kinematics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..sim.layout import rectangles_gap
from ..sim.rotations import top_down_rotation, wrap_angle
from ..sim.task_geometry import BLOCK_HALF_LENGTH_M, BLOCK_WIDTH_M
from ..sim.world import HEAVY_KEEP_OUT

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


def held_footprint(face: np.ndarray, outward: np.ndarray, gap_m: float, angle: float
                   ) -> tuple[float, ...]:
    """The held block's footprint with its near face ``gap_m`` from ``face`` along ``outward``."""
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


def heavy_face_point(direction: np.ndarray) -> np.ndarray:
    """Where a push along ``direction`` through the heavy object's centre meets its near face
    (from the scene's nominal layout, :data:`HEAVY_KEEP_OUT`)."""
    cx, cy, half_x, half_y, yaw = HEAVY_KEEP_OUT
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([c * direction[0] + s * direction[1], -s * direction[0] + c * direction[1]])
    reach = min(half_x / abs(local[0]) if abs(local[0]) > 1e-9 else math.inf,
                half_y / abs(local[1]) if abs(local[1]) > 1e-9 else math.inf)
    return np.array([cx, cy]) - reach * direction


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
    short = wrap_angle(final - axis_rad)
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
