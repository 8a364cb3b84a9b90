"""The assembly task's leaves against the simulated world: detect_blocks, pick, mate, orient,
push, release, back_off, regrip, their failures and their preemption, and a task tree file.

Behaviours are driven here the way the runner drives them: tick the node, then step the world
by one 50 ms period. Success is always checked on the world's ground truth. Vision is a tiny
detector defined here that returns the true poses carried by the frame.
"""

from __future__ import annotations

import itertools
import math
import types
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from bt_assembly import hookimpl, load_registry, load_tree, load_tree_text
from bt_assembly.behaviours.clearance import (
    _assembly_footprint,
    _gap,
    heavy_face_point,
    plan_orientation,
    reachable_in_turn,
    turn_steps,
)
from bt_assembly.behaviours.gripper import GRIP_LEVELS, Pick, Regrip, Release
from bt_assembly.behaviours.motion import BackOff, Mate, Orient, Push
from bt_assembly.behaviours.perception import DetectBlocks
from bt_assembly.context import RunContext, SimClock
from bt_assembly.errors import TreeError
from bt_assembly.protocols import Detection
from bt_assembly.runner import Runner
from bt_assembly.sim.world import HEAVY_KEEP_OUT, AssemblyWorld

FIXTURES = Path(__file__).resolve().parent / "fixtures"
PERIOD_S = 0.05


class TruthDetector:
    """Returns every block's true pose (what an ``oracle`` detector does), minus ``drop``."""

    def __init__(self, drop: tuple[str, ...] = ()):
        self.drop = drop

    def detect(self, frame):
        assert frame.rgb.shape == (480, 640, 3) and frame.depth_m.shape == (480, 640)
        return [Detection(color, 0.99, pose=pose)
                for color, pose in frame.meta["true_blocks"].items() if color not in self.drop]


def _vision_plugin():
    def hook(register):
        register("test_truth", TruthDetector)

    return types.SimpleNamespace(bt_assembly_register_block_detectors=hookimpl(hook))


def true_blocks(world: AssemblyWorld) -> dict[str, dict[str, float]]:
    """The ``blocks`` blackboard value detect_blocks would write with perfect vision."""
    out = {}
    for color, pose in world.camera("wrist", 64, 48).meta["true_blocks"].items():
        x, y, z = pose.position_m
        out[color] = {"x": x, "y": y, "z": z, "yaw": pose.yaw_rad, "confidence": 1.0}
    return out


def bb(key: str) -> Any:
    return py_trees.blackboard.Blackboard.get(f"/{key}")


class Bench:
    """A world, a run context and a tick loop for single behaviours."""

    def __init__(self, seed: int = 1, detector: Any = None, **world_params: Any):
        py_trees.blackboard.Blackboard.clear()
        self.world = AssemblyWorld(**{"randomize": False, **world_params})
        self.world.reset(seed)
        services = {"vision": detector or TruthDetector()}
        self.context = RunContext(clock=SimClock(PERIOD_S), world=self.world, services=services)
        self.events: list = []

    def node(self, node_type: type, name: str | None = None, **params: Any):
        values = {p.name: p.default for p in node_type.PARAMS}
        values.update(params)
        name = name or node_type.__name__.lower()
        return node_type(name=name, params=values, context=self.context, path=name)

    def tick(self, node) -> Status:
        self.context.events.clear()
        node.tick_once()
        self.events.extend(self.context.events)
        self.world.step(PERIOD_S)
        self.context.clock.tick += 1
        return node.status

    def run(self, node, max_s: float = 60.0, watch: Any = None) -> Status:
        self.events = []
        for _ in range(round(max_s / PERIOD_S)):
            status = self.tick(node)
            if watch is not None:
                watch()
            if status != Status.RUNNING:
                return status
        raise AssertionError(f"{node.name} still RUNNING after {max_s} s")

    def step(self, seconds: float) -> None:
        for _ in range(round(seconds / PERIOD_S)):
            self.world.step(PERIOD_S)

    def tcp(self) -> np.ndarray:
        return self.world.tcp_pose()[0].copy()

    def close(self) -> None:
        self.world.close()


