"""Camera models and offscreen RGB-D rendering of a scene's cameras.

The wrist camera stands in for the paper's RealSense D435i color stream at 640 x 480 with
fx = fy = 615 px (a documented D435i-like intrinsics set); MuJoCo's ``fovy`` in
``scenes/xarm7.xml`` is derived from it, and :func:`intrinsics` recovers K from any camera's
``fovy`` and the image size. Extrinsics follow OpenCV (x right, y down, z forward), whereas a
MuJoCo camera looks along its -z axis with y up: the two differ by a rotation of pi about x.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from ..protocols import CameraFrame
from .physics import before_rendering

_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])

#: A camera's displacement from its mount: an offset (x, y, z) in m and a rotation (a unit
#: quaternion w, x, y, z), both in the camera's own MuJoCo frame.
MountError = tuple[Sequence[float], Sequence[float]]


def intrinsics(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """The 3x3 pinhole matrix of a MuJoCo camera (square pixels, centered principal point)."""
    focal = 0.5 * height / math.tan(math.radians(fovy_deg) / 2)
    return np.array([[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2],
                     [0.0, 0.0, 1.0]])


def world_from_camera(data: mujoco.MjData, camera_id: int) -> np.ndarray:
    """4x4 pose of the camera's OpenCV frame in the world frame."""
    pose = np.eye(4)
    pose[:3, :3] = data.cam_xmat[camera_id].reshape(3, 3) @ _MUJOCO_TO_OPENCV
    pose[:3, 3] = data.cam_xpos[camera_id]
    return pose


class CameraRig:
    """Renders any camera of a model to RGB and depth, reusing one renderer per image size.

    Args:
        model: the compiled scene (its ``<visual><global offwidth/offheight>`` must be at least
            the requested size).
    """

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}

    def _renderer(self, width: int, height: int) -> mujoco.Renderer:
        key = (width, height)
        if key not in self._renderers:
            before_rendering()
            self._renderers[key] = mujoco.Renderer(self.model, height=height, width=width)
        return self._renderers[key]

    def capture(self, data: mujoco.MjData, camera: str, width: int = 640, height: int = 480,
                *, depth: bool = True, mount_error: MountError | None = None) -> CameraFrame:
        """An RGB-D frame of ``camera`` (depth in metres along the optical axis).

        Args:
            mount_error: ``(offset, rotation)``: the camera sits this far from where the
                scene mounts it, an offset (x, y, z) in m and a rotation (a unit quaternion
                w, x, y, z), both in its own MuJoCo frame. The image is rendered from the
                displaced camera and the frame's ``world_from_camera`` is the mount's
                nominal pose: what a robot whose camera calibration is off by that much
                believes. The model is left as it was.
        """
        camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if camera_id < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise ValueError(f"unknown camera '{camera}'; available: {', '.join(names)}")
        believed = world_from_camera(data, camera_id)
        if mount_error is None:
            rgb, depth_m = self._render(data, camera_id, width, height, depth)
        else:
            model = self.model
            position, rotation = model.cam_pos[camera_id].copy(), model.cam_quat[camera_id].copy()
            offset, turn = mount_error
            frame = np.empty(9)
            mujoco.mju_quat2Mat(frame, rotation)
            model.cam_pos[camera_id] = position + frame.reshape(3, 3) @ np.asarray(offset)
            displaced = np.empty(4)
            mujoco.mju_mulQuat(displaced, rotation, np.asarray(turn, dtype=float))
            model.cam_quat[camera_id] = displaced
            try:
                mujoco.mj_camlight(model, data)
                rgb, depth_m = self._render(data, camera_id, width, height, depth)
            finally:
                model.cam_pos[camera_id], model.cam_quat[camera_id] = position, rotation
                mujoco.mj_camlight(model, data)
        fovy = float(self.model.cam_fovy[camera_id])
        return CameraFrame(rgb=rgb, depth_m=depth_m, intrinsics=intrinsics(fovy, width, height),
                           world_from_camera=believed,
                           meta={"camera": camera, "time_s": float(data.time)})

    def _render(self, data: mujoco.MjData, camera_id: int, width: int, height: int,
                depth: bool) -> tuple[np.ndarray, np.ndarray]:
        """The RGB image and (when ``depth``) the depth image of a camera as it is now."""
        renderer = self._renderer(width, height)
        renderer.update_scene(data, camera=camera_id)
        rgb = renderer.render().copy()
        depth_m = np.zeros((height, width), dtype=np.float32)
        if depth:
            renderer.enable_depth_rendering()
            renderer.update_scene(data, camera=camera_id)
            depth_m = renderer.render().astype(np.float32)
            renderer.disable_depth_rendering()
        return rgb, depth_m

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
