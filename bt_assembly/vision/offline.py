"""Import ultralytics with every network access switched off and its settings out of ``~``.

ultralytics phones home in three places (measured in the prototype, see
``shared/reference/prototype-findings.md``): an online check at import time (stopped by
``YOLO_OFFLINE=1`` before the import), a font download on every training run (stopped by an
``Arial.ttf`` in its config folder: we copy matplotlib's DejaVuSans there) and its settings
file with sync (moved by ``YOLO_CONFIG_DIR``, sync switched off). :func:`ultralytics_offline`
does all of that once and returns the module; every other module of the package imports
ultralytics only through it.

The config folder is ``$BT_ASSEMBLY_YOLO_DIR`` when set, else ``bt-assembly-ultralytics`` in
the system temporary folder: never the user's home.

Threads: on CPU ultralytics uses ``min(8, cpu_count - 1)`` threads (1 on a 2-core machine);
:func:`use_all_cores` raises that to every core (about 1.5x faster training).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from types import ModuleType

_MODULE: ModuleType | None = None


def config_dir() -> Path:
    """The folder that holds ultralytics' settings and font (created on demand)."""
    folder = os.environ.get("BT_ASSEMBLY_YOLO_DIR") or str(
        Path(tempfile.gettempdir()) / "bt-assembly-ultralytics")
    path = Path(folder)
    path.mkdir(parents=True, exist_ok=True)
    return path


def _install_font(folder: Path) -> None:
    """Put a TTF named Arial.ttf where ``check_font`` looks, so it never downloads one."""
    target = folder / "Ultralytics" / "Arial.ttf"  # ultralytics adds this sub-folder
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.exists():
        return
    import matplotlib

    source = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    shutil.copyfile(source, target)


def ultralytics_offline() -> ModuleType:
    """Return the ``ultralytics`` module, imported offline with settings in :func:`config_dir`."""
    global _MODULE
    if _MODULE is not None:
        return _MODULE
    folder = config_dir()
    _install_font(folder)
    os.environ["YOLO_OFFLINE"] = "1"
    os.environ["YOLO_CONFIG_DIR"] = str(folder)
    os.environ.setdefault("YOLO_VERBOSE", "False")
    import ultralytics
    from ultralytics.utils import SETTINGS

    if SETTINGS.get("sync", False):
        SETTINGS.update({"sync": False})
    _MODULE = ultralytics
    return ultralytics


def preload_torch_inductor() -> None:
    """Import ``torch._inductor.config`` now, before any EGL rendering in this process.

    ultralytics' seeding calls ``torch.use_deterministic_algorithms``, which imports torch's
    inductor; on this project's machines that import segfaults once MuJoCo has created an EGL
    context in the same process. Processes that render *and* train (the tests, the benchmark)
    call this first; ``vision generate`` and ``vision train`` are separate processes anyway.
    """
    import torch._inductor.config  # noqa: F401


def use_all_cores() -> int:
    """Let ultralytics and torch use every CPU core; returns the thread count."""
    ultralytics_offline()
    import torch
    from ultralytics.utils import torch_utils

    threads = os.cpu_count() or 1
    torch_utils.NUM_THREADS = threads
    torch.set_num_threads(threads)
    return threads
