"""Rendered YOLO-OBB datasets: images, labels from the true geometry, a yaml and a manifest.

Layout of a dataset folder (what ``bt-assembly vision generate`` writes)::

    DIR/images/{train,val}/NNNNN.png   640 x 480 wrist-camera images (RGB saved as PNG)
    DIR/labels/{train,val}/NNNNN.txt   one line per block wholly in view:
                                       ``class x1 y1 x2 y2 x3 y3 x4 y4`` (normalized corners of
                                       the top face, ultralytics' OBB format)
    DIR/data.yaml                      the ultralytics dataset file (path, train, val, names)
    DIR/manifest.json                  format, seed, counts, class names, per-image parameters

Labels are computed, not annotated: the top-face corners of each block's true pose are
projected with the frame's own intrinsics and extrinsics (:mod:`bt_assembly.vision.scenes`).
:func:`draw_labels` draws them on a sample of images, so a person can check them by eye.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from ..errors import UsageError
from ..sim.world import BLOCKS
from .scenes import ObservationRenderer

FORMAT = "bt-assembly-vision-dataset/1"
CLASS_NAMES = tuple(BLOCKS)


def label_lines(corners_px: dict[str, np.ndarray], width: int, height: int) -> list[str]:
    """ultralytics OBB label lines for the blocks in ``corners_px`` (pixel corners)."""
    lines = []
    for block, uv in corners_px.items():
        norm = np.clip(uv / (width - 1, height - 1), 0.0, 1.0)
        coords = " ".join(f"{v:.6f}" for v in norm.ravel())
        lines.append(f"{CLASS_NAMES.index(block)} {coords}")
    return lines


def generate(out: str | Path, images: int, seed: int, *, val_fraction: float = 0.2,
             progress: Callable[[int, int], None] | None = None) -> dict:
    """Render a dataset of ``images`` scenes (a ``val_fraction`` share for validation).

    Scene ``i`` is observation ``i`` of ``seed`` (see :class:`ObservationRenderer`); the same
    arguments always give the same images and labels.

    Returns:
        The manifest (also written to ``out/manifest.json``).

    Raises:
        UsageError: for fewer than 2 images or a bad ``val_fraction``.
    """
    if images < 2:
        raise UsageError(f"vision generate: need at least 2 images, got {images}")
    if not 0 < val_fraction < 1:
        raise UsageError(f"vision generate: val_fraction must be in (0, 1), got {val_fraction}")
    out = Path(out)
    n_val = max(1, round(images * val_fraction))
    renderer = ObservationRenderer(seed)
    records = []
    started = time.perf_counter()
    try:
        for index in range(images):
            split = "val" if index >= images - n_val else "train"
            observation = renderer.render(index)
            frame = observation.frame
            height, width = frame.rgb.shape[:2]
            name = f"{index:05d}"
            image_dir, label_dir = out / "images" / split, out / "labels" / split
            image_dir.mkdir(parents=True, exist_ok=True)
            label_dir.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(image_dir / f"{name}.png"), frame.rgb[..., ::-1])
            lines = label_lines(observation.corners_px, width, height)
            (label_dir / f"{name}.txt").write_text("".join(f"{line}\n" for line in lines))
            records.append({"image": f"images/{split}/{name}.png", "split": split,
                            "blocks": sorted(observation.corners_px), **observation.params})
            if progress is not None:
                progress(index + 1, images)
    finally:
        renderer.close()
    elapsed = time.perf_counter() - started
    (out / "data.yaml").write_text(
        f"path: {out.resolve()}\ntrain: images/train\nval: images/val\n"
        "names:\n" + "".join(f"  {i}: {n}\n" for i, n in enumerate(CLASS_NAMES)))
    manifest = {"format": FORMAT, "seed": seed, "images": images,
                "train_images": images - n_val, "val_images": n_val,
                "names": list(CLASS_NAMES), "width": width, "height": height,
                "render_s_per_image": round(elapsed / images, 4), "records": records}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return manifest


def read_manifest(folder: str | Path) -> dict:
    """The manifest of a dataset folder.

    Raises:
        UsageError: when the folder is not a dataset written by :func:`generate`.
    """
    path = Path(folder) / "manifest.json"
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError):
        raise UsageError(f"{folder}: not a vision dataset (no readable manifest.json); "
                         "make one with 'bt-assembly vision generate'") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise UsageError(f"{folder}: manifest.json is not a {FORMAT} manifest")
    return manifest


def draw_labels(folder: str | Path, out: str | Path, count: int = 8) -> list[Path]:
    """Draw the labelled boxes and class names on the first ``count`` images of a dataset.

    Returns:
        The written PNG files (in ``out``).
    """
    manifest = read_manifest(folder)
    folder, out = Path(folder), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    colors = {"black": (255, 255, 255), "blue": (255, 128, 0), "red": (0, 0, 255),
              "green": (0, 200, 0)}
    written = []
    for record in manifest["records"][:count]:
        image_path = folder / record["image"]
        image = cv2.imread(str(image_path))
        height, width = image.shape[:2]
        label_path = folder / record["image"].replace("images/", "labels/", 1)
        label_path = label_path.with_suffix(".txt")
        for line in label_path.read_text().splitlines():
            values = line.split()
            name = CLASS_NAMES[int(values[0])]
            uv = np.array(values[1:], dtype=float).reshape(4, 2) * (width - 1, height - 1)
            points = uv.round().astype(np.int32)
            cv2.polylines(image, [points], True, colors[name], 1, cv2.LINE_AA)
            cv2.putText(image, name, tuple(int(v) for v in points[0]), cv2.FONT_HERSHEY_SIMPLEX,
                        0.45, colors[name], 1, cv2.LINE_AA)
        target = out / Path(record["image"]).name
        cv2.imwrite(str(target), image)
        written.append(target)
    return written