@pytest.fixture
def bench():
    made = []

    def make(**options):
        made.append(Bench(**options))
        return made[-1]

    yield make
    for b in made:
        b.close()


# -- one episode, step by step: the paper's sequence with the gentle grip ---------------------


@pytest.fixture(scope="module")
def episode():
    """Pick gentle, mate, orient, push (slips), release, back off, regrip firm, finish the push.

    Each step's measurements are kept under its name; the chain stops at the first failure.
    """
    b = Bench(seed=1)
    world = b.world
    py_trees.blackboard.Blackboard.set("/blocks", true_blocks(world))
    steps = [
        ("pick", b.node(Pick, block="black", grip="gentle")),
        ("mate", b.node(Mate, target="blue")),
        ("orient", b.node(Orient, direction=[0.0, 1.0])),
        ("push", b.node(Push, distance_m=0.11)),
        ("release", b.node(Release)),
        ("back_off", b.node(BackOff)),
        ("regrip", b.node(Regrip, grip="firm")),
        ("finish_push", b.node(Push, name="finish_push", contact_drop=0.05, distance_m=0.06)),
    ]
    results: dict[str, dict[str, Any]] = {}
    for name, node in steps:
        settled_trace: list[Any] = []

        def watch(trace=settled_trace):
            trace.append(py_trees.blackboard.Blackboard.storage.get("/grasp_settled"))

        before = {"tcp": b.tcp(), "heavy": world.heavy_displacement_m(),
                  "in_tcp": world.block_in_tcp("black"), "time": world.time_s}
        status = b.run(node, watch=watch)
        results[name] = {
            "status": status, "feedback": node.feedback_message, "events": list(b.events),
            "before": before, "settled": settled_trace,
            "bb": {k.lstrip("/"): v for k, v in py_trees.blackboard.Blackboard.storage.items()},
            "after": {"tcp": b.tcp(), "heavy": world.heavy_displacement_m(),
                      "in_tcp": world.block_in_tcp("black"), "time": world.time_s,
                      "force": world.load_cell_n(), "pads": world.blocks_between_pads(),
                      "latched": world.latched("black", "blue"),
                      "black": world.block_pose("black"), "blue": world.block_pose("blue")},
        }
        if status != Status.SUCCESS:
            break
    yield results
    b.close()


def step_of(episode, name: str) -> dict[str, Any]:
    if name not in episode:
        pytest.fail(f"the episode stopped before {name}: "
                    f"{ {k: (v['status'].name, v['feedback']) for k, v in episode.items()} }")
    result = episode[name]
    assert result["status"] == Status.SUCCESS, result["feedback"]
    return result


def test_pick_holds_the_block_with_the_gentle_grip(episode):
    pick = step_of(episode, "pick")["after"]
    assert "black" in pick["pads"]
    assert pick["black"].position_m[2] > 0.08  # lifted with the TCP (0.10 m)
    assert 3.0 < pick["force"] < 8.0
    board = episode["pick"]["bb"]
    assert board["held_block"] == "black" and board["grip_level"] == "gentle"
    assert board["grip_closure_m"] == GRIP_LEVELS["gentle"]
    # grasp_settled: False while the jaws close, True once settled (before the lift)
    trace = episode["pick"]["settled"]
    assert False in trace and trace[-1] is True
    assert trace.index(True) > trace.index(False)


def test_mate_latches_black_onto_blue(episode):
    mate = step_of(episode, "mate")
    assert mate["after"]["latched"]
    assert "latched" in mate["feedback"]


def test_orient_points_the_assembly_at_the_heavy_object(episode):
    after = step_of(episode, "orient")["after"]
    assert after["latched"]
    black, blue = np.array(after["black"].position_m[:2]), np.array(after["blue"].position_m[:2])
    axis = blue - black
    assert math.degrees(abs(math.atan2(axis[0], axis[1]))) < 5.0  # blue leads, along +y
    assert abs(blue[0] - 0.45) < 0.01  # lined up with the heavy object's centre


