"""The block detector's weights format: tensors only, so loading cannot execute code.

ultralytics' own ``.pt`` checkpoints are pickles of whole model objects, and unpickling runs
code. A bt-assembly weights file is instead two files side by side:

- ``NAME.pt``: ``torch.save`` of a plain ``dict[str, Tensor]`` (the network's state dict, half
  precision), read back with ``torch.load(weights_only=True)``, which refuses anything else;
- ``NAME.json``: the metadata (format, class names, image size, the model yaml text that
  rebuilds the network, and how the weights were trained: data seed, image count, time,
  metrics, the command).

:func:`load_weights` turns every problem (missing, truncated, not tensors, wrong format,
shapes that do not fit the network) into a one-line :class:`~bt_assembly.errors.UsageError`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from ..errors import UsageError

FORMAT = "bt-assembly-block-obb/1"
DEFAULT_WEIGHTS = Path(__file__).parent / "weights" / "block_obb.pt"
MODEL_YAML = Path(__file__).parent / "weights" / "block_obb.yaml"


def metadata_path(weights: str | Path) -> Path:
    """The metadata file that goes with a weights file (same name, ``.json``)."""
    return Path(weights).with_suffix(".json")


def save_weights(path: str | Path, state_dict: dict, metadata: dict[str, Any]) -> None:
    """Write ``state_dict`` (tensors only, stored as float16) and its metadata JSON."""
    import torch

    tensors = {}
    for key, value in state_dict.items():
        if not isinstance(value, torch.Tensor):
            raise TypeError(f"state dict entry {key!r} is not a tensor")
        value = value.detach().cpu().contiguous()
        tensors[key] = value.half() if value.is_floating_point() else value.clone()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(tensors, path)
    metadata_path(path).write_text(json.dumps({"format": FORMAT, **metadata}, indent=1) + "\n")


def load_weights(path: str | Path) -> tuple[dict, dict[str, Any]]:
    """Read a weights file and its metadata; tensors only (``weights_only=True``).

    Returns:
        (state dict of float32 tensors, metadata).

    Raises:
        UsageError: for a missing, corrupted or foreign file (one line, the cause named).
    """
    import torch

    path = Path(path)
    meta_file = metadata_path(path)
    if not path.is_file():
        raise UsageError(f"block detector weights '{path}' not found")
    if not meta_file.is_file():
        raise UsageError(f"block detector weights '{path}': metadata file '{meta_file.name}' "
                         "is missing")
    try:
        metadata = json.loads(meta_file.read_text())
    except (OSError, ValueError) as error:
        raise UsageError(f"block detector weights '{path}': unreadable metadata: "
                         f"{str(error).splitlines()[0]}") from None
    if not isinstance(metadata, dict) or metadata.get("format") != FORMAT:
        raise UsageError(f"block detector weights '{path}': metadata is not {FORMAT}")
    for key in ("names", "imgsz", "model_yaml"):
        if key not in metadata:
            raise UsageError(f"block detector weights '{path}': metadata lacks '{key}'")
    try:
        tensors = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # any unpickling failure means a corrupt file
        reason = (str(error).splitlines() or [type(error).__name__])[0][:200]
        raise UsageError(f"block detector weights '{path}' are corrupted or not a tensors-only "
                         f"file ({reason})") from None
    if not isinstance(tensors, dict) or not all(
            isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in tensors.items()):
        raise UsageError(f"block detector weights '{path}': not a dict of tensors")
    return {k: (v.float() if v.is_floating_point() else v) for k, v in tensors.items()}, metadata


def build_network(model_yaml: str, names: list[str], state_dict: dict | None = None,
                  source: str = "weights"):
    """The OBB network from a model yaml text, with ``state_dict`` loaded when given.

    Raises:
        UsageError: when the yaml is invalid or the tensors do not fit the network.
    """
    import yaml

    from .offline import ultralytics_offline

    ultralytics_offline()
    from ultralytics.nn.tasks import OBBModel

    try:
        cfg = yaml.safe_load(model_yaml)
        network = OBBModel(cfg=cfg, ch=3, nc=len(names), verbose=False)
    except Exception as error:  # ultralytics raises many kinds
        raise UsageError(f"{source}: cannot build the network from its model yaml "
                         f"({str(error).splitlines()[0] if str(error) else type(error).__name__})"
                         ) from None
    network.names = dict(enumerate(names))
    if state_dict is not None:
        expected = network.state_dict()
        missing = sorted(set(expected) - set(state_dict))
        unexpected = sorted(set(state_dict) - set(expected))
        wrong = [k for k in expected if k in state_dict
                 and tuple(state_dict[k].shape) != tuple(expected[k].shape)]
        if missing or unexpected or wrong:
            detail = (f"{len(missing)} missing, {len(unexpected)} unexpected, "
                      f"{len(wrong)} mis-shaped tensors")
            raise UsageError(f"{source}: the tensors do not fit the network ({detail})")
        network.load_state_dict(state_dict, strict=True)
    return network
