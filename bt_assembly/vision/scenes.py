"""Randomized wrist-camera observations of the assembly table, with their true block poses.

One *observation* is what the task sees when the arm stops above the table to look for the
blocks: the tool points straight down and the wrist camera looks at the block area from 0.3 to
0.5 m above the table. :class:`ObservationRenderer` draws such observations from a seed,
reproducibly (scene ``i`` of seed ``s`` uses ``numpy.random.default_rng([s, i])``):

- layout: half the scenes keep the world's own layout (``AssemblyWorld.reset``: the task's
  clearances, blocks anywhere in the block area); the other half pack the four blocks into the
  camera's view with clearances from 0 (touching) to 3 cm, any yaw;
- camera: the arm is put at a random observation pose (TCP position and yaw) by inverse
  kinematics, and the camera's mounting is jittered (a few mm, about 2 degrees);
- rendering only (a private copy of the model, the world is untouched): light intensities and
  directions, headlight, table tint, a slight tint of each block's color.

A block's top face must be either wholly in the image or wholly outside it: ultralytics rejects
label coordinates outside the image, and a clipped oriented box would be wrong. Poses that cut a
top face are redrawn. The heavy object is in the scene and is seen whenever the view reaches it.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..protocols import BlockPose, CameraFrame
from ..sim.camera import CameraRig
from ..sim.layout import LayoutConfig, sample_layout
from ..sim.physics import before_rendering
from ..sim.rotations import top_down_rotation
from ..sim.world import BLOCKS, HEAVY_KEEP_OUT, AssemblyWorld

BLOCK_SIZE_M = (0.15, 0.04, 0.04)
CAMERA = "wrist_cam"
WIDTH, HEIGHT = 640, 480


def top_face_corners(pose: BlockPose) -> np.ndarray:
    """World coordinates (4, 3) of a block's top face corners, in order around the face."""
    half_l, half_w, half_h = (s / 2 for s in BLOCK_SIZE_M)
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    local = np.array([[half_l, half_w], [-half_l, half_w], [-half_l, -half_w], [half_l, -half_w]])
    xy = local @ np.array([[c, s], [-s, c]]) + np.asarray(pose.position_m[:2])
    return np.column_stack([xy, np.full(4, pose.position_m[2] + half_h)])


def project(points_world: np.ndarray, frame: CameraFrame) -> np.ndarray:
    """Pixel coordinates (n, 2) of world points (n, 3), and NaN for points behind the camera."""
    camera_from_world = np.linalg.inv(frame.world_from_camera)
    cam = points_world @ camera_from_world[:3, :3].T + camera_from_world[:3, 3]
    uvw = cam @ frame.intrinsics.T
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = uvw[:, :2] / uvw[:, 2:3]
    uv[cam[:, 2] <= 0] = np.nan
    return uv


