"""Randomization profiles: the nominal draws unmoved, what ``wide`` draws and where it acts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly.campaign import Campaign, run_campaign
from bt_assembly.episode import with_randomization
from bt_assembly.errors import UsageError
from bt_assembly.sim import randomization as profiles
from bt_assembly.sim.world import BLOCKS, HEAVY_KEEP_OUT, RANGES, AssemblyWorld
from bt_assembly.tree.loader import load_tree
from bt_assembly.workers import process_registry

from conftest import cli

IDLE_TREE = """version: 1
name: idle
scene: {name: assembly, params: {randomize: %s}}
root:
  wait: {ticks: 2}
"""


@pytest.fixture(scope="module")
def wide():
    world = AssemblyWorld(randomization="wide")
    yield world
    world.close()


@pytest.fixture(scope="module")
def nominal():
    world = AssemblyWorld()
    yield world
    world.close()


def test_wide_draws_are_seeded_within_their_ranges_and_apart_from_the_nominal_stream():
    first = profiles.draw_wide(4, BLOCKS)
    assert profiles.draw_wide(4, BLOCKS) == first
    assert profiles.draw_wide(5, BLOCKS) != first
    for seed in range(40):
        draw = profiles.draw_wide(seed, BLOCKS)
        assert set(draw.block_mass_scale) == set(BLOCKS)
        assert all(profiles.BLOCK_MASS_SCALE[0] <= s <= profiles.BLOCK_MASS_SCALE[1]
                   for s in draw.block_mass_scale.values())
        assert profiles.HEAVY_OFFSET_Y_M[0] <= draw.heavy_offset_m[1] <= \
            profiles.HEAVY_OFFSET_Y_M[1]
        assert max(abs(v) for v in draw.camera_offset_m) <= profiles.CAMERA_OFFSET_M
        w = draw.camera_rotation[0]
        assert math.isclose(float(np.linalg.norm(draw.camera_rotation)), 1.0)
        assert 2 * math.acos(min(1.0, w)) <= profiles.CAMERA_TILT_RAD + 1e-12
        assert profiles.LOAD_CELL_NOISE_N[0] <= draw.load_cell_noise_n <= \
            profiles.LOAD_CELL_NOISE_N[1]
        assert draw.reading_delay_samples in (0, 1)
    assert profiles.ranges("nominal") == RANGES
    with pytest.raises(ValueError, match="known: nominal, wide"):
        profiles.ranges("narrow")


def test_a_nominal_episode_draws_what_it_always_did(nominal):
    nominal.reset(8)
    episode = nominal.episode
    rng = np.random.default_rng(8)  # the order of the draws before profiles existed
    mu_s = rng.uniform(*RANGES["pad_mu_static"])
    assert episode.pad_mu_static == mu_s
    assert episode.pad_mu_kinetic == mu_s * rng.uniform(*RANGES["kinetic_ratio"])
    assert episode.block_table_mu == rng.uniform(*RANGES["block_table_mu"])
    assert episode.heavy_table_mu == rng.uniform(*RANGES["heavy_table_mu"])
    assert episode.heavy_mass_kg == rng.uniform(*RANGES["heavy_mass_kg"])
    assert episode.wide is None and nominal.wide is None


def test_a_wide_episode_scales_the_blocks_moves_the_heavy_object_and_dims_the_lights(
        wide, nominal):
    nominal.reset(3)
    wide.reset(3)
    draw = wide.wide
    assert wide.episode.wide == draw.as_dict()
    low, high = profiles.WIDE_RANGES["heavy_mass_kg"]
    assert low <= wide.episode.heavy_mass_kg <= high
    for block in BLOCKS:
        body = wide.model.body(block).id
        assert wide.model.body_mass[body] == pytest.approx(
            nominal.model.body_mass[body] * draw.block_mass_scale[block])
    heavy = wide.data.xpos[wide.model.body("heavy").id][:2]
    scene = nominal.data.xpos[nominal.model.body("heavy").id][:2]
    assert heavy == pytest.approx(scene + np.array(draw.heavy_offset_m), abs=1e-3)
    assert wide.model.light_diffuse == pytest.approx(
        nominal.model.light_diffuse * draw.light_scale)
    # the layout keeps clear of where the heavy object is, not of where the scene put it
    x, y = HEAVY_KEEP_OUT[0] + draw.heavy_offset_m[0], HEAVY_KEEP_OUT[1] + draw.heavy_offset_m[1]
    for block in BLOCKS:
        bx, by = wide.block_pose(block).position_m[:2]
        assert not (abs(bx - x) < HEAVY_KEEP_OUT[2] and abs(by - y) < HEAVY_KEEP_OUT[3])


def test_a_late_episode_hands_the_tree_each_reading_one_sample_after_it_was_taken(wide):
    seed = next(s for s in range(100) if profiles.draw_wide(s, BLOCKS).reading_delay_samples)
    wide.reset(seed)
    for _ in range(10):
        wide.step(0.05)
    taken_s, _ = wide.load_cell.output_t_s, wide.load_cell.output_n
    given_s, given_n = wide.load_cell_sample()
    assert given_s == pytest.approx(taken_s - 0.05)
    assert wide.load_cell_n() == given_n
    assert wide.load_cell_history(-1.0)[-1] == (given_s, given_n)
    punctual = next(s for s in range(100)
                    if not profiles.draw_wide(s, BLOCKS).reading_delay_samples)
    wide.reset(punctual)
    wide.step(0.5)
    assert wide.load_cell_sample() == (wide.load_cell.output_t_s, wide.load_cell.output_n)
    assert wide.load_cell.config.noise_std_n == wide.wide.load_cell_noise_n


def test_the_wrist_camera_renders_off_its_mount_while_the_vision_is_told_the_mount(
        wide, nominal):
    wide.reset(3)
    nominal.reset(3)
    camera = wide.model.camera("wrist_cam").id
    mount = wide.model.cam_pos[camera].copy(), wide.model.cam_quat[camera].copy()
    off = wide.camera("wrist", 160, 120)
    assert np.array_equal(wide.model.cam_pos[camera], mount[0])
    assert np.array_equal(wide.model.cam_quat[camera], mount[1])
    true_pose = wide.cameras.capture(wide.data, "wrist_cam", 160, 120)
    assert np.array_equal(off.world_from_camera, true_pose.world_from_camera)
    assert not np.array_equal(off.rgb, true_pose.rgb)  # the image comes from elsewhere
    assert np.array_equal(wide.data.cam_xpos[camera], true_pose.world_from_camera[:3, 3])


def test_a_profile_that_draws_needs_a_scene_that_draws(tmp_path):
    with pytest.raises(UsageError, match="needs randomize: true"):
        AssemblyWorld(randomize=False, randomization="wide")
    fixed = tmp_path / "fixed.yaml"
    fixed.write_text(IDLE_TREE % "false")
    spec = load_tree(fixed, process_registry())
    with pytest.raises(UsageError, match="sets randomize: false"):
        with_randomization(spec, "wide")
    with_randomization(spec, "nominal")  # draws nothing: allowed
    with pytest.raises(UsageError, match="known: nominal, wide"):
        with_randomization(spec, "narrow")


def test_eval_refuses_a_wide_campaign_of_a_fixed_scene_or_with_faults(tmp_path):
    fixed = tmp_path / "fixed.yaml"
    fixed.write_text(IDLE_TREE % "false")
    result = cli("eval", str(fixed), "--episodes", "1", "--randomization", "wide",
                 "--out", str(tmp_path / "out"))
    assert result.returncode != 0 and "randomize: false" in result.stderr
    assert "Traceback" not in result.stderr
    result = cli("eval", "trees/assembly.yaml", "--randomization", "wide", "--faults",
                 "trees/faults/matrix.yaml", "--out", str(tmp_path / "faults"))
    assert result.returncode != 0 and "does not go with --faults" in result.stderr


def test_a_wide_campaign_is_another_campaign(tmp_path):
    tree = tmp_path / "idle.yaml"
    tree.write_text(IDLE_TREE % "true")
    out = tmp_path / "campaign"
    run_campaign(Campaign(str(tree), seed=0, episodes=1), out, workers=1)
    with pytest.raises(UsageError, match="randomization"):
        run_campaign(Campaign(str(tree), seed=0, episodes=1, randomization="wide"), out,
                     workers=1)
    summary = run_campaign(Campaign(str(tree), seed=0, episodes=1, randomization="wide"),
                           tmp_path / "wide", workers=1)
    assert summary["campaign"]["randomization"] == "wide"



def test_a_dm_env_agent_drives_the_wide_world():
    from bt_assembly.environment import AssemblyEnvironment

    env = AssemblyEnvironment(seed=3, scene_params={"randomization": "wide"})
    timestep = env.reset()
    assert env.world.wide == profiles.draw_wide(3, BLOCKS)
    action = {key: spec.generate_value() for key, spec in env.action_spec().items()}
    action["tcp_position"] = timestep.observation["tcp_position"]  # hold where it is
    for _ in range(25):
        timestep = env.step(action)
    assert math.isfinite(float(timestep.observation["load_cell"]))
    assert not timestep.last()
    env.close()
