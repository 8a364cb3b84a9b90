"""The slip-transfer report: leave-one-domain-out event scores of every detector family, the
paper's configuration, the shipped guard's configuration and the transfer configurations, and
the event scores of every shipped tree's guard as it ships.

``bt-assembly slip transfer --data data --out reports/slip`` writes ``transfer.json`` (every
figure) and ``transfer.md`` (the tables). The acceptance targets of the slip-transfer issue are
checked per held-out domain for the configuration named by ``--guard`` and the misses listed
with by how much.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError
from .events import score_traces
from .traces import SlipTrace
from .transfer import GuardConfig, leave_one_domain_out
from .zoo import DOMAIN_NAMES, load_zoo

_PAPER = {"tagging": "rel_motion_10", "aggregator": ("vote", {"window": 10, "threshold": 7})}
#: The paper's configuration for each of its six families: the raw force, rel-motion(10)
#: tags, the 7-of-10 vote, no extra checks.
PAPER_CONFIGS = tuple(
    GuardConfig(f"paper_{family}", ((family, "gradient" if family == "heuristic" else "force"),),
                **_PAPER) for family in ("heuristic", "svm", "random_forest", "rnn", "cnn",
                                         "lstm"))
#: What trees/assembly.yaml shipped before this report: the force and gradient LSTMs,
#: rel-motion(5) tags, 6 of 10 flags, the force-step and lost-grasp checks.
TASK_GUARD_CONFIG = GuardConfig("task_guard", (("lstm", "force"), ("lstm", "gradient")),
                                tagging="rel_motion_5",
                                aggregator=("vote", {"window": 10, "threshold": 6}),
                                lost_fraction=0.3, step_fraction=0.22)
#: The transfer configurations: the force normalized per grasp (in units of its quiet noise),
#: "slipping now" tags, a short vote (3 of the last 5 flags); ``grasp_cnn`` flags at a
#: threshold calibrated on the quiet stable stretches of the training domains (their 99th
#: percentile), ``grasp_cnn_t50`` at 0.5 (what calibration costs and buys).
TRANSFER_CONFIGS = (
    GuardConfig("grasp_cnn", (("cnn", "force"),), normalize="noise",
                aggregator=("vote", {"window": 5, "threshold": 3}), stable_quantile=0.99),
    GuardConfig("grasp_cnn_t50", (("cnn", "force"),), normalize="noise",
                aggregator=("vote", {"window": 5, "threshold": 3})),
)
#: Every configuration of the report, by name.
CONFIGS = {c.name: c for c in (*PAPER_CONFIGS, TASK_GUARD_CONFIG, *TRANSFER_CONFIGS)}
#: The shipped trees whose guards are scored as they ship.
#: (built-in tree names, or tree files: :func:`bt_assembly.resources.resolve_tree`)
SHIPPED_TREES = tuple(f"assembly{suffix}" for suffix in (
    "", "_paper", "_heuristic", "_svm", "_random_forest", "_rnn", "_cnn"))

#: The acceptance targets, per held-out domain: (summary key, bound, "min" or "max").
TARGETS = (("declared_pct", 95.0, "min"), ("within_0_5s_pct", 90.0, "min"),
           ("median_latency_s", 0.25, "max"), ("false_per_min_quiet", 0.05, "max"),
           ("false_per_min_disturbed", 0.5, "max"))


def subsample(zoo: dict[str, list[SlipTrace]], limit: int | None, seed: int
              ) -> dict[str, list[SlipTrace]]:
    """At most ``limit`` traces per domain, a seeded random choice kept in order."""
    if limit is None:
        return zoo
    out = {}
    for name, traces in zoo.items():
        if len(traces) <= limit:
            out[name] = traces
            continue
        rng = np.random.default_rng([seed, DOMAIN_NAMES.index(name)])
        out[name] = [traces[i] for i in np.sort(rng.choice(len(traces), limit, replace=False))]
    return out


def target_misses(summary: dict[str, Any]) -> list[str]:
    """The acceptance targets a summary misses, each with its value and the bound."""
    misses = []
    for key, bound, kind in TARGETS:
        value = summary.get(key)
        if value is None:
            continue
        if (kind == "min" and value < bound) or (kind == "max" and value > bound):
            misses.append(f"{key} {value:.3g} ({'>=' if kind == 'min' else '<='} {bound:g})")
    return misses


def build_transfer_report(data_root: str | Path, out_dir: str | Path, *,
                          configs: Sequence[str] = tuple(CONFIGS), trees: Sequence[str] = (),
                          guard: str | None = None, seed: int = 0,
                          max_traces: int | None = 200, windows_per_domain: int = 10_000,
                          epochs: int | None = None,
                          progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the leave-one-domain-out table and score the shipped trees; write the report.

    Args:
        data_root: the folder holding one set per domain (``data_root/NAME``; absent domains
            are left out and listed).
        out_dir: where ``transfer.json`` and ``transfer.md`` go.
        configs: names of :data:`CONFIGS` to run (none: keep the rows of a report already in
            ``out_dir`` made on the same traces, and re-score only ``trees``).
        trees: tree files whose guards are scored as they ship.
        guard: the configuration whose held-out figures are checked against the targets.
        seed: the seed of the subsampling, the splits and the training.
        max_traces: traces per domain (None: all).
        windows_per_domain: training windows drawn from each domain.
        epochs: the neural members' epochs (None: each configuration's).
        progress: called with a line of text as the report advances.
    """
    say = progress or (lambda text: None)
    started = time.perf_counter()
    full = load_zoo(data_root, missing_ok=True)
    if not full:
        raise UsageError(f"{data_root}: no slip domain set found (bt-assembly slip generate "
                         f"NAME --out {Path(data_root) / 'NAME'}; make slip-data makes them all)")
    zoo = subsample(full, max_traces, seed)
    report: dict[str, Any] = {
        "format": "bt-assembly-slip-transfer/1", "seed": seed, "max_traces": max_traces,
        "windows_per_domain": windows_per_domain,
        "domains": {name: {"traces": len(traces), "of": len(full[name])}
                    for name, traces in zoo.items()},
        "missing_domains": [n for n in DOMAIN_NAMES if n not in zoo],
        "configs": {}, "trees": {}, "guard": guard,
    }
    if not configs:
        report["configs"], report["trees"], kept_wall_s = _kept_rows(out_dir, report)
        if report["configs"]:
            report["configs_wall_s"] = kept_wall_s
    for name in configs:
        config = CONFIGS[name]
        if epochs is not None:
            config = replace(config, epochs=epochs)
        t0 = time.perf_counter()
        table = leave_one_domain_out(config, zoo, seed=seed,
                                     windows_per_domain=windows_per_domain, progress=say)
        report["configs"][name] = {"config": config.as_dict(), "domains": table,
                                   "wall_s": round(time.perf_counter() - t0, 1)}
        say(f"{name}: done in {time.perf_counter() - t0:.0f} s")
        _write(out_dir, report, started)  # a checkpoint: an interrupted report keeps its rows
    if trees:
        from .tree_guards import tree_guard  # the registry and the loader, only when asked
    for tree in trees:
        shipped = tree_guard(tree)
        scores = {name: score_traces(shipped.make_decider, traces).summary()
                  for name, traces in zoo.items()}
        # a kept row of the same tree file under another name (a path, a built-in name)
        # is the tree before this score
        for kept in [k for k in report["trees"] if k != tree and _same_tree(k, tree)]:
            del report["trees"][kept]
        report["trees"][tree] = {"detector": shipped.detector, "aggregator": shipped.aggregator,
                                 "domains": scores}
        say(f"{tree}: scored")
    if guard is not None and guard in report["configs"]:
        report["guard_misses"] = {
            name: target_misses(result["held_out"])
            for name, result in report["configs"][guard]["domains"].items()}
    _write(out_dir, report, started)
    return report


