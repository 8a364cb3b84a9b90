"""The ``yolo_obb`` and ``oracle`` block detectors: the shipped weights, errors, empty scenes."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from bt_assembly.errors import UsageError
from bt_assembly.protocols import BlockDetector, CameraFrame
from bt_assembly.sim.world import BLOCKS
from bt_assembly.vision.oracle import OracleDetector
from bt_assembly.vision.pose import yaw_error_rad
from bt_assembly.vision.scenes import ObservationRenderer
from bt_assembly.vision.weights_file import DEFAULT_WEIGHTS, metadata_path
from bt_assembly.vision.yolo import YoloObbDetector

HELD_OUT_SEED = 424242  # no dataset or evaluation in the project uses it


@pytest.fixture(scope="module")
def scenes():
    renderer = ObservationRenderer(HELD_OUT_SEED)
    observations = [renderer.render(i) for i in range(3)]
    empty = renderer.render(3, empty=True)
    renderer.close()
    return observations, empty


@pytest.fixture(scope="module")
def yolo():
    return YoloObbDetector()


def test_plugins_are_registered(registry):
    assert {"yolo_obb", "oracle"} <= set(registry.names("block_detectors"))
    oracle = registry.get("block_detectors", "oracle").factory()
    assert isinstance(oracle, BlockDetector)


def test_shipped_weights_find_all_four_blocks(yolo, scenes):
    observations, _ = scenes
    for observation in observations:
        detections = yolo.detect(observation.frame)
        truth = observation.frame.meta["true_blocks"]
        assert sorted({d.color for d in detections}) == sorted(observation.corners_px)
        assert len(observation.corners_px) == 4
        for color in BLOCKS:
            best = next(d for d in detections if d.color == color)
            assert best.confidence > 0.5
            error = np.subtract(best.pose.position_m, truth[color].position_m)
            assert np.linalg.norm(error) < 0.006, color
            assert math.degrees(yaw_error_rad(best.pose.yaw_rad, truth[color].yaw_rad)) < 5


def test_no_blocks_gives_an_empty_list(yolo, scenes):
    _, empty = scenes
    assert empty.corners_px == {}
    assert yolo.detect(empty.frame) == []
    assert OracleDetector().detect(empty.frame) == []


def test_wrong_shaped_images_are_usage_errors(yolo, scenes):
    frame = scenes[0][0].frame
    for rgb in (frame.rgb[..., 0], frame.rgb[:10, :10], frame.rgb.astype(float)):
        bad = CameraFrame(rgb, frame.depth_m, frame.intrinsics, frame.world_from_camera)
        with pytest.raises(UsageError, match="yolo_obb"):
            yolo.detect(bad)
    bad = CameraFrame(frame.rgb, frame.depth_m[:5], frame.intrinsics, frame.world_from_camera)
    with pytest.raises(UsageError, match="depth image"):
        yolo.detect(bad)


def test_oracle_reports_the_true_poses(scenes):
    observation = scenes[0][0]
    detections = OracleDetector().detect(observation.frame)
    assert [d.color for d in detections] == list(BLOCKS)
    for detection in detections:
        assert detection.pose == observation.frame.meta["true_blocks"][detection.color]
        assert detection.confidence == 1.0


def test_oracle_needs_ground_truth(scenes):
    frame = scenes[0][0].frame
    real = CameraFrame(frame.rgb, frame.depth_m, frame.intrinsics, frame.world_from_camera)
    with pytest.raises(UsageError, match="no ground truth"):
        OracleDetector().detect(real)


def _copy_weights(tmp_path):
    target = tmp_path / "w.pt"
    shutil.copyfile(DEFAULT_WEIGHTS, target)
    shutil.copyfile(metadata_path(DEFAULT_WEIGHTS), metadata_path(target))
    return target


def test_missing_and_corrupted_weights_are_usage_errors(tmp_path):
    with pytest.raises(UsageError, match="not found"):
        YoloObbDetector(weights=str(tmp_path / "none.pt"))
    target = _copy_weights(tmp_path)
    target.write_bytes(target.read_bytes()[:1000])  # truncated
    with pytest.raises(UsageError, match="corrupted"):
        YoloObbDetector(weights=str(target))
    target.write_bytes(b"\x00garbage" * 50)
    with pytest.raises(UsageError, match="corrupted"):
        YoloObbDetector(weights=str(target))
    metadata_path(target).unlink()
    with pytest.raises(UsageError, match="metadata"):
        YoloObbDetector(weights=str(target))


def test_a_pickled_object_is_refused(tmp_path):
    import torch

    target = _copy_weights(tmp_path)
    torch.save({"model": OracleDetector()}, target)  # an object, not tensors
    with pytest.raises(UsageError, match="corrupted or not a tensors-only"):
        YoloObbDetector(weights=str(target))


def test_mismatched_weights_are_usage_errors(tmp_path):
    import torch

    target = _copy_weights(tmp_path)
    state = torch.load(target, weights_only=True)
    state[next(iter(state))] = torch.zeros(3)
    torch.save(state, target)
    with pytest.raises(UsageError, match="do not fit the network"):
        YoloObbDetector(weights=str(target))
    meta = json.loads(metadata_path(target).read_text())
    meta["format"] = "something else"
    metadata_path(target).write_text(json.dumps(meta))
    with pytest.raises(UsageError, match="metadata is not"):
        YoloObbDetector(weights=str(target))


def test_parameters_are_checked():
    with pytest.raises(UsageError, match="confidence"):
        YoloObbDetector(confidence=2.0)
    with pytest.raises(UsageError, match="multiple of 32"):
        YoloObbDetector(image_size=100)
