"""The task without a behaviour tree: pick, mate, gentle push slips, firm regrip pushes."""

from __future__ import annotations

from bt_assembly.sim.scripted import run_scripted_assembly


def test_gentle_grip_slips_and_firm_regrip_moves_the_heavy_object():
    result = run_scripted_assembly(seed=1)
    assert result.latched
    assert 3.0 < result.gentle_grip_n < 8.0
    assert result.firm_grip_n > 10.0
    # gentle: the block slides in the fingers while the heavy object barely moves
    assert result.gentle_slip_m > 0.02
    assert result.gentle_heavy_m < 0.005
    # firm, after the 8 cm back-off: the push moves the heavy object at least 5 cm
    assert result.firm_heavy_m >= 0.05
    assert result.firm_slip_m < 0.01
