"""The ``bt-assembly`` command line, one module per command group.

- :mod:`.main`: the entry point (:func:`main`, the console script ``bt_assembly.cli:main``) and
  the parser assembled from the groups;
- :mod:`.args`: what the groups share: the parser class, the argument types, the chosen
  plugins' registry, the output helpers;
- :mod:`.tree_commands`: ``validate``, ``nodes``, ``schema``, ``plugins``, ``run``;
- :mod:`.scene_commands`: ``scene list|render|record|calibrate-grip``;
- :mod:`.slip_commands`: ``slip generate|train|report``;
- :mod:`.vision_commands`: ``vision generate|train|eval|draw``;
- :mod:`.campaign_commands`: ``eval`` (campaigns and fault matrices);
- :mod:`.log_commands`: ``plot`` and ``replay`` (run logs).

Each group adds its commands with ``add_parsers(sub)`` and imports its heavy modules (torch,
MuJoCo, the campaign machinery) only when one of its commands runs. The command line is the
top layer: nothing else in bt_assembly imports it.
"""

from .main import main, make_parser

__all__ = ["main", "make_parser"]
