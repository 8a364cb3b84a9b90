"""The same seed gives the same physics: a scripted episode's trajectory and a rig case's record
against ``tests/fixtures/physics_reference.json``, recorded from the code before the world and
the rig were held by a dm_control Physics (the slip sets and weights were made with it)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bt_assembly.sim.rig import RigCase, simulate_rig_case
from bt_assembly.sim.scripted import run_scripted_assembly

from conftest import REPO

REFERENCE = json.loads((REPO / "tests" / "fixtures" / "physics_reference.json").read_text())


def test_a_scripted_episode_follows_its_reference_trajectory():
    expected = REFERENCE["scripted_seed_1"]
    rows, shears = [], []

    def record(world):
        rows.append([world.time_s, *world.tcp_pose()[0].tolist(),
                     *world.block_pose("black").position_m, world.load_cell_n(),
                     world.heavy_displacement_m()])
        # the shear coupling's contact sensor against a scan of the contact list
        shears.append((world._left_pad_shear_n(), world._scanned_left_pad_shear_n()))

    result = run_scripted_assembly(seed=1, on_period=record)
    assert [a for a, _ in shears] == [b for _, b in shears]
    assert sum(1 for a, _ in shears if a > 0.05) > 100  # a gripped block's shear was read
    np.testing.assert_allclose(np.array(rows[::5]), np.array(expected["every_5th_period"]),
                               rtol=0, atol=1e-9)
    assert result.to_dict() == pytest.approx(expected["result"], abs=1e-9)


def test_a_rig_case_records_its_reference():
    expected = REFERENCE["rig_case"]
    trace = simulate_rig_case(RigCase(*expected["case"]), seed=expected["seed"],
                              duration_s=expected["duration_s"])
    for name, values in (("true_normal_250hz_n", trace.true_normal_250hz_n[::10]),
                         ("out_20hz_n", trace.out_20hz_n), ("rel_disp_20hz_m",
                                                             trace.rel_disp_20hz_m)):
        reference = expected[name if name != "true_normal_250hz_n" else
                             "true_normal_250hz_n_every_10th"]
        np.testing.assert_allclose(values, reference, rtol=0, atol=1e-9, err_msg=name)


def test_a_variant_scene_in_a_few_lines_runs_the_scripted_assembly():
    from bt_assembly.sim.physics import scene_mjcf
    from bt_assembly.sim.world import AssemblyWorld

    root = scene_mjcf()  # the shipped scene, editable: a fifth block beside the task's
    fifth = root.worldbody.add("body", name="yellow", pos=[0.7, -0.35, 0.0201])
    fifth.add("freejoint")
    fifth.add("geom", name="yellow_block", type="box", size=[0.075, 0.02, 0.02], mass=0.1,
              rgba=[1, 0.9, 0, 1])
    world = AssemblyWorld(mjcf_model=root, randomize=False)
    result = run_scripted_assembly(seed=1, world=world)
    assert result.latched and result.firm_heavy_m >= 0.05 and result.gentle_slip_m > 0.02
    # the fifth block is a body of the physics: it fell onto the table and rests there
    resting = world.physics.named.data.xpos["yellow"]
    np.testing.assert_allclose(resting, [0.7, -0.35, 0.02], atol=2e-3)
