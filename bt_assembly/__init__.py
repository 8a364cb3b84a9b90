"""bt-assembly: behavior trees for autonomous robot assembly with slip-aware grasping.

The public API for plugin authors and scripts:

- :class:`Behaviour`, :class:`Param`, :class:`Key`: declare a node type.
- :data:`hookimpl`: mark a plugin's hook implementations (see :mod:`bt_assembly.hookspecs`).
- :func:`load_registry`, :func:`load_tree`, :class:`Runner`: load plugins, load a tree, run it.
"""

import logging
import os

from ._version import __version__

# MuJoCo picks its offscreen GL backend when it is first imported; EGL works on CPU-only
# machines (Mesa). Set here, before anything can import mujoco, unless the user chose one.
os.environ.setdefault("MUJOCO_GL", "egl")

# A library never configures logging; without this, warnings would reach stderr through
# logging's last-resort handler and interleave with the console output of a run.
logging.getLogger("bt_assembly").addHandler(logging.NullHandler())

from .behaviour import Behaviour  # noqa: E402
from .hookspecs import hookimpl  # noqa: E402
from .plugins import load_registry  # noqa: E402
from .runner import Runner  # noqa: E402
from .tree.loader import load_tree, load_tree_text  # noqa: E402
from .vocabulary.params import Key, Param  # noqa: E402

__all__ = [
    "Behaviour",
    "Key",
    "Param",
    "Runner",
    "__version__",
    "hookimpl",
    "load_registry",
    "load_tree",
    "load_tree_text",
]
