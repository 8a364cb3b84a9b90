"""The plugin registry, in process: what a plugin may register, and how a bad one is contained.

Plugins here are small objects whose hooks are decorated with ``bt_assembly.hookimpl`` and
passed to ``load_registry("builtin", extra=[(name, plugin)])``; the built-ins load from their
entry points as usual. ``tests/test_install.py`` covers plugins installed as distributions.
"""

from __future__ import annotations

import importlib.util
import re
import types
from pathlib import Path
from typing import Any

import pytest
from py_trees.common import Status

from bt_assembly import Behaviour, Key, Param, Runner, hookimpl, load_registry, load_tree_text
from bt_assembly.errors import BtAssemblyError, TreeError, UsageError
from bt_assembly.plugins import ENV_VAR, KINDS
from bt_assembly.vocabulary.catalogue import NodeKind

REPO = Path(__file__).resolve().parents[1]
EXAMPLE_MODULE = REPO / "examples" / "bt-assembly-example-plugin" / "bt_assembly_example"



def third_party(registry, kind):
    """Names of ``kind`` registered by the test's own plugins (not bt-assembly's built-ins)."""
    builtin = {n for n in registry.names(kind)
               if registry.plugins[registry.get(kind, n).plugin].distribution == "bt-assembly"}
    return sorted(set(registry.names(kind)) - builtin)

def plugin(registrations: dict[str, Any], kind: str = "nodes") -> object:
    """A plugin whose ``kind`` hook registers ``registrations`` (name -> factory), in order."""

    def hook(register):
        for name, factory in registrations.items():
            register(name, factory)

    return types.SimpleNamespace(**{KINDS[kind]: hookimpl(hook)})


def load(*plugins: tuple[str, object]):
    return load_registry("builtin", extra=plugins)


def assert_broken(registry, name: str, *fragments: str) -> str:
    info = registry.plugins[name]
    assert info.status == "broken", info
    for fragment in fragments:
        assert fragment in info.error, info.error
    assert info.provides == {}
    assert not registry.manager.has_plugin(name)
    return info.error


def assert_builtins_intact(registry) -> None:
    for name in ("core", "observers"):
        assert registry.plugins[name].status == "ok", registry.plugins[name]
    assert registry.catalogue["sequence"].plugin == "core"
    assert registry.names("observers") == ["jsonl"]


class Tally(Behaviour):
    """Add one to a blackboard key on every tick; succeed when it reaches ``until``.

    - RUNNING before, SUCCESS from then on.
    """

    PARAMS = (
        Param("key", "str", "The key counted in.", blackboard=False),
        Param("until", "int", "The count that succeeds.", default=2, minimum=1),
    )
    WRITES = (Key.named_by("key", "The count."),)

    def update(self) -> Status:
        key = self.params["key"]
        count = (self.blackboard.get(key) if self.blackboard.exists(key) else 0) + 1
        self.blackboard.set(key, count, overwrite=True)
        return Status.SUCCESS if count >= self.param("until") else Status.RUNNING


TALLY_TREE = """\
version: 1
blackboard: {n: 0}
root:
  sequence:
    memory: true
    children:
      - tally: {key: n, until: 3}
      - check_blackboard: {key: n, op: "==", value: 3}
"""


class FakeSlipDetector:
    """A complete slip detector (every protocol method), with declared parameters."""

    PARAMS = (
        Param("window_size", "int", "Samples per window.", default=20, minimum=1),
        Param("threshold", "float", "Slip probability threshold.", default=0.5, minimum=0.0,
              maximum=1.0),
    )

    def __init__(self, window_size: int = 20, threshold: float = 0.5):
        self.window_size = window_size
        self.threshold = threshold

    def fit(self, windows, labels): ...

    def predict_proba(self, windows): ...

    def reset(self): ...

    def update(self, force_n): ...

    def save(self, path): ...

    @classmethod
    def load(cls, path): ...


class HalfSlipDetector:
    """A slip detector that forgot most of the protocol."""

    def fit(self, windows, labels): ...

    def predict_proba(self, windows): ...


class FakeBlockDetector:
    def detect(self, frame):
        return []


# -- the built-ins --------------------------------------------------------------------------


def test_builtins_load_from_their_entry_points():
    registry = load()
    assert_builtins_intact(registry)
    for name in ("core", "observers"):
        assert registry.plugins[name].distribution == "bt-assembly"
        assert registry.plugins[name].module == f"bt_assembly.builtin_plugins.{name}"


