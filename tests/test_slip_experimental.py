"""The experimental slip set: clamped block, four grip levels, parameters the rig never saw.

A tiny run (4 instances, one per grip level, short slides, 2 workers) is generated once per
module; tests that change it work on a copy.
"""

from __future__ import annotations

import json
import shutil
import zipfile

import numpy as np
import pytest

from bt_assembly.errors import UsageError
from bt_assembly.sim.friction import pair_index
from bt_assembly.sim.rig import RigCase
from bt_assembly.sim.world import AssemblyWorld
from bt_assembly.slip_study.datasets import RigDatasetError
from bt_assembly.slip_study.experimental import (
    ARRAYS,
    EXPERIMENTAL_RANGES,
    FORMAT,
    GRIP_LEVELS_MM,
    RIG_RANGES,
    ExperimentalDatasetError,
    ExperimentalDatasetMismatchError,
    draw_instance,
    generate_experimental_dataset,
    load_experimental_dataset,
    simulate_experimental_instance,
)
from bt_assembly.slip_study.shard_format import MANIFEST_NAME

SEED = 3
TINY = dict(instances=4, hold_s=0.4, slide_distance_m=0.012, slide_speed_m_s=0.025,
            tail_s=0.2)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    out = tmp_path_factory.mktemp("xarm") / "data"
    calls = []
    summary = generate_experimental_dataset(out, SEED, workers=2,
                                            progress=lambda *a: calls.append(a), **TINY)
    assert summary.generated_cases == 4 and summary.kept_shards == []
    assert len(summary.generated_shards) == 4  # one shard per grip level
    assert calls == [(i, 4) for i in range(5)]
    return out


@pytest.fixture(scope="module")
def dataset(pristine):
    return load_experimental_dataset(pristine)


def test_rig_field_names_and_shapes(dataset):
    n, m = dataset.force_20hz_n.shape
    assert n == 4 and dataset.grip_level_mm.tolist() == list(GRIP_LEVELS_MM)
    # 0.4 + 1.875 * 0.012 / 0.025 + 0.2 = 1.5 s: 375 raw samples, 30 at 20 Hz
    assert dataset.raw_250hz_n.shape == (4, 375) and m == 30
    np.testing.assert_allclose(dataset.t_20hz_s[0], np.arange(m) / 20)
    np.testing.assert_allclose(dataset.t_250hz_s, np.arange(375) / 250)
    for name in ("t_20hz_s", "force_20hz_n", "rel_disp_20hz_m", "rel_speed_20hz_m_s",
                 "slip_20hz", "onset_s", "mu", "normal_force_n"):
        assert getattr(dataset, name).shape[0] == 4
    # 20 Hz output k is raw sample floor(12.5 k) (the rig's "latest" decimation)
    index = np.floor(np.arange(m) * 12.5).astype(int)
    np.testing.assert_array_equal(dataset.force_20hz_n, dataset.raw_250hz_n[:, index])


def test_every_instance_slips_after_the_hold_and_not_before(dataset):
    hold = dataset.parameters["hold_s"]
    assert np.all(np.isfinite(dataset.onset_s)) and np.all(dataset.onset_s > hold)
    before = dataset.t_20hz_s < hold[:, None]
    assert not dataset.slip_20hz[before].any()
    assert dataset.slip_20hz.any(axis=1).all()
    # the fingers slid most of the commanded 12 mm along the block, which stayed put
    assert np.all(dataset.rel_disp_20hz_m[:, -1] > 0.008)
    assert np.all(dataset.clamp_creep_m < 5e-5)
    clear = np.abs(dataset.rel_speed_20hz_m_s - 1e-3) > 1e-6  # float32 storage
    np.testing.assert_array_equal(dataset.slip_20hz[clear],
                                  dataset.rel_speed_20hz_m_s[clear] > 1e-3)


def test_forces_rise_with_the_grip_level(dataset):
    hold = dataset.t_20hz_s[0] < dataset.parameters["hold_s"][0]
    force = dataset.force_20hz_n[:, hold].mean(axis=1)
    assert np.all(np.diff(force) > 0.5), force
    assert np.all(np.diff(dataset.normal_force_n) > 0.5)
    assert force[0] > 1.0 and force[-1] < 9.0


