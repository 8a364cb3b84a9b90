"""Is the slip signature physical? The shipped rig LSTM with the rig's slip mechanisms off.

Runs :func:`bt_assembly.slip_study.ablation.run_ablation` (the same ablation as the slip report's,
which runs it on the Model 1 it trains) on the shipped rig-trained LSTM (Model 1,
``weights: shipped``): 48 cases (forces 0.1-5 N x friction 0.2-0.8, two noise seeds) with
every mechanism on, with the static/kinetic drop and the pad's compliance off, and with all
four off.

Run ``python bench/slip_ablation.py``; writes ``bench/results/slip_ablation.json``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from bt_assembly.slip.neural import LstmDetector
from bt_assembly.slip_study.ablation import run_ablation

RESULTS = Path(__file__).resolve().parent / "results" / "slip_ablation.json"


def main() -> int:
    started = time.perf_counter()
    result = run_ablation(LstmDetector(weights="shipped"))
    for name, scores in result["variants"].items():
        print(f"{name:<30} {json.dumps(scores)}")
    report = {**result, "detector": "lstm (shipped, rig Model 1)",
              "wall_s": round(time.perf_counter() - started, 1)}
    RESULTS.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