# -- node types -------------------------------------------------------------------------------


def test_valid_leaf_is_registered_and_runs():
    registry = load(("tallies", plugin({"tally": Tally})))
    info = registry.plugins["tallies"]
    assert (info.status, info.error, info.provides) == ("ok", "", {"nodes": ["tally"]})
    assert info.distribution == ""  # shown as "in-process" by `bt-assembly plugins`
    node_type = registry.catalogue["tally"]
    assert (node_type.kind, node_type.plugin) == (NodeKind.LEAF, "tallies")
    assert node_type.summary == Tally.__doc__.splitlines()[0]
    assert [p.name for p in node_type.params] == ["key", "until"]
    assert registry.get("nodes", "tally").plugin == "tallies"
    result = Runner(load_tree_text(TALLY_TREE, registry), registry).run(max_ticks=10)
    assert (result.outcome, result.ticks) == ("SUCCESS", 3)
    assert_builtins_intact(registry)


def test_node_type_is_renamed_and_attributed():
    sequence = load().catalogue["sequence"]
    registry = load(("mine", plugin({"my_sequence": sequence})))
    registered = registry.catalogue["my_sequence"]
    assert (registered.name, registered.plugin, registered.kind) == (
        "my_sequence", "mine", NodeKind.COMPOSITE)
    assert registry.catalogue["sequence"].plugin == "core"


