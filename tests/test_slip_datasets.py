"""The rig dataset on disk: grid, randomization, determinism, shards, manifest, resuming.

A tiny grid (3 forces x 2 frictions, 2 s records, 2 cases per shard, 2 workers) keeps this fast;
one dataset is generated per module and copied where a test changes it.
"""

from __future__ import annotations

import io
import json
import math
import shutil
from dataclasses import fields

import numpy as np
import pytest

from bt_assembly.sim.rig import RigCase, simulate_rig_case
from bt_assembly.slip_study.datasets import (
    ARRAYS,
    FORMAT,
    RigDatasetError,
    RigDatasetMismatchError,
    generate_rig_dataset,
    load_rig_dataset,
    randomized_case,
    rig_grid,
)
from bt_assembly.slip_study.shard_format import MANIFEST_NAME
from bt_assembly.workers import MP_START_METHOD, ProgressBar

SEED = 7
TINY = dict(forces=3, frictions=2, duration_s=3.5, shard_size=2)
SHARDS = ["shard_00000.npz", "shard_00001.npz", "shard_00002.npz"]


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """A generated tiny dataset (do not modify: copy it with ``copy_of``)."""
    out = tmp_path_factory.mktemp("rig") / "data"
    calls = []
    summary = generate_rig_dataset(out, SEED, workers=2, progress=lambda *a: calls.append(a),
                                   **TINY)
    assert sorted(summary.generated_shards) == SHARDS and summary.kept_shards == []
    assert summary.generated_cases == 6 and summary.workers == 2
    assert calls == [(i, 6) for i in range(7)]
    return out


@pytest.fixture
def copy_of(pristine, tmp_path):
    def copy():
        target = tmp_path / "copy"
        shutil.copytree(pristine, target)
        return target
    return copy


def _arrays(directory):
    out = {}
    for name in SHARDS:
        with np.load(directory / name, allow_pickle=False) as npz:
            out[name] = {key: npz[key] for key in npz.files}
    return out


def _assert_same_arrays(a, b):
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].keys() == b[name].keys()
        for key in a[name]:
            np.testing.assert_array_equal(a[name][key], b[name][key], err_msg=f"{name}:{key}")


def test_grid_is_the_papers_in_force_major_order():
    grid = rig_grid()
    assert len(grid) == 3000
    assert [p.case_id for p in grid] == list(range(3000))
    forces = sorted({p.normal_force_n for p in grid})
    mus = sorted({p.mu for p in grid})
    assert len(forces) == 150 and len(mus) == 20
    assert forces[0] == 0.02 and forces[-1] == 5.0 and mus[0] == 0.2 and mus[-1] == 0.8
    np.testing.assert_allclose(np.diff(forces), (5.0 - 0.02) / 149)
    np.testing.assert_allclose(np.diff(mus), 0.6 / 19)
    assert grid[1].normal_force_n == 0.02 and grid[1].mu == mus[1]
    assert grid[20].normal_force_n == forces[1] and grid[20].mu == 0.2
    for p in grid:
        assert p.case_id == p.force_index * 20 + p.mu_index
        assert (p.normal_force_n, p.mu) == (forces[p.force_index], mus[p.mu_index])
    tiny = [(p.normal_force_n, p.mu) for p in rig_grid(3, 2)]
    np.testing.assert_allclose(tiny, [(0.02, 0.2), (0.02, 0.8), (2.51, 0.2), (2.51, 0.8),
                                      (5.0, 0.2), (5.0, 0.8)])
    with pytest.raises(ValueError):
        rig_grid(0, 20)


def test_randomization_depends_on_seed_and_case_id_only():
    point = rig_grid(3, 2)[4]
    case, noise_seed = randomized_case(SEED, point)
    assert (case, noise_seed) == randomized_case(SEED, point)
    rng = np.random.default_rng([SEED, 4])
    assert case == RigCase.randomized(point.normal_force_n, point.mu, rng)
    assert noise_seed == int(rng.integers(2**32))
    other, other_seed = randomized_case(SEED + 1, point)
    assert other.mu_kinetic_ratio != case.mu_kinetic_ratio and other_seed != noise_seed
    assert (other.normal_force_n, other.mu) == (case.normal_force_n, case.mu)
    # the same case id in a bigger grid draws the same parameters
    big = rig_grid(150, 20)[4]
    assert randomized_case(SEED, big)[0].hold_s == case.hold_s


