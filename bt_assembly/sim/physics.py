"""MuJoCo through dm_control, without dm_control's OpenGL backend, and the one rendering rule.

:func:`load_physics` compiles a scene file into a :class:`dm_control.mujoco.Physics` (MuJoCo's
own loader compiles it, so the model is the one bare MuJoCo gets). dm_control opens an OpenGL
backend when it is first imported; the scenes render through :class:`mujoco.Renderer`
(:mod:`bt_assembly.sim.camera`, :mod:`bt_assembly.vision.scenes`) instead, so dm_control's is
switched off while it is imported here (``Physics.render`` is not used).

Why it matters: an EGL context here is Mesa's, which loads its own LLVM, and a process that has
loaded it crashes (a segmentation fault) when it then imports ``triton``, which torch imports
the first time an optimizer is built (training a slip detector). :func:`before_rendering`
imports ``triton`` first, where it is installed, so a process that renders and then trains
(a notebook, a test session, ``slip report`` after a scene) keeps working.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import os
import sys
from pathlib import Path

_saved = os.environ.get("MUJOCO_GL")
if "dm_control._render" not in sys.modules:  # else dm_control chose its backend already
    os.environ["MUJOCO_GL"] = "disable"
try:
    from dm_control import mjcf
    from dm_control import mujoco as dm_mujoco
    from dm_control.mujoco import wrapper as dm_wrapper
finally:
    if _saved is None:
        os.environ.pop("MUJOCO_GL", None)
    else:
        os.environ["MUJOCO_GL"] = _saved

__all__ = ["before_rendering", "dm_mujoco", "dm_wrapper", "load_physics", "mjcf",
           "physics_of", "scene_mjcf"]

_rendering_ready = False


def load_physics(path: str | Path) -> dm_mujoco.Physics:
    """A scene file as a :class:`dm_control.mujoco.Physics`."""
    return dm_mujoco.Physics.from_xml_path(str(path))


def scene_mjcf(name: str = "assembly") -> mjcf.RootElement:
    """A built-in scene (``scenes/NAME.xml``) as an editable ``dm_control.mjcf`` model, to make a
    variant in a few lines of Python and give it to ``AssemblyWorld(mjcf_model=...)``::

        root = scene_mjcf()
        extra = root.worldbody.add("body", name="yellow", pos=[0.7, -0.35, 0.0201])
        extra.add("freejoint")
        extra.add("geom", type="box", size=[0.075, 0.02, 0.02], mass=0.1)

    ``mjcf`` writes the model out again in its own order (an included file's bodies after the
    file's own), so even an unedited copy compiles to a model whose contacts are listed in
    another order: a variant's physics is its own, not the shipped scene's to the last bit.
    """
    from ..resources import scenes_dir

    return mjcf.from_path(str(scenes_dir() / f"{name}.xml"))


def physics_of(model: mjcf.RootElement) -> dm_mujoco.Physics:
    """An edited ``mjcf`` model compiled into a :class:`dm_control.mujoco.Physics`."""
    return mjcf.Physics.from_mjcf_model(model)


def before_rendering() -> None:
    """Call before the first OpenGL context of the process: loads ``triton`` ahead of Mesa's
    LLVM (module docstring); does nothing after the first call or where triton is absent."""
    global _rendering_ready
    if _rendering_ready:
        return
    _rendering_ready = True
    if importlib.util.find_spec("triton") is not None:
        # a broken triton must not stop rendering; torch reports it when it needs it
        with contextlib.suppress(Exception):
            importlib.import_module("triton")
