"""The slip report: Tables I-III regenerated on tiny datasets in quick mode, and the paper's
values as transcribed."""

from __future__ import annotations

import json

import pytest

from bt_assembly.slip_study.datasets import generate_rig_dataset
from bt_assembly.slip_study.experimental import (
    generate_experimental_dataset,
    load_experimental_dataset,
)
from bt_assembly.slip_study.feasibility import dataset_latency_bound
from bt_assembly.slip_study.report import (
    CELLS,
    PAPER,
    TABLE2_MODELS,
    VOTE,
    build_report,
    paper_table2,
)

TINY_EXP = dict(instances=4, hold_s=0.4, slide_distance_m=0.012, slide_speed_m_s=0.025,
                tail_s=0.2)


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    root = tmp_path_factory.mktemp("report-data")
    generate_rig_dataset(root / "rig", seed=0, workers=1, forces=4, frictions=3,
                         duration_s=3.5)
    generate_experimental_dataset(root / "exp", seed=0, workers=1, **TINY_EXP)
    return root / "rig", root / "exp"


@pytest.fixture(scope="module")
def built(datasets, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    lines = []
    report = build_report(*datasets, out, seed=0, quick=True, progress=lines.append)
    return out, report, lines


def test_writes_the_three_files(built):
    out, report, lines = built
    assert (out / "report.md").is_file() and (out / "report.json").is_file()
    assert (out / "fig6_lstm.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob("*.tmp"))
    on_disk = json.loads((out / "report.json").read_text())
    assert on_disk == report
    assert report["format"] == "bt-assembly-slip-report/1" and report["complete"] is True
    assert report["settings"]["quick"] is True and report["settings"]["epochs"] == 1
    assert report["figure"]["file"] == "fig6_lstm.png"
    assert lines and lines[-1].startswith("wrote ")
    text = (out / "report.md").read_text()
    for heading in ("## Table I", "## Table II", "## Table III", "## Beyond the paper",
                    "## Method"):
        assert heading in text
    assert "(95.88)" in text and "(96.1)" in text and "build_report(" in text
    assert "Normalized Force Gradient" in text and "…" not in text


def _check_cells(row, paper):
    assert set(row["cells"]) == set(CELLS)
    for key, cell in row["cells"].items():
        assert {"ours", "paper", "ci95", "windows"} <= set(cell)
        assert cell["paper"] == (None if paper is None else paper[key])
        if cell["ours"] is not None:
            assert 0.0 <= cell["ours"] <= 100.0
            low, high = cell["ci95"]
            assert low <= cell["ours"] <= high


def test_fig6_draws_the_heuristic_beside_the_lstm_and_table1_shows_its_threshold(built):
    """The paper's Fig. 6: a-b (the Table I heuristic) beside c-d (the LSTM), same traces."""
    out, report, _ = built
    assert (out / "fig6.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert report["figure6"]["file"] == "fig6.png"
    assert report["figure6"]["rig_case_index"] == report["figure"]["rig_case_index"]
    (row,) = report["table1"]
    assert row["threshold_n_s"] > 0 and "fig6.png" in (out / "report.md").read_text()


def test_every_cell_of_the_three_tables(built):
    _, report, _ = built
    assert len(report["table1"]) == 1
    _check_cells(report["table1"][0], PAPER["table1"][0])

    rows = {(r["model"], r["trained_on"]): r for r in report["table2"]}
    assert set(rows) == {(m, t) for m, _ in TABLE2_MODELS for t in ("rig", "experimental")}
    for (model, trained_on), row in rows.items():
        _check_cells(row, paper_table2(model, trained_on))
        assert row["split"] == ("condition" if trained_on == "rig" else "instance 70/30")
    assert paper_table2("lstm", "experimental") is None  # the paper has no such row
    assert all(cell["ours"] is not None for cell in rows["lstm", "rig"]["cells"].values())

    assert [r["model"] for r in report["table3"]] == list(range(1, 13))
    for row, paper in zip(report["table3"], PAPER["table3"], strict=True):
        _check_cells(row, paper)
    assert [r["input"] for r in report["table3"][9:]] == ["normalized_gradient"] * 3
    assert [r["tagging"] for r in report["table3"][:3]] == ["rel_motion_10", "rel_motion_5",
                                                            "incipient_2"]
    # Model 1 is Table II's rig-trained LSTM, trained once
    lstm = rows["lstm", "rig"]["cells"]
    assert [lstm[k]["ours"] for k in CELLS] == \
        [report["table3"][0]["cells"][k]["ours"] for k in CELLS]
    by_case = report["table3_model1_by_case"]
    assert by_case["split"] == "case 70/30"
    _check_cells(by_case, PAPER["table3"][0])


def test_guard_metrics_beyond_the_paper(built):
    _, report, _ = built
    assert [e["model"] for e in report["beyond"]] == [m for m, _ in TABLE2_MODELS]
    for entry in report["beyond"]:
        assert entry["aggregator"] == {"kind": "vote", "window": 10, "threshold": 7}
        assert entry["stable_minutes"] > 0 and entry["false_alarms"] >= 0
        assert entry["false_alarms_per_min"] == pytest.approx(
            entry["false_alarms"] / entry["stable_minutes"])
        assert len(entry["latency_s"]) == entry["slipping_instances"]
        assert 0 <= entry["detected"] <= entry["slipping_instances"]
        for key in CELLS:
            assert set(entry[key]) == {"value", "ci95"}
        cusum = entry["cusum"]  # the faster aggregator, on the same probabilities
        assert cusum["aggregator"] == {"kind": "cusum", "drift": 0.5, "threshold": 2.0}
        assert cusum["stable_minutes"] == entry["stable_minutes"]
        assert len(cusum["latency_s"]) == entry["slipping_instances"]


def test_ablation_of_the_slip_mechanisms(built):
    out, report, _ = built
    ablation = report["ablation"]
    assert set(ablation["variants"]) == {"full", "no_static_kinetic_compliance", "none"}
    assert ablation["variants"]["none"]["mechanisms_off"] == ["lever", "static_kinetic",
                                                              "texture", "compliance"]
    for scores in ablation["variants"].values():
        assert scores["slipping_cases"] == ablation["cases"] == 2
        assert scores["windows"] > 0 and 0 <= scores["specificity"] <= 1
    text = (out / "report.md").read_text()
    assert "## The slip signature is physical: ablation" in text
    assert "none (no lever, drop, texture or compliance)" in text


def test_what_the_tags_allow(datasets, built):
    out, report, _ = built
    bounds = report["feasibility"]
    assert [(b["aggregator"]["kind"], b["latency_s"], b["tagging"]) for b in bounds] == [
        ("vote", 0.4, "rel_motion_10"), ("vote", 0.4, "rel_motion_5"),
        ("cusum", 0.2, "rel_motion_10"), ("cusum", 0.2, "rel_motion_5")]
    # The tiny records slip 0.54-0.69 s in and their first window ends at 0.95 s: no tick
    # within the targets has the 7 (vote) or 4 (CUSUM) windows an alarm needs behind it.
    for bound in bounds:
        assert bound["slipping_records"] == TINY_EXP["instances"]
        assert bound["needed_in_time"] == 2
        assert bound["cost_counts"] == {"inf": 4}
        assert bound["min_false_positives"] is None and bound["max_specificity"] is None
    assert bounds[0]["no_slip_windows"] == bounds[2]["no_slip_windows"] > 0
    # Given a second, every slip can be caught with no flag on a no-slip window.
    late = dataset_latency_bound(load_experimental_dataset(datasets[1]), 1.0, VOTE)
    assert late["cost_counts"] == {"0": 4} and late["max_specificity"] == 1.0
    text = (out / "report.md").read_text()
    assert "## What the tags allow: latency against specificity" in text
    assert (f"| vote | < 400 ms | Rel. motion (10) | inf (4 slips) | n/a of "
            f"{bounds[0]['no_slip_windows']} | n/a |") in text


def test_rig_trained_rows_train_on_augmented_windows(built):
    out, report, _ = built
    for table in ("table1", "table2", "table3"):
        for row in report[table]:
            augmented = row["trained_on"] == "rig" and row["model"] != "heuristic"
            assert row["augmentation"] == ({"noise_n": 0.05, "gain": 4.0} if augmented
                                           else {"noise_n": 0.0, "gain": 1.0}), row["label"]
    assert "gain log-uniform in [1, 4]" in (out / "report.md").read_text()


def test_seeded(datasets, built, tmp_path):
    _, first, _ = built
    again = build_report(*datasets, tmp_path, seed=0, quick=True, progress=None)
    for table in ("table1", "table2", "table3"):
        assert [r["cells"] for r in again[table]] == [r["cells"] for r in first[table]]
    assert again["beyond"] == first["beyond"]


def test_paper_values_as_printed():
    (table1,) = PAPER["table1"]
    assert (table1["rig_specificity"], table1["rig_sensitivity"], table1["exp_specificity"],
            table1["exp_sensitivity"]) == (95.88, 28.09, 86.82, 24.17)
    model1 = PAPER["table3"][0]
    assert (model1["rig_specificity"], model1["rig_sensitivity"], model1["exp_specificity"],
            model1["exp_sensitivity"]) == (96.1, 95.2, 93.1, 78)
    assert PAPER["table3"][11]["input"] == "Force Gradient"  # as printed ...
    assert PAPER["table3"][11]["feature"] == "normalized_gradient"  # ... and as meant
    assert (PAPER["table3"][11]["rig_specificity"], PAPER["table3"][11]["exp_sensitivity"]) \
        == (82, 21)
    rnn = paper_table2("rnn", "experimental")
    assert (rnn["rig_sensitivity"], rnn["rig_specificity"], rnn["exp_sensitivity"],
            rnn["exp_specificity"]) == (88.74, 3.68, 80.66, 63.6)
    svm = paper_table2("svm", "rig")
    assert (svm["rig_sensitivity"], svm["exp_sensitivity"]) == (86.3, 72.31)
    assert len(PAPER["table2"]) == 9 and len(PAPER["table3"]) == 12