def test_manifest_documents_the_dataset(pristine):
    manifest = json.loads((pristine / MANIFEST_NAME).read_text())
    assert manifest["format"] == FORMAT == "bt-assembly-rig/1"
    assert manifest["seed"] == SEED and manifest["n_cases"] == 6 and manifest["complete"]
    gen = manifest["generator"]
    assert {k: gen[k] for k in TINY} == TINY
    assert gen["forces"] == 3 and gen["normal_force_range_n"] == [0.02, 5.0]
    assert gen["mu_range"] == [0.2, 0.8] and "order" in gen and "randomization" in gen
    assert {"bt_assembly", "mujoco", "numpy", "python"} <= set(manifest["versions"])
    assert len(manifest["fingerprint"]) == 64
    assert set(manifest["arrays"]) == set(ARRAYS)
    assert [s["file"] for s in manifest["shards"]] == SHARDS
    assert [s["case_ids"] for s in manifest["shards"]] == [[0, 1], [2, 3], [4, 5]]
    import hashlib
    for shard in manifest["shards"]:
        digest = hashlib.sha256((pristine / shard["file"]).read_bytes()).hexdigest()
        assert shard["sha256"] == digest
    columns = manifest["case_parameters"]
    expected = {"case_id", "force_index", "mu_index", "noise_seed"}
    expected |= {f.name for f in fields(RigCase) if f.name != "load_cell"}
    expected |= {f"load_cell_{f.name}" for f in fields(RigCase.__dataclass_fields__[
        "load_cell"].default_factory())}
    assert set(columns) == expected
    assert all(len(values) == 6 for values in columns.values())
    for i, point in enumerate(rig_grid(3, 2)):
        case, noise_seed = randomized_case(SEED, point)
        assert columns["mu_kinetic_ratio"][i] == case.mu_kinetic_ratio
        assert columns["load_cell_noise_std_n"][i] == case.load_cell.noise_std_n
        assert columns["noise_seed"][i] == noise_seed


def test_shards_hold_no_objects_and_match_the_documented_format(pristine):
    for name in SHARDS:
        with np.load(pristine / name, allow_pickle=False) as npz:
            assert set(npz.files) == set(ARRAYS)
            for key in npz.files:
                arr = npz[key]
                assert arr.dtype != object
                spec = ARRAYS[key]
                assert arr.dtype.kind == "U" if spec.dtype == "str" else arr.dtype == spec.dtype
                sizes = {"case": 2, "n_20hz": 70, "n_250hz": 875}
                assert arr.shape == tuple(sizes[s] for s in spec.shape), key
    assert list((pristine).glob(".*")) == []  # no temporary files left


def test_loaded_dataset_is_consistent_with_the_simulator(pristine):
    ds = load_rig_dataset(pristine)
    assert len(ds) == 6 and ds.seed == SEED
    assert ds.case_id.tolist() == list(range(6))
    assert ds.force_20hz_n.shape == (6, 70) and ds.raw_250hz_n.shape == (6, 875)
    assert ds.raw_250hz_n.dtype == np.float32 and ds.t_20hz_s.dtype == np.float64
    np.testing.assert_allclose(ds.t_20hz_s[0], np.arange(70) / 20)
    np.testing.assert_allclose(ds.t_250hz_s, np.arange(875) / 250)
    # "latest" decimation: output k is raw sample floor(12.5 k), and so is the true force
    ends = np.floor(np.arange(70) * 12.5 + 1e-9).astype(int)
    np.testing.assert_array_equal(ds.force_20hz_n, ds.raw_250hz_n[:, ends])
    np.testing.assert_array_equal(ds.true_normal_20hz_n, ds.true_normal_250hz_n[:, ends])
    assert np.all(np.isfinite(ds.onset_s))  # every case slips within 3.5 s
    assert np.all(ds.slip_20hz == (ds.rel_speed_20hz_m_s > 1e-3))
    case, noise_seed = ds.rig_case(5)
    assert (case, noise_seed) == randomized_case(SEED, rig_grid(3, 2)[5])
    trace = simulate_rig_case(case, seed=noise_seed, duration_s=TINY["duration_s"])
    np.testing.assert_array_equal(ds.force_20hz_n[5], trace.out_20hz_n.astype(np.float32))
    np.testing.assert_array_equal(ds.rel_disp_20hz_m[5], trace.rel_disp_20hz_m.astype(np.float32))
    assert ds.onset_s[5] == trace.slip_onset_s
    assert ds.parameters["load_cell_decimation"].tolist() == ["latest"] * 6


