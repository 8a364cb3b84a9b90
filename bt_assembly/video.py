"""Short GIF films of a simulated run from one of the scene's cameras, and the camera frames
recorded beside a run log for the viewer."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .runlog import FRAME_CAMERAS, frame_name, frames_folder


class GifRecorder:
    """Keeps every ``every``-th control period's frame of ``camera`` and writes a GIF.

    Args:
        camera: the scene's camera (``overview``, ``wrist``).
        every: keep one frame per this many control periods.
        width: frame width in pixels.
        height: frame height in pixels.
    """

    def __init__(self, camera: str = "overview", every: int = 4, width: int = 320,
                 height: int = 240):
        self.camera, self.every, self.width, self.height = camera, every, width, height
        self.frames: list[Any] = []
        self._periods = 0

    def capture(self, world: Any) -> None:
        """Call once per control period with the world."""
        from PIL import Image

        self._periods += 1
        if self._periods % self.every == 0:
            frame = world.camera(self.camera, self.width, self.height)
            self.frames.append(Image.fromarray(frame.rgb).quantize(colors=128))

    def save(self, path: str | Path, speed: float = 4.0, period_s: float = 0.05) -> Path:
        """Write the frames to ``path``, played ``speed`` times faster than simulated time."""
        if not self.frames:
            raise ValueError("no frames were captured")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        duration_ms = round(1000 * period_s * self.every / speed)
        self.frames[0].save(path, save_all=True, append_images=self.frames[1:],
                            duration=duration_ms, loop=0)
        return path


class FrameRecorder:
    """Saves the overview and wrist frames every ``every`` ticks as PNG files in the folder
    beside the run log (``run --log L --frames S``: ``L.frames/tick_000120_wrist.png``), where
    ``bt-assembly view L`` shows them at their tick. Not inside the JSONL: a frame is 100 kB.

    Args:
        log: the run log the frames belong to.
        every: one frame per this many ticks (the first after tick 0).
        width, height: frame size in pixels.
    """

    def __init__(self, log: str | Path, every: int, width: int = 320, height: int = 240):
        self.folder = frames_folder(log)
        self.every, self.width, self.height = every, width, height
        self.saved = 0
        self.folder.mkdir(parents=True, exist_ok=True)
        for old in self.folder.glob("tick_*.png"):  # a new run replaces the last one's frames
            old.unlink()

    def capture(self, world: Any, tick: int) -> None:
        """Call after each tick with the world and the tick's number."""
        from PIL import Image

        if tick % self.every:
            return
        for camera in FRAME_CAMERAS:
            frame = world.camera(camera, self.width, self.height)
            Image.fromarray(frame.rgb).save(self.folder / frame_name(tick, camera))
            self.saved += 1
