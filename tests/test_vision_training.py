"""A short training run on a handful of rendered images, offline, with the network blocked."""

from __future__ import annotations

import socket

import pytest

from bt_assembly.errors import UsageError
from bt_assembly.vision.dataset import generate
from bt_assembly.vision.offline import preload_torch_inductor
from bt_assembly.vision.training import train
from bt_assembly.vision.weights_file import load_weights
from bt_assembly.vision.yolo import YoloObbDetector

# at collection, before any test of the session renders with EGL (see preload_torch_inductor)
preload_torch_inductor()


@pytest.fixture
def no_network(monkeypatch):
    """Every connection or name lookup attempt is recorded and refused."""
    attempts = []

    def refuse(*args, **kwargs):
        attempts.append(args)
        raise OSError("network disabled in tests")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket.socket, "connect_ex", refuse)
    monkeypatch.setattr(socket, "getaddrinfo", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    return attempts


def test_training_smoke_run_offline(tmp_path, no_network):
    data = tmp_path / "data"
    generate(data, 4, seed=9, val_fraction=0.25)
    rows = []
    out = tmp_path / "w.pt"
    metadata = train(data, out, hours=0.0008, seed=0, imgsz=128, batch=4,
                     command="test", runs_dir=tmp_path / "runs", progress=rows.append)
    assert no_network == []
    assert rows and rows[0]["epoch"] == 1
    assert metadata["training"]["data_seed"] == 9 and metadata["training"]["images"] == 4
    assert not list((tmp_path / "runs").rglob("*.pt")), "no pickled checkpoints are written"
    state, meta = load_weights(out)
    assert meta["imgsz"] == 128 and all(hasattr(v, "shape") for v in state.values())
    assert out.stat().st_size < 5e6
    YoloObbDetector(weights=str(out))  # loads, whatever it has learned


def test_training_needs_a_dataset(tmp_path):
    with pytest.raises(UsageError, match="not a vision dataset"):
        train(tmp_path, tmp_path / "w.pt")
