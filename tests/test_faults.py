"""Fault injection from the tree file (bt_assembly.faults): the ``faults:`` section's
validation, each fault type's effect, and each safe reaction (the slip guard's sensor faults,
a contained plugin exception, a world that raises, the grip force limit)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly import load_tree_text
from bt_assembly.errors import TreeError
from bt_assembly.faults import InjectedFault
from bt_assembly.faults.camera import CameraBlack, CameraMissing, CameraUnavailable, DepthHoles
from bt_assembly.faults.sensor import LoadCellDrift, LoadCellNoise
from bt_assembly.protocols import CameraFrame
from bt_assembly.runner import WORLD_PATH, Runner

from conftest import ClockedCell, Recorder

PERIOD_S = 0.05


def guard_tree(faults: str, readings=(2.0,) * 200, scene_params: str = "") -> str:
    return f"""
version: 1
scene: {{name: clocked_cell, params: {{readings: {list(readings)}{scene_params}}}}}
plugins: {{slip_detector: {{name: below, params: {{limit: -1.0}}}}}}  # never slips
blackboard: {{grasp_settled: true}}
faults:
{faults}
root:
  slip_guard: {{settle_ticks: 0}}
"""


def run_guard(registry, faults: str, max_ticks: int = 120, **tree):
    spec = load_tree_text(guard_tree(faults, **tree), registry, file="faults.yaml")
    recorder = Recorder()
    result = Runner(spec, registry, observers=[recorder]).run(max_ticks)
    ticks = [r for r in recorder.records if r.get("type") == "tick"]
    events = [e for r in ticks for e in r["events"]]
    return result, events, recorder.records


# -- the faults: section --------------------------------------------------------------------


def test_faults_section_is_validated_and_filled_with_defaults(cell_registry):
    spec = load_tree_text(guard_tree("  - load_cell_stuck: {at_s: 1.0}\n  - tug: {when: "
                                     "grasp_settled}"), cell_registry, file="f.yaml")
    stuck, tug = spec.faults
    assert (stuck.name, stuck.params["at_s"], stuck.params["duration_s"]) == (
        "load_cell_stuck", 1.0, None)
    assert tug.params["force_n"] == 6.0 and tug.params["duration_s"] == 0.3
    assert spec.to_dict()["faults"][0] == {"load_cell_stuck": stuck.params}


@pytest.mark.parametrize("entry, message", [
    ("  - load_cell_stuk: {at_s: 1}", r"f.yaml:7:\d+: fault: unknown .*did you mean "
                                      r"'load_cell_stuck'"),
    ("  - load_cell_stuck: {}", r"f.yaml:7:\d+: fault .load_cell_stuck.: needs a start"),
    ("  - load_cell_stuck: {at_s: 1, when: grasp_settled}", r"give 'at_s' or 'when', not both"),
    ("  - load_cell_noise: {at_s: 1, std_n: -1}", r"f.yaml:7:\d+: parameter 'std_n' of fault"),
    ("  - tug: {at_s: 1, mass: 3}", r"unknown parameter 'mass' for fault 'tug'"),
    ("  - tug: {when: no_such_key}", r"unknown blackboard key 'no_such_key'"),
    ("  - tug: {at_s: 1, direction: [0, 0, 0]}", r"'direction' needs 3 components"),
    ("  - [tug]", r"a fault is one \{TYPE: \{params\}\} mapping"),
    ("  - tug: 3", r"fault 'tug' expects a mapping of parameters, got int"),
])
def test_bad_fault_entries_are_located_errors(cell_registry, entry, message):
    with pytest.raises(TreeError, match=message):
        load_tree_text(guard_tree(entry), cell_registry, file="f.yaml")


def test_faults_must_be_a_list(cell_registry):
    with pytest.raises(TreeError, match=r"'faults' is a list"):
        load_tree_text("version: 1\nfaults: {tug: {}}\nroot: success\n", cell_registry)


# -- load-cell faults and the slip guard's reactions ---------------------------------------


@pytest.mark.parametrize("fault, reason, at_s", [
    ("load_cell_dropout: {at_s: 1.0}", "no load-cell sample for 0.20 s (dropout)", 1.2),
    # the first faulted sample is the one after the fault's start (t = 1.05 s)
    ("load_cell_stuck: {at_s: 1.0}", "load cell stuck at", 1.05 + 9 * PERIOD_S),
    ("load_cell_spikes: {at_s: 1.0, duration_s: 0.05}", "load cell reads nan N", 1.05),
    ("load_cell_spikes: {at_s: 1.0, kind: inf}", "load cell reads inf N", 1.05),
    ("load_cell_spikes: {at_s: 1.0, kind: out_of_range}", "load cell reads 500.0 N", 1.05),
])
def test_invalid_stream_is_a_sensor_fault_never_no_slip(cell_registry, fault, reason, at_s):
    result, events, records = run_guard(cell_registry, f"  - {fault}")
    assert result.outcome == "FAILURE"
    kinds = [e["kind"] for e in events]
    assert kinds[0] == "fault_start" and "sensor_fault" in kinds and "slip" not in kinds
    (sensor,) = [e for e in events if e["kind"] == "sensor_fault"]
    assert reason in sensor["message"]
    assert sensor["time_s"] == pytest.approx(at_s)
    assert records[-1]["type"] == "end"  # the run ended cleanly, the log complete


def test_without_faults_the_same_stream_is_watched_to_the_tick_limit(cell_registry):
    result, events, _ = run_guard(cell_registry, "  - load_cell_noise: {at_s: 0, std_n: 0}")
    assert result.outcome == "TICK_LIMIT"
    assert [e["kind"] for e in events] == ["fault_start"]


def test_a_dropout_that_ends_in_time_is_ridden_out(cell_registry):
    result, events, _ = run_guard(cell_registry,
                                  "  - load_cell_dropout: {at_s: 1.0, duration_s: 0.1}")
    assert result.outcome == "TICK_LIMIT"
    assert [e["kind"] for e in events] == ["fault_start", "fault_end"]


def test_drift_and_noise_change_the_reading_reproducibly():
    drift = LoadCellDrift(at_s=0.0, rate_n_per_s=2.0)
    drift.start(None, {})
    assert drift.sample(10.0, 1.0) == (10.0, 1.0)
    assert drift.sample(10.5, 1.0) == (10.5, 2.0)
    noisy = [LoadCellNoise(at_s=0.0, std_n=0.1) for _ in range(2)]
    for fault in noisy:
        fault.rng = np.random.default_rng([7, 0])
    first, second = ([f.sample(t, 1.0)[1] for t in range(200)] for f in noisy)
    assert first == second
    assert 0.08 < np.std(first) < 0.12


def test_faulty_reading_is_what_the_log_records(cell_registry):
    _, _, records = run_guard(cell_registry, "  - load_cell_drift: {at_s: 0.5, rate_n_per_s: "
                                              "1.0}", max_ticks=30)
    ticks = [r for r in records if r.get("type") == "tick"]
    # the log's telemetry carries the reading the tree saw, and names the active fault
    assert [r["world"].get("faults") for r in ticks[:10]] == [None] * 10
    assert all(r["world"]["faults"] == ["faults/0:load_cell_drift"] for r in ticks[10:])
    assert ticks[14]["world"]["load_cell_n"] == pytest.approx(2.0 + 1.0 * (0.75 - 0.55), abs=0.006)
    spec = load_tree_text(guard_tree("  - load_cell_drift: {at_s: 0.5, rate_n_per_s: 1.0}"),
                          cell_registry)
    runner = Runner(spec, cell_registry)
    runner.start()
    for _ in range(20):
        record = runner.tick()
        assert record["world"]["load_cell_n"] == round(
            runner.context.world.load_cell_sample()[1], 5)
    t_s, reading = runner.context.world.load_cell_sample()
    # the drift counts from the first faulted sample, the one after the start (0.55 s)
    assert reading == pytest.approx(2.0 + 1.0 * (t_s - 0.55), abs=0.006)
    runner.close()


# -- contained exceptions -------------------------------------------------------------------


def test_plugin_that_raises_is_that_nodes_failure_with_its_path(cell_registry):
    result, events, records = run_guard(
        cell_registry, "  - plugin_raises: {at_s: 0.0, role: slip_detector, call: 3}")
    assert result.outcome == "FAILURE"
    (fault,) = [e for e in events if e["kind"] == "fault"]
    assert fault["node"] == "slip_guard"
    assert "InjectedFault: injected fault: slip_detector plugin's update() raised on call 3" \
        in fault["message"]
    # calls count from the fault's start, after the first tick (faults start before a step)
    assert fault["time_s"] == pytest.approx(3 * PERIOD_S)
    assert records[-1]["type"] == "end"


def test_world_that_raises_ends_the_run_with_failure_and_a_complete_log(cell_registry):
    spec = load_tree_text(guard_tree("  []", scene_params=", fail_at_s: 0.5"), cell_registry)
    recorder = Recorder()
    runner = Runner(spec, cell_registry, observers=[recorder])
    result = runner.run(100)
    assert result.outcome == "FAILURE" and result.ticks == 11
    (fault,) = [e for r in recorder.records if r.get("type") == "tick" for e in r["events"]]
    assert fault["node"] == WORLD_PATH and "RuntimeError: physics diverged" in fault["message"]
    assert recorder.records[-1] == {"type": "end", "outcome": "FAILURE", "ticks": 11,
                                    "time_s": pytest.approx(0.55), "faults": 1}


def test_faulty_plugin_forwards_everything_else(cell_registry):
    from bt_assembly.faults.injector import FaultInjector

    spec = load_tree_text(guard_tree("  - plugin_raises: {at_s: 0.0, role: vision}"),
                          cell_registry)

    class Vision:
        threshold = 0.5

        def detect(self, frame):
            return ["seen"]

    context = type("Context", (), {"record": lambda *a, **k: None})()
    injector = FaultInjector(spec.faults, cell_registry, 0, context)
    vision = injector.wrap_service("vision", Vision())
    assert injector.wrap_service("slip_detector", "untouched") == "untouched"
    assert vision.threshold == 0.5
    assert vision.detect(None) == ["seen"]  # not active yet
    injector.update(ClockedCell([1.0]))
    with pytest.raises(InjectedFault, match="call 1"):
        vision.detect(None)
    assert vision.detect(None) == ["seen"]  # count 1: the next call works


# -- camera faults --------------------------------------------------------------------------


def frame(height=4, width=6):
    return CameraFrame(rgb=np.full((height, width, 3), 200, np.uint8),
                       depth_m=np.full((height, width), 0.4, np.float32),
                       intrinsics=np.eye(3), world_from_camera=np.eye(4))


def test_camera_faults_change_frames_as_documented():
    black = CameraBlack(at_s=0.0).frame(frame())
    assert not black.rgb.any() and (black.depth_m == 0.4).all()
    with pytest.raises(CameraUnavailable):
        CameraMissing(at_s=0.0).frame(frame())
    holes = DepthHoles(at_s=0.0, fraction=0.5)
    holes.rng = np.random.default_rng(1)
    original = frame(100, 100)
    holed = holes.frame(original)
    assert 0.4 < (holed.depth_m == 0).mean() < 0.6
    assert (original.depth_m == 0.4).all()  # the world's frame is not modified
    assert not (DepthHoles(at_s=0.0).frame(frame()).depth_m).any()


DETECT_TREE = """
version: 1
scene: {{name: assembly, params: {{randomize: true}}}}
plugins: {{vision: {vision}}}
faults:
  - {fault}