def _same_tree(first: str, second: str) -> bool:
    """Whether two tree arguments (paths or built-in names) name the same file."""
    from ..resources import resolve_tree
    try:
        return resolve_tree(first).resolve() == resolve_tree(second).resolve()
    except UsageError:
        return False


def _kept_rows(out_dir: str | Path, report: dict[str, Any]
               ) -> tuple[dict[str, Any], dict[str, Any], float | None]:
    """The configuration and tree rows of the report already in ``out_dir`` when it was made
    on the same traces (seed, traces per domain, training windows and domains): run with no
    configuration, the report re-scores the trees it is given and keeps the rest, so a
    changed shipped tree is measured in minutes rather than the table's half hour."""
    path = Path(out_dir) / "transfer.json"
    try:
        old = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}
    except (OSError, ValueError):
        old = {}
    if not old or any(old.get(key) != report[key]
                      for key in ("seed", "max_traces", "windows_per_domain", "domains")):
        return {}, {}, None
    return (dict(old.get("configs", {})), dict(old.get("trees", {})),
            old.get("configs_wall_s", old.get("wall_s")))


def _write(out_dir: str | Path, report: dict[str, Any], started: float) -> None:
    """Write ``transfer.json`` and ``transfer.md`` of the report so far."""
    report["wall_s"] = round(time.perf_counter() - started, 1)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "transfer.json").write_text(json.dumps(_clean(report), indent=1) + "\n",
                                       encoding="utf-8")
    (out / "transfer.md").write_text(transfer_markdown(report), encoding="utf-8")


