"""A non-editable install works, with third-party plugins installed beside it.

The development checkout is an editable install, which can hide packaging mistakes: a data file
missing from the wheel, a package left out of ``[tool.setuptools] packages``, an entry point that
only resolves from the checkout. These tests build real wheels of bt-assembly, of the example
plugin (``examples/bt-assembly-example-plugin``) and of a deliberately broken plugin package
(``tests/fixtures/broken_plugin``), install them into fresh virtual environments, and drive the
installed ``bt-assembly`` console script from a directory outside the checkout.

The heavy dependencies (py_trees, numpy, torch, ...) are not reinstalled: each temporary
environment gets a ``.pth`` file naming the development environment's site-packages. A
directory added by a ``.pth`` line is only appended to ``sys.path``; its own ``.pth`` files (the
editable install's finder among them) are not processed, and ``importlib.metadata`` keeps the
first distribution of a name on ``sys.path``, so the wheel installed in the temporary
environment is the bt-assembly that runs. ``test_installed_package_is_the_wheel`` checks this.

Every environment is built once per module and is never modified by a test, so the tests do not
depend on their order. Sources are copied before building so that no ``build/`` or
``*.egg-info`` folder is written into the checkout (and no stale one is packaged).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

import bt_assembly

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "bt-assembly-example-plugin"
COUNT_TREE = EXAMPLE / "trees" / "count.yaml"
BROKEN = REPO / "tests" / "fixtures" / "broken_plugin"
# the built-in plugins, as pyproject.toml declares them (so this list cannot drift)
BUILTIN = tuple(tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
                ["entry-points"]["bt_assembly.plugins"])
THIRD_PARTY = ("example", "broken_example", "import_error_example")

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("pip") is None or importlib.util.find_spec("setuptools") is None,
    reason="building and installing wheels needs pip and setuptools in the test environment",
)

#: Left out when copying a source tree to build it: environments, caches, build outputs.
_IGNORED_AT_TOP = {".venv", ".git", "build", "dist", "runs", "data"}
_IGNORED_ANYWHERE = {"__pycache__", ".pytest_cache", ".ruff_cache", ".hypothesis"}


def _run(command: list[str], *, cwd: Path, env: dict[str, str] | None = None,
         timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout, check=False)


def _checked(result: subprocess.CompletedProcess[str]) -> subprocess.CompletedProcess[str]:
    assert result.returncode == 0, (
        f"{' '.join(result.args)} exited {result.returncode}\n"
        f"--- stdout\n{result.stdout}\n--- stderr\n{result.stderr}"
    )
    return result


def _base_env() -> dict[str, str]:
    """The environment for child processes: no plugin selection, no user site, no PYTHONPATH."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("BT_ASSEMBLY_PLUGINS", "PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env.update(PYTHONNOUSERSITE="1", PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_NO_INPUT="1")
    return env


def _clean_copy(source: Path, destination: Path) -> Path:
    def ignore(folder: str, names: list[str]) -> set[str]:
        top = Path(folder) == source
        return {n for n in names if n in _IGNORED_ANYWHERE or n.endswith(".egg-info")
                or (top and n in _IGNORED_AT_TOP)}

    shutil.copytree(source, destination, ignore=ignore)
    return destination


