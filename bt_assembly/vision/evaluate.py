"""Evaluate a block detector on freshly rendered scenes (``bt-assembly vision eval``).

Scenes come from :class:`~bt_assembly.vision.scenes.ObservationRenderer` with the given seed
(use one the training data did not: scene ``i`` of seed ``s`` draws from
``default_rng([s, i])``, so another seed gives other layouts, poses and lighting). The ground
truth is every block whose top face lies wholly in the image, with its simulator pose, and as
its true box the minimum-area rectangle of its projected top face: the box that the label's four
corners define for ultralytics (it fits that rectangle to them when it reads a label). The
projected face itself is not quite a rectangle (perspective); ``mAP50_95_face`` scores the
boxes against the face polygon instead, a stricter figure.

Report keys (all in the returned dict and the ``--json`` file):

- ``detector``, ``weights``, ``images``, ``seed``, ``confidence``: what was evaluated;
- ``ground_truth_blocks``: blocks in view over all scenes;
- ``mAP50``, ``mAP50_95``: mean over the classes of the average precision at box IoU 0.5, and
  averaged over IoU 0.50:0.05:0.95 (COCO's 101-point interpolated AP; the IoU is the exact
  overlap of the two oriented boxes as polygons); ``per_class_AP50``, ``per_class_AP50_95``:
  the same per color;
- ``position_error_mm`` and ``yaw_error_deg``: ``{"median", "p95", "max", "n"}`` over the
  ground-truth blocks matched by a detection of their color (box IoU >= 0.5, most confident
  first); position is the 3-D distance between the estimated and true block centers, yaw the
  smallest angle between the two yaws under the block's half-turn symmetry;
- ``mAP50_95_face``: mAP50-95 with the projected top-face polygon as the true box;
- ``missed``, ``missed_fraction``: ground-truth blocks with no matching detection;
- ``spurious``: detections that match no ground-truth block;
- ``no_pose``: matched detections without a pose estimate;
- ``latency_ms``: ``{"median", "p95", "mean"}`` of ``detect`` per frame (network and poses),
  first call (warm-up) excluded; ``threads``: torch's thread count;
- ``render_s_per_image``: time to render a scene (not part of the latency).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import cv2
import numpy as np

from ..protocols import BlockDetector, OrientedBox
from ..sim.world import BLOCKS
from .pose import yaw_error_rad
from .scenes import ObservationRenderer

IOU_THRESHOLDS = np.linspace(0.5, 0.95, 10)


def box_polygon(box: OrientedBox) -> np.ndarray:
    """The 4 corners (float32) of an oriented box."""
    (u, v), (long_side, short_side) = box.center_px, box.size_px
    c, s = math.cos(box.angle_rad), math.sin(box.angle_rad)
    half = np.array([[long_side, short_side], [-long_side, short_side],
                     [-long_side, -short_side], [long_side, -short_side]]) / 2
    return (half @ np.array([[c, s], [-s, c]]) + (u, v)).astype(np.float32)


def polygon_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two convex polygons (exact)."""
    a = cv2.convexHull(np.asarray(a, np.float32))
    b = cv2.convexHull(np.asarray(b, np.float32))
    inter, _ = cv2.intersectConvexConvex(a, b)
    union = cv2.contourArea(a) + cv2.contourArea(b) - inter
    return float(inter / union) if union > 0 else 0.0


def average_precision(scores: list[float], hits: list[bool], positives: int) -> float:
    """COCO's 101-point interpolated AP of ranked detections (``hits``: true positive or not)."""
    if positives == 0:
        return math.nan
    order = np.argsort(-np.asarray(scores, dtype=float), kind="stable")
    tp = np.asarray(hits, dtype=float)[order]
    if tp.size == 0:
        return 0.0
    tp_cum, fp_cum = np.cumsum(tp), np.cumsum(1 - tp)
    recall = tp_cum / positives
    precision = tp_cum / (tp_cum + fp_cum)
    envelope = np.maximum.accumulate(precision[::-1])[::-1]
    points = np.linspace(0, 1, 101)
    index = np.searchsorted(recall, points, side="left")
    values = np.where(index < len(envelope), envelope[np.minimum(index, len(envelope) - 1)], 0)
    return float(values.mean())


def _stats(values: list[float]) -> dict:
    if not values:
        return {"median": None, "p95": None, "max": None, "n": 0}
    array = np.asarray(values)
    return {"median": round(float(np.median(array)), 3),
            "p95": round(float(np.percentile(array, 95)), 3),
            "max": round(float(array.max()), 3), "n": int(array.size)}


def _rank(detections, order, truth, ranked) -> list[float]:
    """Add the detections of one image to ``ranked`` (per class and IoU threshold); each true
    block is matched at most once, most confident first. Returns each detection's IoU."""
    ious = [polygon_iou(box_polygon(d.box), truth[d.color])
            if d.box is not None and d.color in truth else 0.0 for d in detections]
    for t, threshold in enumerate(IOU_THRESHOLDS):
        taken: set[str] = set()
        for k in order:
            detection = detections[k]
            if detection.color not in ranked:
                continue
            hit = ious[k] >= threshold and detection.color not in taken
            if hit:
                taken.add(detection.color)
            scores, hits = ranked[detection.color][t]
            scores.append(detection.confidence)
            hits.append(hit)
    return ious


