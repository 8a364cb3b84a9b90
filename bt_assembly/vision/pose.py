"""Block poses on the table from an oriented box in the image and the depth image.

Position: the box center is back-projected with the depth measured there. The depth is the
median over a patch around the center (half the box's short side across), using only valid
pixels (finite, positive), so holes and a few outliers do not move it. The point found is the
center of the block's top face; the block's center is half a block height (20 mm) below it.
When no pixel of the patch is valid the ray through the center is intersected with the plane
of a top face resting on the table, and the confidence says so.

Yaw: the two ends of the box's long side (the paper's Fig. 7b) are back-projected onto the
horizontal plane through the top face, and the yaw is the direction between them. A block is
symmetric under a half turn, so the yaw is folded to [-pi/2, pi/2), as
:meth:`bt_assembly.sim.world.AssemblyWorld.block_pose` reports it.

Confidence, in [0, 1]: the share of valid depth pixels in the patch (0.3 for the plane
fallback), times a penalty when the depth spread over the patch is large (the patch straddles
an edge) and when the metric length of the long side differs from the block's 150 mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..protocols import BlockPose, CameraFrame, OrientedBox
from ..sim.task_geometry import BLOCK_LENGTH_M

BLOCK_HEIGHT_M = 0.04
TABLE_Z_M = 0.0  # the table top, world frame
FALLBACK_CONFIDENCE = 0.3


@dataclass(frozen=True)
class PoseEstimate:
    """A block pose with its confidence and what it was computed from.

    Attributes:
        pose: the block's pose (center, folded yaw).
        confidence: see the module docstring.
        depth_m: the depth used at the box center (NaN for the plane fallback).
        valid_fraction: share of valid depth pixels in the patch.
        length_m: the metric length of the box's long side.
    """

    pose: BlockPose
    confidence: float
    depth_m: float
    valid_fraction: float
    length_m: float


def fold_yaw(yaw_rad: float) -> float:
    """A yaw folded to [-pi/2, pi/2) (a block looks the same after a half turn)."""
    return (yaw_rad + math.pi / 2) % math.pi - math.pi / 2


def yaw_error_rad(a: float, b: float) -> float:
    """The smallest angle between two yaws of a half-turn symmetric block, in [0, pi/2]."""
    return abs(fold_yaw(a - b))


def box_from_xywhr(x: float, y: float, w: float, h: float, r: float) -> OrientedBox:
    """An :class:`OrientedBox` (long side first, its angle in [0, pi)) from ultralytics' xywhr."""
    if w < h:
        w, h, r = h, w, r + math.pi / 2
    return OrientedBox((float(x), float(y)), (float(w), float(h)), float(r % math.pi))


def box_from_corners(corners_px: np.ndarray) -> OrientedBox:
    """The oriented box of a quadrilateral given as 4 corners in order (e.g. a top face)."""
    corners = np.asarray(corners_px, dtype=float)
    edges = np.roll(corners, -1, axis=0) - corners
    lengths = np.linalg.norm(edges, axis=1)
    long_a = (lengths[0] + lengths[2]) / 2
    long_b = (lengths[1] + lengths[3]) / 2
    if long_b > long_a:
        edges, long_a, long_b = np.roll(edges, -1, axis=0), long_b, long_a
    direction = edges[0] - edges[2]  # opposite edges run opposite ways: average them
    angle = math.atan2(direction[1], direction[0]) % math.pi
    center = corners.mean(axis=0)
    return OrientedBox((float(center[0]), float(center[1])), (float(long_a), float(long_b)),
                       float(angle))


def _ray_world(frame: CameraFrame, u: float, v: float) -> tuple[np.ndarray, np.ndarray]:
    """Camera center and the world direction of the ray through pixel (u, v) (z = 1 in camera)."""
    ray_cam = np.linalg.solve(frame.intrinsics, np.array([u, v, 1.0]))
    rotation, origin = frame.world_from_camera[:3, :3], frame.world_from_camera[:3, 3]
    return origin, rotation @ ray_cam


def _on_plane(frame: CameraFrame, u: float, v: float, z_m: float) -> np.ndarray | None:
    origin, direction = _ray_world(frame, u, v)
    if abs(direction[2]) < 1e-9:
        return None
    t = (z_m - origin[2]) / direction[2]
    return origin + t * direction if t > 0 else None


def patch_depth(depth_m: np.ndarray, u: float, v: float, half_px: int) -> tuple[float, float,
                                                                                  float]:
    """Median depth over a square patch, the share of valid pixels, and their spread (MAD)."""
    height, width = depth_m.shape
    iu, iv = round(u), round(v)
    u0, u1 = max(0, iu - half_px), min(width, iu + half_px + 1)
    v0, v1 = max(0, iv - half_px), min(height, iv + half_px + 1)
    patch = depth_m[v0:v1, u0:u1].astype(float)
    if patch.size == 0:
        return math.nan, 0.0, math.nan
    valid = patch[np.isfinite(patch) & (patch > 0)]
    if valid.size == 0:
        return math.nan, 0.0, math.nan
    median = float(np.median(valid))
    return median, valid.size / patch.size, float(np.median(np.abs(valid - median)))


def estimate_pose(box: OrientedBox, frame: CameraFrame) -> PoseEstimate | None:
    """The block pose for ``box`` in ``frame`` (see the module docstring), or None when the
    box's rays miss the table (a box above the horizon)."""
    u, v = box.center_px
    half = max(1, round(box.size_px[1] / 4))
    depth, valid_fraction, spread = patch_depth(frame.depth_m, u, v, half)
    top_z = TABLE_Z_M + BLOCK_HEIGHT_M
    if math.isfinite(depth):
        ray_cam = np.linalg.solve(frame.intrinsics, np.array([u, v, 1.0]))
        top = frame.world_from_camera[:3, :3] @ (depth * ray_cam) + frame.world_from_camera[:3, 3]
        confidence = valid_fraction * math.exp(-spread / 0.01)
    else:
        top = _on_plane(frame, u, v, top_z)
        if top is None:
            return None
        confidence = FALLBACK_CONFIDENCE
    dx, dy = (box.size_px[0] / 2) * math.cos(box.angle_rad), \
        (box.size_px[0] / 2) * math.sin(box.angle_rad)
    end_a = _on_plane(frame, u + dx, v + dy, float(top[2]))
    end_b = _on_plane(frame, u - dx, v - dy, float(top[2]))
    if end_a is None or end_b is None:
        return None
    axis = end_a - end_b
    length = float(np.linalg.norm(axis[:2]))
    yaw = fold_yaw(math.atan2(axis[1], axis[0]))
    confidence *= math.exp(-abs(length - BLOCK_LENGTH_M) / 0.03)
    center = (float(top[0]), float(top[1]), float(top[2] - BLOCK_HEIGHT_M / 2))
    return PoseEstimate(BlockPose(center, yaw), float(min(1.0, max(0.0, confidence))), depth,
                        float(valid_fraction), length)
