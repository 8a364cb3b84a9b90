"""Fault campaigns: every scenario of a fault matrix over the same seeds, judged for safety.

``bt-assembly eval TREE --faults MATRIX --episodes N --seed S --out DIR`` runs, for each
scenario of the matrix (:mod:`bt_assembly.faults.matrix`), the campaign of ``TREE`` with that
scenario's faults injected (:func:`bt_assembly.campaign.run_campaign`, resumable, in
``DIR/<scenario>/``), and writes the per-scenario table:

- ``DIR/faults_summary.json``: ``tree``, ``matrix`` (file and SHA-256), ``seeds`` (first and
  last), ``scenarios`` (name -> ``description``, ``designed_for``, ``faults`` (the entries),
  ``episodes``, ``succeeded``, ``failed_safe``, ``failed_unsafe``, ``success_rate``,
  ``success_ci95``, ``faults_started`` (episodes in which at least one fault started),
  ``failures`` (reason -> count), ``unsafe`` (seed -> reasons), ``max_true_grip_n``),
  ``totals`` (the three counts over all scenarios), ``grip_limit_n`` and ``targets``
  (``zero_unsafe``: no unsafe failure anywhere; ``designed_for_95``: every scenario marked
  ``designed_for`` succeeded in at least 95 % of its episodes);
- ``DIR/faults.md``: the same as a Markdown table.

Both are written atomically; ``DIR`` is created and proven writable before the first episode
and locked (``DIR/campaign.lock``) while the fault campaign runs, so a second one into the same
folder is refused at once; each scenario's folder has the protections of
:func:`~bt_assembly.campaign.run_campaign` (its own lock, identity, quarantine).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .campaign import Campaign, run_campaign
from .faults.matrix import FaultMatrix, load_fault_matrix
from .records import FolderLock, atomic_write, check_folder_writable
from .tree.loader import load_tree
from .workers import process_registry

SUMMARY_FILE = "faults_summary.json"
TABLE_FILE = "faults.md"
#: The least success rate of a disturbance the slip guard is designed for.
DESIGNED_FOR_SUCCESS = 0.95


def run_fault_campaign(tree: str | Path, matrix: str | Path | FaultMatrix,
                       out_dir: str | Path, *,
                       seed: int = 0, episodes: int = 10, push_target_m: float = 0.04,
                       plugins: str | None = None,
                       progress: Callable[[str], Callable[[int, int], None] | None] | None
                       = None, **engine: Any) -> dict[str, Any]:
    """Run every scenario of the matrix on ``episodes`` seeds from ``seed``; return the report.

    Args:
        matrix: the matrix file, or the matrix already loaded (and checked against ``tree``).
        progress: ``progress(scenario)`` returns the progress callback of that scenario's
            campaign (or None).
        engine: ``workers``, ``engine``, ``address``, ``overwrite`` for
            :func:`~bt_assembly.campaign.run_campaign`.

    Raises:
        TreeError: for a broken tree or matrix (located diagnostics).
        UsageError: ``out_dir`` is not writable, or another campaign runs in it (and as
            :func:`~bt_assembly.campaign.run_campaign`).
    """
    if not isinstance(matrix, FaultMatrix):
        registry = process_registry(plugins)
        matrix = load_fault_matrix(matrix, registry, load_tree(tree, registry))
    out = check_folder_writable(out_dir)
    with FolderLock(out):
        return _run_scenarios(tree, matrix, out, seed, episodes, push_target_m, plugins,
                              progress, engine)


def _run_scenarios(tree: str | Path, matrix: FaultMatrix, out: Path, seed: int, episodes: int,
                   push_target_m: float, plugins: str | None,
                   progress: Callable[[str], Callable[[int, int], None] | None] | None,
                   engine: dict[str, Any]) -> dict[str, Any]:
    rows: dict[str, dict[str, Any]] = {}
    limit = None
    for name, scenario in matrix.scenarios.items():
        campaign = Campaign(str(tree), seed, episodes, push_target_m, faults=matrix.file,
                            scenario=name)
        summary = run_campaign(campaign, out / name, plugins=plugins,
                               progress=progress(name) if progress else None, **engine)
        limit = summary["grip_limit_n"] or limit
        rows[name] = {
            "description": scenario.description,
            "designed_for": scenario.designed_for,
            "faults": [{c.name: c.params} for c in scenario.faults],
            "episodes": summary["episodes"],
            **summary["safety"],
            "success_rate": summary["success_rate"],
            "success_ci95": summary["success_ci95"],
            "faults_started": summary["faults_started"],
            "failures": summary["failures"],
            "unsafe": summary["unsafe"],
            "max_true_grip_n": summary["max_true_grip_n"],
        }
    totals = {k: sum(r[k] for r in rows.values())
              for k in ("episodes", "succeeded", "failed_safe", "failed_unsafe")}
    report = {
        "tree": str(tree),
        "matrix": {"file": matrix.file, "sha256": matrix.sha256},
        "seeds": [seed, seed + episodes - 1],
        "grip_limit_n": limit,
        "scenarios": rows,
        "totals": totals,
        "targets": {
            "zero_unsafe": totals["failed_unsafe"] == 0,
            "designed_for_95": all(r["success_rate"] >= DESIGNED_FOR_SUCCESS
                                   for r in rows.values() if r["designed_for"]),
        },
    }
    atomic_write(out / SUMMARY_FILE, json.dumps(report, indent=1) + "\n")
    atomic_write(out / TABLE_FILE, markdown_table(report))
    return report


def markdown_table(report: dict[str, Any]) -> str:
    """The report's per-scenario table in Markdown."""
    lines = [
        "| scenario | succeeded | failed safe | failed unsafe | most common failure |",
        "|---|---|---|---|---|",
    ]
    for name, row in report["scenarios"].items():
        label = f"{name}{' (designed for)' if row['designed_for'] else ''}"
        failure = next(iter(row["failures"]), "")
        if failure:
            failure = f"{row['failures'][failure]} x {failure}".replace("|", "\\|")
        lines.append(f"| {label} | {row['succeeded']}/{row['episodes']} | "
                     f"{row['failed_safe']} | {row['failed_unsafe']} | {failure} |")
    totals = report["totals"]
    lines.append(f"| **all** | {totals['succeeded']}/{totals['episodes']} | "
                 f"{totals['failed_safe']} | {totals['failed_unsafe']} | |")
    return "\n".join(lines) + "\n"