root:
  selector:
    memory: true
    children:
      - detect_blocks: {{name: first_look, required: [black, blue]}}
      - detect_blocks: {{name: second_look, pose: [0.46, 0.0, 0.48], required: [black, blue]}}
"""


@pytest.mark.parametrize("vision, fault, reason", [
    ("oracle", "camera_missing: {at_s: 0.0, duration_s: 3.5}",
     "no camera frame: CameraUnavailable: camera frame missing (driver timeout)"),
    ("oracle", "plugin_raises: {at_s: 0.0, role: vision}",
     "vision plugin failed: InjectedFault: injected fault: vision plugin's detect() raised "
     "on call 1"),
    ("yolo_obb", "camera_black: {at_s: 0.0, duration_s: 3.5}",
     "no black or blue block found (found: none)"),
])
def test_vision_failure_fails_detect_with_its_reason_and_the_tree_looks_again(
        registry, vision, fault, reason):
    result, records = _run(registry, DETECT_TREE.format(vision=vision, fault=fault))
    assert result.outcome == "SUCCESS"
    failures = [e for r in records if r.get("type") == "tick" for e in r["events"]
                if e["kind"] == "failure"]
    assert [(e["node"], e["message"]) for e in failures] == [("selector/first_look", reason)]


def test_depth_full_of_holes_falls_back_to_the_table_plane(registry):
    result, records = _run(registry, DETECT_TREE.format(
        vision="yolo_obb", fault="depth_holes: {at_s: 0.0}"))
    assert result.outcome == "SUCCESS"
    (detection,) = [e for r in records if r.get("type") == "tick" for e in r["events"]
                    if e["kind"] == "detection"]
    # no valid depth anywhere: the pose comes from the table plane, with confidence 0.3 times
    # the detector's
    assert all(detection["data"]["blocks"][b]["confidence"] <= 0.3 for b in ("black", "blue"))


def _run(registry, text, max_ticks=400):
    spec = load_tree_text(text, registry, file="detect.yaml")
    recorder = Recorder()
    result = Runner(spec, registry, seed=2, observers=[recorder]).run(max_ticks)
    return result, recorder.records


# -- physical disturbances and the grip limit ----------------------------------------------


@pytest.fixture(scope="module")
def world():
    from bt_assembly.sim.world import AssemblyWorld

    scene = AssemblyWorld(max_grip_force_n=6.0)
    scene.reset(0)
    yield scene
    scene.close()


def test_tug_pushes_the_block_for_its_duration_then_lets_go(world):
    from bt_assembly.faults.physical import Tug

    tug = Tug(at_s=0.0, block="red", force_n=5.0)
    body = world.model.body("red").id
    message = tug.start(world, {"push_direction": [0.0, 1.0, 0.0]})
    assert message == "tugging red with 5 N along [-0.00, -1.00, 0.00]"
    assert world.data.xfrc_applied[body, :3] == pytest.approx([0.0, -5.0, 0.0])
    tug.stop(world)
    assert not world.data.xfrc_applied[body].any()
    assert Tug(at_s=0.0).start(world, {}) == "no block held: nothing to tug"


class _Fingers:
    """A world whose fingers hold ``held``, recording the external forces applied."""

    def __init__(self, held):
        self.held, self.forces = set(held), []

    def blocks_gripped(self):
        return set(self.held)

    def apply_external_force(self, body, force_n):
        self.forces.append((body, list(force_n)))


def test_a_tug_on_a_held_block_ends_when_the_block_leaves_the_fingers():
    from bt_assembly.faults.physical import Tug

    fingers = _Fingers({"black"})
    tug = Tug(at_s=0.0)
    tug.start(fingers, {"push_direction": [0.0, 1.0, 0.0]})
    assert not tug.finished(fingers)
    fingers.held.clear()  # released: the pull must not throw the free block
    assert tug.finished(fingers)
    held_on = Tug(at_s=0.0, while_held=False)
    held_on.start(_Fingers({"black"}), {})
    assert not held_on.finished(_Fingers(()))
    free = Tug(at_s=0.0, block="red")  # a block not held to begin with: its duration rules
    free.start(fingers, {})
    assert not free.finished(fingers)


def test_the_injector_stops_a_fault_that_finished_before_its_duration(cell_registry):
    from bt_assembly.faults.injector import FaultInjector
    from bt_assembly.tree.loader import load_tree_text

    spec = load_tree_text(guard_tree("  - tug: {at_s: 0.0, duration_s: 5.0}\n"), cell_registry)
    events = []
    context = type("Context", (), {"record": lambda self, *a, **k: events.append(a[1])})()
    injector = FaultInjector(spec.faults, cell_registry, seed=0, context=context)
    fingers = _Fingers({"black"})
    fingers.time_s = 0.0
    injector.update(fingers)
    fingers.time_s, fingers.held = 0.5, set()
    injector.update(fingers)
    assert events == ["fault_start", "fault_end"]
    assert fingers.forces[-1] == ("black", [0.0, 0.0, 0.0])


def test_heavy_mass_scales_and_restores_the_mass(world):
    from bt_assembly.faults.physical import HeavyMass

    before = world.heavy_mass_kg
    fault = HeavyMass(at_s=0.0, factor=1.5)
    fault.start(world, {})
    assert world.heavy_mass_kg == pytest.approx(1.5 * before)
    fault.stop(world)
    assert world.heavy_mass_kg == pytest.approx(before)


def test_grip_force_never_exceeds_the_scene_limit_whatever_the_tree_asks(registry):
    text = """