def test_gentle_push_slips_in_the_fingers(episode):
    push = step_of(episode, "push")
    slip = np.linalg.norm(push["after"]["in_tcp"] - push["before"]["in_tcp"])
    assert slip > 0.02
    assert push["after"]["heavy"] - push["before"]["heavy"] < 0.005
    assert push["bb"]["push_direction"] == [0.0, 1.0, 0.0]


def test_release_clears_the_pads(episode):
    release = step_of(episode, "release")
    assert release["after"]["pads"] == set()
    assert release["settled"] and not any(release["settled"])
    assert release["after"]["latched"]


def test_back_off_moves_8_cm_against_the_push_within_2_mm(episode):
    back_off = step_of(episode, "back_off")
    moved = back_off["after"]["tcp"] - back_off["before"]["tcp"]
    assert abs(np.linalg.norm(moved) - 0.08) < 0.002
    assert abs(moved[1] + 0.08) < 0.002 and abs(moved[0]) < 0.002 and abs(moved[2]) < 0.002
    assert back_off["after"]["pads"] == set()


def test_regrip_is_verified_by_the_load_cell(episode):
    regrip = step_of(episode, "regrip")
    assert regrip["after"]["force"] > 10.0
    assert "black" in regrip["after"]["pads"]
    assert regrip["bb"]["grip_level"] == "firm" and regrip["bb"]["grasp_settled"] is True
    assert regrip["settled"][0] is False and regrip["settled"][-1] is True


def test_finishing_push_feels_for_the_heavy_object_then_moves_it(episode):
    push = step_of(episode, "finish_push")
    assert push["after"]["heavy"] - push["before"]["heavy"] >= 0.05
    assert np.linalg.norm(push["after"]["in_tcp"] - push["before"]["in_tcp"]) < 0.01
    assert push["after"]["latched"] and "black" in push["after"]["pads"]
    assert push["feedback"].startswith("pushed; contact after")


def scripted_load_cell(world, readings):
    """Make ``world`` read ``readings(t)`` N (t: seconds since now) on its load cell."""
    start = world.time_s
    world.load_cell_n = lambda: readings(world.time_s - start)


def test_a_contact_push_stops_feeling_at_the_drop_and_pushes_its_distance_from_there(bench):
    b = bench()
    start = b.tcp()
    # 12 N relaxing by 2 % over the first second (not a contact), then a 10 % drop at 1.5 s
    scripted_load_cell(b.world, lambda t: 12.0 * (1 - 0.02 * min(t, 1.0)) * (
        0.9 if t >= 1.5 else 1.0))
    node = b.node(Push, direction=[1.0, 0.0], contact_drop=0.05, distance_m=0.03,
                  speed_m_s=0.05, max_approach_m=0.1)
    assert b.run(node) == Status.SUCCESS, node.feedback_message
    travelled = b.tcp()[0] - start[0]
    contact_mm = float(node.feedback_message.split("contact after ")[1].split(" mm")[0])
    assert 5 < contact_mm < 60  # stopped early, well short of 0.1 m
    assert travelled == pytest.approx(contact_mm / 1000 + 0.03, abs=0.003)
    assert np.allclose(bb("push_goal")[:2], b.tcp()[:2], atol=0.002)


def test_a_contact_push_that_feels_nothing_fails_with_the_reason(bench):
    b = bench()
    start = b.tcp()
    scripted_load_cell(b.world, lambda t: 12.0 * (1 - 0.03 * min(t, 2.0)))  # slow relaxation
    node = b.node(Push, direction=[1.0, 0.0], contact_drop=0.05, speed_m_s=0.05,
                  max_approach_m=0.04)
    assert b.run(node) == Status.FAILURE
    assert node.feedback_message == ("no contact felt within 0.04 m: the load cell never fell "
                                     "5% within 2 s")
    assert b.tcp()[0] - start[0] == pytest.approx(0.04, abs=0.002)


