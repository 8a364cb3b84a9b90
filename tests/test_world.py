"""The assembly world: determinism, stepping, sensors, parameters, failures, rendering."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_assembly.errors import UsageError
from bt_assembly.sim.world import BLOCKS, AssemblyWorld, SimulationError

from conftest import cli


@pytest.fixture(scope="module")
def world():
    world = AssemblyWorld()
    yield world
    world.close()


def poses(world):
    return {b: world.block_pose(b) for b in BLOCKS}


def test_reset_is_deterministic_and_seeded(world):
    world.reset(5)
    first, params = poses(world), world.episode
    world.reset(6)
    assert poses(world) != first
    world.reset(5)
    assert poses(world) == first and world.episode == params
    for block, pose in first.items():
        assert pose.position_m[2] == pytest.approx(0.02, abs=0.001), block  # resting flat
        assert -math.pi / 2 <= pose.yaw_rad < math.pi / 2


def test_randomized_physics_stay_in_their_ranges(world):
    from bt_assembly.sim.world import RANGES

    for seed in range(5):
        world.reset(seed)
        episode = world.episode
        assert RANGES["heavy_mass_kg"][0] <= episode.heavy_mass_kg <= RANGES["heavy_mass_kg"][1]
        assert episode.pad_mu_kinetic < episode.pad_mu_static
        heavy = world.model.body("heavy").id
        assert world.model.body_mass[heavy] == pytest.approx(episode.heavy_mass_kg)


def test_step_advances_one_period_and_the_load_cell_runs_at_20_hz(world):
    world.reset(1)
    for _ in range(20):
        world.step(0.05)
        assert len(world.load_cell_samples) == 1
    assert world.time_s == pytest.approx(1.0)
    assert world.load_cell.output_count == 20
    assert abs(world.load_cell_n()) < 0.05  # nothing between the pads: noise around zero
    position, rotation = world.tcp_pose()
    assert np.allclose(position, (0.39984, 0.0, 0.22781), atol=1e-3)  # home, holding still
    assert rotation[2, 2] == pytest.approx(-1.0, abs=1e-3)  # tool points down
    assert world.heavy_displacement_m() < 1e-4


def test_period_must_be_whole_physics_steps(world):
    world.reset(0)
    with pytest.raises(UsageError, match="whole number"):
        world.step(0.0503)


@pytest.mark.parametrize(("params", "message"), [
    ({"physics_timestep_s": 0.003}, "must divide"),
    ({"physics_timestep_s": 0.5}, "must be <= 0.004"),
    ({"heavy_mass_kg": "heavy"}, "expects float"),
    ({"colour": 1}, "unknown parameter 'colour'"),
])
def test_bad_parameters_are_named(params, message):
    with pytest.raises(UsageError, match=message):
        AssemblyWorld(**params)


def test_divergence_is_an_error_not_silence(world):
    world.reset(0)
    world.data.qvel[:] = np.nan
    with pytest.raises(SimulationError, match=r"diverged|unstable"):
        world.step(0.05)


def test_cameras_render_rgb_and_depth(world):
    world.reset(2)
    frame = world.camera("wrist_cam")
    assert frame.rgb.shape == (480, 640, 3) and frame.depth_m.shape == (480, 640)
    assert frame.intrinsics[0, 0] == pytest.approx(615.0, rel=1e-3)  # the D435i-like set
    camera_height = frame.world_from_camera[2, 3]
    # looking straight down at the table (z = 0) from the camera's height
    assert np.median(frame.depth_m) == pytest.approx(camera_height, rel=0.15)
    assert frame.world_from_camera[2, 2] == pytest.approx(-1.0, abs=0.01)  # optical axis down
    overview = world.camera("overview", 320, 240)
    assert overview.rgb.std() > 10  # not a blank image


def test_scene_cli_render_and_calibrate(tmp_path):
    out = tmp_path / "o.png"
    result = cli("scene", "render", "assembly", "--camera", "overview", "--width", "160",
                 "--height", "120", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    result = cli("scene", "render", "nosuch", "--out", str(out))
    assert result.returncode == 2 and "unknown scene 'nosuch'" in result.stderr
    result = cli("scene", "calibrate-grip")
    assert result.returncode == 0, result.stderr
    forces = [float(line.split()[2]) for line in result.stdout.splitlines()[1:]]
    assert forces == sorted(forces) and forces[0] < 0.1 < 10 < forces[-1]


@pytest.mark.slow
def test_scene_record_writes_an_animated_gif(tmp_path):
    out = tmp_path / "task.gif"
    result = cli("scene", "record", "--every", "40", "--width", "96", "--height", "72",
                 "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:6] == b"GIF89a"
    assert "gentle push slipped" in result.stdout


def test_a_process_that_renders_a_scene_can_then_train_a_network():
    # Mesa's EGL loads its own LLVM; importing triton after it (torch does, on its first
    # optimizer) crashed the process: bt_assembly.sim.physics keeps dm_control's backend off
    # and loads triton before the first context
    import subprocess
    import sys

    code = ("from bt_assembly.sim.world import AssemblyWorld\n"
            "world = AssemblyWorld(); world.reset(1); world.camera('wrist', 64, 48)\n"
            "import torch\n"
            "torch.optim.Adam(torch.nn.Linear(2, 2).parameters())\n"
            "print('trained')\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0 and result.stdout == "trained\n", result.stderr[-500:]


@pytest.mark.slow
def test_a_scene_without_the_pads_contact_sensor_scans_the_contacts_to_the_same_episode(
        tmp_path):
    """The load cell's shear coupling reads MuJoCo's ``left_pad_contacts`` sensor (compared
    with a scan of the contact list, bit for bit, in tests/test_physics_reference.py); a scene
    without the sensor scans the list, and its episode reads and moves the same, bit for bit:
    the sensor does not move the physics."""
    from bt_assembly.resources import scenes_dir
    from bt_assembly.sim.scripted import run_scripted_assembly

    scenes = tmp_path / "scenes"
    scenes.mkdir()
    for part in scenes_dir().glob("*.xml"):
        text = part.read_text()
        if part.name == "xarm7.xml":
            start = text.index("    <contact name=\"left_pad_contacts\"")
            text = text[:start] + text[text.index("/>", start) + 3:]
        (scenes / part.name).write_text(text)
    bare = AssemblyWorld(randomize=False, scene_file=str(scenes / "assembly.xml"))
    assert bare._pad_contacts is None and bare.model.nsensor == 1
    readings = []
    run_scripted_assembly(seed=1, world=bare, on_period=lambda w: readings.append(
        (w.load_cell_n(), *w.data.qpos.tolist())))
    shipped = []
    run_scripted_assembly(seed=1, on_period=lambda w: shipped.append(
        (w.load_cell_n(), *w.data.qpos.tolist())))
    assert readings == shipped
