"""Rotation helpers of the arm's tool frame: elementary rotations, the tool orientations the task
uses (top-down, tilted) and conversions between rotation matrices and axis-angle vectors.

They live apart from the kinematics because they are pure geometry on 3x3 matrices: the IK, the
moves, the scripted task and the vision scenes all build or compare tool orientations with them,
and none of them needs a model.

Frames and units: world frame, radians. The tool frame is the ``tcp`` site of
``scenes/xarm7.xml``: z along the tool axis (out of the gripper), y along the jaw opening
direction, x = y cross z.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np


def wrap_angle(angle_rad: float) -> float:
    """An angle wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def rot_z(angle_rad: float) -> np.ndarray:
    """Rotation matrix about z by ``angle_rad``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle_rad: float) -> np.ndarray:
    """Rotation matrix about y by ``angle_rad``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def tilted_rotation(yaw_rad: float, tilt_rad: float) -> np.ndarray:
    """Tool orientation ``Rz(yaw) @ Ry(pi - tilt)`` (world from tool).

    With ``tilt_rad = 0`` the tool points straight down (see :func:`top_down_rotation`). A
    positive tilt leans the tool axis away from vertical, about the jaw (tool y) axis, so that
    the tool points down and towards ``(cos yaw, sin yaw, 0)``: the jaws stay horizontal.

    Args:
        yaw_rad: rotation about world z (rad).
        tilt_rad: angle between the tool axis and straight down (rad).

    Returns:
        A 3x3 rotation matrix whose columns are the tool axes in the world frame.
    """
    return rot_z(yaw_rad) @ rot_y(math.pi - tilt_rad)


def top_down_rotation(yaw_rad: float) -> np.ndarray:
    """Tool pointing straight down, rotated ``yaw_rad`` about world z: ``Rz(yaw) @ Ry(pi)``.

    The jaws then open along ``(-sin yaw, cos yaw, 0)``, so a block whose long axis has yaw
    ``yaw_rad`` (as :class:`bt_assembly.protocols.BlockPose` defines it) fits between them.
    At the zero joint pose the tool has yaw 0.

    Args:
        yaw_rad: rotation about world z (rad).

    Returns:
        A 3x3 rotation matrix (world from tool).
    """
    return tilted_rotation(yaw_rad, 0.0)


def rotation_vector(rot: np.ndarray) -> np.ndarray:
    """Axis times angle (rad) of a rotation matrix; angle in [0, pi]."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=float).reshape(9))
    if quat[0] < 0.0:
        quat = -quat
    sin_half = np.linalg.norm(quat[1:])
    if sin_half < 1e-12:
        return np.zeros(3)
    angle = 2.0 * math.atan2(sin_half, quat[0])
    return quat[1:] / sin_half * angle


def rotation_from_vector(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix of an axis-times-angle vector (Rodrigues' formula)."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.eye(3)
    k = np.asarray(rotvec, dtype=float) / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def rotation_angle_rad(rot_a: np.ndarray, rot_b: np.ndarray) -> float:
    """The angle (rad) of the rotation that takes ``rot_a`` to ``rot_b``, in [0, pi]."""
    # via the quaternion (atan2), not acos of the trace, which loses precision near 0
    return float(np.linalg.norm(rotation_vector(rot_a.T @ rot_b)))