def test_a_contact_push_needs_a_valid_reading(bench):
    b = bench()  # nothing held: the load cell reads about 0 N
    node = b.node(Push, contact_drop=0.05)
    assert b.run(node) == Status.FAILURE
    assert node.feedback_message.startswith("no valid load-cell reading to feel for contact")


def scripted_lag(world, lag_m, along=(1.0, 0.0, 0.0)):
    """Make ``world``'s measured TCP trail its true pose by ``lag_m(t)`` m along ``along``
    (t: seconds since now): the arm meeting a resistance its servos give way to."""
    start, true_pose, along = world.time_s, world.tcp_pose, np.asarray(along)

    def tcp_pose():
        position, rotation = true_pose()
        return position - lag_m(world.time_s - start) * along, rotation

    world.tcp_pose = tcp_pose
    return true_pose


def test_a_stall_push_stops_feeling_when_the_tcp_lags_and_pushes_its_distance_from_there(
        bench):
    b = bench()
    start = b.tcp()
    # the TCP falls 4 mm behind its command over 0.5 s from 1 s on, as against the heavy
    # object; the load cell (nothing held: about 0 N) is not read
    true_pose = scripted_lag(b.world, lambda t: 0.004 * min(max(t - 1.0, 0.0) / 0.5, 1.0))
    node = b.node(Push, direction=[1.0, 0.0], contact_lag_m=0.002, distance_m=0.03,
                  speed_m_s=0.05, max_approach_m=0.1)
    assert b.run(node) == Status.SUCCESS, node.feedback_message
    travelled = true_pose()[0][0] - start[0]
    contact_mm = float(node.feedback_message.split("contact after ")[1].split(" mm")[0])
    assert 5 < contact_mm < 60  # stopped early, well short of 0.1 m
    assert travelled == pytest.approx(contact_mm / 1000 + 0.03, abs=0.003)


def test_a_stall_push_feels_no_lag_across_the_push_nor_a_lead(bench):
    b = bench()
    # 4 mm sideways and a TCP 4 mm ahead of its command are no stall along the push
    scripted_lag(b.world, lambda t: 0.004 if t > 1.0 else 0.0, along=(0.0, 1.0, 0.0))
    node = b.node(Push, direction=[1.0, 0.0], contact_lag_m=0.002, speed_m_s=0.05,
                  max_approach_m=0.04)
    assert b.run(node) == Status.FAILURE
    b = bench()
    scripted_lag(b.world, lambda t: -0.004 if t > 1.0 else 0.0)
    node = b.node(Push, direction=[1.0, 0.0], contact_lag_m=0.002, speed_m_s=0.05,
                  max_approach_m=0.04)
    assert b.run(node) == Status.FAILURE
    assert node.feedback_message.startswith("no contact felt within 0.04 m")


def test_a_free_stall_push_feels_nothing_and_fails_with_the_largest_lag(bench):
    b = bench()
    start = b.tcp()
    node = b.node(Push, direction=[1.0, 0.0], contact_lag_m=0.002, speed_m_s=0.05,
                  max_approach_m=0.04)
    assert b.run(node) == Status.FAILURE
    message = node.feedback_message
    assert message.startswith("no contact felt within 0.04 m: the TCP never lagged its "
                              "command by 2.0 mm (at most "), message
    # the servos' own tracking error in free motion is well under the threshold
    assert float(message.split("at most ")[1].split(" mm")[0]) < 1.0
    assert b.tcp()[0] - start[0] == pytest.approx(0.04, abs=0.002)


def stall_then(after):
    """A lag that builds to 4 mm over 0.1 s from 1 s on (contact), then ``after(t)`` more."""
    return lambda t: 0.004 * min(max(t - 1.0, 0.0) / 0.1, 1.0) + (after(t) if t > 1.1 else 0.0)


def test_a_push_whose_lag_holds_still_after_contact_pushed_the_object(bench):
    b = bench()
    scripted_lag(b.world, stall_then(lambda t: 0.0005 * math.sin(t)))  # a slow wander
    node = b.node(Push, direction=[1.0, 0.0], contact_lag_m=0.002, distance_m=0.06,
                  speed_m_s=0.03, max_lag_jitter_m=0.00023)
    assert b.run(node) == Status.SUCCESS, node.feedback_message


