"""Campaigns: Wilson intervals, judging from ground truth, and resuming an interrupted run."""

from __future__ import annotations

import json

import pytest

from bt_assembly.campaign import Campaign, run_campaign, summarize, wilson_interval
from bt_assembly.campaign_records import EPISODES_FILE
from bt_assembly.episode import TaskMonitor
from bt_assembly.errors import UsageError

SHORT_TREE = """version: 1
name: idle
scene: {name: assembly, params: {randomize: false}}
root:
  wait: {ticks: 2}
"""


def test_wilson_interval_matches_hand_computation():
    low, high = wilson_interval(9, 10)
    assert low == pytest.approx(0.5958, abs=1e-4)
    assert high == pytest.approx(0.9821, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    assert wilson_interval(100, 100)[1] == 1.0


class Pose:
    def __init__(self, z):
        self.position_m = (0.0, 0.0, z)


class FakeWorld:
    """Just what TaskMonitor reads: the block slides in the fingers from tick 5 to 9."""

    def __init__(self):
        self.tick = 0
        self.time_s = 0.0

    def blocks_between_pads(self):
        return {"black"}

    def block_in_tcp(self, block):
        slid = min(max(self.tick - 5, 0), 4) * 0.002  # 2 mm per 50 ms tick = 40 mm/s
        return (slid, 0.0, 0.0)

    def block_pose(self, block):
        return Pose(0.02)

    def load_cell_n(self):
        return 5.0

    def latched(self, a, b):
        return True

    def heavy_displacement_m(self):
        return 0.05


def observe(monitor, world, ticks, slip_at=(), guarded=True):
    for tick in range(ticks):
        world.tick, world.time_s = tick, tick * 0.05
        events = [{"kind": "slip"}] if tick in slip_at else []
        # the guard stops watching when it declares, as slip_guard does
        board = {"slip_guard_active": guarded} if tick == 0 else {}
        if tick in slip_at:
            board = {"slip_guard_active": False}
        monitor.observe(world, {"changed": {}, "events": events, "blackboard": board}, 0.05)


def test_a_declared_slip_is_caught_with_its_latency_and_distance():
    monitor, world = TaskMonitor(), FakeWorld()
    observe(monitor, world, 14, slip_at={8})
    (slip,) = monitor.slips
    assert slip.onset_s == pytest.approx(0.25)
    assert slip.declared_s - slip.onset_s == pytest.approx(0.15)
    assert slip.distance_mm == pytest.approx(6.0)
    assert monitor.false_declarations == 0
    assert monitor.checks(world)["slips_caught"]


def test_an_undeclared_slip_fails_and_a_declaration_without_slip_is_false():
    monitor, world = TaskMonitor(), FakeWorld()
    observe(monitor, world, 3, slip_at={1})
    assert monitor.false_declarations == 1
    monitor, world = TaskMonitor(), FakeWorld()
    observe(monitor, world, 14)
    assert not monitor.checks(world)["slips_caught"]


def test_a_short_slip_that_stops_by_itself_is_a_micro_slip():
    class Nudge(FakeWorld):
        def block_in_tcp(self, block):  # 1 mm per tick for two ticks: 2 mm in all
            return (min(max(self.tick - 5, 0), 2) * 0.001, 0.0, 0.0)

    monitor, world = TaskMonitor(), Nudge()
    observe(monitor, world, 14)
    assert len(monitor.slips) == 1 and not monitor.slips[0].counts
    assert monitor.checks(world)["slips_caught"]


def test_a_slip_no_guard_watches_is_counted_apart():
    monitor, world = TaskMonitor(), FakeWorld()
    observe(monitor, world, 14, guarded=False)
    assert monitor.slips == [] and monitor.unguarded_slips == 1
    assert monitor.checks(world)["slips_caught"]


def test_a_declaration_just_before_the_block_moves_is_an_early_detection():
    monitor, world = TaskMonitor(), FakeWorld()
    observe(monitor, world, 14, slip_at={3})  # onset at tick 5
    assert monitor.false_declarations == 0 and monitor.incipient_declarations == 1
    assert monitor.checks(world)["slips_caught"]


def test_a_declaration_at_high_friction_utilization_is_incipient():
    class Loaded(FakeWorld):
        def friction_utilization(self):
            return 0.9

        def block_in_tcp(self, block):
            return (0.0, 0.0, 0.0)

    monitor, world = TaskMonitor(), Loaded()
    observe(monitor, world, 10, slip_at={4})
    assert (monitor.false_declarations, monitor.incipient_declarations) == (0, 1)


def test_summary_counts_and_reasons():
    base = {"success": True, "failed_node": None, "failure_reason": None, "true_slips": 1,
            "micro_slips": 0,
            "unguarded_slips": 0,
            "slips_detected": 1, "slip_declarations": 1, "incipient_declarations": 0,
            "false_declarations": 0,
            "detection_latency_s": [0.3], "slip_distance_mm": [4.0], "corrective_actions": 1,
            "sensor_faults": 0, "peak_grip_n": 12.0, "mean_grip_n": 6.0, "simulated_s": 40.0,
            "wall_s": 4.0}
    failed = {**base, "success": False, "failed_node": "root/mate",
              "failure_reason": "magnets did not latch", "detection_latency_s": [0.5],
              "detector_faults": 2}
    summary = summarize([base, base, failed])
    assert summary["detector_faults"] == 2  # records without the key (older ones) count 0
    assert summary["successes"] == 2 and summary["episodes"] == 3
    assert summary["failures"] == {"root/mate: magnets did not latch": 1}
    assert summary["median_latency_s"] == pytest.approx(0.3)


class Interrupt(Exception):
    pass


def test_an_interrupted_campaign_resumes_without_losing_or_repeating(tmp_path):
    tree = tmp_path / "idle.yaml"
    tree.write_text(SHORT_TREE)
    campaign = Campaign(str(tree), seed=10, episodes=3)
    out = tmp_path / "campaign"

    def stop_after_two(done, total):
        if done == 2:
            raise Interrupt

    with pytest.raises(Interrupt):
        run_campaign(campaign, out, workers=1, progress=stop_after_two)
    with (out / EPISODES_FILE).open("a") as stream:
        stream.write('{"seed": 12, "succ')  # a line torn by the kill
    summary = run_campaign(campaign, out, workers=1)
    lines = (out / EPISODES_FILE).read_text().splitlines()
    seeds = [json.loads(line)["seed"] for line in lines[1:]]
    assert sorted(seeds) == [10, 11, 12]
    assert summary["episodes"] == 3
    assert all(not e for e in [summary["successes"]])  # an idle tree never pushes


def test_another_campaign_in_the_same_folder_is_refused(tmp_path):
    tree = tmp_path / "idle.yaml"
    tree.write_text(SHORT_TREE)
    out = tmp_path / "campaign"
    run_campaign(Campaign(str(tree), seed=0, episodes=1), out)
    with pytest.raises(UsageError, match="another campaign"):
        run_campaign(Campaign(str(tree), seed=5, episodes=1), out)
