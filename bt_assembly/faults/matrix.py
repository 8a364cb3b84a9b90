"""A fault matrix: named fault scenarios that a campaign runs over its seeds.

``bt-assembly eval TREE --faults MATRIX.yaml --episodes N`` runs every scenario of the matrix
on the same ``N`` seeds (each episode is ``TREE`` with the scenario's faults in its
``faults:`` section) and reports, per scenario, how many episodes succeeded, failed safe and
failed unsafe (:func:`bt_assembly.episode.classify_safety`). The file (YAML, read with
``yaml.safe_load`` semantics, located errors):

.. code-block:: yaml

    version: 1
    description: what the matrix is for
    scenarios:
      tug:
        description: a 6 N pull against the push, 1 s into the guarded push
        designed_for: true      # a disturbance the slip guard is designed for
        faults:
          - tug: {when: slip_guard_active, after_s: 1.0, force_n: 6.0}

The shipped matrix is ``trees/faults/matrix.yaml``.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..errors import Diagnostic, TreeError
from ..tree.loader import load_fault_section
from ..tree.spec import PluginChoice, TreeSpec
from ..tree.yaml_source import parse_yaml

FORMAT_VERSION = 1
_TOP_KEYS = ("version", "description", "scenarios")
_SCENARIO_KEYS = ("description", "designed_for", "faults")


@dataclass
class FaultScenario:
    """One row of the matrix.

    Attributes:
        name: the scenario's name (a folder of the campaign's output).
        description: what it injects.
        designed_for: whether the slip guard is designed for it (the >= 95 % success target).
        faults: the validated fault entries.
    """

    name: str
    description: str
    designed_for: bool
    faults: list[PluginChoice] = field(default_factory=list)


@dataclass
class FaultMatrix:
    """A validated fault matrix: its file, content hash and scenarios in file order."""

    file: str
    sha256: str
    description: str
    scenarios: dict[str, FaultScenario]


def load_fault_matrix(path: str | Path, registry: Any,
                      tree: TreeSpec | None = None) -> FaultMatrix:
    """Read and validate a fault matrix; with ``tree``, also check that every ``when`` names
    a blackboard key of that tree.

    Raises:
        TreeError: with every problem found, each located in the matrix file.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except OSError as error:
        raise TreeError([Diagnostic(str(path), 1, 1, f"cannot read fault matrix: "
                                    f"{error.strerror or error}")]) from None
    except UnicodeDecodeError:
        raise TreeError([Diagnostic(str(path), 1, 1, "fault matrix is not UTF-8 text")]
                        ) from None
    document = parse_yaml(text, str(path))
    problems = list(document.problems)
    data = document.data

    def problem(where: tuple[Any, ...], message: str) -> None:
        problems.append(document.diagnostic(where, message))

    scenarios: dict[str, FaultScenario] = {}
    if not isinstance(data, dict):
        problem((), "a fault matrix is a mapping with version, description, scenarios")
        raise TreeError(problems)
    for key in data:
        if key not in _TOP_KEYS:
            problem((key,), f"unknown key '{key}' (expected {', '.join(_TOP_KEYS)})")
    if data.get("version") != FORMAT_VERSION or isinstance(data.get("version"), bool):
        problem(("version",), f"unsupported or missing version {data.get('version')!r}; this "
                f"reader reads version {FORMAT_VERSION}")
    raw_scenarios = data.get("scenarios")
    if not isinstance(raw_scenarios, dict) or not raw_scenarios:
        problem(("scenarios",), "'scenarios' maps scenario names to {description, "
                "designed_for, faults}")
        raw_scenarios = {}
    known = set(tree.blackboard) | set(tree.written) if tree is not None else None
    for name, entry in raw_scenarios.items():
        where = ("scenarios", name)
        if not isinstance(name, str) or not name.replace("_", "").isalnum():
            problem(where, f"scenario name {name!r} must be letters, digits and '_'")
            continue
        if not isinstance(entry, dict):
            problem(where, f"scenario '{name}' is a mapping with {', '.join(_SCENARIO_KEYS)}")
            continue
        for key in entry:
            if key not in _SCENARIO_KEYS:
                problem((*where, key), f"unknown key '{key}' in scenario '{name}' (expected "
                        f"{', '.join(_SCENARIO_KEYS)})")
        designed = entry.get("designed_for", False)
        if not isinstance(designed, bool):
            problem((*where, "designed_for"), "'designed_for' is true or false")
        description = entry.get("description", "")
        if not isinstance(description, str):
            problem((*where, "description"), "'description' is text")
            description = ""
        choices, found = load_fault_section(registry, document, entry.get("faults") or [],
                                            (*where, "faults"), known)
        problems.extend(found)
        scenarios[name] = FaultScenario(name, description, designed is True, choices)
    if problems:
        raise TreeError(problems)
    return FaultMatrix(str(path), hashlib.sha256(raw).hexdigest(),
                       str(data.get("description", "")), scenarios)


@functools.lru_cache(maxsize=8)
def cached_matrix(path: str, registry: Any) -> FaultMatrix:
    """One parsed matrix per process (a campaign's workers read it once)."""
    return load_fault_matrix(path, registry)


def faults_from_entries(entries: list[dict[str, Any]], registry: Any,
                        file: str = "<generated faults>") -> list[PluginChoice]:
    """Validate fault entries built in code (``[{"tug": {"at_s": 3.0}}]``) as a tree file's
    ``faults:`` section is validated.

    Raises:
        TreeError: for an invalid entry.
    """
    if not entries:
        return []
    document = parse_yaml(yaml.safe_dump({"faults": entries}), file)
    choices, problems = load_fault_section(registry, document, entries, ("faults",))
    if problems:
        raise TreeError(problems)
    return choices
