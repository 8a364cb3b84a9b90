"""Plot what the 20 Hz load cell reads through stick, slip onset, sliding and the stop.

Two rig cases shaped like the rig set's records (1.5 s hold, a 2 s slide at 20 mm/s, then the
drive stops and the pad sticks again; 6.5 s), a low and a high grip force at the same
friction, with the default load cell (noise, quantization, 40 Hz bandwidth). Each panel shows
the true normal force (250 Hz), the load cell's 20 Hz stream, the slip onset and, on a twin
axis, the block-to-pad relative displacement. Writes ``bench/results/rig_stick_slip.png``.
Usage: ``python bench/rig_plot.py [--mu 0.5] [--low 0.5] [--high 4.0] [--speed 0.02]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from bt_assembly.sim.rig import RigCase, simulate_rig_case

OUT = Path(__file__).resolve().parent / "results" / "rig_stick_slip.png"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mu", type=float, default=0.5, help="static friction coefficient")
    parser.add_argument("--low", type=float, default=0.5, help="low grip force, N")
    parser.add_argument("--high", type=float, default=4.0, help="high grip force, N")
    parser.add_argument("--speed", type=float, default=0.02, help="slide speed, m/s")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)

    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for ax, force_n in zip(axes, (args.low, args.high), strict=True):
        case = RigCase(force_n, args.mu, slide_speed_m_s=args.speed, hold_s=1.5, slide_s=2.0)
        tr = simulate_rig_case(case, seed=0, duration_s=6.5)
        ax.plot(tr.t_250hz_s, tr.true_normal_250hz_n, color="0.6", lw=1,
                label="true normal force (250 Hz)")
        ax.plot(tr.t_20hz_s, tr.out_20hz_n, "o-", ms=3, lw=1, color="C0",
                label="load cell, 20 Hz")
        ax.axvline(case.hold_s, color="0.3", ls=":", lw=1, label="drive starts")
        ax.axvline(case.hold_s + case.slide_s, color="0.3", ls="--", lw=1, label="drive stops")
        ax.axvline(tr.slip_onset_s, color="C3", lw=1.5,
                   label=f"slip onset ({tr.slip_onset_s:.3f} s)")
        ax.set_ylabel("normal force (N)")
        ax.set_title(f"N0 = {force_n:g} N, mu_s = {case.mu:g}, mu_k = {case.mu_kinetic:.3g}, "
                     f"noise {case.load_cell.noise_std_n:g} N, {case.load_cell.bandwidth_hz:g} Hz")
        twin = ax.twinx()
        twin.plot(tr.t_20hz_s, 1e3 * tr.rel_disp_20hz_m, color="C2", lw=1.5,
                  label="relative displacement")
        twin.set_ylabel("block - pad displacement (mm)", color="C2")
        lines = ax.get_legend_handles_labels()
        more = twin.get_legend_handles_labels()
        ax.legend(lines[0] + more[0], lines[1] + more[1], loc="center left", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