def _clean(value: Any) -> Any:
    if isinstance(value, float):
        return round(value, 4) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def event_cell(summary: dict[str, Any] | None) -> str:
    """``declared % / within 0.5 s % / median ms / false per min quiet, disturbed``."""
    if not summary:
        return "-"

    def f(key: str, digits: int = 0, scale: float = 1.0) -> str:
        value = summary.get(key)
        return "-" if value is None else f"{value * scale:.{digits}f}"

    return (f"{f('declared_pct')} / {f('within_0_5s_pct')} / {f('median_latency_s', 0, 1e3)} / "
            f"{f('false_per_min_quiet', 2)}, {f('false_per_min_disturbed', 2)}")


def transfer_markdown(report: dict[str, Any]) -> str:
    """The report's tables as Markdown."""
    domains = list(report["domains"])
    lines = ["# Slip detection across domains", "",
             "Each cell: visible slip events declared % / declared within 0.5 s of the "
             "physical onset % / median latency ms / false declarations per minute of quiet, "
             "of disturbed stable grasp. Traces per domain: "
             + ", ".join(f"{n} {d['traces']} of {d['of']}" for n, d in
                         report["domains"].items()) + ".", ""]
    if report["missing_domains"]:
        lines += [f"Domains without a set here (left out): "
                  f"{', '.join(report['missing_domains'])}.", ""]
    for part, title in (("held_out", "Leave one domain out (trained on all the others)"),
                        ("in_domain", "In domain (trained on 70 % of every domain, scored on "
                                      "the other 30 %)")):
        lines += [f"## {title}", "", "| configuration | " + " | ".join(domains) + " |",
                  "|---" * (len(domains) + 1) + "|"]
        for name, result in report["configs"].items():
            cells = [event_cell(result["domains"].get(d, {}).get(part)) for d in domains]
            lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
        lines.append("")
    if report["trees"]:
        lines += ["## The shipped trees' guards, as they ship", "",
                  "| tree | " + " | ".join(domains) + " |", "|---" * (len(domains) + 1) + "|"]
        for tree, result in report["trees"].items():
            lines.append(f"| `{tree}` | " + " | ".join(event_cell(result["domains"].get(d))
                                                     for d in domains) + " |")
        lines.append("")
    events = ["## Events per domain", "", "| domain | events | visible | invisible "
              "(declared by the guard) |", "|---|---|---|---|"]
    guard = report.get("guard")
    for name in domains:
        source = report["configs"].get(guard, {}).get("domains", {}).get(name, {}).get(
            "held_out") or next((r["domains"][name].get("held_out") for r in
                                 report["configs"].values() if name in r["domains"]), None)
        if source:
            events.append(f"| {name} | {source['events']} | {source['visible_events']} | "
                          f"{source['invisible_events']} ({source['invisible_declared']}) |")
    lines += [*events, ""]
    if report.get("guard_misses"):
        lines += [f"## Targets missed by `{guard}` (held out)", ""]
        for name, misses in report["guard_misses"].items():
            lines.append(f"- {name}: {'; '.join(misses) if misses else 'all met'}")
        lines.append("")
    kept = report.get("configs_wall_s")
    lines.append(f"Made in {report['wall_s']:.0f} s (seed {report['seed']})"
                 + (f"; the configuration rows kept from a run of {kept:.0f} s." if kept
                    else "."))
    return "\n".join(lines) + "\n"
