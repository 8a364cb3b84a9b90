"""Benchmark: generating each slip-zoo domain's default set, and what the sets hold.

For every domain of :data:`bt_assembly.slip_study.domains.DOMAINS` (or those named), generates
its default set into an empty temporary folder (or ``--out DIR/<domain>``) with
:func:`~bt_assembly.slip_study.domains.domain_set.generate_domain_set`, loads it back, and
reports the wall-clock time and cases per second, the simulation time per 10 s of trace, the
grasp model's own time per 10 s (in this process, without the sensor chain and the
counterfactual run), and the set's content: traces, minutes, slipping traces, slip events,
events "expected invisible" (``visibility_hint`` < 3 noise stds: the reading changes by less
than that around the onset, whatever moved it), first events whose slip signature (the
difference slip itself makes to the noiseless reading) is under 3 noise stds, the minutes of
stable grasp and of disturbed samples, and how the mechanics were drawn. Prints a table and
writes ``bench/results/slip_domains.json``. The aim (issue): under 60 s per default set on 2
cores.

Usage: ``python bench/bench_slip_domains.py [--workers 2] [--seed 0] [--domains a,b]
[--out DIR]``
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bt_assembly.slip_study.domains import DOMAINS
from bt_assembly.slip_study.domains.domain_set import (
    draw_case,
    generate_domain_set,
    load_domain_set,
)
from bt_assembly.slip_study.domains.grasp_model import simulate_grasp
from bt_assembly.slip_study.domains.scenario import INVISIBLE_BELOW, build_loads
from bt_assembly.slip_study.shard_format import MANIFEST_NAME


def _share(traces, test) -> float:
    return float(np.mean([bool(test(t.params)) for t in traces]))


def grasp_model_ms_per_10s(name: str, seed: int, cases: int = 20) -> float:
    """The grasp model alone (no sensor chain, no counterfactual), in this process: ms per
    10 s of trace over the domain's first ``cases`` cases."""
    specs = [draw_case(name, seed, i) for i in range(cases)]
    loads = [build_loads(spec) for spec in specs]
    start = time.perf_counter()
    for spec, load in zip(specs, loads, strict=True):
        simulate_grasp(spec.mechanics, load)
    return 1e4 * (time.perf_counter() - start) / sum(spec.duration_s for spec in specs)


def run(name: str, out: Path, args: argparse.Namespace) -> dict[str, object]:
    """Generate domain ``name``'s default set into ``out`` (empty) and summarize it."""
    if (out / MANIFEST_NAME).exists():
        raise SystemExit(f"{out} already holds a set; give an empty folder to time a full "
                         "generation")
    summary = generate_domain_set(name, out, args.seed, workers=args.workers)
    traces = load_domain_set(out)
    seconds = sum(t.n - 1 for t in traces) / 20.0
    slipping = [t for t in traces if t.slip.any()]
    stable = sum(float((~t.slip).sum()) for t in traces) / 20.0
    disturbed = sum(float((t.disturbed & ~t.slip).sum()) for t in traces) / 20.0
    signature = [t.params["slip_signature_snr"] for t in slipping]
    return {
        "cases": summary.n_cases,
        "workers": summary.workers,
        "wall_s": round(summary.wall_s, 2),
        "cases_per_s": round(summary.cases_per_s, 2),
        "simulate_ms_per_case": round(1000 * summary.simulate_s / summary.generated_cases, 1),
        "simulate_ms_per_10s_trace": round(1e4 * summary.simulate_s / seconds, 1),
        "grasp_model_ms_per_10s": round(grasp_model_ms_per_10s(name, args.seed), 1),
        "bytes_on_disk": sum(p.stat().st_size for p in out.iterdir()),
        "trace_minutes": round(seconds / 60, 1),
        "mean_trace_s": round(seconds / len(traces), 2),
        "slipping_traces": len(slipping),
        "slip_events": int(sum(t.params["n_slip_events"] for t in traces)),
        "invisible_events_hint_below_3": int(sum(t.params["n_invisible_events"]
                                                  for t in traces)),
        "first_events_signature_below_3": int(sum(1 for s in signature
                                                   if s is None or s < INVISIBLE_BELOW)),
        "stable_grasp_minutes": round(stable / 60, 1),
        "disturbed_stable_minutes": round(disturbed / 60, 1),
        "disturbed_traces": int(sum(1 for t in traces if t.disturbed.any())),
        "share_curved_pad": round(_share(traces, lambda p: p["mech_pad_shape"] == "curved"),
                                  2),
        "share_textured": round(_share(traces, lambda p: p["mech_texture_amplitude"] > 0), 2),
        "share_coupling_below_0.02": round(_share(traces,
                                                  lambda p: abs(p["coupling_total"]) < 0.02),
                                           2),
        "share_force_servo": round(_share(traces, lambda p: p["mech_servo_mode"] == "force"),
                                   2),
        "share_both_fingers": round(_share(traces, lambda p: p["mech_instrumented"] == "both"),
                                    2),
        "share_decimated": round(_share(traces, lambda p: p["sensor_resample"] == "latest"),
                                 2),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--domains", default=",".join(DOMAINS),
                        help="comma-separated domain names (default: all)")
    parser.add_argument("--out", type=Path, help="keep the sets in DIR/<domain>")
    parser.add_argument("--results", type=Path,
                        default=Path(__file__).parent / "results" / "slip_domains.json")
    args = parser.parse_args(argv)
    names = [n for n in args.domains.split(",") if n]
    results: dict[str, object] = {}
    for name in names:
        if args.out is not None:
            results[name] = run(name, args.out / name, args)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                results[name] = run(name, Path(tmp) / name, args)
        row = results[name]
        print(f"{name:15s} {row['cases']:4d} cases {row['wall_s']:6.1f} s "
              f"({row['cases_per_s']:5.1f}/s, {row['simulate_ms_per_10s_trace']:5.1f} ms per "
              f"10 s, model {row['grasp_model_ms_per_10s']:4.1f}) {row['trace_minutes']:5.1f} min, "
              f"{row['slip_events']:4d} slip events, "
              f"{row['invisible_events_hint_below_3']:4d} hint < 3, "
              f"{row['first_events_signature_below_3']:4d} signature < 3, "
              f"{row['stable_grasp_minutes']:5.1f} min stable "
              f"({row['disturbed_stable_minutes']:5.1f} disturbed)", flush=True)
    record = {"seed": args.seed, "cpu": platform.processor() or platform.machine(),
              "python": platform.python_version(), "domains": results}
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
