"""The ``yolo_obb`` block detector: the trained YOLO-OBB network, then a pose from depth.

The network is built from the project's own architecture (with the numbers the weights'
metadata may choose, checked) and given the checked tensors of the weights file
(:mod:`bt_assembly.vision.weights_file`: nothing in either file can execute code). A network
whose output on a blank image is not finite is refused when the detector is made, and a frame
on which its output is not finite is an error, never a detection with a NaN score. Inference
is ultralytics' own pre- and post-processing, called directly: a letterbox to the training
image size (long side, padded to the stride), the fused network, and rotated non-maximum
suppression; boxes are scaled back to the frame's pixels, and
:func:`bt_assembly.vision.pose.estimate_pose` turns each into a table pose.

A detection's confidence is the network's box score times the pose confidence, so a box whose
depth or size does not look like a block ranks lower; one whose pose confidence is under
``min_pose_confidence`` is no block at all (a box around the heavy object, for one) and is
dropped.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError, one_line
from ..protocols import CameraFrame, Detection
from ..vocabulary.params import Param
from .pose import box_from_xywhr, estimate_pose
from .weights_file import DEFAULT_WEIGHTS, build_network, load_weights


def check_frame(frame: CameraFrame, who: str) -> None:
    """Raise a one-line :class:`UsageError` for a frame a detector cannot use."""
    rgb = getattr(frame, "rgb", None)
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or \
            min(rgb.shape[:2]) < 32:
        shape = getattr(rgb, "shape", None)
        raise UsageError(f"{who}: the frame's rgb must be an (height, width, 3) image of at "
                         f"least 32 x 32 pixels, got shape {shape}")
    if rgb.dtype != np.uint8:
        raise UsageError(f"{who}: the frame's rgb must be uint8, got {rgb.dtype}")
    depth = getattr(frame, "depth_m", None)
    if not isinstance(depth, np.ndarray) or depth.shape != rgb.shape[:2]:
        raise UsageError(f"{who}: the depth image must be {rgb.shape[:2]}, got "
                         f"{getattr(depth, 'shape', None)}")


class YoloObbDetector:
    """Detects the four blocks with the trained YOLO-OBB network (implements ``BlockDetector``).

    Args:
        weights: a weights file written by ``bt-assembly vision train`` (default: shipped).
        confidence: the lowest box score kept.
        image_size: the network's input size (long side); default: the training size.
        iou: the rotated-NMS overlap threshold.
        max_per_class: keep at most this many boxes of each color (the scene has one of each).
        min_pose_confidence: drop boxes whose pose confidence is lower (their depth or size is
            nothing like a block's).

    Raises:
        UsageError: for missing or corrupted weights, or parameters out of range.
    """

    PARAMS = (
        Param("weights", "str", "Weights file (.pt, tensors only); the shipped ones when null.",
              default=None, blackboard=False),
        Param("confidence", "float", "Lowest box score kept.", default=0.25, minimum=0.0,
              maximum=1.0, blackboard=False),
        Param("image_size", "int", "Network input size (long side); the training size when null.",
              default=None, minimum=32, maximum=1280, blackboard=False),
        Param("min_pose_confidence", "float", "Boxes whose pose (depth, size) is less like a "
              "block's than this are dropped.", default=0.1, minimum=0.0, maximum=1.0,
              blackboard=False),
    )

    def __init__(self, weights: str | Path | None = None, confidence: float = 0.25,
                 image_size: int | None = None, iou: float = 0.5, max_per_class: int = 3,
                 min_pose_confidence: float = 0.1):
        import torch

        for name, value in (("confidence", confidence),
                            ("min_pose_confidence", min_pose_confidence)):
            if not 0.0 <= value <= 1.0:
                raise UsageError(f"yolo_obb: {name} must be in [0, 1], got {value}")
        self.min_pose_confidence = float(min_pose_confidence)
        self.weights = Path(weights) if weights is not None else DEFAULT_WEIGHTS
        state, self.metadata = load_weights(self.weights)
        self.names = list(self.metadata["names"])
        self.image_size = int(image_size or self.metadata["imgsz"])
        if self.image_size % 32:
            raise UsageError(f"yolo_obb: image_size must be a multiple of 32, got "
                             f"{self.image_size}")
        self.confidence, self.iou, self.max_per_class = float(confidence), float(iou), \
            int(max_per_class)
        network = build_network(self.metadata["model_yaml"], self.names, state,
                                source=f"block detector weights '{self.weights}'")
        network.eval()
        self.network = network.fuse(verbose=False) if hasattr(network, "fuse") else network
        self.stride = int(max(int(network.stride.max()), 32))
        self._torch = torch
        from ultralytics.data.augment import LetterBox

        self._letterbox = LetterBox(new_shape=(self.image_size, self.image_size), auto=True,
                                    stride=self.stride)
        with torch.inference_mode():  # finite weights can still overflow on every image
            probe = self.network(torch.full((1, 3, 64, 64), 0.5))
        if not self._finite(probe):
            raise UsageError(one_line(f"block detector weights '{self.weights}': the network's "
                                      "output on a blank image is not finite"))

    def _finite(self, raw) -> bool:
        """Whether the network's raw output (a tensor, or a tuple whose first item is the
        predictions) is finite throughout."""
        prediction = raw[0] if isinstance(raw, (list, tuple)) else raw
        return bool(self._torch.isfinite(prediction).all())

    @classmethod
    def check(cls, params: dict[str, Any]) -> list[str]:
        """Problems with a tree file's ``weights`` that only reading the file finds (missing,
        not a regular file, too large, metadata or tensors that are not this format's, a model
        yaml other than the project's architecture), without building the network.
        ``bt-assembly validate`` calls it for the chosen block detector (the contract of a slip
        detector's ``check``).

        Returns:
            One-line problems; empty when the weights load.
        """
        weights = params.get("weights")
        try:
            load_weights(Path(weights) if weights is not None else DEFAULT_WEIGHTS)
        except UsageError as error:
            return [str(error)]
        return []

    def boxes(self, rgb: np.ndarray) -> np.ndarray:
        """Raw detections of an RGB image: (n, 7) rows ``x y w h angle score class`` in pixels."""
        from ultralytics.utils import nms, ops

        torch = self._torch
        padded = self._letterbox(image=rgb)  # the network was trained on RGB input
        tensor = torch.from_numpy(np.ascontiguousarray(padded.transpose(2, 0, 1)))
        tensor = tensor.unsqueeze(0).float() / 255.0
        with torch.inference_mode():
            raw = self.network(tensor)
            if not self._finite(raw):
                raise UsageError(one_line(f"yolo_obb: the network's output is not finite "
                                          f"(weights '{self.weights}')"))
            pred = nms.non_max_suppression(raw, self.confidence, self.iou, nc=len(self.names),
                                           rotated=True, max_det=50)[0]
        if pred.shape[0] == 0:
            return np.zeros((0, 7))
        rboxes = torch.cat([pred[:, :4], pred[:, -1:]], dim=-1)
        rboxes[:, :4] = ops.scale_boxes(tensor.shape[2:], rboxes[:, :4], rgb.shape, xywh=True)
        return torch.cat([rboxes, pred[:, 4:6]], dim=-1).numpy().astype(float)

    def detect(self, frame: CameraFrame) -> list[Detection]:
        """The blocks in ``frame``, most confident first (so best first within each color)."""
        check_frame(frame, "yolo_obb")
        detections = []
        counts: dict[str, int] = {}
        for x, y, w, h, r, score, cls in self.boxes(frame.rgb):
            color = self.names[int(cls)]
            if counts.get(color, 0) >= self.max_per_class:
                continue
            box = box_from_xywhr(x, y, w, h, r)
            estimate = estimate_pose(box, frame)
            pose_confidence = estimate.confidence if estimate is not None else 0.0
            if estimate is not None and pose_confidence < self.min_pose_confidence:
                continue
            counts[color] = counts.get(color, 0) + 1
            detections.append(Detection(color, float(score) * pose_confidence, box,
                                        estimate.pose if estimate is not None else None))
        detections.sort(key=lambda d: -d.confidence)
        return detections
