"""Benchmark: generating the paper's full rig dataset (3000 cases) on a few cores.

Times :func:`bt_assembly.slip_study.datasets.generate_rig_dataset` from an empty folder (a temporary
one unless ``--out DIR``), then loading it back, and reports the wall-clock time, cases per
second, the summed per-case simulation time (all workers) and the size on disk. Prints a table
and writes ``bench/results/rig_dataset.json``. The aim (issue): under 2 minutes on 2 cores.

Usage: ``python bench/bench_rig_dataset.py [--workers 2] [--seed 0] [--out DIR]``
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

from bt_assembly.slip_study.datasets import generate_rig_dataset, load_rig_dataset
from bt_assembly.slip_study.shard_format import MANIFEST_NAME
from bt_assembly.workers import MP_START_METHOD, ProgressBar


def run(out: Path, args: argparse.Namespace) -> dict[str, object]:
    """Generate into ``out`` (which must hold no dataset) and load it; return the figures."""
    if (out / MANIFEST_NAME).exists():
        raise SystemExit(f"{out} already holds a dataset; give an empty folder to time "
                         "a full generation")
    summary = generate_rig_dataset(
        out, args.seed, workers=args.workers, forces=args.forces, frictions=args.frictions,
        duration_s=args.duration, shard_size=args.shard_size,
        progress=None if args.quiet else ProgressBar())
    start = time.perf_counter()
    dataset = load_rig_dataset(out)
    load_s = time.perf_counter() - start
    files = [out / MANIFEST_NAME, *sorted(out.glob("shard_*.npz"))]
    size = sum(p.stat().st_size for p in files)
    return {
        "cases": summary.n_cases,
        "workers": summary.workers,
        "start_method": MP_START_METHOD,
        "duration_s_per_case": args.duration,
        "shard_size": args.shard_size,
        "wall_s": summary.wall_s,
        "cases_per_s": summary.cases_per_s,
        "simulate_s_summed": summary.simulate_s,
        "simulate_ms_per_case": 1000 * summary.simulate_s / summary.generated_cases,
        "load_s": load_s,
        "bytes_on_disk": size,
        "manifest_bytes": (out / MANIFEST_NAME).stat().st_size,
        "shards": len(files) - 1,
        "loaded_cases": len(dataset),
        "cpu": platform.processor() or platform.machine(),
        "python": platform.python_version(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--forces", type=int, default=150)
    parser.add_argument("--frictions", type=int, default=20)
    parser.add_argument("--duration", type=float, default=6.5, help="seconds per case")
    parser.add_argument("--shard-size", type=int, default=100)
    parser.add_argument("--out", type=Path, help="dataset folder (default: a temporary one)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--no-results", action="store_true",
                        help="do not write bench/results/rig_dataset.json")
    args = parser.parse_args(argv)
    if args.out is not None:
        results = run(args.out, args)
    else:
        with tempfile.TemporaryDirectory(prefix="rig-dataset-") as tmp:
            results = run(Path(tmp), args)
    rows = [
        ("cases", f"{results['cases']}"),
        ("workers (start method)", f"{results['workers']} ({results['start_method']})"),
        ("generation wall time (s)", f"{results['wall_s']:.1f}"),
        ("cases per second", f"{results['cases_per_s']:.1f}"),
        ("simulation per case, in a worker (ms)", f"{results['simulate_ms_per_case']:.1f}"),
        ("load with hash check (s)", f"{results['load_s']:.2f}"),
        ("size on disk (MB)", f"{results['bytes_on_disk'] / 1e6:.1f}"),
    ]
    print(f"{'benchmark':40} {'value':>14}")
    for name, value in rows:
        print(f"{name:40} {value:>14}")
    if not args.no_results:
        out = Path(__file__).parent / "results" / "rig_dataset.json"
        out.parent.mkdir(exist_ok=True)
        out.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