def evaluate_detector(detector: BlockDetector, images: int, seed: int, *,
                      progress: Callable[[int, int], None] | None = None) -> dict:
    """Run ``detector`` on ``images`` fresh scenes of ``seed``; the report (module docstring)."""
    import torch

    renderer = ObservationRenderer(seed)
    # per class and IoU threshold: (scores, hits); the ground-truth counts per class
    ranked = {c: [([], []) for _ in IOU_THRESHOLDS] for c in BLOCKS}
    ranked_face = {c: [([], []) for _ in IOU_THRESHOLDS] for c in BLOCKS}
    positives = dict.fromkeys(BLOCKS, 0)
    position_mm, yaw_deg, latency, render_s = [], [], [], []
    missed = spurious = no_pose = 0
    try:
        for index in range(images):
            started = time.perf_counter()
            observation = renderer.render(index)
            render_s.append(time.perf_counter() - started)
            frame = observation.frame
            started = time.perf_counter()
            detections = detector.detect(frame)
            latency.append(time.perf_counter() - started)
            faces = observation.corners_px
            truth = {c: cv2.boxPoints(cv2.minAreaRect(uv.astype(np.float32)))
                     for c, uv in faces.items()}
            for color in truth:
                positives[color] += 1
            order = sorted(range(len(detections)), key=lambda k: -detections[k].confidence)
            ious = _rank(detections, order, truth, ranked)
            _rank(detections, order, faces, ranked_face)
            matched: set[str] = set()
            for k in order:
                detection = detections[k]
                if ious[k] < 0.5 or detection.color in matched:
                    spurious += 1
                    continue
                matched.add(detection.color)
                if detection.pose is None:
                    no_pose += 1
                    continue
                true_pose = frame.meta["true_blocks"][detection.color]
                error = np.subtract(detection.pose.position_m, true_pose.position_m)
                position_mm.append(float(np.linalg.norm(error)) * 1000)
                yaw_deg.append(math.degrees(yaw_error_rad(detection.pose.yaw_rad,
                                                          true_pose.yaw_rad)))
            missed += len(set(truth) - matched)
            if progress is not None:
                progress(index + 1, images)
    finally:
        renderer.close()
    ap = {c: [average_precision(*ranked[c][t], positives[c]) for t in range(len(IOU_THRESHOLDS))]
          for c in BLOCKS}
    ap_face = {c: [average_precision(*ranked_face[c][t], positives[c])
                   for t in range(len(IOU_THRESHOLDS))] for c in BLOCKS}
    classes = [c for c in BLOCKS if positives[c] > 0]
    total = sum(positives.values())
    timed = np.asarray(latency[1:] or latency) * 1000
    return {
        "images": images, "seed": seed, "ground_truth_blocks": total,
        "mAP50": round(float(np.mean([ap[c][0] for c in classes])), 4) if classes else None,
        "mAP50_95": round(float(np.mean([np.mean(ap[c]) for c in classes])), 4)
        if classes else None,
        "mAP50_95_face": round(float(np.mean([np.mean(ap_face[c]) for c in classes])), 4)
        if classes else None,
        "per_class_AP50": {c: round(ap[c][0], 4) for c in classes},
        "per_class_AP50_95": {c: round(float(np.mean(ap[c])), 4) for c in classes},
        "position_error_mm": _stats(position_mm), "yaw_error_deg": _stats(yaw_deg),
        "missed": missed, "missed_fraction": round(missed / total, 4) if total else 0.0,
        "spurious": spurious, "no_pose": no_pose,
        "latency_ms": {"median": round(float(np.median(timed)), 2),
                       "p95": round(float(np.percentile(timed, 95)), 2),
                       "mean": round(float(timed.mean()), 2)},
        "threads": torch.get_num_threads(),
        "render_s_per_image": round(float(np.mean(render_s)), 4),
    }


def evaluate(weights: str | None, images: int, seed: int, *, detector: str = "yolo_obb",
             confidence: float = 0.25, progress: Callable[[int, int], None] | None = None
             ) -> dict:
    """Evaluate the ``yolo_obb`` detector with ``weights`` (or the ``oracle``)."""
    if detector == "oracle":
        from .oracle import OracleDetector

        instance, label = OracleDetector(), None
    else:
        from .yolo import YoloObbDetector

        instance = YoloObbDetector(weights=weights, confidence=confidence)
        label = str(instance.weights)
    report = evaluate_detector(instance, images, seed, progress=progress)
    return {"detector": detector, "weights": label, "confidence": confidence, **report}


def format_report(report: dict) -> str:
    """A few readable lines of a report."""
    pos, yaw, lat = report["position_error_mm"], report["yaw_error_deg"], report["latency_ms"]
    per_class = ", ".join(f"{c} {v:.3f}" for c, v in report["per_class_AP50_95"].items())
    return "\n".join([
        f"{report['detector']} on {report['images']} scenes (seed {report['seed']}), "
        f"{report['ground_truth_blocks']} blocks in view",
        f"mAP50 {report['mAP50']}  mAP50-95 {report['mAP50_95']}  (AP50-95: {per_class}; "
        f"against the face polygon {report['mAP50_95_face']})",
        f"position error median {pos['median']} mm, p95 {pos['p95']} mm; yaw error median "
        f"{yaw['median']} deg, p95 {yaw['p95']} deg",
        f"missed {report['missed']} ({report['missed_fraction'] * 100:.1f}%), spurious "
        f"{report['spurious']}, no pose {report['no_pose']}",
        f"latency median {lat['median']} ms, p95 {lat['p95']} ms per frame "
        f"({report['threads']} threads)",
    ])
