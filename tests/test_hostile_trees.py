"""Hostile tree files (issue 16): what the loader reads, where includes may reach, what its
messages quote, and the bounds on durations, the tick period and the grip force.

- The tree file and its includes are read as regular files only, at most MAX_TREE_BYTES:
  ``/dev/zero`` was read without bound, a FIFO hung the loader.
- An include must resolve (symlinks followed) inside the tree's folder or the built-in trees
  unless allowed; a file that is no tree document is reported without quoting it: ``include:
  /etc/shadow`` printed ``unknown top-level key 'root:*:...'``.
- ``wait``/``timeout`` seconds are at most MAX_DURATION_S (1e308 overflowed at run time),
  ``tick_period_s`` from 1 ms to 1 s (3000 s ran 1.5 M physics steps a tick), and a tree may
  lower the scene's grip force limit, never raise it past the 20 N ceiling.
"""

from __future__ import annotations

import dataclasses
import os
import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from bt_assembly import files
from bt_assembly.cli import main
from bt_assembly.errors import TreeError, UsageError
from bt_assembly.resources import trees_dir
from bt_assembly.runner import Runner
from bt_assembly.sim.world import GRIP_FORCE_CEILING_N, AssemblyWorld
from bt_assembly.tree import yaml_source
from bt_assembly.tree.loader import INCLUDE_ANYWHERE_ENV, load_tree, load_tree_text
from bt_assembly.vocabulary.params import MAX_DURATION_S

from conftest import REPO, deadline

#: An /etc/shadow-like file: YAML reads each line ending in ':' as a mapping key.
SHADOW = "root:*:19000:0:99999:7:::\ndaemon:*:19000:0:99999:7:::\n"


