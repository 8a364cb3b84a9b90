"""The ablation of the rig's slip mechanisms: what a detector sees with them switched off."""

from __future__ import annotations

import numpy as np
import pytest

from bt_assembly.slip_study.ablation import VARIANTS, ablation_case, run_ablation


class _Oracle:
    """Flags a window when its force moves more than a fixed step: a stand-in detector."""

    window_size, threshold = 20, 0.5

    def predict_proba(self, windows):
        spread = np.ptp(np.asarray(windows), axis=1)
        return (spread > 0.05).astype(float)


def test_cases_have_the_rig_sets_shape():
    case = ablation_case(2.0, 0.4)
    assert (case.normal_force_n, case.mu, case.slide_s, case.hold_s) == (2.0, 0.4, 2.0, 1.5)
    assert case.slide_speed_m_s * case.slide_s <= 0.05


def test_run_ablation_scores_each_variant():
    result = run_ablation(_Oracle(), forces_n=(3.0,), mus=(0.5,), seeds=(0,))
    assert result["cases"] == 1 and set(result["variants"]) == set(VARIANTS)
    full, none = result["variants"]["full"], result["variants"]["none"]
    assert full["slipping_cases"] == 1 and full["windows"] == 130 - 19
    # the lever, the drop and the texture move a 3 N grip's force while it slides; without
    # them the stand-in sees (almost) nothing
    assert full["sensitivity"] > 0.5 > none["sensitivity"]
    assert full["declared_within_1s"] == 1.0
    assert 0 <= none["specificity"] <= 1
    with pytest.raises(ValueError, match="unknown mechanism"):
        run_ablation(_Oracle(), forces_n=(1.0,), mus=(0.5,), seeds=(0,),
                     variants={"bad": ("magic",)})
