"""Perception leaf of the assembly task: ``detect_blocks``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..vocabulary.params import Key, Param
from .task_behaviour import Move, Plan, StepFailed, TaskBehaviour, Wait

#: The wrist camera sees the whole block area from here (TCP, world frame, tool pointing down
#: at yaw 0): over 40 seeded layouts every block corner lies at least 56 px inside the
#: 640 x 480 image (measured by projecting the true block corners).
OBSERVATION_POSE_M = (0.50, 0.0, 0.45)

def _frame_problem(frame: Any, width: int, height: int) -> str | None:
    """What is wrong with a captured frame's images, or None."""
    rgb = getattr(frame, "rgb", None)
    depth = getattr(frame, "depth_m", None)
    if not isinstance(rgb, np.ndarray) or rgb.shape != (height, width, 3):
        return (f"RGB image of shape {getattr(rgb, 'shape', None)}, expected "
                f"({height}, {width}, 3)")
    if not isinstance(depth, np.ndarray) or depth.shape != (height, width):
        return f"depth image of shape {getattr(depth, 'shape', None)}, expected ({height}, {width})"
    return None


class DetectBlocks(TaskBehaviour):
    """Move to an observation pose, capture an RGB-D frame and detect the blocks in it.

    The arm moves the TCP to ``pose`` (tool pointing down, at ``yaw_deg``), rests
    ``settle_s``, captures a frame from ``camera`` and runs the tree's ``vision`` plugin on it
    (``plugins: {vision: NAME}``). For each color, the most confident detection with a pose and
    a confidence of at least ``min_confidence`` is kept. The result is written to ``blocks`` as
    plain numbers, and a ``detection`` event lists the blocks found and the detection's
    latency in simulated time (``latency_s``: 0 s, as the physics waits for the detector; a
    detector's wall-clock speed is what ``bt-assembly vision eval`` reports).

    - RUNNING while moving to the observation pose.
    - SUCCESS when every block in ``required`` was found.
    - FAILURE naming the missing blocks otherwise (``blocks`` still holds those found), or
      when the tree chooses no vision plugin, the pose is out of reach, the camera delivers no
      frame or a malformed one, or the vision plugin raises (each with its reason, so a tree
      can retry, for example from another observation pose).

    The default pose sees the whole block area of the ``assembly`` scene.

    .. code-block:: yaml

        - detect_blocks: {required: [black, blue]}
    """

    PARAMS = (
        Param("pose", "list", "Observation TCP position [x, y, z] (m).",
              default=list(OBSERVATION_POSE_M), items="float"),
        Param("yaw_deg", "float", "Tool yaw at the observation pose.", default=0.0,
              minimum=-360.0, maximum=360.0),
        Param("speed_m_s", "float", "Peak TCP speed to the observation pose.", default=0.15,
              minimum=0.005, maximum=0.5),
        Param("settle_s", "float", "Rest before capturing.", default=0.3, minimum=0.0,
              maximum=5.0),
        Param("camera", "str", "The camera to capture from.", default="wrist"),
        Param("width", "int", "Image width (px).", default=640, minimum=16, maximum=1920),
        Param("height", "int", "Image height (px).", default=480, minimum=16, maximum=1080),
        Param("required", "list", "Blocks that must be found.", default=["black", "blue"],
              items="str"),
        Param("min_confidence", "float", "Least confidence that counts as found.",
              default=0.25, minimum=0.0, maximum=1.0),
    )
    WRITES = (
        Key("blocks", "Detected block poses, {color: {x, y, z, yaw, confidence}} (m, rad; yaw "
            "of the long axis in [-pi/2, pi/2))."),
    )

    @staticmethod
    def check(params: dict[str, Any]) -> list[str]:
        pose = params.get("pose")
        if isinstance(pose, list) and len(pose) != 3:
            return [f"'pose' needs 3 components [x, y, z], got {len(pose)}"]
        return []

    def plan(self) -> Plan:
        try:
            detector = self.context.service("vision")
        except LookupError as error:
            raise StepFailed(f"{error}: add 'plugins: {{vision: oracle}}' (or yolo_obb)"
                             ) from None
        pose = [float(v) for v in self.param("pose")]
        if len(pose) != 3:
            raise StepFailed(f"'pose' needs 3 components [x, y, z], got {len(pose)}")
        yield Move(pose, math.radians(self.param("yaw_deg")), speed_m_s=self.param("speed_m_s"),
                   settle_s=0.0, label="move to the observation pose")
        if self.param("settle_s") > 0:
            yield Wait(self.param("settle_s"), label="settle before capturing")
        world = self.world
        try:
            frame = world.camera(self.param("camera"), self.param("width"), self.param("height"))
        except Exception as error:  # a driver timeout, a lost frame: fail, the tree may retry
            raise StepFailed(f"no camera frame: {type(error).__name__}: "
                             f"{error}".splitlines()[0][:200]) from None
        problem = _frame_problem(frame, self.param("width"), self.param("height"))
        if problem:
            raise StepFailed(f"bad camera frame: {problem}")
        captured_s = self.context.clock.time_s
        try:
            detections = list(detector.detect(frame))
        except Exception as error:
            raise StepFailed(f"vision plugin failed: {type(error).__name__}: "
                             f"{error}".splitlines()[0][:200]) from None
        # simulated time, so that the run log of a seed is the same on every run (0 while the
        # physics waits for the detector); `bt-assembly vision eval` measures the wall clock
        latency_s = self.context.clock.time_s - captured_s
        blocks: dict[str, dict[str, float]] = {}
        minimum = self.param("min_confidence")
        for detection in detections:
            if detection.pose is None or not detection.confidence >= minimum:
                continue
            kept = blocks.get(detection.color)
            if kept is not None and kept["confidence"] >= detection.confidence:
                continue
            x, y, z = (float(v) for v in detection.pose.position_m)
            blocks[str(detection.color)] = {
                "x": round(x, 6), "y": round(y, 6), "z": round(z, 6),
                "yaw": round(float(detection.pose.yaw_rad), 6),
                "confidence": round(float(detection.confidence), 4),
            }
        self.write("blocks", blocks)
        missing = [b for b in self.param("required") if b not in blocks]
        found = ", ".join(f"{color} ({b['x']:.3f}, {b['y']:.3f}) m "
                          f"{math.degrees(b['yaw']):.0f} deg {b['confidence']:.2f}"
                          for color, b in sorted(blocks.items())) or "nothing"
        self.context.record(self.path, "detection", f"found {found}", blocks=blocks,
                            missing=missing, latency_s=round(latency_s, 6),
                            detections=len(detections))
        if missing:
            raise StepFailed(f"no {' or '.join(missing)} block found "
                             f"(found: {', '.join(sorted(blocks)) or 'none'})", missing=missing)
        self.feedback_message = f"found {', '.join(sorted(blocks))}"


NODE_TYPES = (("detect_blocks", DetectBlocks),)