def test_a_push_whose_lag_jerks_after_contact_slid_in_the_fingers_and_fails(bench):
    b = bench()
    # stick-slip: the lag jumps 0.6 mm and back every other sample (20 Hz ticks)
    scripted_lag(b.world, stall_then(lambda t: 0.0006 * (round(t / 0.05) % 2)))
    node = b.node(Push, direction=[1.0, 0.0], contact_lag_m=0.002, distance_m=0.06,
                  speed_m_s=0.03, max_lag_jitter_m=0.00023)
    assert b.run(node) == Status.FAILURE
    message = node.feedback_message
    assert message.startswith("the block slid in the fingers instead of pushing: the arm's "
                              "lag jittered "), message
    assert "more than 0.23 mm; the heavy object needs a firmer grip" in message
    jitter_mm = float(message.split("jittered ")[1].split(" mm")[0])
    assert 0.4 < jitter_mm < 0.7
    # the same stream without the check is a push like any other
    b = bench()
    scripted_lag(b.world, stall_then(lambda t: 0.0006 * (round(t / 0.05) % 2)))
    node = b.node(Push, direction=[1.0, 0.0], contact_lag_m=0.002, distance_m=0.06,
                  speed_m_s=0.03)
    assert b.run(node) == Status.SUCCESS


def test_the_lag_jitter_check_needs_a_contact_cue(registry):
    text = """
version: 1
scene: {name: assembly}
root: {push: {max_lag_jitter_m: 0.0002}}
"""
    with pytest.raises(TreeError, match="'max_lag_jitter_m' watches the push after contact"):
        load_tree_text(text, registry, file="push.yaml")


# -- detect_blocks --------------------------------------------------------------------------


def test_detect_blocks_sees_all_four_from_the_observation_pose(bench):
    b = bench(seed=3)
    node = b.node(DetectBlocks, required=["black", "blue", "red", "green"])
    assert b.run(node) == Status.SUCCESS
    blocks = bb("blocks")
    truth = true_blocks(b.world)
    assert sorted(blocks) == ["black", "blue", "green", "red"]
    for color, pose in blocks.items():
        assert set(pose) == {"x", "y", "z", "yaw", "confidence"}
        assert all(type(v) is float for v in pose.values())
        assert math.hypot(pose["x"] - truth[color]["x"], pose["y"] - truth[color]["y"]) < 1e-4
    assert np.allclose(b.tcp(), [0.50, 0.0, 0.45], atol=0.002)
    [event] = [e for e in b.events if e.kind == "detection"]
    assert event.data["missing"] == [] and event.data["latency_s"] >= 0


def test_detect_blocks_fails_naming_the_missing_block(bench):
    b = bench(detector=TruthDetector(drop=("blue",)))
    node = b.node(DetectBlocks)
    assert b.run(node) == Status.FAILURE
    assert node.feedback_message.startswith("no blue block found")
    assert [e.kind for e in b.events if e.kind == "failure"] == ["failure"]
    assert "blue" not in bb("blocks") and "black" in bb("blocks")


def test_detect_blocks_without_a_vision_plugin_fails_with_a_reason(bench):
    b = bench()
    b.context.services.clear()
    node = b.node(DetectBlocks)
    assert b.run(node) == Status.FAILURE
    assert "no plugin for role 'vision'" in node.feedback_message
    assert "\n" not in node.feedback_message


# -- failures ----------------------------------------------------------------------------------


def test_mate_fails_when_the_magnets_do_not_latch(bench):
    b = bench()
    blocks = true_blocks(b.world)
    blue = blocks["blue"]
    # a wrong blue pose: 5 cm to the side of the true one, so the slide ends in free space
    blue["x"] -= 0.05 * math.sin(blue["yaw"])
    blue["y"] += 0.05 * math.cos(blue["yaw"])
    py_trees.blackboard.Blackboard.set("/blocks", blocks)
    assert b.run(b.node(Pick, grip="firm")) == Status.SUCCESS
    mate = b.node(Mate)
    assert b.run(mate) == Status.FAILURE
    assert mate.feedback_message.startswith("magnets did not latch")
    assert not b.world.latched("black", "blue")
    assert any(e.kind == "failure" and "magnets" in e.message for e in b.events)


