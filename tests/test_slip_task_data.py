"""The task slip set: recorded push phases, their labels, and windows for training."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bt_assembly.errors import UsageError
from bt_assembly.slip_study.task_data import (
    PRE_PUSH_S,
    TASK_SLIP_SPEED_M_S,
    generate_task_dataset,
    load_task_dataset,
)
from bt_assembly.slip_study.training import windowed


@pytest.fixture(scope="module")
def task_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("task")
    generate_task_dataset(out, seed=10000, episodes=1, workers=2)
    return load_task_dataset(out)


def test_the_gentle_push_slips_and_the_firm_one_holds(task_set):
    kept = {entry["grip"]: entry for entry in task_set.manifest["kept"]}
    assert set(kept) == {"gentle", "firm"}
    assert kept["gentle"]["slip_samples"] >= 10  # the block slides for over half a second
    assert kept["firm"]["slip_samples"] == 0
    for t, force in zip(task_set.t_20hz_s, task_set.force_20hz_n, strict=True):
        assert np.allclose(np.diff(t), 0.05, atol=1e-6)  # one sample per tick, no gaps
        assert np.isfinite(force).all() and force.min() > 1.0  # a held grasp throughout


def test_each_trace_begins_with_the_settled_grasp_before_the_push(task_set):
    assert task_set.manifest["pre_s"] == PRE_PUSH_S
    for entry, pre, force in zip(task_set.manifest["kept"], task_set.pre_samples,
                                 task_set.force_20hz_n, strict=True):
        assert entry["pre_samples"] == pre
        # the grasp settles long before the push: the whole 2 s are there
        assert pre == round(PRE_PUSH_S / 0.05)
        assert entry["samples"] == len(force) and len(force) - pre >= 20


def test_a_set_of_the_first_format_loads_with_no_samples_before_the_push(task_set, tmp_path):
    import shutil

    shutil.copy(task_set.directory / "traces.npz", tmp_path / "traces.npz")
    manifest = dict(task_set.manifest, format="bt-assembly-task-slip/1")
    manifest["kept"] = [{k: v for k, v in e.items() if k != "pre_samples"}
                        for e in manifest["kept"]]
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    assert load_task_dataset(tmp_path).pre_samples == [0] * len(task_set)


def test_windows_use_the_task_sets_slip_threshold(task_set):
    data = windowed(task_set, np.arange(len(task_set)))
    gentle = [e["grip"] for e in task_set.manifest["kept"]].index("gentle")
    speed = task_set.rel_speed_20hz_m_s[gentle]
    assert task_set.slip_speed_m_s == TASK_SLIP_SPEED_M_S
    # creep between 1 and 5 mm/s is not slip on the task set
    assert data.tags[data.case_index != gentle].sum() == 0
    assert data.tags[data.case_index == gentle].sum() > 0
    assert np.isfinite(task_set.onset_s[gentle]) and (speed > TASK_SLIP_SPEED_M_S).any()


def test_a_folder_of_another_format_is_refused(tmp_path):
    with pytest.raises(UsageError, match="not a task slip set"):
        load_task_dataset(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "other"}))
    np.savez(tmp_path / "traces.npz", x=np.zeros(1))
    with pytest.raises(UsageError, match="not a task slip set of format"):
        load_task_dataset(tmp_path)


def test_random_tugs_are_reproducible_valid_faults_within_their_ranges(registry):
    from bt_assembly.faults.matrix import faults_from_entries
    from bt_assembly.slip_study.task_data import TUG_RANGES, random_tug

    tugs = [random_tug(seed) for seed in range(50)]
    assert tugs[7] == random_tug(7) and tugs[7] != tugs[8]
    for tug in tugs:
        for key, (low, high) in TUG_RANGES.items():
            assert low <= tug["tug"][key] <= high
    (choice,) = faults_from_entries([tugs[0]], registry)
    assert choice.name == "tug" and choice.params["when"] == "push_direction"
    assert choice.params["force_n"] == tugs[0]["tug"]["force_n"]


def test_generated_faults_are_validated(registry):
    from bt_assembly.errors import TreeError
    from bt_assembly.faults.matrix import faults_from_entries

    with pytest.raises(TreeError, match="parameter 'force_n' of fault 'tug'"):
        faults_from_entries([{"tug": {"at_s": 1.0, "force_n": -2.0}}], registry)


def test_an_undisturbed_set_records_no_faults(task_set):
    assert task_set.manifest["tugs"] is False
    assert all(entry["faults"] == [] for entry in task_set.manifest["kept"])
