"""How much of the slip-onset signature in the 20 Hz normal force is physical (run directly).

Re-simulates the same rig cases four ways and measures the onset signature each time:

- ``full``: lever coupling and the static/kinetic friction drop both on;
- ``no_lever``: the hinge level with the contact (``lever_offset_m = 0``);
- ``no_static_kinetic``: ``mu_kinetic_ratio = 1``;
- ``none``: both off. What remains is MuJoCo's soft-contact artefact (the contact needs a
  little normal motion to start sliding) and the pad's shear geometry.

The signature is read from a clean load cell (no noise, no quantization, no offset; the 40 Hz
low-pass and the 20 Hz decimation kept), so the numbers are the mechanics', not the noise's:

- ``step_n``: mean of the 3 outputs after onset minus the mean of the 3 before (the onset
  sample itself excluded), in N;
- ``slope_change_n_s``: gradient over the 0.5 s after onset minus the gradient over the
  0.25 s before, in N/s (the lever's "falls while stuck, flat while sliding");
- ``slide_std_n``: std of the 20 Hz force from 0.5 s after onset to the end (chatter).

Prints one table per quantity (median of the signed values, median of absolute values, and
the median relative to N) and the artefact's share, ``none / full`` of the median |value|.
Note that the lever's fall while stuck and the static/kinetic rise at onset have opposite
signs in ``step_n``, so switching one off can make the step larger.
Usage: ``python bench/rig_signature.py [--quick]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from bt_assembly.sim.load_cell import LoadCellConfig
from bt_assembly.sim.rig import RigCase, RigTrace, simulate_rig_case

CLEAN_CELL = LoadCellConfig(noise_std_n=0.0, resolution_n=0.0)
VARIANTS: dict[str, tuple[str, ...]] = {
    "full": (),
    "no_lever": ("lever",),
    "no_static_kinetic": ("static_kinetic",),
    "none": ("lever", "static_kinetic"),
}


def signature(trace: RigTrace) -> dict[str, float]:
    """The onset signature of one trace (see the module docstring), NaN without onset."""
    t, f = trace.t_20hz_s, trace.out_20hz_n
    on = trace.slip_onset_s
    if not np.isfinite(on):
        return {"step_n": np.nan, "slope_change_n_s": np.nan, "slide_std_n": np.nan}
    k = int(np.searchsorted(t, on))  # first output at or after onset
    step = float(f[k + 1:k + 4].mean() - f[max(k - 3, 0):k].mean())
    before = (t >= on - 0.25) & (t < on)
    after = (t > on) & (t <= on + 0.5)
    slope_before = np.polyfit(t[before], f[before], 1)[0] if before.sum() >= 2 else np.nan
    slope_after = np.polyfit(t[after], f[after], 1)[0]
    sliding = t > on + 0.5
    return {"step_n": step, "slope_change_n_s": float(slope_after - slope_before),
            "slide_std_n": float(f[sliding].std())}


def grid(quick: bool) -> list[RigCase]:
    """Cases over the paper's force and friction ranges (a coarse subset of its grid)."""
    forces = (0.02, 0.5, 2.0, 5.0) if quick else (0.02, 0.1, 0.5, 1.0, 2.0, 3.5, 5.0)
    mus = (0.2, 0.8) if quick else (0.2, 0.4, 0.6, 0.8)
    return [RigCase(n, mu, load_cell=CLEAN_CELL) for n in forces for mu in mus]


def run(quick: bool = False) -> dict[str, dict[str, list[float]]]:
    """Measure every variant on every case; returns ``{variant: {quantity: values}}``."""
    cases = grid(quick)
    results: dict[str, dict[str, list[float]]] = {}
    for variant, off in VARIANTS.items():
        rows = [signature(simulate_rig_case(c.without(*off), seed=0)) for c in cases]
        results[variant] = {key: [r[key] for r in rows] for key in rows[0]}
        results[variant]["force_n"] = [c.normal_force_n for c in cases]
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="8 cases instead of 28")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    results = run(args.quick)
    n_cases = len(results["full"]["step_n"])
    print(f"{n_cases} cases x {len(VARIANTS)} variants, {time.perf_counter() - t0:.1f} s")
    for key in ("step_n", "slope_change_n_s", "slide_std_n"):
        print(f"\n{key}: median (signed), median |value|, median |value| / N, max |value| / N")
        for variant, res in results.items():
            signed = np.asarray(res[key])
            rel = np.abs(signed) / np.asarray(res["force_n"])
            print(f"  {variant:<18} {np.median(signed):+10.5f} {np.median(np.abs(signed)):10.5f}"
                  f"   {100 * np.median(rel):7.2f} %   {100 * rel.max():7.2f} %")
        full = statistics.median(np.abs(results["full"][key]))
        none = statistics.median(np.abs(results["none"][key]))
        if full > 0:
            print(f"  artefact share (none / full): {none / full:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
