"""What a ``--randomization wide`` campaign's failures and false declarations drew.

Each episode's draws are a function of its seed (:mod:`bt_assembly.sim.randomization`), so
they are drawn again here, not stored: the friction, the heavy object's mass and place, the
block masses, the light, the camera's mounting error, the load cell's noise, offset and late
readings. Prints every failed episode with its draws and the outcome by the draws that matter
most to the task (the heavy object's mass against the pads' friction, the late reading, the
load cell's noise), and writes them beside the campaign's records.

    python bench/wide_draws.py reports/campaigns/assembly_wide

Writes ``DIR/draws.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from itertools import pairwise
from pathlib import Path

import numpy as np

from bt_assembly.campaign_records import EPISODES_FILE
from bt_assembly.sim.randomization import draw_physics, draw_wide
from bt_assembly.sim.world import BLOCKS

#: Bins of the heavy object's mass (kg) and of the load cell's noise (N).
MASS_BINS = (1.0, 2.0, 3.0, 4.0, 5.0)
NOISE_BINS = (0.005, 0.01, 0.02, 0.03)


def draws(seed: int) -> dict[str, object]:
    """Everything episode ``seed`` of a wide campaign drew, besides the block layout."""
    physics = draw_physics(np.random.default_rng(seed), "wide")
    return {**{k: round(v, 4) for k, v in physics.items()},
            **draw_wide(seed, BLOCKS).as_dict()}


def tally(episodes: list[dict], labels: list[str]) -> dict[str, dict[str, int]]:
    """Episodes, successes and false declarations per label (one label an episode), in the
    labels' first-seen order."""
    out: dict[str, dict[str, int]] = {}
    for episode, label in zip(episodes, labels, strict=True):
        row = out.setdefault(label, {"episodes": 0, "succeeded": 0, "false_declarations": 0})
        row["episodes"] += 1
        row["succeeded"] += int(episode["success"])
        row["false_declarations"] += episode["false_declarations"]
    return out


def by_bins(episodes: list[dict], values: list[float], edges: tuple[float, ...],
            unit: str) -> dict[str, dict[str, int]]:
    """:func:`tally` per bin of ``values`` (the last bin holds its upper edge), every bin
    listed in order, empty ones too."""
    bins = [f"{low:g}-{high:g} {unit}" for low, high in pairwise(edges)]
    labels = [bins[min(int(np.searchsorted(edges, v, side="right")) - 1, len(bins) - 1)]
              for v in values]
    counts = tally(episodes, labels)
    empty = {"episodes": 0, "succeeded": 0, "false_declarations": 0}
    return {label: counts.get(label, dict(empty)) for label in bins}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="a campaign folder run with --randomization wide")
    args = parser.parse_args()
    folder = Path(args.folder)
    lines = (folder / EPISODES_FILE).read_text().splitlines()
    header = json.loads(lines[0])
    if header.get("randomization") != "wide":
        print(f"{folder}: not a --randomization wide campaign", file=sys.stderr)
        return 1
    episodes = sorted((json.loads(line) for line in lines[1:] if line.strip()),
                      key=lambda e: e["seed"])
    drawn = [draws(e["seed"]) for e in episodes]
    failures = [{"seed": e["seed"], "safety": e["safety"], "failed_node": e["failed_node"],
                 "reason": e["failure_reason"], "draws": d}
                for e, d in zip(episodes, drawn, strict=True) if not e["success"]]
    # what the finishing push must overcome: the heavy object's friction on the floor
    load = [d["heavy_mass_kg"] * 9.81 * d["heavy_table_mu"] for d in drawn]
    result = {
        "campaign": str(folder), "episodes": len(episodes),
        "succeeded": sum(e["success"] for e in episodes),
        "failures": failures,
        "by_heavy_mass": by_bins(episodes, [d["heavy_mass_kg"] for d in drawn], MASS_BINS,
                                 "kg"),
        "by_load_cell_noise": by_bins(episodes, [d["load_cell_noise_n"] for d in drawn],
                                      NOISE_BINS, "N"),
        "by_late_reading": dict(sorted(tally(
            episodes, [str(d["reading_delay_samples"]) for d in drawn]).items())),
        "heavy_friction_force_n": {"min": round(min(load), 2), "max": round(max(load), 2)},
    }
    (folder / "draws.json").write_text(json.dumps(result, indent=1) + "\n")
    print(f"{folder}: {result['succeeded']}/{result['episodes']} succeeded")
    for failure in failures:
        d = failure["draws"]
        print(f"  seed {failure['seed']} ({failure['safety']}): {failure['reason']}\n"
              f"    heavy {d['heavy_mass_kg']} kg at mu {d['heavy_table_mu']}, pad mu "
              f"{d['pad_mu_static']}/{d['pad_mu_kinetic']}, block-table mu "
              f"{d['block_table_mu']}, noise {d['load_cell_noise_n']:.3f} N, late "
              f"{d['reading_delay_samples']}, light {d['light_scale']:.2f}")
    for key in ("by_heavy_mass", "by_load_cell_noise", "by_late_reading"):
        print(f"{key}: " + ", ".join(f"{k}: {v['succeeded']}/{v['episodes']}"
                                     for k, v in result[key].items()))
    print(f"wrote {folder / 'draws.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