def _build_wheel(source: Path, work: Path) -> Path:
    """Build a wheel of ``source`` from a clean copy of it; return the wheel's path."""
    out = work / "wheel"
    copy = _clean_copy(source, work / "src")
    _checked(_run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                   "--no-index", "-w", str(out), str(copy)], cwd=work, env=_base_env()))
    wheels = list(out.glob("*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


@dataclass
class InstalledEnv:
    """A temporary virtual environment with some wheels installed."""

    root: Path
    cwd: Path

    @property
    def python(self) -> Path:
        return self.root / "bin" / "python"

    def cli(self, *args: str, plugins: str | None = None) -> subprocess.CompletedProcess[str]:
        """Run the environment's ``bt-assembly`` console script from outside the checkout."""
        env = _base_env()
        if plugins is not None:
            env["BT_ASSEMBLY_PLUGINS"] = plugins
        return _run([str(self.root / "bin" / "bt-assembly"), *args], cwd=self.cwd, env=env,
                    timeout=120)

    def ok(self, *args: str, plugins: str | None = None) -> str:
        """Run the CLI, check it exits 0 and printed no traceback; return its stdout."""
        result = _checked(self.cli(*args, plugins=plugins))
        assert "Traceback" not in result.stderr, result.stderr
        return result.stdout

    def plugins(self, plugins: str | None = None) -> dict[str, dict[str, Any]]:
        return {p["name"]: p for p in json.loads(self.ok("plugins", "--json", plugins=plugins))}

    def nodes(self) -> dict[str, dict[str, Any]]:
        return {n["name"]: n for n in json.loads(self.ok("nodes", "--json"))}

    def probe(self, code: str) -> Any:
        """Run ``code`` (which prints JSON) with the environment's interpreter."""
        return json.loads(_checked(_run([str(self.python), "-c", code], cwd=self.cwd,
                                        env=_base_env())).stdout)


def _make_env(root: Path, wheels: list[Path]) -> InstalledEnv:
    # a venv of the interpreter behind the development environment, so that the compiled
    # dependencies made visible below match it; without pip (seconds faster): the outer pip
    # installs into it with --python
    base = getattr(sys, "_base_executable", sys.executable)
    _checked(_run([base, "-m", "venv", "--without-pip", str(root)], cwd=root.parent))
    python = root / "bin" / "python"
    where = "import sysconfig; print(sysconfig.get_path('purelib'))"
    site_packages = Path(_checked(_run([str(python), "-c", where], cwd=root.parent,
                                       env=_base_env())).stdout.strip())
    outer = dict.fromkeys([sysconfig.get_path("purelib"), sysconfig.get_path("platlib")])
    (site_packages / "_bt_assembly_test_dependencies.pth").write_text(
        "".join(f"{path}\n" for path in outer), encoding="utf-8")
    _checked(_run([sys.executable, "-m", "pip", "--python", str(python),
                   "install", "--no-deps", "--no-index", *map(str, wheels)],
                  cwd=root.parent, env=_base_env()))
    cwd = root.parent / "cwd"
    cwd.mkdir(exist_ok=True)
    return InstalledEnv(root=root, cwd=cwd)


@pytest.fixture(scope="module")
def wheels(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    work = tmp_path_factory.mktemp("wheels")
    built = {}
    for label, source in (("bt-assembly", REPO), ("example", EXAMPLE), ("broken", BROKEN)):
        (work / label).mkdir()
        built[label] = _build_wheel(source, work / label)
    return built


@pytest.fixture(scope="module")
def base_env(tmp_path_factory, wheels) -> InstalledEnv:
    """bt-assembly alone."""
    return _make_env(tmp_path_factory.mktemp("base") / "venv", [wheels["bt-assembly"]])


@pytest.fixture(scope="module")
def example_env(tmp_path_factory, wheels) -> InstalledEnv:
    """bt-assembly and the example plugin."""
    return _make_env(tmp_path_factory.mktemp("example") / "venv",
                     [wheels["bt-assembly"], wheels["example"]])


@pytest.fixture(scope="module")
def broken_env(tmp_path_factory, wheels) -> InstalledEnv:
    """bt-assembly, the example plugin and the broken fixture plugins."""
    return _make_env(tmp_path_factory.mktemp("broken") / "venv",
                     [wheels["bt-assembly"], wheels["example"], wheels["broken"]])


# -- bt-assembly alone ---------------------------------------------------------------------

_PROBE = """
import importlib.metadata, importlib.resources, json, sys
import bt_assembly, bt_assembly.builtin_plugins.core
dist = importlib.metadata.distribution("bt-assembly")
eps = importlib.metadata.entry_points(group="bt_assembly.plugins")
print(json.dumps({
    "module": bt_assembly.__file__,
    "core": bt_assembly.builtin_plugins.core.__file__,
    "trees": str(importlib.resources.files("bt_assembly.trees")),
    "dist": str(dist.locate_file("")),
    "direct_url": dist.read_text("direct_url.json"),
    "entry_points": {ep.name: str(ep.dist.locate_file("")) for ep in eps},
    "editable_finders": [repr(f) for f in sys.meta_path if "editable" in repr(f).lower()],
}))
"""


def test_installed_package_is_the_wheel(base_env):
    found = base_env.probe(_PROBE)
    root = base_env.root.resolve()
    for what in ("module", "core", "trees", "dist"):
        path = Path(found[what]).resolve()
        assert path.is_relative_to(root), f"{what} resolves to {path}, not inside {root}"
        assert not path.is_relative_to(REPO), f"{what} resolves into the checkout: {path}"
    assert found["editable_finders"] == []
    direct_url = json.loads(found["direct_url"] or "{}")
    assert not direct_url.get("dir_info", {}).get("editable"), direct_url
    # the entry points come from the installed wheel's metadata, not the checkout's
    assert set(found["entry_points"]) == set(BUILTIN)
    for name, location in found["entry_points"].items():
        assert Path(location).resolve().is_relative_to(root), (name, location)


def test_plugins_lists_the_builtins(base_env):
    plugins = base_env.plugins()
    assert set(plugins) == set(BUILTIN)
    for name in BUILTIN:
        assert plugins[name]["status"] == "ok", plugins[name]
        assert plugins[name]["distribution"] == "bt-assembly"
        assert plugins[name]["version"] == bt_assembly.__version__
        assert plugins[name]["module"] == f"bt_assembly.builtin_plugins.{name}"
    assert "sequence" in plugins["core"]["provides"]["nodes"]
    assert plugins["observers"]["provides"] == {"observers": ["jsonl"]}
    text = base_env.ok("plugins")
    assert f"core  (bt-assembly {bt_assembly.__version__})  ok" in text


def test_builtin_tree_by_name(base_env):
    assert base_env.ok("validate", "demo").startswith("demo: ok (")
    assert base_env.ok("validate", "builtin:demo").startswith("builtin:demo: ok (")
    out = base_env.ok("run", "demo", "--quiet")
    # the tree came from the installed package, not from the checkout
    first = out.splitlines()[0]
    assert first.startswith("tree 'demo' from "), first
    shown = Path(first.removeprefix("tree 'demo' from ").split(" (seed")[0])
    assert shown.resolve().is_relative_to(base_env.root.resolve()), first
    assert "outcome: SUCCESS" in out


def test_unknown_builtin_tree_is_a_usage_error(base_env):
    result = base_env.cli("validate", "dmeo")
    assert result.returncode == 2
    assert "no built-in tree 'dmeo' (did you mean 'demo'?)" in result.stderr
    assert "Traceback" not in result.stderr


def test_nodes_json(base_env):
    nodes = base_env.nodes()
    for name in ("sequence", "selector", "retry", "wait", "log", "set_blackboard"):
        assert nodes[name]["plugin"] == "core", nodes[name]
    assert nodes["wait"]["kind"] == "leaf"
    assert {p["name"] for p in nodes["wait"]["params"]} == {"ticks", "seconds"}
    assert "count_up" not in nodes


def test_log_and_replay(base_env):
    log = base_env.cwd / "demo.jsonl"
    base_env.ok("run", "demo", "--quiet", "--log", str(log))
    assert "outcome: SUCCESS" in base_env.ok("replay", str(log), "--quiet")


# -- with the example plugin -----------------------------------------------------------------


def test_example_plugin_is_listed(example_env):
    plugins = example_env.plugins()
    assert set(plugins) == {*BUILTIN, "example"}
    example = plugins["example"]
    assert example["status"] == "ok", example
    assert example["distribution"] == "bt-assembly-example-plugin"
    assert example["version"] == "0.1.0"
    assert example["module"] == "bt_assembly_example"
    assert example["provides"] == {"nodes": ["count_up"]}
    found = example_env.probe("import bt_assembly_example, json; "
                              "print(json.dumps(bt_assembly_example.__file__))")
    assert Path(found).resolve().is_relative_to(example_env.root.resolve()), found


def test_example_node_is_documented(example_env):
    count_up = example_env.nodes()["count_up"]
    assert count_up["plugin"] == "example"
    assert count_up["kind"] == "leaf"
    assert count_up["summary"].startswith("Add one to a blackboard counter")
    params = {p["name"]: p for p in count_up["params"]}
    assert set(params) == {"key", "target"}
    assert params["key"]["required"] and params["key"]["type"] == "str"
    assert params["target"]["type"] == "int" and params["target"]["default"] == 3
    assert [k["key"] for k in count_up["writes"]] == ["<value of 'key'>"]


def test_example_tree_validates_and_runs(example_env):
    assert "ok (" in example_env.ok("validate", str(COUNT_TREE))
    out = example_env.ok("run", str(COUNT_TREE), "--quiet")
    assert "counted to 3" in out
    assert "outcome: SUCCESS after 3 ticks" in out


def test_builtin_selection_hides_the_example(example_env):
    plugins = example_env.plugins(plugins="builtin")
    assert plugins["example"]["status"] == "disabled"
    assert plugins["example"]["provides"] == {}
    assert all(plugins[name]["status"] == "ok" for name in BUILTIN)
    result = example_env.cli("validate", str(COUNT_TREE), plugins="builtin")
    assert result.returncode == 2
    assert "unknown node type 'count_up'" in result.stderr
    # --plugins on the command line wins over the environment variable
    assert "counted to 3" in example_env.ok("--plugins", "builtin,example", "run",
                                            str(COUNT_TREE), "--quiet", plugins="builtin")


# -- with broken plugins installed too -------------------------------------------------------


def test_broken_plugins_are_reported(broken_env):
    plugins = broken_env.plugins()
    assert set(plugins) == {*BUILTIN, *THIRD_PARTY}
    broken = plugins["broken_example"]
    assert broken["status"] == "broken"
    assert broken["distribution"] == "bt-assembly-broken-fixture"
    assert "node 'not_a_behaviour'" in broken["error"]
    assert "expected a bt_assembly.Behaviour subclass or a NodeType" in broken["error"]
    assert broken["provides"] == {}
    failed = plugins["import_error_example"]
    assert failed["status"] == "broken"
    assert failed["error"].startswith("import failed: ImportError: ")
    assert "a_missing_dependency" in failed["error"]
    for name in (*BUILTIN, "example"):
        assert plugins[name]["status"] == "ok", plugins[name]
    text = broken_env.ok("plugins")
    assert "broken_example  (bt-assembly-broken-fixture 0.1.0)  broken" in text
    assert "    error: import failed: ImportError: " in text


def test_broken_plugin_registers_nothing(broken_env):
    nodes = broken_env.nodes()
    assert "half_registered" not in nodes
    assert "not_a_behaviour" not in nodes
    assert nodes["count_up"]["plugin"] == "example"


def test_everything_else_still_works(broken_env):
    assert "outcome: SUCCESS" in broken_env.ok("run", "demo", "--quiet")
    assert "ok (" in broken_env.ok("validate", "demo", str(COUNT_TREE))
    assert "counted to 3" in broken_env.ok("run", str(COUNT_TREE), "--quiet")


def test_builtin_selection_disables_third_party_plugins(broken_env):
    plugins = broken_env.plugins(plugins="builtin")
    for name in THIRD_PARTY:
        assert plugins[name]["status"] == "disabled", plugins[name]
        assert plugins[name]["error"] == ""
    for name in BUILTIN:
        assert plugins[name]["status"] == "ok"
    assert "outcome: SUCCESS" in broken_env.ok("run", "demo", "--quiet", plugins="builtin")
    chosen = broken_env.plugins(plugins="builtin,example")
    assert chosen["example"]["status"] == "ok"
    assert chosen["broken_example"]["status"] == "disabled"


def test_unknown_plugin_selection_is_a_usage_error(broken_env):
    result = broken_env.cli("plugins", plugins="builtin,exampel")
    assert result.returncode == 2
    assert "names unknown plugin 'exampel' (did you mean 'example'?)" in result.stderr
    assert "Traceback" not in result.stderr
