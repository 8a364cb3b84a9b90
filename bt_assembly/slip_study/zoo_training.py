"""Train a guard configuration on every domain of the zoo and ship its detector's weights.

``bt-assembly slip train-zoo --config grasp_cnn --data data --out
bt_assembly/slip/weights/cnn_zoo.pt`` trains :data:`~bt_assembly.slip_study.transfer_report.
CONFIGS` ``grasp_cnn`` (:func:`~bt_assembly.slip_study.transfer.train_guard`, the same number of
windows from every domain found under ``data``) and saves its one detector: a neural weights
file carries its per-grasp normalization, its flag threshold (calibrated on the stable
stretches) is written into the metadata beside it, ``NAME.meta.json``, with the configuration,
every domain's folder, seed and fingerprint, the event-level scores on each domain's own
traces (in-sample: the leave-one-domain-out table of ``bt-assembly slip transfer`` is the
out-of-sample measure) and the command.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

from ..errors import UsageError
from .training import metadata_path
from .transfer import score_guard, train_guard
from .transfer_report import CONFIGS
from .zoo import load_zoo


def _fingerprint(folder: Path) -> dict[str, Any]:
    manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    return {"folder": str(folder), "seed": manifest.get("seed"),
            "fingerprint": manifest.get("fingerprint")}


def train_zoo_detector(config_name: str, data_root: str | Path, out: str | Path, *,
                       seed: int = 0, windows_per_domain: int = 30_000,
                       epochs: int | None = None) -> dict[str, Any]:
    """Train ``config_name`` on every domain under ``data_root``; save and describe it.

    Raises:
        UsageError: an unknown configuration, one of several members (an ensemble is shipped
            as its members), or no domain found.
    """
    if config_name not in CONFIGS:
        raise UsageError(f"unknown configuration {config_name!r}; known: {', '.join(CONFIGS)}")
    config = CONFIGS[config_name]
    if epochs is not None:
        from dataclasses import replace
        config = replace(config, epochs=epochs)
    if len(config.members) != 1:
        raise UsageError(f"{config_name} has {len(config.members)} members; train-zoo ships one "
                         f"detector")
    zoo = load_zoo(data_root, missing_ok=True)
    if not zoo:
        raise UsageError(f"{data_root}: no slip domain set found (bt-assembly slip generate)")
    started = time.perf_counter()
    guard = train_guard(config, zoo, seed=seed, windows_per_domain=windows_per_domain)
    wall_s = time.perf_counter() - started
    detector = guard.streaming()
    detector.save(out)
    scores = {name: score_guard(guard, traces).summary() for name, traces in zoo.items()}
    meta = {
        "detector": config.members[0][0], "trained_on": "zoo", "config": config.as_dict(),
        "threshold": guard.threshold,
        "grasp_normalization": (detector.grasp_normalizer.as_dict()
                                if getattr(detector, "grasp_normalizer", None) else None),
        "seed": seed, "windows_per_domain": windows_per_domain,
        "data": {name: _fingerprint(Path(data_root) / name) for name in zoo},
        "train_wall_s": round(wall_s, 1),
        "in_sample_event_scores": scores,
        "command": " ".join(["bt-assembly", *sys.argv[1:]]),
        "metadata_file": str(metadata_path(out)),
    }
    metadata_path(out).write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
    return meta
