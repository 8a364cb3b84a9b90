"""Where the built-in trees and scenes are, in a checkout and in an installed wheel alike.

``trees/`` and ``scenes/`` sit at the top of the checkout and install as the packages
``bt_assembly.trees`` and ``bt_assembly.scenes`` (see ``pyproject.toml``), so both are found
through :mod:`importlib.resources` whichever way bt-assembly was installed.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from .errors import UsageError, available, did_you_mean


def _folder(package: str) -> Path:
    return Path(str(importlib.resources.files(package)))


def trees_dir() -> Path:
    """The folder of built-in tree files."""
    return _folder("bt_assembly.trees")


def scenes_dir() -> Path:
    """The folder of built-in MJCF scenes."""
    return _folder("bt_assembly.scenes")


def builtin_trees() -> dict[str, Path]:
    """Built-in tree files by name (file stem)."""
    return {p.stem: p for p in sorted(trees_dir().glob("*.yaml"))}


def _exists(path: Path) -> bool:
    """Whether ``path`` exists; False, not OSError, for a name the system refuses to look up
    (longer than the file system allows): the loader then reports it as a file it cannot read.
    """
    try:
        return path.exists()
    except OSError:
        return False


def resolve_tree(argument: str) -> Path:
    """A tree file path, or the name of a built-in tree (``demo``, ``builtin:demo``).

    Raises:
        UsageError: when it is neither an existing file nor a built-in tree.
    """
    name = argument.removeprefix("builtin:")
    path = Path(argument)
    if not argument.startswith("builtin:") and _exists(path):
        return path
    trees = builtin_trees()
    if name in trees:
        return trees[name]
    if argument.startswith("builtin:") or not path.suffix:
        raise UsageError(f"no built-in tree '{name}'{did_you_mean(name, trees)}; "
                         f"{available(trees)}")
    return path  # let the loader report the missing file with its name
