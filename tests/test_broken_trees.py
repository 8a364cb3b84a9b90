"""Every file in ``tests/broken/`` is an invalid tree that must be rejected with located messages.

Each case declares what it expects in comment lines at its top:

- ``# expect: TEXT`` (first line, repeatable): a substring that must appear in the messages.
- ``# at: LINE:COL``: where the message holding the first expected substring must point.
- ``# also: PATH``: another file (relative to the case) whose messages belong to this case, for
  problems that are reported inside an included file.
- ``# xfail: REASON``: a known loader bug; the case is expected to fail (strictly) until fixed.

The command line is run once for all ordinary cases (one process per case is slow) and its
output split by file name; cases with ``also`` or ``xfail`` run in a process of their own, so
an included file's messages are attributed unambiguously and a crash cannot hide the messages
of later files. The same cases are then loaded in-process to check the raised
:class:`~bt_assembly.errors.TreeError` itself.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from bt_assembly import load_registry, load_tree
from bt_assembly.errors import TreeError

REPO = Path(__file__).resolve().parents[1]
BROKEN = Path(__file__).resolve().parent / "broken"
_DIRECTIVE = re.compile(r"^#\s*(expect|at|also|xfail):\s*(.*?)\s*$")
_LOCATED = re.compile(r"^(?P<file>.+?):(?P<line>\d+):(?P<column>\d+): (?P<message>.*)$")


@dataclass(frozen=True)
class Case:
    """One broken tree file and what it declares."""

    path: Path
    shown: str  # the path relative to the checkout, as given to the CLI and shown in messages
    expects: tuple[str, ...]
    at: tuple[int, int] | None
    also: tuple[str, ...]  # other files (shown form) whose messages belong to this case
    xfail: str | None
    first_line: str

    @property
    def isolated(self) -> bool:
        return bool(self.also) or self.xfail is not None

    @property
    def files(self) -> tuple[str, ...]:
        return (self.shown, *self.also)


def _shown(path: Path) -> str:
    return path.resolve().relative_to(REPO).as_posix()


def read_case(path: Path) -> Case:
    # decoded leniently: one case is deliberately not UTF-8 (its header is plain ASCII)
    lines = path.read_bytes().decode("utf-8", errors="replace").splitlines()
    directives: dict[str, list[str]] = {"expect": [], "at": [], "also": [], "xfail": []}
    for line in lines:
        if not line.startswith("#"):
            break
        match = _DIRECTIVE.match(line)
        if match:
            directives[match.group(1)].append(match.group(2))
    at = None
    if directives["at"]:
        line_text, column_text = directives["at"][0].split(":")
        at = (int(line_text), int(column_text))
    return Case(
        path=path,
        shown=_shown(path),
        expects=tuple(directives["expect"]),
        at=at,
        also=tuple(_shown(path.parent / other) for other in directives["also"]),
        xfail=directives["xfail"][0] if directives["xfail"] else None,
        first_line=lines[0] if lines else "",
    )


CASES = [read_case(path) for path in sorted(BROKEN.glob("*.yaml"))]


def _params(cases: list[Case]) -> list:
    params = []
    for case in cases:
        marks = [pytest.mark.xfail(strict=True, reason=case.xfail)] if case.xfail else []
        params.append(pytest.param(case, id=case.path.stem, marks=marks))
    return params


def run_cli(*args: str) -> subprocess.CompletedProcess:
    environment = {**os.environ, "BT_ASSEMBLY_PLUGINS": "builtin"}
    return subprocess.run([sys.executable, "-m", "bt_assembly", *args], capture_output=True,
                          text=True, env=environment, cwd=REPO, timeout=120)


def check_messages(case: Case, lines: list[str]) -> None:
    """The assertions shared by the subprocess and the in-process tests."""
    assert lines, f"{case.shown}: no messages at all"
    located = []
    for line in lines:
        match = _LOCATED.match(line)
        assert match, f"not a FILE:LINE:COL: message: {line!r}"
        assert match.group("file") in case.files, f"message for an unexpected file: {line!r}"
        line_number, column = int(match.group("line")), int(match.group("column"))
        assert line_number >= 1 and column >= 1, line
        located.append((line_number, column, line))
    text = "\n".join(lines)
    assert "Traceback" not in text
    for expected in case.expects:
        assert expected in text, f"expected {expected!r} in:\n{text}"
    if case.at is not None:
        first = next(item for item in located if case.expects[0] in item[2])
        assert first[:2] == case.at, f"expected at {case.at}: {first[2]}"


# -- the cases themselves ----------------------------------------------------------------------


def test_there_are_enough_cases():
    assert len(CASES) >= 20
    assert len([c for c in CASES if c.xfail is None]) >= 24


@pytest.mark.parametrize("case", CASES, ids=[c.path.stem for c in CASES])
def test_case_declares_what_it_expects(case):
    assert re.match(r"^\d\d_[a-z0-9_]+\.yaml$", case.path.name), case.path.name
    assert case.first_line.startswith("# expect: "), "the first line must be '# expect: ...'"
    assert all(case.expects)
    for other in case.also:
        assert (REPO / other).is_file(), other


def test_helper_files_are_not_cases():
    helpers = sorted((BROKEN / "includes").glob("*.yaml"))
    assert helpers, "the include cases need their helper files"
    shown = {c.shown for c in CASES}
    assert not shown & {_shown(h) for h in helpers}


# -- through the command line ------------------------------------------------------------------


@pytest.fixture(scope="module")
def batch():
    """One ``validate`` run over every ordinary case; stderr lines grouped by file."""
    cases = [c for c in CASES if not c.isolated]
    process = run_cli("validate", *[c.shown for c in cases])
    by_file: dict[str | None, list[str]] = {c.shown: [] for c in cases}
    for line in process.stderr.splitlines():
        owner = next((c.shown for c in cases if line.startswith(c.shown + ":")), None)
        by_file.setdefault(owner, []).append(line)
    return process, by_file


def test_batch_run_rejects_every_file_without_a_traceback(batch):
    process, by_file = batch
    assert process.returncode == 2
    assert "Traceback" not in process.stderr
    assert process.stdout == "", "some broken file validated as ok"
    assert None not in by_file, f"messages for no known case: {by_file.get(None)}"


@pytest.mark.parametrize("case", _params(CASES))
def test_cli_reports_the_problem(case, batch):
    if case.isolated:
        process = run_cli("validate", case.shown)
        assert process.returncode == 2, process.stdout + process.stderr
        assert process.stdout == ""
        assert "Traceback" not in process.stderr, process.stderr
        lines = process.stderr.splitlines()
    else:
        lines = batch[1][case.shown]
    check_messages(case, lines)


# -- in process --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def builtin_registry():
    return load_registry("builtin")


@pytest.mark.parametrize("case", _params(CASES))
def test_load_tree_raises_tree_error(case, builtin_registry, monkeypatch):
    monkeypatch.chdir(REPO)  # included files are named relative to the working directory
    with pytest.raises(TreeError) as raised:
        load_tree(case.shown, builtin_registry)
    diagnostics = raised.value.diagnostics
    assert diagnostics == sorted(set(diagnostics))
    assert str(raised.value) == "\n".join(str(d) for d in diagnostics)
    check_messages(case, [str(d) for d in diagnostics])


def test_several_problems_are_all_reported(builtin_registry, monkeypatch):
    monkeypatch.chdir(REPO)
    case = next(c for c in CASES if "several_problems" in c.path.name)
    assert len(case.expects) >= 5
    with pytest.raises(TreeError) as raised:
        load_tree(case.shown, builtin_registry)
    assert len(raised.value.diagnostics) >= len(case.expects)
    for expected in case.expects:
        assert sum(expected in d.message for d in raised.value.diagnostics) == 1, expected
