"""Camera faults: black frames, missing frames, a depth image full of holes."""

from __future__ import annotations

import dataclasses

import numpy as np

from ..vocabulary.params import Param
from .base import SCHEDULE_PARAMS, Fault


class CameraUnavailable(RuntimeError):
    """Raised by a capture while a ``camera_missing`` fault is active."""


class CameraBlack(Fault):
    """Frames arrive black (the lens covered, the exposure failed); depth is unaffected."""

    def frame(self, frame):
        return dataclasses.replace(frame, rgb=np.zeros_like(frame.rgb))


class CameraMissing(Fault):
    """No frame arrives: a capture raises :class:`CameraUnavailable` (a driver timeout)."""

    def frame(self, frame):
        raise CameraUnavailable("camera frame missing (driver timeout)")


class DepthHoles(Fault):
    """A share ``fraction`` of the depth pixels, drawn at random, are holes (0 m)."""

    PARAMS = (
        *SCHEDULE_PARAMS,
        Param("fraction", "float", "Share of depth pixels that are holes.", default=1.0,
              minimum=0.0, maximum=1.0, blackboard=False),
    )

    def frame(self, frame):
        depth = np.array(frame.depth_m, copy=True)
        holes = self.rng.random(depth.shape) < self.params["fraction"]
        depth[holes] = 0.0
        return dataclasses.replace(frame, depth_m=depth)


FAULT_TYPES = (
    ("camera_black", CameraBlack),
    ("camera_missing", CameraMissing),
    ("depth_holes", DepthHoles),
)