def inside(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """Which pixel coordinates lie inside a ``width`` x ``height`` image (pixel centers 0..n-1)."""
    finite = np.isfinite(uv).all(axis=1)
    with np.errstate(invalid="ignore"):
        return finite & (uv[:, 0] >= 0) & (uv[:, 0] <= width - 1) & (uv[:, 1] >= 0) & \
            (uv[:, 1] <= height - 1)


@dataclass
class Observation:
    """One rendered observation.

    Attributes:
        frame: the RGB-D frame (``meta["true_blocks"]`` holds every block's true pose).
        corners_px: color -> (4, 2) top-face corners in pixels, for blocks wholly in view.
        params: what was drawn (seed, index, layout kind, camera pose, lighting), for the manifest.
    """

    frame: CameraFrame
    corners_px: dict[str, np.ndarray]
    params: dict = field(default_factory=dict)


class ObservationRenderer:
    """Renders seeded, randomized observations (see the module docstring).

    Args:
        seed: the dataset seed; scene ``index`` draws from ``default_rng([seed, index])``.
        randomize_render: randomize lighting, tints and the camera mounting (off: the scene as
            the task renders it, for tests).
    """

    def __init__(self, seed: int, *, randomize_render: bool = True):
        self.seed = int(seed)
        self.randomize_render = randomize_render
        self.world = AssemblyWorld(randomize=False)
        self._render_model = copy.deepcopy(self.world.model)
        self._render_data = mujoco.MjData(self._render_model)
        self._rig = CameraRig(self._render_model)
        self._base = copy.deepcopy(self.world.model)  # the unrandomized render parameters
        self._camera_id = self.world.model.camera(CAMERA).id
        self._table_mat = self.world.model.material("table").id
        self._block_mats = [self.world.model.material(b).id for b in BLOCKS]

    def close(self) -> None:
        self._rig.close()
        self.world.close()

    # -- drawing a scene -----------------------------------------------------------------

    def render(self, index: int, *, empty: bool = False) -> Observation:
        """Observation ``index`` of this seed (``empty``: blocks moved off the table)."""
        rng = np.random.default_rng([self.seed, int(index)])
        world = self.world
        world.reset(int(rng.integers(2**31)))
        packed = bool(rng.random() < 0.5)
        params: dict = {"seed": self.seed, "index": int(index), "packed": packed}
        for _attempt in range(60):
            tcp, yaw = self._observation_pose(rng, packed)
            if not self._place_arm(tcp, yaw):
                continue
            if packed and not self._pack_blocks(rng, tcp, yaw):
                continue
            if empty:
                self._clear_blocks()
            self._randomize(rng, params)
            frame = self._capture()
            corners, cut = self._labels(frame)
            if cut:
                continue
            params.update(tcp_m=[round(float(v), 4) for v in tcp], tcp_yaw_rad=round(yaw, 4))
            return Observation(frame, corners, params)
        raise RuntimeError(f"scene {index} of seed {self.seed}: no observation pose keeps "
                           "every top face whole in the image")

    def _observation_pose(self, rng: np.random.Generator, packed: bool
                          ) -> tuple[np.ndarray, float]:
        height = rng.uniform(0.30, 0.42) if packed else rng.uniform(0.42, 0.52)
        tcp = np.array([rng.uniform(0.36, 0.52), rng.uniform(-0.08, 0.08), height])
        yaw = float(rng.uniform(-math.pi / 2, math.pi / 2))
        # the camera sits 75 mm along the tool's x axis: center the view, not the TCP
        rotation = top_down_rotation(yaw)
        tcp[:2] -= (rotation @ np.array([0.075, 0.0, 0.0]))[:2]
        return tcp, yaw

    def _place_arm(self, tcp: np.ndarray, yaw: float) -> bool:
        world = self.world
        result = world.kinematics.solve_ik(tcp, top_down_rotation(yaw))
        if not result.converged:
            return False
        world.data.qpos[world.kinematics.qpos_adr] = result.q
        mujoco.mj_forward(world.model, world.data)
        return True

    def _view_rectangle(self, tcp: np.ndarray, yaw: float, margin: float
                        ) -> tuple[tuple[float, float], tuple[float, float]]:
        """An axis-aligned table rectangle inside the camera's view (for packed layouts)."""
        world = self.world
        cam_pos = world.data.cam_xpos[self._camera_id]
        depth = cam_pos[2] - BLOCK_SIZE_M[2]
        half_u, half_v = depth * 0.52, depth * 0.39  # 320/615, 240/615
        # the largest axis-aligned rectangle in the rotated view: keep it simple and safe
        c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
        half = min(half_u, half_v) * (1.0 if min(c, s) < 0.2 else 0.8) - margin
        half_x = half_y = max(half, 0.05)
        if min(c, s) < 0.2:  # view nearly axis aligned: use its real aspect
            long_axis_is_x = s > c  # camera u runs along world y at yaw 0
            half_x, half_y = ((half_v, half_u) if not long_axis_is_x else (half_u, half_v))
            half_x, half_y = half_x - margin, half_y - margin
        cx, cy = cam_pos[0], cam_pos[1]
        return (cx - half_x, cx + half_x), (cy - half_y, cy + half_y)

    def _pack_blocks(self, rng: np.random.Generator, tcp: np.ndarray, yaw: float) -> bool:
        x_range, y_range = self._view_rectangle(tcp, yaw, margin=0.01)
        config = LayoutConfig(x_range_m=x_range, y_range_m=y_range,
                              clearance_m=float(rng.choice([0.0, 0.002, 0.01, 0.03])),
                              keep_out=(HEAVY_KEEP_OUT,), max_attempts=20)
        try:
            layout = sample_layout(list(BLOCKS), int(rng.integers(2**31)), config)
        except RuntimeError:
            return False
        world = self.world
        for placement in layout:
            body = world.model.body(placement.name)
            adr = int(world.model.jnt_qposadr[body.jntadr[0]])
            world.data.qpos[adr:adr + 3] = (placement.x_m, placement.y_m, BLOCK_SIZE_M[2] / 2)
            world.data.qpos[adr + 3:adr + 7] = (math.cos(placement.yaw_rad / 2), 0.0, 0.0,
                                                math.sin(placement.yaw_rad / 2))
        mujoco.mj_forward(world.model, world.data)
        return True

    def _clear_blocks(self) -> None:
        world = self.world
        for k, block in enumerate(BLOCKS):
            body = world.model.body(block)
            adr = int(world.model.jnt_qposadr[body.jntadr[0]])
            world.data.qpos[adr:adr + 3] = (-1.5 - 0.3 * k, 2.0, -0.73)  # on the floor, away
        mujoco.mj_forward(world.model, world.data)

    def _randomize(self, rng: np.random.Generator, params: dict) -> None:
        model, base = self._render_model, self._base
        if not self.randomize_render:
            return
        scale = rng.uniform(0.6, 1.5)
        model.light_diffuse[:] = np.clip(base.light_diffuse * scale, 0, 1)
        model.light_pos[:] = base.light_pos + rng.uniform(-0.4, 0.4, base.light_pos.shape)
        direction = base.light_dir + rng.uniform(-0.3, 0.3, base.light_dir.shape)
        model.light_dir[:] = direction / np.linalg.norm(direction, axis=1, keepdims=True)
        model.vis.headlight.ambient[:] = base.vis.headlight.ambient * rng.uniform(0.5, 1.6)
        model.vis.headlight.diffuse[:] = base.vis.headlight.diffuse * rng.uniform(0.5, 1.6)
        tint = rng.uniform(0.7, 1.0, 3)
        model.mat_rgba[self._table_mat, :3] = tint
        for mat in self._block_mats:
            model.mat_rgba[mat, :3] = np.clip(
                base.mat_rgba[mat, :3] * rng.uniform(0.85, 1.15, 3), 0, 1)
        model.cam_pos[self._camera_id] = base.cam_pos[self._camera_id] + \
            rng.uniform(-0.004, 0.004, 3)
        axis = rng.normal(size=3)
        angle = math.radians(rng.uniform(0, 2.0))
        jitter = np.zeros(4)
        mujoco.mju_axisAngle2Quat(jitter, axis / np.linalg.norm(axis), angle)
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, base.cam_quat[self._camera_id], jitter)
        model.cam_quat[self._camera_id] = quat
        params.update(light_scale=round(float(scale), 3),
                      table_tint=[round(float(v), 3) for v in tint])

    def _capture(self) -> CameraFrame:
        world, data = self.world, self._render_data
        data.qpos[:] = world.data.qpos
        mujoco.mj_forward(self._render_model, data)
        frame = self._rig.capture(data, CAMERA, WIDTH, HEIGHT)
        frame.meta["true_blocks"] = {b: world.block_pose(b) for b in BLOCKS}
        return frame

    def block_masks(self) -> dict[str, np.ndarray]:
        """Boolean pixel masks of each block's geom in the last rendered observation (from a
        segmentation render of the same scene; for checking labels against pixels)."""
        before_rendering()
        renderer = mujoco.Renderer(self._render_model, height=HEIGHT, width=WIDTH)
        try:
            renderer.enable_segmentation_rendering()
            renderer.update_scene(self._render_data, camera=self._camera_id)
            segmentation = renderer.render()
        finally:
            renderer.close()
        geom = mujoco.mjtObj.mjOBJ_GEOM
        return {b: (segmentation[..., 0] == self._render_model.geom(f"{b}_block").id)
                & (segmentation[..., 1] == geom) for b in BLOCKS}

    def _labels(self, frame: CameraFrame) -> tuple[dict[str, np.ndarray], bool]:
        """Top-face corners of the blocks wholly in view; ``cut`` when a face is partly in."""
        corners: dict[str, np.ndarray] = {}
        cut = False
        for block, pose in frame.meta["true_blocks"].items():
            uv = project(top_face_corners(pose), frame)
            seen = inside(uv, frame.rgb.shape[1], frame.rgb.shape[0])
            if seen.all():
                corners[block] = uv
            elif seen.any():
                cut = True
        return corners, cut
