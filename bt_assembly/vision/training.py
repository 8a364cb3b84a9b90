"""Train the block detector: ultralytics YOLO-OBB from a model yaml, offline, on CPU, seeded.

No pretrained weights exist offline, so the network starts from the scaled-down model yaml in
``weights/block_obb.yaml`` (:data:`~bt_assembly.vision.weights_file.MODEL_YAML`). Training
follows the prototype's recipe (``shared/reference/prototype-findings.md``): image size 320,
batch 16 (``nbs`` 16, so no gradient accumulation), images cached in RAM, a wall-clock budget
(ultralytics' ``time=`` in hours, which re-plans the epochs and the learning-rate schedule to
fit it) and every core. ultralytics' checkpoints are pickles, so :class:`_SafeTrainer` never
writes them: at each new best validation fitness it keeps the EMA network's state dict in
memory, and at the end writes it in the tensors-only format of
:mod:`bt_assembly.vision.weights_file` with its metadata. Its final "validate best.pt" step,
which would read a pickle back, is skipped (the best epoch's validation metrics are kept).
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..errors import UsageError
from .dataset import read_manifest
from .offline import ultralytics_offline, use_all_cores
from .weights_file import MODEL_YAML, save_weights


def _trainer_class():
    ultralytics_offline()
    from ultralytics.models.yolo.obb import OBBTrainer

    class _SafeTrainer(OBBTrainer):
        """OBBTrainer that keeps the best state dict in memory instead of pickling models."""

        best_state: dict | None = None
        best_metrics: dict | None = None
        best_epoch: int = -1
        history: list[dict]

        def save_model(self):
            if self.best_fitness == self.fitness:
                ema = self.ema.ema
                self.best_state = {k: v.detach().clone() for k, v in ema.state_dict().items()}
                self.best_metrics = {k: float(v) for k, v in self.metrics.items()}
                self.best_epoch = int(self.epoch)
            return False  # nothing written, so no on_model_save callback

        def final_eval(self):
            """Skipped: it would read best.pt (a pickle) back; the best epoch's metrics stand."""

    return _SafeTrainer


def train(data: str | Path, out: str | Path, *, hours: float = 0.2, epochs: int = 300,
          seed: int = 0, imgsz: int = 320, batch: int = 16, command: str = "",
          runs_dir: str | Path | None = None,
          progress: Callable[[dict], None] | None = None) -> dict[str, Any]:
    """Train on a dataset folder and write the weights (``out``) and metadata (``out`` .json).

    Args:
        data: a folder written by ``bt-assembly vision generate``.
        out: the weights file to write (``.pt``, tensors only).
        hours: the wall-clock budget (training stops at it, or after ``epochs``).
        epochs: the most epochs.
        seed: the training seed (initialization, augmentation, batch order).
        imgsz: the training image size (long side).
        batch: the batch size.
        command: the command line, recorded in the metadata.
        runs_dir: where ultralytics writes its logs (default: a temporary folder).
        progress: called after every epoch with ``epoch, epochs, elapsed_s, mAP50, mAP50_95``.

    Returns:
        The metadata written next to the weights.

    Raises:
        UsageError: for a folder that is not a dataset, or a non-positive budget.
    """
    manifest = read_manifest(data)
    if hours <= 0 or epochs < 1:
        raise UsageError(f"vision train: need a positive time budget and epochs, got "
                         f"hours={hours}, epochs={epochs}")
    out = Path(out)
    if out.suffix != ".pt":
        raise UsageError(f"vision train: --out must end in .pt, got '{out}'")
    threads = use_all_cores()
    trainer_cls = _trainer_class()
    temp = None
    if runs_dir is None:
        temp = tempfile.TemporaryDirectory(prefix="bt-assembly-train-")
        runs_dir = temp.name
    overrides = dict(model=str(MODEL_YAML), data=str(Path(data).resolve() / "data.yaml"),
                     task="obb", epochs=epochs, time=hours, imgsz=imgsz, batch=batch, nbs=batch,
                     device="cpu", workers=0, cache="ram", seed=seed, deterministic=True,
                     pretrained=False, amp=False, plots=False, val=True, patience=1000,
                     project=str(Path(runs_dir).resolve()), name="train", exist_ok=True,
                     verbose=progress is None)
    started = time.perf_counter()
    trainer = trainer_cls(overrides=overrides)
    history: list[dict] = []

    def on_epoch_end(tr) -> None:
        metrics = tr.metrics or {}
        row = {"epoch": int(tr.epoch) + 1, "epochs": int(tr.epochs),
               "elapsed_s": round(time.perf_counter() - started, 1),
               "mAP50": round(float(metrics.get("metrics/mAP50(B)", 0.0)), 4),
               "mAP50_95": round(float(metrics.get("metrics/mAP50-95(B)", 0.0)), 4)}
        history.append(row)
        if progress is not None:
            progress(row)

    trainer.add_callback("on_fit_epoch_end", on_epoch_end)
    try:
        trainer.train()
    finally:
        if temp is not None:
            temp.cleanup()
    elapsed = time.perf_counter() - started
    if trainer.best_state is None:
        raise UsageError("vision train: no epoch finished validation; raise --hours")
    metrics = trainer.best_metrics or {}
    metadata = {
        "names": manifest["names"], "imgsz": imgsz, "model_yaml": MODEL_YAML.read_text(),
        "training": {
            "command": command, "data_seed": manifest["seed"], "images": manifest["images"],
            "train_images": manifest["train_images"], "val_images": manifest["val_images"],
            "train_seed": seed, "hours_budget": hours, "batch": batch, "threads": threads,
            "epochs_run": len(history), "best_epoch": trainer.best_epoch + 1,
            "training_s": round(elapsed, 1),
            "val_mAP50": round(metrics.get("metrics/mAP50(B)", 0.0), 4),
            "val_mAP50_95": round(metrics.get("metrics/mAP50-95(B)", 0.0), 4),
            "history": history,
        },
    }
    save_weights(out, trainer.best_state, metadata)
    return metadata


def print_progress(row: dict) -> None:
    """A one-line progress display per epoch (stderr)."""
    print(f"epoch {row['epoch']}/{row['epochs']}  {row['elapsed_s']:7.1f} s  "
          f"mAP50 {row['mAP50']:.3f}  mAP50-95 {row['mAP50_95']:.3f}", file=sys.stderr,
          flush=True)
