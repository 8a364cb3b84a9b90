"""The contracts that plugins implement: slip detectors, block detectors, worlds, observers.

These are :class:`typing.Protocol` classes, so a plugin needs no base class: the registry checks
that a registered factory has the required methods and names the plugin and the missing method
when it does not. The data classes here are what crosses the plugin boundary. The world's
contract (:class:`World` and the capabilities task nodes use) is in
:mod:`bt_assembly.world_contract`; :class:`World` is re-exported here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from .world_contract import World as World  # re-exported: the scene plugins' contract

#: What an aggregator's ``update`` is fed each tick (its ``INPUT``): the detector's flag...
FLAG = "flag"
#: ... or its probability.
PROBABILITY = "probability"


@runtime_checkable
class StreamingSlipDetector(Protocol):
    """Classifies the 20 Hz fingertip normal-force stream, one sample at a time: what the slip
    guard calls on every tick.

    A window is the last ``window_size`` samples of the stream, in newtons. Subclassing this
    protocol gives :meth:`flag` (the rule below); a detector that only has the attributes and
    methods gets the same rule from :func:`slip_flag`.

    Attributes:
        window_size: samples per window (the paper uses 20).
        threshold: probability at or above which a window is flagged as slip.
    """

    window_size: int
    threshold: float

    def reset(self) -> None:
        """Forget the streaming history (called when a new grasp starts)."""

    def update(self, force_n: float) -> float:
        """Feed one sample; return the slip probability of the latest window.

        Returns NaN until ``window_size`` samples have been seen since :meth:`reset`.
        """

    def flag(self, probability: float) -> bool:
        """Whether ``probability`` (one :meth:`update` result) flags slip: at or above
        :attr:`threshold`; NaN (a window filling) never does."""
        return probability == probability and probability >= self.threshold


@runtime_checkable
class TrainableSlipDetector(Protocol):
    """A slip detector that is trained and evaluated on arrays of windows and keeps its
    weights in a file: what ``bt-assembly slip train`` and the slip study use.

    Attributes:
        window_size: samples per window.
        threshold: probability at or above which a window is flagged as slip.
    """

    window_size: int
    threshold: float

    def fit(self, windows: np.ndarray, labels: np.ndarray) -> None:
        """Train on ``windows`` of shape (n, window_size) and 0/1 ``labels`` of shape (n,)."""

    def predict_proba(self, windows: np.ndarray) -> np.ndarray:
        """Slip probability of each window: shape (n, window_size) -> (n,), values in [0, 1]."""

    def save(self, path: str | Path) -> None:
        """Write the trained detector to ``path`` in a format that cannot execute code."""

    @classmethod
    def load(cls, path: str | Path) -> TrainableSlipDetector:
        """Read a detector written by :meth:`save`; must not execute code from the file."""


@runtime_checkable
class SlipAggregator(Protocol):
    """Turns a detector's per-tick output into the slip guard's decision (the paper's 7-of-10
    vote, a CUSUM, ...).

    Attributes:
        INPUT: what :meth:`update` is fed: :data:`FLAG` (the detector's flag, a bool; the
            default for an aggregator that declares none) or :data:`PROBABILITY`.
        evidence: optional, how far the aggregator is toward a declaration (0 after a reset,
            1 and above when it declares): the slip guard writes it to ``slip_evidence`` for
            logs and the viewer.
    """

    INPUT: ClassVar[str]

    def update(self, value: Any) -> bool:
        """Feed one tick's detector output; return whether slip is declared now."""

    def reset(self) -> None:
        """Forget the history (a new grasp starts)."""


def slip_flag(detector: Any, probability: float) -> bool:
    """``detector``'s flag for ``probability``: its own :meth:`~StreamingSlipDetector.flag`,
    or, for a detector without one, the protocol's rule (at or above its ``threshold``)."""
    own = getattr(detector, "flag", None)
    if not callable(own):
        return StreamingSlipDetector.flag(detector, probability)
    return bool(own(probability))


def aggregator_input(aggregator: Any) -> str:
    """What ``aggregator``'s ``update`` is fed: its ``INPUT``, :data:`FLAG` when it declares
    none."""
    return getattr(aggregator, "INPUT", FLAG)


@dataclass(frozen=True)
class OrientedBox:
    """An oriented bounding box in image pixels.

    Attributes:
        center_px: (u, v) of the box center.
        size_px: (long side, short side).
        angle_rad: angle of the long side from the image's +u axis, in [0, pi).
    """

    center_px: tuple[float, float]
    size_px: tuple[float, float]
    angle_rad: float


@dataclass(frozen=True)
class BlockPose:
    """A block's pose on the table, in the world frame.

    Attributes:
        position_m: (x, y, z) of the block's center.
        yaw_rad: rotation of the long axis about world z, in [-pi/2, pi/2) (180-degree symmetric).
    """

    position_m: tuple[float, float, float]
    yaw_rad: float


@dataclass(frozen=True)
class Detection:
    """One detected block.

    Attributes:
        color: the class name (``black``, ``blue``, ...).
        confidence: detector confidence in [0, 1].
        box: the oriented box in the image, or None for detectors that do not use images.
        pose: the estimated pose, or None when it could not be estimated.
    """

    color: str
    confidence: float
    box: OrientedBox | None = None
    pose: BlockPose | None = None


@dataclass(frozen=True)
class CameraFrame:
    """One RGB-D capture with its camera model.

    Attributes:
        rgb: uint8 array (height, width, 3).
        depth_m: float32 array (height, width), metres along the optical axis; 0 or NaN = hole.
        intrinsics: 3x3 pinhole matrix K, in pixels.
        world_from_camera: 4x4 pose of the camera frame (OpenCV convention: x right, y down,
            z forward) in the world frame.
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    intrinsics: np.ndarray
    world_from_camera: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class BlockDetector(Protocol):
    """Finds the colored blocks in an RGB-D frame (the paper's YOLOv8-OBB stage)."""

    def detect(self, frame: CameraFrame) -> list[Detection]:
        """Return the blocks seen in ``frame``, best first within each color."""


@runtime_checkable
class TickObserver(Protocol):
    """Receives every tick of a run (loggers, live plots, metrics).

    Observers must not change the tree or the world; an observer that raises is reported and
    detached, and the run goes on.
    """

    def on_start(self, header: dict[str, Any]) -> None:
        """Called once before the first tick with the run header (tree definition, seed)."""

    def on_tick(self, record: dict[str, Any]) -> None:
        """Called after every tick with the tick record (see :mod:`bt_assembly.runlog`)."""

    def on_end(self, summary: dict[str, Any]) -> None:
        """Called once when the run ends, with the outcome."""


#: Methods each plugin kind's factory must provide (checked on registration).
REQUIRED_METHODS: dict[str, tuple[str, ...]] = {
    "slip_detectors": ("reset", "update"),  # StreamingSlipDetector
    "slip_aggregators": ("update", "reset"),
    "block_detectors": ("detect",),
    "observers": ("on_start", "on_tick", "on_end"),
    "faults": ("start", "stop", "sample", "frame", "plugin_call"),
}

#: Optional contracts, checked on registration once a factory has any method that starts one:
#: kind -> (those methods, all the methods it then needs). A slip detector with ``fit``,
#: ``save`` or ``load`` is a :class:`TrainableSlipDetector`; one without is streaming only.
OPTIONAL_METHODS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "slip_detectors": (("fit", "save", "load"), ("fit", "predict_proba", "save", "load")),
}