def bounded_cli(*args: str, cwd: Path = REPO) -> subprocess.CompletedProcess:
    """``bt-assembly ARGS`` in a subprocess limited to 1 GiB of memory and 60 s, so that a
    reader without bound fails the test (MemoryError, timeout) instead of the machine."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))

    env = {**os.environ, "BT_ASSEMBLY_PLUGINS": "builtin"}
    env.pop(INCLUDE_ANYWHERE_ENV, None)
    return subprocess.run([sys.executable, "-m", "bt_assembly", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=60, preexec_fn=limit)


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def problems(error: pytest.ExceptionInfo) -> list[str]:
    return [str(d) for d in error.value.diagnostics]


# -- the main tree file and includes: regular files only, bounded -----------------------------


def test_the_loader_and_the_reader_share_one_size_limit():
    assert yaml_source.MAX_BYTES == files.MAX_TREE_BYTES


def test_main_tree_dev_zero_is_one_line_at_1_1_via_the_cli():
    result = bounded_cli("validate", "/dev/zero")
    assert result.returncode == 2, result.stderr[-500:]
    assert result.stderr == "/dev/zero:1:1: cannot read tree file: not a regular file (a device)\n"


@pytest.mark.parametrize("kind", ["fifo", "directory"])
def test_main_tree_that_is_a_fifo_or_a_folder_is_a_diagnostic_at_1_1(registry, tmp_path, kind):
    path = tmp_path / "tree.yaml"
    os.mkfifo(path) if kind == "fifo" else path.mkdir()
    shown = "a FIFO" if kind == "fifo" else "a directory"
    with deadline(), pytest.raises(TreeError) as error:
        load_tree(path, registry)
    assert problems(error) == [f"{path}:1:1: cannot read tree file: not a regular file ({shown})"]


def test_main_tree_fifo_via_the_cli_exits_2_without_hanging(tmp_path, capsys):
    fifo = tmp_path / "t.yaml"
    os.mkfifo(fifo)
    with deadline():
        assert main(["validate", str(fifo)]) == 2
    err = capsys.readouterr().err
    assert err == f"{fifo}:1:1: cannot read tree file: not a regular file (a FIFO)\n"


def test_a_tree_file_over_the_limit_is_refused_at_1_1(registry, tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text("version: 1\nroot: success\n#" + "x" * files.MAX_TREE_BYTES + "\n")
    with pytest.raises(TreeError) as error:
        load_tree(path, registry)
    [problem] = problems(error)
    assert problem.startswith(f"{path}:1:1: cannot read tree file: larger than "
                              f"{files.MAX_TREE_BYTES} bytes")


@pytest.mark.parametrize("target, shown", [("/dev/zero", "a device"), ("fifo", "a FIFO"),
                                           ("folder", "a directory")])
def test_an_include_that_is_not_a_regular_file_is_refused(registry, tmp_path, target, shown):
    if target == "fifo":
        os.mkfifo(tmp_path / "fifo")
    elif target == "folder":
        (tmp_path / "folder").mkdir()
    tree = write(tmp_path / "t.yaml", f"version: 1\nroot: {{include: {target}}}\n")
    with deadline(), pytest.raises(TreeError) as error:
        load_tree(tree, registry, include_anywhere=True)
    assert problems(error) == [f"{tree}:2:17: cannot include '{target}': not a regular file "
                               f"({shown})"]


# -- includes: confined to the tree's folder and the built-in trees ---------------------------


def test_include_of_etc_passwd_is_refused_without_its_content(registry, tmp_path):
    tree = write(tmp_path / "t.yaml", "version: 1\nroot: {include: /etc/passwd}\n")
    with pytest.raises(TreeError) as error:
        load_tree(tree, registry)
    [problem] = problems(error)
    assert problem.startswith(f"{tree}:2:17: cannot include '/etc/passwd': it is outside "
                              f"'{tmp_path.resolve()}'")
    assert problem.endswith(f"; set {INCLUDE_ANYWHERE_ENV}=1 to allow it")
    assert "root:" not in problem


def test_include_of_a_sibling_below_and_a_builtin_tree_still_works(registry, tmp_path):
    write(tmp_path / "lib.yaml", "version: 1\nsubtrees: {ok: success}\nroot: success\n")
    write(tmp_path / "sub" / "deeper.yaml", "version: 1\nroot: {include: ../lib.yaml}\n")
    tree = write(tmp_path / "t.yaml", f"""\
        version: 1
        root:
          sequence:
            memory: true
            children:
              - include: lib.yaml
              - include: {{file: lib.yaml, subtree: ok}}
              - include: sub/deeper.yaml
              - include: {trees_dir() / "demo.yaml"}
        """)
    spec = load_tree(tree, registry)
    assert len(spec.root.children["children"]) == 4
    assert any(f.endswith("demo.yaml") for f in spec.files)


def test_a_builtin_tree_is_included_by_name_from_anywhere(registry, tmp_path):
    tree = write(tmp_path / "t.yaml", "version: 1\nroot: {include: builtin:demo}\n")
    spec = load_tree(tree, registry)
    assert spec.files[1].endswith("demo.yaml")
    escape = write(tmp_path / "e.yaml", "version: 1\nroot: {include: builtin:../../x}\n")
    with pytest.raises(TreeError) as error:
        load_tree(escape, registry)
    assert "cannot include 'builtin:../../x': it is outside" in problems(error)[0]


def test_dot_dot_escape_is_refused(registry, tmp_path):
    write(tmp_path / "lib.yaml", "version: 1\nroot: success\n")
    tree = write(tmp_path / "project" / "t.yaml", "version: 1\nroot: {include: ../lib.yaml}\n")
    with pytest.raises(TreeError) as error:
        load_tree(tree, registry)
    assert "cannot include '../lib.yaml': it is outside" in problems(error)[0]


def test_an_included_file_cannot_escape_either(registry, tmp_path):
    write(tmp_path / "outside.yaml", "version: 1\nroot: success\n")
    write(tmp_path / "project" / "sub" / "lib.yaml",
          "version: 1\nroot: {include: ../../outside.yaml}\n")
    tree = write(tmp_path / "project" / "t.yaml", "version: 1\nroot: {include: sub/lib.yaml}\n")
    with pytest.raises(TreeError) as error:
        load_tree(tree, registry)
    assert "cannot include '../../outside.yaml': it is outside" in problems(error)[0]


def test_symlink_escape_is_refused(registry, tmp_path):
    write(tmp_path / "secret" / "lib.yaml", "version: 1\nroot: success\n")
    (tmp_path / "project").mkdir()
    (tmp_path / "project" / "lib.yaml").symlink_to(tmp_path / "secret" / "lib.yaml")
    (tmp_path / "project" / "linked").symlink_to(tmp_path / "secret", target_is_directory=True)
    for name in ("lib.yaml", "linked/lib.yaml"):
        tree = write(tmp_path / "project" / "t.yaml", f"version: 1\nroot: {{include: {name}}}\n")
        with pytest.raises(TreeError) as error:
            load_tree(tree, registry)
        assert f"cannot include '{name}': it is outside" in problems(error)[0]


def test_the_environment_and_the_api_allow_includes_anywhere(registry, tmp_path, monkeypatch,
                                                              capsys):
    write(tmp_path / "lib.yaml", "version: 1\nroot: success\n")
    tree = write(tmp_path / "project" / "t.yaml", "version: 1\nroot: {include: ../lib.yaml}\n")
    monkeypatch.delenv(INCLUDE_ANYWHERE_ENV, raising=False)
    assert load_tree(tree, registry, include_anywhere=True).root.type == "success"
    assert main(["validate", str(tree)]) == 2
    monkeypatch.setenv(INCLUDE_ANYWHERE_ENV, "1")
    assert load_tree(tree, registry).root.type == "success"
    assert main(["validate", str(tree)]) == 0
    assert f"{tree}: ok (1 nodes)" in capsys.readouterr().out
    with pytest.raises(TreeError):  # the argument wins over the environment
        load_tree(tree, registry, include_anywhere=False)


def test_a_non_tree_include_is_named_without_quoting_it(registry, tmp_path):
    write(tmp_path / "shadow", SHADOW)
    tree = write(tmp_path / "t.yaml", "version: 1\nroot: {include: shadow}\n")
    with pytest.raises(TreeError) as error:
        load_tree(tree, registry)
    [problem] = problems(error)
    assert problem.startswith(f"{tmp_path / 'shadow'}:1:1: not a bt-assembly tree file")
    assert "root:" not in problem and "19000" not in problem and "daemon" not in problem


@pytest.mark.parametrize("text", [SHADOW, "root:*:1:2:::\nroot:*:1:2:::\n",
                                  "a: !!python/name:os.system x\n"])
def test_a_main_file_that_is_no_tree_is_named_without_quoting_it(tmp_path, capsys, text):
    path = write(tmp_path / "notes.txt", text)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:1:1: not a bt-assembly tree file")
    assert err.count("\n") == 1
    assert "19000" not in err and "*:1:2" not in err and "os.system" not in err


# -- durations, the tick period, the grip force ------------------------------------------------


@pytest.mark.parametrize("node, where", [
    ("{wait: {seconds: 1.0e+308}}", "2:24"),
    ("{timeout: {seconds: 1.0e+308, child: success}}", "2:27"),
])
def test_durations_are_bounded(registry, node, where):
    with pytest.raises(TreeError) as error:
        load_tree_text(f"version: 1\nroot: {node}\n", registry, file="t.yaml")
    [problem] = problems(error)
    assert problem.startswith(f"t.yaml:{where}: parameter 'seconds' of ")
    assert f"must be <= {MAX_DURATION_S}" in problem


def test_a_duration_from_the_blackboard_is_bounded_too(registry):
    with pytest.raises(TreeError) as error:
        load_tree_text("version: 1\nblackboard: {d: 1.0e+308}\nroot: {wait: {seconds: '{d}'}}\n",
                       registry, file="t.yaml")
    assert "blackboard key 'd' must be <= 86400.0" in problems(error)[0]


def test_a_day_long_wait_is_accepted(registry):
    spec = load_tree_text("version: 1\ntick_period_s: 0.001\nroot: {wait: {seconds: 86400}}\n",
                          registry, file="t.yaml")
    assert spec.root.params["seconds"] == 86400


@pytest.mark.parametrize("period, shown", [("3000", "3000"), ("1.5", "1.5"),
                                           ("0.0005", "0.0005"), ("1.0e-300", "1e-300")])
def test_the_tick_period_is_bounded(registry, period, shown):
    with pytest.raises(TreeError) as error:
        load_tree_text(f"version: 1\ntick_period_s: {period}\nroot: success\n", registry,
                       file="t.yaml")
    assert problems(error) == [f"t.yaml:2:16: 'tick_period_s' expects a positive float from "
                               f"0.001 to 1 s, got {shown}"]


def test_the_runner_refuses_a_tick_period_out_of_bounds_set_in_code(registry):
    spec = load_tree_text("version: 1\ntick_period_s: 1\nroot: success\n", registry)
    assert Runner(spec, registry).spec.tick_period_s == 1.0
    with pytest.raises(UsageError, match=r"tick_period_s must be from 0\.001 to 1 s, got 3000$"):
        Runner(dataclasses.replace(spec, tick_period_s=3000), registry)


def test_a_tree_may_lower_the_grip_ceiling_but_not_raise_it(registry):
    def scene(force: float) -> str:
        return (f"version: 1\nscene:\n  name: assembly\n  params: {{max_grip_force_n: {force}}}\n"
                "root: success\n")

    assert load_tree_text(scene(12.5), registry).scene.params["max_grip_force_n"] == 12.5
    with pytest.raises(TreeError) as error:
        load_tree_text(scene(25.0), registry, file="t.yaml")
    assert problems(error) == ["t.yaml:4:30: parameter 'max_grip_force_n' of scene 'assembly' "
                               "must be <= 20.0, got 25.0"]


def test_the_grip_ceiling_is_the_scenes_and_the_readmes_20_n():
    assert GRIP_FORCE_CEILING_N == 20.0
    declared = {p.name: p for p in AssemblyWorld.PARAMS}["max_grip_force_n"]
    assert declared.maximum == declared.default == GRIP_FORCE_CEILING_N
    readme = " ".join((REPO / "README.md").read_text(encoding="utf-8").split())
    assert "(20 N per jaw, for the paper's brittle in-situ materials: a ceiling a tree may " \
        "lower, never raise" in readme
    with pytest.raises(UsageError, match="max_grip_force_n"):
        AssemblyWorld(max_grip_force_n=25.0)
