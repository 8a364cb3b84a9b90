"""The world contract: scenes checked at registration, the faulted view implementing every
member by name, one clock, and a run that closes its world and logs the same on every run."""

from __future__ import annotations

import json
import types
from typing import ClassVar

import pytest

from bt_assembly import hookimpl, load_registry, load_tree, load_tree_text
from bt_assembly.errors import UsageError
from bt_assembly.faults.injector import INTERCEPTED, FaultyWorld
from bt_assembly.resources import resolve_tree
from bt_assembly.runner import Runner
from bt_assembly.sim.world import AssemblyWorld
from bt_assembly.tree.builder import Substitution
from bt_assembly.world_contract import (
    WORLD_METHODS,
    AssemblyScene,
    TaskWorld,
    World,
    members,
)

from conftest import Recorder


class HalfScene:
    """A scene that cannot be stepped or closed."""

    PARAMS = None

    def reset(self, seed):
        pass


class ClosingScene:
    """A complete minimal scene that remembers every instance and whether it was closed."""

    PARAMS = None
    made: ClassVar[list[ClosingScene]] = []

    def __init__(self, **_):
        self.closed = False
        ClosingScene.made.append(self)

    def reset(self, seed):
        pass

    def step(self, period_s):
        pass

    def close(self):
        self.closed = True


def scenes(registrations: dict) -> object:
    def hook(register):
        for name, factory in registrations.items():
            register(name, factory)

    return types.SimpleNamespace(bt_assembly_register_scenes=hookimpl(hook))


def test_the_minimal_world_is_reset_step_close():
    assert WORLD_METHODS == ("reset", "step", "close")
    assert set(WORLD_METHODS) <= set(members(TaskWorld))


def test_a_scene_lacking_world_methods_is_a_broken_plugin_naming_them():
    registry = load_registry("builtin", extra=[("half", scenes({"half": HalfScene}))])
    info = registry.plugins["half"]
    assert info.status == "broken"
    assert info.error == "scenes 'half': 'HalfScene' lacks step, close required by the protocol"
    assert "half" not in registry.names("scenes")
    assert registry.plugins["scenes"].status == "ok"  # the built-in scene is unaffected


def test_a_complete_scene_registers():
    registry = load_registry("builtin", extra=[("closing", scenes({"closing": ClosingScene}))])
    assert registry.plugins["closing"].status == "ok"
    assert isinstance(ClosingScene(), World)


def test_the_faulted_view_declares_every_member_of_the_contract_by_name():
    assert not hasattr(FaultyWorld, "__getattr__")
    declared = set(vars(FaultyWorld))
    missing = [m for m in members(AssemblyScene) if m not in declared]
    assert missing == []
    assert set(INTERCEPTED) <= set(members(AssemblyScene))
    for name in INTERCEPTED:  # overridden, not passed through
        assert "not faulted" not in (getattr(FaultyWorld, name).__doc__ or ""), name


def test_the_assembly_scene_and_its_faulted_view_implement_the_contract():
    world = AssemblyWorld(randomize=False)
    try:
        world.reset(0)
        assert isinstance(world, AssemblyScene)
        injector = types.SimpleNamespace(update=lambda w: None, sample=lambda t, v: (t, v),
                                         frame=lambda f: f, active=[])
        faulty = FaultyWorld(world, injector)
        assert isinstance(faulty, AssemblyScene)
        assert faulty.unfaulted is world
        assert faulty.arm is world.arm and faulty.params is world.params
        with pytest.raises(AttributeError):
            faulty.model  # noqa: B018 - not in the contract: not reachable through the view
    finally:
        world.close()


def test_the_world_clock_equals_the_tree_clock_every_tick(registry):
    spec = load_tree(resolve_tree("assembly_oracle"), registry)
    runner = Runner(spec, registry, seed=1)
    runner.start()
    world, clock = runner.context.world, runner.context.clock
    try:
        assert world.time_s == clock.time_s == 0.0
        for _ in range(100):
            runner.tick()
            assert abs(world.time_s - clock.time_s) < 1e-9
    finally:
        runner.close()


def test_run_closes_the_world_when_the_start_fails():
    registry = load_registry("builtin", extra=[("closing", scenes({"closing": ClosingScene}))])
    spec = load_tree_text("version: 1\nscene: closing\nroot: success\n", registry)
    runner = Runner(spec, registry, substitutions=[Substitution("no/such/node", "success")])
    ClosingScene.made.clear()
    with pytest.raises(UsageError):
        runner.run(10)
    [world] = ClosingScene.made
    assert world.closed and runner.context.world is None


def test_two_runs_of_one_seed_record_the_same_ticks(registry):
    def records():
        recorder = Recorder()
        spec = load_tree(resolve_tree("assembly_oracle"), registry)
        Runner(spec, registry, seed=1, observers=[recorder]).run(max_ticks=90)
        return [json.dumps(r, sort_keys=True) for r in recorder.records]

    first = records()
    assert any('"detection"' in line for line in first)  # past detect_blocks
    assert records() == first