def test_pick_fails_without_a_pose_and_regrip_fails_in_free_air(bench):
    b = bench()
    py_trees.blackboard.Blackboard.set("/blocks", {"blue": true_blocks(b.world)["blue"]})
    pick = b.node(Pick)
    assert b.run(pick) == Status.FAILURE
    assert "no pose for the black block" in pick.feedback_message
    regrip = b.node(Regrip)
    assert b.run(regrip) == Status.FAILURE
    assert regrip.feedback_message.startswith("grip force below the minimum")
    assert bb("grasp_settled") is False


def test_a_missing_goal_or_an_unreachable_target_fails_with_a_reason(bench):
    b = bench()
    resume = b.node(Push, start="last_goal")
    assert b.run(resume) == Status.FAILURE
    assert "'push_goal' is not set" in resume.feedback_message
    node = b.node(BackOff, direction=[1.0, 0.0], distance_m=0.5)
    assert b.run(node) == Status.FAILURE
    assert "out of reach" in node.feedback_message


# -- preemption -----------------------------------------------------------------------------


def test_preempting_a_move_midway_stops_the_arm(bench):
    b = bench()
    start = b.tcp()
    node = b.node(BackOff, direction=[0.0, 1.0], distance_m=0.1)
    for _ in range(20):  # 1 s of a 3.75 s move
        assert b.tick(node) == Status.RUNNING
    node.stop(Status.INVALID)
    stopped = b.tcp()
    b.step(1.0)
    assert 0.01 < stopped[1] - start[1] < 0.09
    assert np.linalg.norm(b.tcp() - stopped) < 0.002
    assert not b.world.arm.busy
    assert [e.kind for e in b.context.events] == ["preempted"]


def test_preempting_a_push_holds_the_arm_and_keeps_the_goal(bench):
    b = bench()
    node = b.node(Push, direction=[1.0, 0.0], distance_m=0.1, speed_m_s=0.05)
    start = b.tcp()
    for _ in range(20):
        b.tick(node)
    node.stop(Status.INVALID)
    stopped = b.tcp()
    b.step(0.5)
    assert np.linalg.norm(b.tcp() - stopped) < 0.002
    assert np.allclose(bb("push_goal"), start + np.array([0.1, 0.0, 0.0]), atol=0.002)
    # resumed from the goal: the arm goes the rest of the way
    resume = b.node(Push, name="resume", direction=[1.0, 0.0], start="last_goal", distance_m=0.0)
    assert b.run(resume) == Status.SUCCESS
    assert np.allclose(b.tcp(), start + np.array([0.1, 0.0, 0.0]), atol=0.002)


def test_preempting_a_grasp_stops_the_jaws(bench):
    b = bench()
    b.step(1.0)  # the jaws finish opening after the reset
    gripper = b.world.gripper
    assert gripper.commanded_opening_m == gripper.max_opening_m
    node = b.node(Regrip, grip="firm")
    for _ in range(5):
        b.tick(node)
    node.stop(Status.INVALID)
    held = gripper.commanded_opening_m
    assert gripper.max_opening_m - 0.02 < held < gripper.max_opening_m - 0.005
    b.step(0.5)
    assert gripper.commanded_opening_m == pytest.approx(held)
    assert bb("grasp_settled") is False


# -- tree files -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def task_registry():
    return load_registry("builtin", extra=[("test_truth_vision", _vision_plugin())])