def test_example_plugin_in_process():
    spec = importlib.util.spec_from_file_location("bt_assembly_example",
                                                  EXAMPLE_MODULE / "__init__.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    registry = load(("example", module))
    assert registry.plugins["example"].provides == {"nodes": ["count_up"]}
    tree = REPO / "examples" / "bt-assembly-example-plugin" / "trees" / "count.yaml"
    text = tree.read_text(encoding="utf-8")
    result = Runner(load_tree_text(text, registry, file=str(tree)), registry).run(max_ticks=10)
    assert (result.outcome, result.ticks) == ("SUCCESS", 3)


def test_duplicate_node_name_across_plugins():
    registry = load(("first", plugin({"tally": Tally})), ("second", plugin({"tally": Tally})))
    assert registry.plugins["first"].status == "ok"
    assert_broken(registry, "second", "nodes name 'tally' is already registered by plugin "
                  "'first'")
    assert registry.catalogue["tally"].plugin == "first"


def test_duplicate_of_a_builtin_node_name():
    registry = load(("shadow", plugin({"tally": Tally, "success": Tally})))
    assert_broken(registry, "shadow", "'success' is already registered by plugin 'core'")
    assert "tally" not in registry.catalogue  # withdrawn with the plugin
    assert registry.catalogue["success"].plugin == "core"


def test_duplicate_within_one_plugin():
    hooks = types.SimpleNamespace(bt_assembly_register_nodes=hookimpl(
        lambda register: (register("tally", Tally), register("tally", Tally))))
    registry = load(("twice", hooks))
    assert_broken(registry, "twice", "'tally' is already registered by plugin 'twice'")
    assert "tally" not in registry.catalogue


@pytest.mark.parametrize("name", ["Tally", "has-dash", "1st", "", "with space", "ünï", 42, None])
def test_invalid_node_name(name):
    registry = load(("badname", plugin({name: Tally})))
    assert_broken(registry, "badname", "invalid nodes name", "lower_case letters, digits and '_'")
    assert_builtins_intact(registry)


@pytest.mark.parametrize("factory", [
    object(),
    FakeBlockDetector,  # a class, not a Behaviour
    lambda **params: None,
    Status,
])
def test_invalid_node_factory(factory):
    registry = load(("badfactory", plugin({"thing": factory})))
    assert_broken(registry, "badfactory",
                  "node 'thing': expected a bt_assembly.Behaviour subclass or a NodeType")
    assert "thing" not in registry.catalogue


def test_py_trees_behaviour_is_not_enough():
    import py_trees

    registry = load(("plain", plugin({"plain": py_trees.behaviours.Success})))
    assert_broken(registry, "plain", "expected a bt_assembly.Behaviour subclass")


# -- slip detectors, block detectors, observers -----------------------------------------------


def test_complete_slip_detector():
    registry = load(("slip", plugin({"fake": FakeSlipDetector}, kind="slip_detectors")))
    assert registry.plugins["slip"].status == "ok"
    assert registry.plugins["slip"].provides == {"slip_detectors": ["fake"]}
    assert third_party(registry, "slip_detectors") == ["fake"]
    registration = registry.get("slip_detectors", "fake")
    assert registration.factory is FakeSlipDetector
    assert [p.name for p in registration.params] == ["window_size", "threshold"]
    assert registration.summary.startswith("A complete slip detector")


def test_slip_detector_missing_methods():
    registry = load(("slip", plugin({"half": HalfSlipDetector}, kind="slip_detectors")))
    error = assert_broken(registry, "slip", "slip_detectors 'half'", "'HalfSlipDetector'",
                          "lacks reset, update, save, load required by the protocol")
    assert "fit" not in error and "predict_proba" not in error
    assert third_party(registry, "slip_detectors") == []


def test_block_detector():
    ok = load(("fake_vision", plugin({"fake_yolo": FakeBlockDetector}, kind="block_detectors")))
    assert ok.plugins["fake_vision"].status == "ok"
    assert third_party(ok, "block_detectors") == ["fake_yolo"]
    broken = load(("fake_vision", plugin({"blind": HalfSlipDetector}, kind="block_detectors")))
    assert_broken(broken, "fake_vision", "block_detectors 'blind'", "lacks detect")


def test_factory_must_be_callable():
    registry = load(("fake_vision", plugin({"eye": FakeBlockDetector()}, kind="block_detectors")))
    assert_broken(registry, "fake_vision", "block_detectors 'eye': factory", "is not callable")


def test_observer_missing_a_method():
    class NoEnd:
        def on_start(self, header): ...

        def on_tick(self, record): ...

    registry = load(("obs", plugin({"no_end": NoEnd}, kind="observers")))
    assert_broken(registry, "obs", "observers 'no_end'", "lacks on_end")
    assert registry.names("observers") == ["jsonl"]


def test_declared_params_must_be_params():
    class Sloppy(FakeSlipDetector):
        PARAMS = ("window_size",)

    registry = load(("slip", plugin({"sloppy": Sloppy}, kind="slip_detectors")))
    assert_broken(registry, "slip", "PARAMS must be a tuple of bt_assembly.Param")


def test_declared_params_must_be_taken_by_the_factory():
    class Drifted(FakeSlipDetector):
        PARAMS = (*FakeSlipDetector.PARAMS,
                  Param("thresh", "float", "Renamed in __init__, not here.", default=0.5))

    registry = load(("slip", plugin({"drifted": Drifted}, kind="slip_detectors")))
    assert_broken(registry, "slip", "slip_detectors 'drifted': PARAMS declares thresh, which "
                  "'Drifted' does not take as keyword arguments")

    class Open(Drifted):
        def __init__(self, **params):
            super().__init__()

    assert load(("slip", plugin({"open": Open}, kind="slip_detectors"))).plugins[
        "slip"].status == "ok"


# -- hooks that fail --------------------------------------------------------------------------


def test_a_broken_plugin_is_named_where_what_it_would_provide_is_missing():
    def explode(register):
        raise ImportError("No module named 'forcelib'")

    bad = types.SimpleNamespace(bt_assembly_register_nodes=hookimpl(explode))
    registry = load(("forces", bad))
    problems = [d.message for d in diagnostics(
        registry, "version: 1\nroot: {wait_for_force: {}}\n")]
    assert problems == ["unknown node type 'wait_for_force'; broken plugin that may provide "
                        "it: 'forces' (ImportError in bt_assembly_register_nodes while "
                        "registering: No module named 'forcelib') (bt-assembly plugins)"]
    with pytest.raises(UsageError, match="broken plugin that may provide it: 'forces'"):
        registry.get("slip_detectors", "force_drop")


def test_hook_that_raises_is_contained():
    def explode(register):
        register("tally", Tally)
        raise RuntimeError("boom\nsecond line")

    bad = types.SimpleNamespace(bt_assembly_register_nodes=hookimpl(explode))
    good = plugin({"fake": FakeSlipDetector}, kind="slip_detectors")
    registry = load(("bad", bad), ("good", good))
    error = assert_broken(registry, "bad",
                          "RuntimeError in bt_assembly_register_nodes while registering: boom")
    assert "\n" not in error  # one line per problem
    assert "tally" not in registry.catalogue
    assert registry.names("nodes") == load().names("nodes")
    assert registry.plugins["good"].status == "ok"
    assert third_party(registry, "slip_detectors") == ["fake"]
    assert_builtins_intact(registry)


def test_failure_in_a_later_hook_withdraws_the_earlier_ones():
    hooks = types.SimpleNamespace(
        bt_assembly_register_nodes=hookimpl(lambda register: register("tally", Tally)),
        bt_assembly_register_slip_detectors=hookimpl(
            lambda register: register("half", HalfSlipDetector)),
    )
    registry = load(("mixed", hooks))
    assert_broken(registry, "mixed", "slip_detectors 'half'")
    assert "tally" not in registry.catalogue
    assert third_party(registry, "slip_detectors") == []
    # the broken plugin's hooks are gone from the plugin manager too
    assert all(impl.plugin_name != "mixed"
               for hook in KINDS.values()
               for impl in getattr(registry.manager.hook, hook).get_hookimpls())


def test_hook_with_wrong_argument_name():
    hooks = types.SimpleNamespace(
        bt_assembly_register_nodes=hookimpl(lambda reg: reg("tally", Tally)))
    registry = load(("wrongarg", hooks))
    assert_broken(registry, "wrongarg", "invalid hook implementation",
                  "'bt_assembly_register_nodes'")
    assert "tally" not in registry.catalogue
    assert_builtins_intact(registry)


def test_hook_with_wrong_argument_name_says_which_argument():
    hooks = types.SimpleNamespace(
        bt_assembly_register_nodes=hookimpl(lambda reg: reg("tally", Tally)))
    assert "'reg'" in load(("wrongarg", hooks)).plugins["wrongarg"].error


def test_misspelled_hook_name():
    hooks = types.SimpleNamespace(
        bt_assembly_register_node=hookimpl(lambda register: register("tally", Tally)))
    registry = load(("typo", hooks))
    assert_broken(registry, "typo", "bt_assembly_register_node")


def test_hook_taking_no_register_argument_registers_nothing():
    hooks = types.SimpleNamespace(bt_assembly_register_nodes=hookimpl(lambda: None))
    registry = load(("quiet", hooks))
    assert (registry.plugins["quiet"].status, registry.plugins["quiet"].provides) == ("ok", {})


def test_in_process_plugin_named_like_an_installed_one():
    registry = load(("core", plugin({"tally": Tally})))
    assert registry.manager.has_plugin("core")
    assert registry.catalogue["sequence"].plugin == "core"
    assert registry.plugins["core"].status == "ok"


def test_leaf_with_invalid_params_is_broken():
    class Sloppy(Behaviour):
        """Declares its parameters wrongly."""

        PARAMS = ("key",)

    registry = load(("sloppy", plugin({"sloppy": Sloppy})))
    assert registry.plugins["sloppy"].status == "broken"


# -- a tree file's plugin choices, validated against the factory's PARAMS ----------------------


@pytest.fixture(scope="module")
def slip_registry():
    class NeedsModel(FakeSlipDetector):
        """A slip detector with a required parameter."""

        PARAMS = (Param("model", "str", "Path of the trained model."),)

        def __init__(self, model: str):
            super().__init__()
            self.model = model

    class Undeclared(FakeSlipDetector):
        """Declares no PARAMS: anything goes through to the factory."""

        PARAMS = None

        def __init__(self, **params):
            super().__init__()
            self.params = params

    return load(("slip", plugin({"fake": FakeSlipDetector, "needs_model": NeedsModel,
                                 "undeclared": Undeclared}, kind="slip_detectors")),
                ("fake_vision", plugin({"fake_yolo": FakeBlockDetector}, kind="block_detectors")))


def tree_with(plugins_yaml: str) -> str:
    return f"version: 1\nplugins:\n{plugins_yaml}root: success\n"


def diagnostics(registry, text: str) -> list:
    with pytest.raises(TreeError) as caught:
        load_tree_text(text, registry, file="t.yaml")
    return caught.value.diagnostics


def test_plugin_choice_with_defaults_filled_in(slip_registry):
    text = tree_with("  slip_detector: {name: fake, params: {threshold: 0.7}}\n"
                     "  vision: fake_yolo\n")
    spec = load_tree_text(text, slip_registry)
    (choice,) = spec.plugins["slip_detector"]
    assert (choice.kind, choice.name) == ("slip_detectors", "fake")
    assert choice.params == {"window_size": 20, "threshold": 0.7}
    assert spec.plugins["vision"][0].name == "fake_yolo"
    runner = Runner(spec, slip_registry)
    runner.start()
    detector = runner.context.services["slip_detector"]
    assert isinstance(detector, FakeSlipDetector)
    assert (detector.window_size, detector.threshold) == (20, 0.7)


def test_plugin_choice_unknown_param(slip_registry):
    text = tree_with("  slip_detector:\n    name: fake\n    params:\n      threshhold: 0.7\n")
    (problem,) = diagnostics(slip_registry, text)
    assert problem.message == ("unknown parameter 'threshhold' for slip_detector 'fake' "
                               "(did you mean 'threshold'?); its parameters: window_size, "
                               "threshold")
    assert (problem.file, problem.line) == ("t.yaml", 6)


@pytest.mark.parametrize(("params", "message"), [
    ("{window_size: '20'}", "parameter 'window_size' of slip_detector 'fake' expects int, "
                            "got str '20'"),
    ("{window_size: 2.5}", "parameter 'window_size' of slip_detector 'fake' expects int"),
    ("{threshold: true}", "parameter 'threshold' of slip_detector 'fake' expects float, got bool"),
    ("{threshold: 1.5}", "parameter 'threshold' of slip_detector 'fake' must be <= 1.0, got 1.5"),
    ("{window_size: 0}", "parameter 'window_size' of slip_detector 'fake' must be >= 1, got 0"),
])
def test_plugin_choice_wrong_value(slip_registry, params, message):
    text = tree_with(f"  slip_detector: {{name: fake, params: {params}}}\n")
    (problem,) = diagnostics(slip_registry, text)
    assert problem.message.startswith(message), problem.message


def test_plugin_choice_missing_required_param(slip_registry):
    (problem,) = diagnostics(slip_registry, tree_with("  slip_detector: needs_model\n"))
    assert problem.message == "missing required parameter 'model' for slip_detector 'needs_model'"


def test_plugin_choice_every_problem_at_once(slip_registry):
    text = tree_with("  slip_detector: {name: fake, params: {windowsize: 3, threshold: x},"
                     " extra: 1}\n")
    messages = sorted(d.message for d in diagnostics(slip_registry, text))
    assert len(messages) == 3, messages
    assert any("unknown key 'extra'" in m for m in messages)
    assert any("unknown parameter 'windowsize'" in m for m in messages)
    assert any("'threshold' of slip_detector 'fake' expects float" in m for m in messages)


def test_plugin_choice_unknown_plugin(slip_registry):
    (problem,) = diagnostics(slip_registry, tree_with("  slip_detector: faek\n"))
    assert problem.message.startswith("slip_detector: unknown slip detector 'faek' "
                                      "(did you mean 'fake'?); available: ")
    assert {"fake", "needs_model"} <= set(problem.message.split("available: ")[1].split(", "))


def test_plugin_choice_without_declared_params_passes_them_through(slip_registry):
    text = tree_with("  slip_detector: {name: undeclared, params: {anything: [1, 2]}}\n")
    spec = load_tree_text(text, slip_registry)
    assert spec.plugins["slip_detector"][0].params == {"anything": [1, 2]}


# -- choosing which plugins load --------------------------------------------------------------


def test_unknown_name_in_the_selection():
    with pytest.raises(UsageError) as caught:
        load_registry("builtin,cores")
    message = str(caught.value)
    assert "the plugin selection names unknown plugin 'cores' (did you mean 'core'?)" in message
    assert re.search(r"available: builtin, core, faults, observers(, \w+)*$", message), message
    assert isinstance(caught.value, BtAssemblyError) and caught.value.exit_code == 2


def test_misspelled_builtin_in_the_selection():
    with pytest.raises(UsageError, match=r"'bultin' \(did you mean 'builtin'\?\)"):
        load_registry("bultin")


def test_unknown_name_in_the_environment_variable(monkeypatch):
    monkeypatch.setenv(ENV_VAR, "core, nope")
    with pytest.raises(UsageError, match=f"^{ENV_VAR} names unknown plugin 'nope'"):
        load_registry()


def test_selection_disables_the_others(monkeypatch):
    monkeypatch.setenv(ENV_VAR, " core , ")
    registry = load_registry()
    assert registry.plugins["core"].status == "ok"
    assert registry.plugins["observers"].status == "disabled"
    assert registry.names("observers") == []
    assert "sequence" in registry.catalogue


@pytest.mark.parametrize("spec", ["", "all", "builtin", "core,observers"])
def test_selection_of_everything(monkeypatch, spec):
    monkeypatch.delenv(ENV_VAR, raising=False)
    registry = load_registry(spec)
    assert_builtins_intact(registry)


def test_in_process_plugins_are_not_filtered():
    registry = load_registry("core", extra=[("tallies", plugin({"tally": Tally}))])
    assert registry.plugins["tallies"].status == "ok"
    assert "tally" in registry.catalogue