def test_same_seed_same_arrays_whatever_the_workers(pristine, tmp_path):
    summary = generate_rig_dataset(tmp_path / "again", SEED, workers=1, **TINY)
    assert summary.workers == 1
    _assert_same_arrays(_arrays(pristine), _arrays(tmp_path / "again"))
    other = load_rig_dataset(generate_rig_dataset(tmp_path / "other", SEED + 1, workers=2,
                                                  **TINY).directory)
    ds = load_rig_dataset(pristine)
    np.testing.assert_array_equal(other.normal_force_n, ds.normal_force_n)
    assert np.all(other.parameters["hold_s"] != ds.parameters["hold_s"])
    assert not np.array_equal(other.force_20hz_n, ds.force_20hz_n)


def test_resume_regenerates_only_missing_and_corrupt_shards(pristine, copy_of):
    data = copy_of()
    (data / SHARDS[1]).unlink()
    corrupt = data / SHARDS[2]
    raw = bytearray(corrupt.read_bytes())
    raw[len(raw) // 2: len(raw) // 2 + 64] = bytes(64)
    corrupt.write_bytes(bytes(raw))
    kept_mtime = (data / SHARDS[0]).stat().st_mtime_ns
    calls = []
    summary = generate_rig_dataset(data, SEED, workers=2, progress=lambda *a: calls.append(a),
                                   **TINY)
    assert summary.kept_shards == [SHARDS[0]]
    assert sorted(summary.generated_shards) == SHARDS[1:]
    assert summary.generated_cases == 4
    assert calls == [(i, 6) for i in range(2, 7)]
    assert (data / SHARDS[0]).stat().st_mtime_ns == kept_mtime
    _assert_same_arrays(_arrays(pristine), _arrays(data))
    assert load_rig_dataset(data).case_id.tolist() == list(range(6))
    # a complete dataset: nothing to do
    again = generate_rig_dataset(data, SEED, workers=2, **TINY)
    assert again.generated_cases == 0 and again.kept_shards == SHARDS


class _Interrupt(Exception):
    pass


def test_interrupted_run_keeps_finished_shards_and_resumes(pristine, tmp_path):
    data = tmp_path / "data"

    def stop_after_three(done, total):
        if done >= 3:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        generate_rig_dataset(data, SEED, workers=2, progress=stop_after_three, **TINY)
    manifest = json.loads((data / MANIFEST_NAME).read_text())
    assert not manifest["complete"]
    written = [s["file"] for s in manifest["shards"] if s["sha256"] is not None]
    assert written and sorted(p.name for p in data.glob("shard_*.npz")) == written
    assert list(data.glob(".*")) == []
    with pytest.raises(RigDatasetError, match="incomplete") as err:
        load_rig_dataset(data)
    assert "shard_0000" in str(err.value)
    summary = generate_rig_dataset(data, SEED, workers=2, **TINY)
    assert summary.kept_shards == written and summary.generated_cases == 6 - 2 * len(written)
    _assert_same_arrays(_arrays(pristine), _arrays(data))


def test_shard_written_before_its_manifest_entry_is_adopted(copy_of):
    data = copy_of()
    manifest = json.loads((data / MANIFEST_NAME).read_text())
    manifest["shards"][1]["sha256"] = None  # interrupted between os.replace and the manifest
    manifest["complete"] = False
    (data / MANIFEST_NAME).write_text(json.dumps(manifest))
    summary = generate_rig_dataset(data, SEED, workers=2, **TINY)
    assert summary.generated_cases == 0 and summary.kept_shards == SHARDS
    assert load_rig_dataset(data).manifest["complete"]


def test_other_parameters_are_refused_naming_the_differences(copy_of):
    data = copy_of()
    before = _arrays(data)
    with pytest.raises(RigDatasetMismatchError, match="seed 7 != 8") as err:
        generate_rig_dataset(data, SEED + 1, workers=2, **TINY)
    assert str(data / MANIFEST_NAME) in str(err.value)
    with pytest.raises(RigDatasetMismatchError, match=r"duration_s 3\.5 != 4\.0"):
        generate_rig_dataset(data, SEED, workers=2, **{**TINY, "duration_s": 4.0})
    with pytest.raises(RigDatasetMismatchError, match="forces 3 != 4"):
        generate_rig_dataset(data, SEED, workers=2, **{**TINY, "forces": 4})
    manifest = json.loads((data / MANIFEST_NAME).read_text())
    manifest["case_parameters"]["hold_s"][0] += 0.1
    manifest["fingerprint"] = "0" * 64
    (data / MANIFEST_NAME).write_text(json.dumps(manifest))
    with pytest.raises(RigDatasetMismatchError, match=r"per-case parameters differ \(hold_s\)"):
        generate_rig_dataset(data, SEED, workers=2, **TINY)
    _assert_same_arrays(before, _arrays(data))  # nothing touched
    # shards of another dataset without a manifest are not overwritten silently either
    (data / MANIFEST_NAME).unlink()
    with pytest.raises(RigDatasetMismatchError, match="another dataset"):
        generate_rig_dataset(data, SEED + 1, workers=2, **TINY)
    summary = generate_rig_dataset(data, SEED + 1, workers=2, overwrite=True,
                                   **{**TINY, "forces": 1})
    assert summary.generated_shards == ["shard_00000.npz"]
    assert sorted(p.name for p in data.iterdir()) == [MANIFEST_NAME, "shard_00000.npz"]
    assert load_rig_dataset(data).seed == SEED + 1


def test_load_names_the_bad_file(copy_of):
    data = copy_of()
    shard = data / SHARDS[1]
    raw = bytearray(shard.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    shard.write_bytes(bytes(raw))
    with pytest.raises(RigDatasetError, match="SHA-256") as err:
        load_rig_dataset(data)
    assert err.value.path == shard and str(shard) in str(err.value)
    with pytest.raises(RigDatasetError, match="corrupt") as err:
        load_rig_dataset(data, verify=False)  # the zip's CRC or zlib catches it
    assert err.value.path == shard
    shard.unlink()
    with pytest.raises(RigDatasetError, match="missing") as err:
        load_rig_dataset(data)
    assert err.value.path == shard
    manifest_path = data / MANIFEST_NAME
    manifest = json.loads(manifest_path.read_text())
    manifest["format"] = "bt-assembly-rig/2"
    manifest_path.write_text(json.dumps(manifest))
    with pytest.raises(RigDatasetError, match="bt-assembly-rig/2") as err:
        load_rig_dataset(data)
    assert err.value.path == manifest_path
    with pytest.raises(RigDatasetError, match="no rig dataset"):
        load_rig_dataset(data / "nowhere")


def test_arguments_are_checked(tmp_path):
    for bad in (dict(seed=-1), dict(seed=1.5), dict(shard_size=0), dict(workers=0),
                dict(duration_s=0.0)):
        args = {"seed": SEED, **TINY, **bad}
        with pytest.raises(ValueError):
            generate_rig_dataset(tmp_path, **args)
    assert not (tmp_path / MANIFEST_NAME).exists()


def test_progress_bar_draws_counts_and_eta():
    stream = io.StringIO()
    bar = ProgressBar(stream, width=10, max_rate_hz=math.inf)
    bar(0, 4)
    bar(2, 4)
    bar(4, 4)
    text = stream.getvalue()
    assert "\r[..........] 0/4 cases" in text and "ETA ?" in text
    assert "[#####.....] 2/4 cases" in text and "ETA" in text.split("\r")[2]
    assert text.endswith("[##########] 4/4 cases, 0 s\n")


def test_workers_are_not_forked():
    assert MP_START_METHOD in ("forkserver", "spawn")
