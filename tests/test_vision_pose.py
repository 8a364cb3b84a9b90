"""Pose estimation from oriented boxes and depth, on synthetic frames with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly.protocols import CameraFrame, OrientedBox
from bt_assembly.vision.pose import (
    FALLBACK_CONFIDENCE,
    box_from_corners,
    box_from_xywhr,
    estimate_pose,
    fold_yaw,
    yaw_error_rad,
)

FOCAL, WIDTH, HEIGHT = 615.0, 640, 480
CAMERA_XY, CAMERA_Z = (0.45, 0.02), 0.42
TOP_Z = 0.04


def _frame(depth: np.ndarray | None = None) -> CameraFrame:
    """A camera straight above the table: image +u along world +x, +v along world -y."""
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]]).T
    pose[:3, 3] = (*CAMERA_XY, CAMERA_Z)
    intrinsics = np.array([[FOCAL, 0, (WIDTH - 1) / 2], [0, FOCAL, (HEIGHT - 1) / 2], [0, 0, 1]])
    if depth is None:
        depth = np.full((HEIGHT, WIDTH), CAMERA_Z - TOP_Z, np.float32)
    return CameraFrame(np.zeros((HEIGHT, WIDTH, 3), np.uint8), depth, intrinsics, pose)


def _box(x: float, y: float, yaw: float) -> OrientedBox:
    """The image box of a block's top face centered at (x, y) with ``yaw`` (exact, top-down)."""
    scale = FOCAL / (CAMERA_Z - TOP_Z)
    u = (WIDTH - 1) / 2 + scale * (x - CAMERA_XY[0])
    v = (HEIGHT - 1) / 2 - scale * (y - CAMERA_XY[1])
    return OrientedBox((u, v), (0.15 * scale, 0.04 * scale), (-yaw) % math.pi)


@pytest.mark.parametrize("yaw", [0.0, 0.3, -1.2, math.pi / 2 - 1e-3, -math.pi / 2])
def test_position_and_yaw_are_recovered(yaw):
    estimate = estimate_pose(_box(0.5, -0.06, yaw), _frame())
    assert estimate.pose.position_m == pytest.approx((0.5, -0.06, 0.02), abs=1e-4)
    assert yaw_error_rad(estimate.pose.yaw_rad, yaw) < 1e-6
    assert -math.pi / 2 <= estimate.pose.yaw_rad < math.pi / 2
    assert estimate.length_m == pytest.approx(0.15, abs=1e-4)
    assert estimate.confidence > 0.99


def test_half_turn_gives_the_same_yaw():
    box = _box(0.4, 0.1, 0.7)
    turned = OrientedBox(box.center_px, box.size_px, box.angle_rad + math.pi)
    a, b = estimate_pose(box, _frame()), estimate_pose(turned, _frame())
    assert a.pose.yaw_rad == pytest.approx(b.pose.yaw_rad, abs=1e-9)
    assert fold_yaw(0.7 + math.pi) == pytest.approx(0.7)
    assert yaw_error_rad(math.pi / 2 - 0.01, -math.pi / 2 + 0.01) == pytest.approx(0.02)


def test_depth_holes_and_outliers_do_not_move_the_position():
    depth = np.full((HEIGHT, WIDTH), CAMERA_Z - TOP_Z, np.float32)
    box = _box(0.47, 0.0, 0.2)
    u, v = (round(c) for c in box.center_px)
    depth[v - 3:v + 2, u - 3:u + 3] = 0.0  # a hole at the center
    depth[v + 2, u - 2:u + 3] = np.nan
    depth[v - 4, u - 4:u] = 5.0  # a few wild readings
    estimate = estimate_pose(box, _frame(depth))
    assert estimate.pose.position_m == pytest.approx((0.47, 0.0, 0.02), abs=5e-4)
    assert 0 < estimate.valid_fraction < 1
    assert estimate.confidence < 0.99  # fewer valid pixels: less sure


def test_no_valid_depth_falls_back_to_the_table_plane():
    depth = np.zeros((HEIGHT, WIDTH), np.float32)
    estimate = estimate_pose(_box(0.52, -0.1, -0.4), _frame(depth))
    assert estimate.pose.position_m == pytest.approx((0.52, -0.1, 0.02), abs=1e-4)
    assert estimate.confidence == pytest.approx(FALLBACK_CONFIDENCE, rel=1e-3)
    assert math.isnan(estimate.depth_m)


def test_a_box_of_the_wrong_size_is_less_confident():
    box = _box(0.45, 0.0, 0.0)
    small = OrientedBox(box.center_px, (box.size_px[0] / 2, box.size_px[1]), box.angle_rad)
    assert estimate_pose(small, _frame()).confidence < 0.2


def test_box_conversions():
    box = box_from_xywhr(100, 50, 10, 40, 0.1)  # short side first: swap, turn a quarter
    assert box.size_px == (40, 10)
    assert box.angle_rad == pytest.approx(0.1 + math.pi / 2)
    corners = np.array([[60, 20], [40, 20], [40, 24], [60, 24]], float)
    box = box_from_corners(corners[[0, 3, 2, 1]])
    assert box.center_px == pytest.approx((50, 22))
    assert box.size_px == pytest.approx((20, 4))
    assert box.angle_rad % math.pi == pytest.approx(0.0, abs=1e-9) or \
        box.angle_rad == pytest.approx(math.pi)
