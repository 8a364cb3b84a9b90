"""Rendered datasets: labels projected from the true geometry match the rendered pixels."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bt_assembly.cli import vision_commands as vision_cli
from bt_assembly.errors import UsageError
from bt_assembly.vision.dataset import CLASS_NAMES, draw_labels, generate, read_manifest
from bt_assembly.vision.scenes import ObservationRenderer, project, top_face_corners


@pytest.fixture(scope="module")
def renderer():
    r = ObservationRenderer(seed=5)
    yield r
    r.close()


def _quad_mask(corners: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    mask = np.zeros(shape, np.uint8)
    cv2.fillPoly(mask, [np.round(corners * 16).astype(np.int32)], 1, shift=4)
    return mask.astype(bool)


@pytest.mark.parametrize("index", [0, 1])
def test_color_mask_lies_in_its_box(renderer, index):
    observation = renderer.render(index)
    masks = renderer.block_masks()
    shape = observation.frame.rgb.shape[:2]
    assert observation.corners_px, "every test scene shows blocks"
    for color, corners in observation.corners_px.items():
        quad = _quad_mask(corners, shape)
        pixels = masks[color]
        # the top face fills the labelled box...
        inner = cv2.erode(quad.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        assert pixels[inner].mean() > 0.97, color
        # ...and the block's pixels lie in it, or on the side faces seen in perspective (inside
        # the hull of the top face and the projected bottom face)
        pose = observation.frame.meta["true_blocks"][color]
        bottom = top_face_corners(pose) - (0.0, 0.0, 0.04)
        hull = cv2.convexHull(np.vstack([corners, project(bottom, observation.frame)])
                              .astype(np.float32))[:, 0]
        solid = cv2.dilate(_quad_mask(hull, shape).astype(np.uint8),
                           np.ones((5, 5), np.uint8)).astype(bool)
        assert pixels[~solid].sum() == 0, color
        assert (pixels & quad).sum() / pixels.sum() > 0.5, color


def test_renderer_is_reproducible(renderer):
    first = renderer.render(7)
    again = ObservationRenderer(seed=5).render(7)
    assert np.array_equal(first.frame.rgb, again.frame.rgb)
    assert first.params == again.params


def test_generate_writes_ultralytics_obb_labels(tmp_path):
    out = tmp_path / "set"
    assert vision_cli.main(["generate", "--out", str(out), "--images", "3", "--seed", "2",
                            "--draw", "2", "--quiet"]) == 0
    manifest = read_manifest(out)
    assert (manifest["train_images"], manifest["val_images"]) == (2, 1)
    labels = sorted((out / "labels").rglob("*.txt"))
    assert len(labels) == 3
    for path in labels:
        for line in path.read_text().splitlines():
            values = line.split()
            assert int(values[0]) in range(len(CLASS_NAMES)) and len(values) == 9
            coords = np.array(values[1:], dtype=float)
            assert ((coords >= 0) & (coords <= 1)).all()
    assert "names:" in (out / "data.yaml").read_text()
    assert len(list((out / "check").glob("*.png"))) == 2
    assert len(draw_labels(out, tmp_path / "drawn", count=1)) == 1


def test_not_a_dataset_is_a_usage_error(tmp_path):
    with pytest.raises(UsageError, match="not a vision dataset"):
        read_manifest(tmp_path)
    with pytest.raises(UsageError, match="at least 2 images"):
        generate(tmp_path / "x", 1, 0)
