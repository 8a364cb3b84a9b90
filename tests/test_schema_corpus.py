"""check-jsonschema, a third-party validator, against ``bt-assembly validate`` on a corpus.

The corpus is every invalid tree of ``tests/broken/``, every shipped tree and the valid trees of
``tests/schema_corpus/`` (one per feature of the tree language). check-jsonschema runs once,
over the whole corpus, with the shipped schema. The two must agree on every file except:

- :data:`BEYOND_A_SCHEMA`: files ``validate`` rejects for a reason a JSON Schema cannot state
  (listed, by reason, in the README's "Editor support"). The set is compared exactly, so a
  case the schema starts to catch, or a new one it misses, fails this test until the list
  says so;
- :data:`UNREADABLE_BY_THE_TOOL`: hostile files that check-jsonschema itself cannot read (its
  YAML reader crashes, or it expands an alias bomb for minutes); ``validate`` rejects them at
  once with a located message.

A file the schema rejects and ``validate`` accepts would be a schema stricter than the
language: never allowed.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bt_assembly import load_registry, load_tree
from bt_assembly.errors import TreeError

REPO = Path(__file__).resolve().parents[1]
SCHEMA = REPO / "bt_assembly" / "bt-assembly.schema.json"

#: reason -> the broken cases ``validate`` rejects and the schema accepts for that reason
BEYOND_A_SCHEMA = {
    "blackboard keys: a key read that nothing writes, or a value of the wrong type": (
        "20", "41", "46", "82", "88", "92"),
    "references to other parts and files: unknown, cyclic, missing or refused subtrees and "
    "includes, and errors inside an included file": (
        "22", "23", "24", "25", "37", "60", "68", "72", "85"),
    "checks that combine parameters: wait's ticks or seconds, parallel's selected, a fault's "
    "at_s or when": ("33", "35", "75"),
    "the little languages inside strings: status scripts, conditions and scripts, format "
    "specs": (
        "34", "84", "86", "87", "93"),
    "YAML values JSON has no type for: NaN, a timestamp": ("49", "66"),
    "the loader's size limits: nesting depth": ("53",),
}
#: case -> why check-jsonschema 0.40 cannot check it (validate rejects each in milliseconds)
UNREADABLE_BY_THE_TOOL = {
    "48": "its YAML reader raises ValueError on `!!int abc`",
    "52": "it expands the alias bomb and runs for minutes",
    "64": "its YAML reader raises KeyError on `!!bool maybe`",
    "65": "its YAML reader raises IndexError on an empty `!!int`",
}


def _number(path: Path) -> str:
    return path.name.split("_", 1)[0]


def _corpus() -> tuple[list[Path], list[Path]]:
    """(invalid, valid) tree files."""
    invalid = [p for p in sorted((REPO / "tests" / "broken").glob("*.yaml"))
               if _number(p) not in UNREADABLE_BY_THE_TOOL]
    valid = sorted((REPO / "trees").glob("*.yaml")) + \
        sorted((REPO / "tests" / "schema_corpus").glob("*.yaml"))
    return invalid, valid


def _tool() -> str:
    found = shutil.which("check-jsonschema", path=str(Path(sys.executable).parent))
    if found is None:
        pytest.fail("check-jsonschema is a dev dependency: pip install -e '.[dev]'")
    return found


def _schema_rejects(files: list[Path]) -> set[Path]:
    """The files check-jsonschema rejects (a schema error or a file it cannot parse)."""
    result = subprocess.run(
        [_tool(), "--schemafile", str(SCHEMA), "-o", "json", *map(str, files)],
        capture_output=True, text=True, timeout=300, cwd=REPO)
    report = json.loads(result.stdout)
    named = [e["filename"] for e in report.get("errors", [])] + \
        [e["filename"] for e in report.get("parse_errors", [])]
    return {(REPO / name).resolve() for name in named}


def _validate_rejects(files: list[Path]) -> set[Path]:
    registry = load_registry("builtin")
    rejected = set()
    for path in files:
        try:
            load_tree(path, registry)
        except TreeError:
            rejected.add(path.resolve())
    return rejected


def test_check_jsonschema_agrees_with_validate_on_the_corpus():
    invalid, valid = _corpus()
    files = invalid + valid
    assert len(invalid) >= 50 and len(valid) >= 25
    by_schema = _schema_rejects(files)
    by_validate = _validate_rejects(files)
    assert by_validate == {p.resolve() for p in invalid}, "the corpus' verdicts are wrong"
    stricter = sorted(p.name for p in by_schema - by_validate)
    assert not stricter, f"the schema rejects trees the loader accepts: {stricter}"
    missed = sorted(_number(p) for p in by_validate - by_schema)
    listed = sorted(n for cases in BEYOND_A_SCHEMA.values() for n in cases)
    assert missed == listed, "update BEYOND_A_SCHEMA (and the README's list)"


def test_the_schemas_message_for_a_misspelt_node_type_names_it(tmp_path):
    tree = tmp_path / "typo.yaml"
    tree.write_text("version: 1\nroot:\n  sequence:\n    memory: true\n"
                    "    children: [{detect_blockz: {camera: wrist}}]\n")
    result = subprocess.run([_tool(), "--schemafile", str(SCHEMA), str(tree)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    assert "$.root.sequence.children[0]: 'detect_blockz' is not one of [" in result.stdout
    assert "other errors" not in result.stdout


def test_the_readme_lists_what_a_schema_cannot_check():
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    for reason in BEYOND_A_SCHEMA:
        assert reason.split(":")[0] in readme, reason
