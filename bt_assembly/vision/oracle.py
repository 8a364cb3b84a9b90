"""The ``oracle`` block detector: the simulator's true block poses, for tests and ablations.

It reads ``frame.meta["true_blocks"]`` (which :meth:`AssemblyWorld.camera` fills in) and
reports every block whose center projects inside the image, with confidence 1, the true pose
and the oriented box of its projected top face. A frame without ground truth (a real camera)
is a usage error: the oracle cannot see.
"""

from __future__ import annotations

import numpy as np

from ..errors import UsageError
from ..protocols import CameraFrame, Detection
from .pose import box_from_corners
from .scenes import inside, project, top_face_corners
from .yolo import check_frame


class OracleDetector:
    """Reports the true poses of the blocks in view (implements ``BlockDetector``)."""

    PARAMS = ()

    def detect(self, frame: CameraFrame) -> list[Detection]:
        """The blocks whose center is in the image, in the simulator's block order."""
        check_frame(frame, "oracle")
        truth = frame.meta.get("true_blocks") if isinstance(frame.meta, dict) else None
        if not isinstance(truth, dict):
            raise UsageError("oracle: the frame has no ground truth (meta['true_blocks']); the "
                             "oracle detector works only on simulated frames")
        height, width = frame.rgb.shape[:2]
        detections = []
        for color, pose in truth.items():
            center = project(np.array([pose.position_m], dtype=float), frame)
            if not inside(center, width, height)[0]:
                continue
            box = box_from_corners(project(top_face_corners(pose), frame))
            detections.append(Detection(color, 1.0, box, pose))
        return detections