def test_parameters_lie_outside_the_rig_ranges(dataset):
    drawn = [draw_instance(s, i, 5.0) for s in range(5) for i in range(20)]
    rng = np.random.default_rng(0)
    rig = [RigCase.randomized(2.0, 0.5, rng) for _ in range(200)]
    rig_values = {
        "pad_mu_kinetic_ratio": [c.mu_kinetic_ratio for c in rig],
        "pad_contact_timeconst_s": [c.contact_timeconst_s for c in rig],
        "pad_normal_stiffness_n_m": [c.pad_normal_stiffness_n_m for c in rig],
        "load_cell_noise_std_n": [c.load_cell.noise_std_n for c in rig],
        "load_cell_offset_n": [c.load_cell.offset_n for c in rig],
        "load_cell_bandwidth_hz": [c.load_cell.bandwidth_hz for c in rig],
    }
    for name, (low, high) in RIG_RANGES.items():
        # RIG_RANGES tracks rig.py's draws
        if name in rig_values:
            assert low <= min(rig_values[name]) and max(rig_values[name]) <= high, name
        values = np.array([getattr(p, name) for p in drawn])
        if name == "load_cell_offset_n":
            values = np.abs(values)
            assert {p.load_cell_offset_n > 0 for p in drawn} == {True, False}
        assert np.all((values < low) | (values > high)), name
        exp_low, exp_high = EXPERIMENTAL_RANGES[name]
        assert exp_low <= values.min() and values.max() <= exp_high
    manifest = dataset.manifest["generator"]
    assert manifest["rig_ranges"] == {k: list(v) for k, v in RIG_RANGES.items()}
    assert set(dataset.mu) == set(dataset.parameters["pad_mu_static"])


def test_deterministic_for_a_seed(dataset):
    again = simulate_experimental_instance(dataset.instance(2))
    for name in ("force_20hz_n", "rel_disp_20hz_m", "rel_speed_20hz_m_s", "raw_250hz_n"):
        np.testing.assert_array_equal(np.asarray(again[name], dtype=np.float32),
                                      getattr(dataset, name)[2], err_msg=name)
    assert again["onset_s"] == dataset.onset_s[2]
    assert draw_instance(SEED, 2, 6.5, **{k: v for k, v in TINY.items()
                                          if k != "instances"}) == dataset.instance(2)
    assert draw_instance(SEED + 1, 2, 6.5) != draw_instance(SEED, 2, 6.5)


def test_manifest_format_hashes_and_no_pickles(pristine, dataset):
    manifest = json.loads((pristine / MANIFEST_NAME).read_text())
    assert manifest["format"] == FORMAT == "bt-assembly-xarm/1" and manifest["complete"]
    assert manifest["n_cases"] == 4 and set(manifest["arrays"]) == set(ARRAYS)
    assert [e["case_ids"] for e in manifest["shards"]] == [[0], [1], [2], [3]]
    for entry in manifest["shards"]:
        path = pristine / entry["file"]
        with zipfile.ZipFile(path) as archive:
            assert sorted(archive.namelist()) == sorted(f"{k}.npy" for k in ARRAYS)
        with np.load(path, allow_pickle=False) as npz:
            assert all(npz[k].dtype != object for k in npz.files)
        assert len(entry["sha256"]) == 64
    assert manifest["case_parameters"]["grip_level_mm"] == list(GRIP_LEVELS_MM)


def test_rerun_keeps_shards_and_other_parameters_are_refused(pristine, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(pristine, copy)
    summary = generate_experimental_dataset(copy, SEED, workers=1, **TINY)
    assert summary.generated_cases == 0 and len(summary.kept_shards) == 4
    with pytest.raises(ExperimentalDatasetMismatchError, match="seed 3 != 4"):
        generate_experimental_dataset(copy, SEED + 1, **TINY)


def test_load_errors_name_the_file(pristine, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(pristine, copy)
    shard = copy / "shard_00001.npz"
    shard.write_bytes(shard.read_bytes()[:-10])
    with pytest.raises(ExperimentalDatasetError, match=r"shard_00001\.npz.*SHA-256"):
        load_experimental_dataset(copy)
    with pytest.raises(RigDatasetError, match=r"shard_00001\.npz.*corrupt"):
        load_experimental_dataset(copy, verify=False)
    with pytest.raises(ExperimentalDatasetError, match="manifest"):
        load_experimental_dataset(tmp_path / "nothing")


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="multiple"):
        generate_experimental_dataset(tmp_path, 0, instances=6)
    with pytest.raises(ValueError, match="slide_distance_m"):
        generate_experimental_dataset(tmp_path, 0, instances=4, slide_distance_m=0.1)
    with pytest.raises(ValueError, match="seed"):
        generate_experimental_dataset(tmp_path, -1)


def test_set_pad_friction_overrides_the_episode():
    world = AssemblyWorld(randomize=True)
    with pytest.raises(UsageError, match="reset"):
        world.set_pad_friction(0.9, 0.5)
    world.reset(1)
    world.set_pad_friction(0.95, 0.6)
    assert (world.episode.pad_mu_static, world.episode.pad_mu_kinetic) == (0.95, 0.6)
    pair = pair_index(world.model, "left_pad", "black_block")
    assert world.model.pair_friction[pair, 0] == pytest.approx(0.95)
    with pytest.raises(UsageError, match="mu_kinetic"):
        world.set_pad_friction(0.5, 0.6)
    world.reset(1)  # the next reset draws again
    assert world.episode.pad_mu_static < 0.8
    world.close()