def run_task(registry, tree: str, seed: int) -> dict[str, Any]:
    """Run a fixture tree for one episode; the outcome, events and ground truth at the end."""
    runner = Runner(load_tree(FIXTURES / tree, registry), registry, seed=seed)
    runner.start()
    world = runner.context.world
    outcome, events = "TICK_LIMIT", []
    try:
        for _ in range(3000):
            record = runner.tick()
            events.extend(record["events"])
            if record["status"] in ("SUCCESS", "FAILURE"):
                outcome = record["status"]
                break
        return {"outcome": outcome, "events": events,
                "failures": [e for e in events if e["kind"] in ("failure", "fault")],
                "latched": world.latched("black", "blue"),
                "heavy_m": world.heavy_displacement_m(),
                "held": "black" in world.blocks_between_pads()}
    finally:
        runner.close()


def test_firm_task_tree_pushes_the_heavy_object(task_registry):
    result = run_task(task_registry, "task_firm.yaml", seed=2)
    assert result["outcome"] == "SUCCESS", result["failures"]
    assert result["latched"]
    assert result["heavy_m"] >= 0.05
    assert result["held"]  # not dropped
    assert any(e["kind"] == "detection" for e in result["events"])


@pytest.mark.slow
@pytest.mark.parametrize(("tree", "minimum"), [("task_firm.yaml", 9), ("task_recover.yaml", 8)])
def test_task_trees_over_seeds(task_registry, tree, minimum):
    """Ten randomized episodes: most succeed; every failure is explained in one line.

    The misses are cluttered layouts (another block in the way of every mating corridor or of
    every turn), and, without a slip guard, a gentle push that slips all the way.
    """
    results = [run_task(task_registry, tree, seed) for seed in range(100, 110)]
    good = [r for r in results if r["outcome"] == "SUCCESS" and r["latched"] and r["held"]
            and r["heavy_m"] >= 0.05]
    assert len(good) >= minimum, [(r["outcome"], [f["message"] for f in r["failures"]])
                            for r in results]
    for r in results:
        if r["outcome"] != "SUCCESS":
            assert r["failures"] and all("\n" not in f["message"] for f in r["failures"])


def _tree(children: str) -> str:
    return ("version: 1\nscene: assembly\nroot:\n  sequence:\n    memory: true\n"
            f"    children:\n{children}")


def test_back_off_reads_the_push_direction_only_without_a_direction(registry):
    with pytest.raises(TreeError, match="unknown blackboard key 'push_direction'"):
        load_tree_text(_tree("      - back_off: {}\n"), registry)
    load_tree_text(_tree("      - back_off: {direction: [0, -1]}\n"), registry)
    load_tree_text(_tree("      - push: {}\n      - back_off: {}\n"), registry)
    with pytest.raises(TreeError, match="no horizontal component"):
        load_tree_text(_tree("      - push: {direction: [0, 0]}\n"), registry)
    with pytest.raises(TreeError, match="cannot be combined with start: last_goal"):
        load_tree_text(_tree("      - push: {}\n      - push: {contact_drop: 0.05, "
                             "start: last_goal}\n"), registry)
    with pytest.raises(TreeError, match="'contact_lag_m' counts distance_m from the contact"):
        load_tree_text(_tree("      - push: {}\n      - push: {contact_lag_m: 0.002, "
                             "start: last_goal}\n"), registry)
    with pytest.raises(TreeError, match="give one of 'contact_drop' and 'contact_lag_m'"):
        load_tree_text(_tree("      - push: {contact_drop: 0.05, contact_lag_m: 0.002}\n"),
                       registry)
    with pytest.raises(TreeError, match="contact_lag_m"):
        load_tree_text(_tree("      - push: {contact_lag_m: -0.001}\n"), registry)
    load_tree_text(_tree("      - push: {contact_lag_m: 0.002, distance_m: 0.1}\n"), registry)


def test_task_nodes_without_a_scene_fail_with_one_line(run_tree):
    result, records = run_tree("version: 1\nroot:\n  back_off: {direction: [1, 0]}\n")
    assert result.outcome == "FAILURE"
    [event] = [e for r in records if r.get("type") == "tick" for e in r["events"]]
    assert "needs a simulated world" in event["message"] and "\n" not in event["message"]


# -- planning around the other blocks and the heavy object ----------------------------------


