"""Camera models and offscreen RGB-D rendering of a scene's cameras.

The wrist camera stands in for the paper's RealSense D435i color stream at 640 x 480 with
fx = fy = 615 px (a documented D435i-like intrinsics set); MuJoCo's ``fovy`` in
``scenes/xarm7.xml`` is derived from it, and :func:`intrinsics` recovers K from any camera's
``fovy`` and the image size. Extrinsics follow OpenCV (x right, y down, z forward), whereas a
MuJoCo camera looks along its -z axis with y up: the two differ by a rotation of pi about x.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..protocols import CameraFrame
from .physics import before_rendering

_MUJOCO_TO_OPENCV = np.diag([1.0, -1.0, -1.0])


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
                *, depth: bool = True) -> CameraFrame:
        """An RGB-D frame of ``camera`` (depth in metres along the optical axis)."""
        camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if camera_id < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise ValueError(f"unknown camera '{camera}'; available: {', '.join(names)}")
        renderer = self._renderer(width, height)
        renderer.update_scene(data, camera=camera_id)
        rgb = renderer.render().copy()
        depth_m = np.zeros((height, width), dtype=np.float32)
        if depth:
            renderer.enable_depth_rendering()
            renderer.update_scene(data, camera=camera_id)
            depth_m = renderer.render().astype(np.float32)
            renderer.disable_depth_rendering()
        fovy = float(self.model.cam_fovy[camera_id])
        return CameraFrame(rgb=rgb, depth_m=depth_m, intrinsics=intrinsics(fovy, width, height),
                           world_from_camera=world_from_camera(data, camera_id),
                           meta={"camera": camera, "time_s": float(data.time)})

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
