"""Benchmarks of the vision stage (run with ``python bench/bench_vision.py``).

- rendering: seconds per randomized wrist-camera observation (layout, IK, lighting, RGB-D);
- training: wall time until the validation mAP50 first reached 0.99, read from the shipped
  weights' training history (``--train DIR`` retrains on a dataset instead, with ``--hours``);
- inference: ``yolo_obb`` ``detect`` per 640 x 480 frame (network, NMS and poses), median and
  95th percentile, with one torch thread and with every core.

Prints a table and writes ``bench/results/vision.json``. CPU timings depend on what else runs
on the machine; the JSON records the load average at the start.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from bt_assembly.vision.offline import preload_torch_inductor
from bt_assembly.vision.scenes import ObservationRenderer
from bt_assembly.vision.weights_file import DEFAULT_WEIGHTS, load_weights
from bt_assembly.vision.yolo import YoloObbDetector

RESULTS = Path(__file__).parent / "results" / "vision.json"


def time_to_map50(history: list[dict], target: float = 0.99) -> float | None:
    """Elapsed training seconds at the first epoch whose validation mAP50 reached ``target``."""
    return next((row["elapsed_s"] for row in history if row["mAP50"] >= target), None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=30, help="frames to render and detect")
    parser.add_argument("--train", metavar="DIR", help="retrain on this dataset and time it")
    parser.add_argument("--hours", type=float, default=0.2)
    args = parser.parse_args()
    import torch

    if args.train:
        preload_torch_inductor()  # before rendering: see its docstring
    load = os.getloadavg()[0]
    renderer = ObservationRenderer(seed=777)
    started = time.perf_counter()
    frames = [renderer.render(i).frame for i in range(args.images)]
    render_s = (time.perf_counter() - started) / args.images
    renderer.close()

    if args.train:
        from bt_assembly.vision.training import train

        with tempfile.TemporaryDirectory() as folder:
            history = train(args.train, Path(folder) / "w.pt", hours=args.hours,
                            command="bench")["training"]["history"]
        source = f"retrained on {args.train}"
    else:
        history = load_weights(DEFAULT_WEIGHTS)[1]["training"]["history"]
        source = "shipped weights' training history"

    inference = {}
    for threads in (1, os.cpu_count() or 1):
        torch.set_num_threads(threads)
        detector = YoloObbDetector()
        detector.detect(frames[0])  # warm-up
        times = []
        for frame in frames:
            start = time.perf_counter()
            detector.detect(frame)
            times.append((time.perf_counter() - start) * 1000)
        inference[threads] = {"median_ms": round(float(np.median(times)), 2),
                              "p95_ms": round(float(np.percentile(times, 95)), 2)}

    results = {"load_average": round(load, 2), "render_s_per_image": round(render_s, 4),
               "train_s_to_mAP50_0.99": time_to_map50(history), "train_source": source,
               "inference_ms_by_threads": inference, "frames": args.images}
    print(f"rendering: {render_s * 1000:.0f} ms per image")
    print(f"training: mAP50 0.99 after {results['train_s_to_mAP50_0.99']} s ({source})")
    for threads, row in inference.items():
        print(f"inference, {threads} thread(s): median {row['median_ms']} ms, "
              f"p95 {row['p95_ms']} ms per frame")
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=1) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