version: 1
scene: {name: assembly, params: {max_grip_force_n: 6.0}}
plugins: {vision: oracle}
root:
  sequence:
    memory: true
    children:
      - detect_blocks: {}
      - pick: {block: black, closure_m: 0.02, min_force_n: 0.5}
      - regrip: {closure_m: 0.02}
"""
    spec = load_tree_text(text, registry)
    runner = Runner(spec, registry, seed=1)
    runner.start()
    world = runner.context.world
    for _ in range(600):
        if runner.tick()["status"] != "RUNNING":
            break
    peak = world.peak_grip_force_n
    runner.close()
    assert 5.0 < peak <= 6.0  # a 20 mm closure squeezes about 13.5 N without the limit


def test_no_reading_means_nothing_is_faulted(cell_registry):
    from bt_assembly.faults.injector import FaultyWorld

    class Nothing:
        time_s = 0.0

        def load_cell_n(self):
            return math.nan

        def step(self, period_s):
            pass

    injector = type("Injector", (), {"update": lambda self, w: None,
                                     "sample": lambda self, t, v: (t, v)})()
    faulty = FaultyWorld(Nothing(), injector)
    faulty.step(0.05)
    assert math.isnan(faulty.load_cell_n())


def test_the_sample_buffer_holds_what_the_tree_saw():
    from bt_assembly.faults.injector import FaultyWorld

    cell = ClockedCell(readings=[float(k) for k in range(20)])

    class Offset:
        """Adds 100 N to every sample, and drops the sample of 0.25 s (a dropout)."""

        def update(self, world):
            pass

        def sample(self, t_s, value_n):
            return None if abs(t_s - 0.25) < 1e-9 else (t_s, value_n + 100.0)

    faulty = FaultyWorld(cell, Offset())
    for _ in range(8):
        faulty.step(PERIOD_S)
    history = faulty.load_cell_history(0.1)
    assert [round(t, 2) for t, _ in history] == [0.15, 0.2, 0.3, 0.35, 0.4]
    assert all(value >= 100.0 for _, value in history)
    assert history[-1] == faulty.load_cell_sample()


def test_the_assembly_world_buffers_its_20_hz_samples(world):
    for _ in range(10):
        world.step(PERIOD_S)
    history = world.load_cell_history(world.time_s - 0.3)
    stamps = [t for t, _ in history]
    assert len(history) == 6 and np.allclose(np.diff(stamps), 0.05)
    assert history[-1] == world.load_cell_sample()