def test_mate_takes_the_connector_whose_corridor_is_clear(bench):
    b = bench(seed=1)
    blocks = true_blocks(b.world)
    blue, black = blocks["blue"], blocks["black"]
    axis = np.array([math.cos(blue["yaw"]), math.sin(blue["yaw"])])
    ends = [np.array([blue["x"], blue["y"]]) + s * 0.075 * axis for s in (1.0, -1.0)]
    near = min(range(2), key=lambda i: math.hypot(*(ends[i] - [black["x"], black["y"]])))
    # a block (on the blackboard only) lying square across the nearer connector's corridor
    spot = ends[near] + (1.0 if near == 0 else -1.0) * 0.12 * axis
    blocks["red"] = {"x": float(spot[0]), "y": float(spot[1]), "z": 0.02,
                     "yaw": blue["yaw"] + math.pi / 2, "confidence": 1.0}
    py_trees.blackboard.Blackboard.set("/blocks", blocks)
    assert b.run(b.node(Pick, grip="firm")) == Status.SUCCESS
    assert b.run(b.node(Mate)) == Status.SUCCESS
    [latch] = [e for e in b.world.events if e.kind == "latched"]
    far = "blue_conn_" + ("b" if near == 0 else "a")
    assert far in (latch.first, latch.second)


def test_orient_plans_a_turn_clear_of_the_heavy_object():
    world = AssemblyWorld(randomize=False)
    world.reset(1)
    try:
        direction = np.array([0.0, 1.0])
        lineup = heavy_face_point(direction) - (0.03 + 0.225) * direction
        here, axis = np.array([0.42, 0.07]), math.radians(-80)  # turning here hits the heavy
        spot, turn, waypoints = plan_orientation(world, here, axis, direction, 0.225, axis,
                                                 0.022, [HEAVY_KEEP_OUT], lineup)
        assert np.allclose(waypoints[-1], lineup)
        assert wrap_angle(axis + turn - math.pi / 2) == pytest.approx(0.0, abs=1e-9)
        for t in np.linspace(0.0, turn, 50):
            assert _gap(_assembly_footprint(spot, axis + t, 0.225), HEAVY_KEEP_OUT) > 0.004
        path = [spot, *waypoints]
        for a, c in itertools.pairwise(path):
            for t in np.linspace(0.0, 1.0, 20):
                footprint = _assembly_footprint(a + t * (c - a), math.pi / 2, 0.225)
                assert _gap(footprint, HEAVY_KEEP_OUT) > 0.004
    finally:
        world.close()


def test_a_turn_is_split_into_moves_of_at_most_the_step_ending_at_the_turn():
    steps = turn_steps(math.radians(-100), math.radians(15))
    assert len(steps) == 7
    assert steps[-1] == pytest.approx(math.radians(-100))
    assert all(abs(b - a) <= math.radians(15) + 1e-12
               for a, b in itertools.pairwise([0.0, *steps]))
    assert turn_steps(math.radians(30), math.radians(15)) == pytest.approx(
        [math.radians(15), math.radians(30)])
    assert turn_steps(0.0, math.radians(15)) == [0.0]


def test_a_turn_is_reachable_only_when_every_pose_is_from_the_one_before():
    world = AssemblyWorld(randomize=False)
    world.reset(1)
    try:
        spot = (0.42, 0.0, 0.022)
        assert reachable_in_turn(world, [(spot, step) for step in
                                         turn_steps(math.radians(90), math.radians(15))])
        assert not reachable_in_turn(world, [(spot, 0.0), ((1.5, 0.0, 0.022), 0.0)])
    finally:
        world.close()


def test_orient_turns_where_the_wrist_can_follow_every_step(task_registry):
    """Seed 105's best clear turn (20 moves, 285-300 deg) was reachable at both ends but
    not at its 17th move, once the wrist had wound up: orient now checks each move from the
    one before and turns elsewhere."""
    result = run_task(task_registry, "task_firm.yaml", seed=105)
    assert result["outcome"] == "SUCCESS", result["failures"]
    assert result["latched"] and result["heavy_m"] >= 0.05


def wrap_angle(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
