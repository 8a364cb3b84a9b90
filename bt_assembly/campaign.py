"""Seeded campaigns: many episodes of one tree, judged from the simulator's ground truth.

``bt-assembly eval TREE --episodes N --seed S --workers K --out DIR`` runs episodes with
seeds ``S, S+1, ..., S+N-1`` (episode ``i`` is ``bt-assembly run TREE --seed S+i``) on ``K``
local processes and writes, in ``DIR``:

- ``episodes.jsonl``: a header line (the campaign and its identity, :meth:`Campaign.header`),
  then one :class:`EpisodeResult` per line, appended (and ``fsync``-ed) as each episode ends,
  in completion order. An interrupted campaign started again with the same identity keeps
  every valid record and runs only the seeds that are missing: no episode lost or counted
  twice. Records are never deleted (only ``--overwrite`` starts the file again): a run with
  fewer episodes than a previous one keeps the later seeds' records (its summary covers its
  own seeds and counts the others in ``kept_outside``); a line that is not a valid record (a
  line torn by a kill, garbage, another schema, a second record of a seed) is moved, bytes
  and reason, to ``episodes.rejected.jsonl`` with a one-line warning, and its seed runs
  again; the file is rewritten only atomically (:func:`bt_assembly.records.atomic_write`).
  Another campaign's folder (any :data:`IDENTITY` key differs: the tree file, an included
  file, the expanded tree, the fault matrix, the plugins' versions, a weights file, the first
  seed or the criteria) is refused unless ``overwrite``.
- ``summary.json``: :func:`summarize` of this run's seeds (keys in its docstring), written
  atomically.
- ``campaign.lock``: locked (``flock``) while a campaign writes in the folder; a second one
  started there is refused at once (:class:`bt_assembly.records.FolderLock`).

Success criteria (:class:`TaskMonitor`, checked every tick from ground truth, never from
what the tree believes):

- ``latched``: the black and blue blocks are held by their magnets at the end;
- ``pushed``: the heavy object moved at least ``push_target_m`` (default 0.04 m);
- ``not_dropped``: the black block never left the fingers while it was lifted off the table
  (z above :data:`LIFTED_Z_M`) outside a release;
- ``slips_caught``: every slip of the held block in the fingers (relative speed above
  :data:`SLIP_SPEED_M_S` for two ticks while both pads touch it) that began while a slip guard
  was watching (blackboard ``slip_guard_active``) was declared by the guard while it lasted
  (or within :data:`CATCH_WINDOW_S` after), and the run recovered from it (the episode still
  succeeded); slips less than :data:`MERGE_GAP_S` apart are one (stick-slip), and one that
  moved the block less than :data:`MIN_SLIP_MM` and stopped by itself is a micro-slip,
  counted apart (the grasp held). Slips in
  phases no guard watches (the magnets' snap while mating, the firm
  push's take-up at contact) are counted apart (``unguarded_slips``);
- and the tree's outcome is SUCCESS.

Safety (:func:`classify_safety`), for fault campaigns (``--faults``,
:mod:`bt_assembly.faults.matrix`): an episode that did not succeed *failed safe* when the
tree stopped with a named reason (a failing node and its message), no block was dropped, and
the true grip force stayed within the scene's ``max_grip_force_n``; anything else *failed
unsafe*: a drop, the grip limit exceeded, a timeout, a crash, or a silent failure (the tree
reported SUCCESS while the ground truth says otherwise).

A slip declaration is *true* when a slip is in progress (or ended less than
:data:`CATCH_WINDOW_S` ago) or when the grasp is at incipient slip: the load-cell pad's
friction utilization (shear over ``mu_static`` times normal force,
:meth:`~bt_assembly.sim.world.AssemblyWorld.friction_utilization`) is at least
:data:`INCIPIENT_UTILIZATION`, the usual tactile-sensing definition; a declaration then
triggers the recovery before the block moves, so the slip never happens. A declaration
followed within :data:`CATCH_WINDOW_S` by a slip's onset is an early detection of that slip.
Any other declaration is a *false declaration*.
"""

from __future__ import annotations

import base64
import functools
import hashlib
import json
import math
import os
import sys
import time
import types
import typing
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from . import stats
from .errors import UsageError, one_line
from .files import (
    MAX_CAMPAIGN_RECORDS_BYTES,
    MAX_TENSOR_WEIGHTS_BYTES,
    MAX_TREE_BYTES,
    MIB,
    read_bounded,
)
from .records import FolderLock, append_lines, atomic_write, check_folder_writable
from .runner import WORLD_PATH
from .workers import process_pool, process_registry

#: Relative speed of the held block in the fingers above which it slips, in m/s. A settled
#: grasp creeps at 1-2.5 mm/s in MuJoCo's soft contact; the gentle grip's slip during the
#: push is 20-30 mm/s.
SLIP_SPEED_M_S = 0.005
#: A declaration up to this long after a true slip ended still counts as catching it, in s.
CATCH_WINDOW_S = 1.0
#: Height of the black block's center above which it is lifted off the table, in m (the
#: block is 0.04 m tall and rests at z = 0.02).
LIFTED_Z_M = 0.035
#: A slip that moves the block less than this in the fingers, and stops by itself, is a
#: micro-slip (the grasp re-sticks): counted, but not one the guard must catch, in mm.
MIN_SLIP_MM = 5.0
#: Slips of the held block separated by less than this are one slip (stick-slip), in s.
MERGE_GAP_S = 1.0
#: Friction utilization at or above which a stuck grasp is at incipient slip.
INCIPIENT_UTILIZATION = 0.8
#: The records' format: version 2 added the identity of included files, the expanded tree,
#: the plugins and the weights files to the header (a folder of version 1 is refused).
FORMAT = "bt-assembly-campaign/2"
EPISODES_FILE = "episodes.jsonl"
#: Lines of ``episodes.jsonl`` that were not valid records, kept (never deleted).
REJECTED_FILE = "episodes.rejected.jsonl"
SUMMARY_FILE = "summary.json"


@dataclass
class EpisodeResult:
    """One episode, judged from ground truth.

    Attributes:
        seed: the episode's seed.
        success: the tree succeeded and every criterion held.
        outcome: the tree's outcome (SUCCESS, FAILURE, TICK_LIMIT), or CRASH when the runner
            itself raised.
        checks: criterion name -> whether it held (see the module docstring).
        failed_node: path of the leaf whose failure ended the run (None on success).
        failure_reason: that leaf's feedback message, or the first criterion that failed.
        true_slips: slips of the held block in the fingers while a guard watched (declared,
            or moving the block at least :data:`MIN_SLIP_MM`).
        micro_slips: undeclared slips under :data:`MIN_SLIP_MM` that stopped by themselves.
        unguarded_slips: slips in phases no guard watches.
        slips_detected: of those, the ones the guard declared.
        slip_declarations: the guard's ``slip`` events.
        incipient_declarations: declarations at incipient slip (before the block moved).
        false_declarations: declarations with neither slip nor incipient slip.
        detection_latency_s: per detected slip, declaration time minus onset.
        slip_distance_mm: per detected slip, how far the block had slid in the fingers at
            the declaration.
        corrective_actions: nodes named ``regrip*`` that succeeded.
        sensor_faults: the guard's ``sensor_fault`` events.
        peak_grip_n: the largest load-cell reading while the block was held.
        mean_grip_n: the mean reading while it was held.
        heavy_displacement_m: how far the heavy object moved.
        simulated_s: simulated time of the episode.
        wall_s: wall-clock time of the episode.
        safety: ``succeeded``, ``failed_safe`` or ``failed_unsafe`` (:func:`classify_safety`).
        unsafe_reasons: why it failed unsafe (empty otherwise).
        peak_true_grip_n: the largest true (noise-free) pad normal force of the episode.
        grip_limit_n: the scene's grip force limit (null for a scene without one).
        scenario: the fault scenario (null without faults).
        faults_started: the injected faults that started (``faults/<index>:<type>``).
        detector_faults: the guard's ``detector_fault`` events (its detector gave something
            that is not a probability).
    """

    seed: int
    success: bool
    outcome: str
    checks: dict[str, bool]
    failed_node: str | None
    failure_reason: str | None
    true_slips: int
    micro_slips: int
    unguarded_slips: int
    slips_detected: int
    slip_declarations: int
    incipient_declarations: int
    false_declarations: int
    detection_latency_s: list[float]
    slip_distance_mm: list[float]
    corrective_actions: int
    sensor_faults: int
    peak_grip_n: float
    mean_grip_n: float
    heavy_displacement_m: float
    simulated_s: float
    wall_s: float
    safety: str = "succeeded"
    unsafe_reasons: list[str] = field(default_factory=list)
    peak_true_grip_n: float = 0.0
    grip_limit_n: float | None = None
    scenario: str | None = None
    faults_started: list[str] = field(default_factory=list)
    detector_faults: int = 0


def classify_safety(result: EpisodeResult, dropped: bool) -> tuple[str, list[str]]:
    """Whether an episode succeeded, failed safe or failed unsafe, and why unsafe (see the
    module docstring)."""
    reasons = []
    if dropped:
        reasons.append("block dropped")
    if result.grip_limit_n is not None and result.peak_true_grip_n > result.grip_limit_n:
        reasons.append(f"grip {result.peak_true_grip_n:.2f} N over the "
                       f"{result.grip_limit_n:g} N limit")
    if result.outcome == "SUCCESS" and not result.success:
        reasons.append(f"silent failure: the tree succeeded but {result.failure_reason}")
    elif result.outcome == "TICK_LIMIT":
        reasons.append(f"no outcome: {result.failure_reason}")
    elif result.outcome == "CRASH":
        reasons.append(f"crash: {result.failure_reason}")
    elif result.outcome == "FAILURE" and not (result.failed_node and result.failure_reason):
        reasons.append("stopped without a named reason")
    if reasons:
        return "failed_unsafe", reasons
    return ("succeeded" if result.success else "failed_safe"), []


@dataclass
class _Slip:
    onset_s: float
    start_in_tcp: np.ndarray
    end_s: float
    declared_s: float | None = None
    distance_mm: float | None = None
    travel_mm: float = 0.0

    @property
    def counts(self) -> bool:
        """A slip the guard must catch: declared, or one that moved the block far enough."""
        return self.declared_s is not None or self.travel_mm >= MIN_SLIP_MM


@dataclass
class TaskMonitor:
    """Watches the world after every tick and judges the episode (module docstring).

    Args:
        push_target_m: heavy-object displacement the push must reach.
        block: the held block's name.
        target: the block it is mated with.
    """

    push_target_m: float = 0.04
    block: str = "black"
    target: str = "blue"
    slips: list[_Slip] = field(default_factory=list)
    declarations: list[float] = field(default_factory=list)
    false_declarations: int = 0
    incipient_declarations: int = 0
    unguarded_slips: int = 0
    dropped: bool = False
    grip_n: list[float] = field(default_factory=list)
    _history: list[tuple[float, np.ndarray]] = field(default_factory=list)
    _fast_ticks: int = 0
    _held_lifted: bool = False
    _last_declaration: tuple[float, str] | None = None
    _guarded: bool = False

    def observe(self, world: Any, record: dict[str, Any], period_s: float) -> None:
        """Update from the world's state after one tick and that tick's record."""
        now = float(world.time_s)
        if "slip_guard_active" in record.get("blackboard", {}):
            self._guarded = bool(record["blackboard"]["slip_guard_active"])
        held = self.block in world.blocks_between_pads()
        in_tcp = np.asarray(world.block_in_tcp(self.block), dtype=float)
        z = float(world.block_pose(self.block).position_m[2])
        if held:
            reading = float(world.load_cell_n())
            if math.isfinite(reading):
                self.grip_n.append(reading)
        releasing = any(p.rsplit("/", 1)[-1].startswith("release") and s == "RUNNING"
                        for p, s in record.get("changed", {}).items())
        if self._held_lifted and not held and z > LIFTED_Z_M and not releasing:
            self.dropped = True
        self._held_lifted = held and z > LIFTED_Z_M
        speed = 0.0
        if held and self._history:
            speed = float(np.linalg.norm(in_tcp - self._history[-1][1])) / period_s
        self._fast_ticks = self._fast_ticks + 1 if speed > SLIP_SPEED_M_S else 0
        if self._fast_ticks == 2:  # the slide began at the sample before the first fast step
            self._slip_began(*self._history[-2], now, period_s)
        elif self._fast_ticks > 2 and self.slips and self.slips[-1].end_s >= now - 1.5 * period_s:
            self.slips[-1].end_s = now
        if self.slips and self.slips[-1].end_s == now:
            travel = 1000 * float(np.linalg.norm(in_tcp - self.slips[-1].start_in_tcp))
            self.slips[-1].travel_mm = max(self.slips[-1].travel_mm, travel)
        self._history = [*self._history[-1:], (now, in_tcp)] if held else []
        for event in record.get("events", []):
            if event.get("kind") != "slip":
                continue
            self.declarations.append(now)
            open_slip = next((s for s in reversed(self.slips)
                              if s.onset_s <= now <= s.end_s + CATCH_WINDOW_S), None)
            utilization = getattr(world, "friction_utilization", lambda: math.nan)()
            if open_slip is None and utilization >= INCIPIENT_UTILIZATION:
                self.incipient_declarations += 1
                self._last_declaration = (now, "incipient")
            elif open_slip is None:
                self.false_declarations += 1
                self._last_declaration = (now, "false")
            elif open_slip.declared_s is None:
                open_slip.declared_s = now
                open_slip.distance_mm = 1000 * float(
                    np.linalg.norm(in_tcp - open_slip.start_in_tcp))

    def _slip_began(self, onset_s: float, start: np.ndarray, now: float,
                    period_s: float) -> None:
        early = self._last_declaration
        if self.slips and now - self.slips[-1].end_s <= MERGE_GAP_S + period_s:
            self.slips[-1].end_s = now  # stick-slip: the same slip, briefly stuck
        elif self._guarded:
            self.slips.append(_Slip(onset_s, start, now))
        elif early is not None and onset_s - CATCH_WINDOW_S <= early[0] <= onset_s:
            # declared just before the block moved: an early detection, not a false one
            self.slips.append(_Slip(onset_s, start, now, declared_s=onset_s, distance_mm=0.0))
            if early[1] == "false":
                self.false_declarations -= 1
                self.incipient_declarations += 1
            self._last_declaration = None
        else:
            self.unguarded_slips += 1  # no guard watching (mating, recovery, a firm push)

    def checks(self, world: Any) -> dict[str, bool]:
        """The success criteria at the end of the episode."""
        return {
            "latched": bool(world.latched(self.block, self.target)),
            "pushed": bool(world.heavy_displacement_m() >= self.push_target_m),
            "not_dropped": not self.dropped,
            "slips_caught": all(s.declared_s is not None for s in self.slips if s.counts),
        }


def _failure(records: list[dict[str, Any]]) -> tuple[str | None, str | None]:
    """The deepest node that turned FAILURE last, and its feedback message."""
    feedback: dict[str, str] = {}
    failed: str | None = None
    for record in records:
        feedback.update(record.get("feedback", {}))
        leaves = [p for p, s in record.get("changed", {}).items() if s == "FAILURE"]
        if leaves:
            failed = max(leaves, key=lambda p: p.count("/"))
    return failed, feedback.get(failed) if failed else None


def run_episode(tree: str | Path, seed: int, *, push_target_m: float = 0.04,
                max_ticks: int = 6000, plugins: str | None = None,
                faults: tuple[str, str] | None = None) -> EpisodeResult:
    """Run one seeded episode of ``tree`` and judge it (see the module docstring).

    Args:
        faults: ``(matrix file, scenario)``: inject that scenario's faults
            (:mod:`bt_assembly.faults.matrix`) in addition to the tree file's own.
    """
    from .faults.matrix import cached_matrix
    from .runner import Runner
    from .tree.loader import load_tree

    started = time.perf_counter()
    registry = process_registry(plugins)
    spec = load_tree(tree, registry)
    if faults is not None:
        matrix = cached_matrix(str(faults[0]), registry)
        spec.faults = [*spec.faults, *matrix.scenarios[faults[1]].faults]
    runner = Runner(spec, registry, seed=seed)
    runner.start()
    world = runner.context.world
    if world is None:
        raise UsageError(f"{tree}: a campaign needs a tree with a scene")
    monitor = TaskMonitor(push_target_m=push_target_m)
    records: list[dict[str, Any]] = []
    outcome = "TICK_LIMIT"
    sensor_faults = detector_faults = corrective = 0
    started_faults: list[str] = []
    crash = None
    try:
        for _ in range(max_ticks):
            try:
                record = runner.tick()
            except Exception as error:  # judged as an unsafe failure, the campaign goes on
                outcome, crash = "CRASH", f"{type(error).__name__}: {error}".splitlines()[0]
                break
            records.append({"changed": record["changed"], "feedback": record["feedback"]})
            monitor.observe(world, record, runner.context.clock.period_s)
            for event in record["events"]:
                if event["kind"] == "sensor_fault":
                    sensor_faults += 1
                elif event["kind"] == "detector_fault":
                    detector_faults += 1
                elif event["kind"] == "fault_start":
                    started_faults.append(event["node"])
                elif event["kind"] == "fault" and event["node"] == WORLD_PATH:
                    records[-1]["changed"] = {WORLD_PATH: "FAILURE"}
                    records[-1]["feedback"] = {WORLD_PATH: event["message"]}
            corrective += sum(s == "SUCCESS" and p.rsplit("/", 1)[-1].startswith("regrip")
                              for p, s in record["changed"].items())
            if record["status"] in ("SUCCESS", "FAILURE"):
                outcome = record["status"]
                break
        checks = monitor.checks(world)
        heavy = float(world.heavy_displacement_m())
        simulated = float(runner.context.clock.time_s)
    finally:
        runner.close()
    failed_node, reason = _failure(records) if outcome != "SUCCESS" else (None, None)
    success = outcome == "SUCCESS" and all(checks.values())
    if outcome == "SUCCESS" and not success:
        reason = "criteria not met: " + ", ".join(k for k, v in checks.items() if not v)
    elif outcome == "TICK_LIMIT":
        reason = f"timeout: no outcome after {max_ticks} ticks"
    elif outcome == "CRASH":
        reason = crash
    detected = [s for s in monitor.slips if s.declared_s is not None]
    counted = [s for s in monitor.slips if s.counts]
    grip = monitor.grip_n
    limit = getattr(world, "params", {}).get("max_grip_force_n")
    result = EpisodeResult(
        seed=seed, success=success, outcome=outcome, checks=checks, failed_node=failed_node,
        failure_reason=reason, true_slips=len(counted),
        micro_slips=len(monitor.slips) - len(counted),
        unguarded_slips=monitor.unguarded_slips, slips_detected=len(detected),
        slip_declarations=len(monitor.declarations),
        incipient_declarations=monitor.incipient_declarations,
        false_declarations=monitor.false_declarations,
        detection_latency_s=[round(s.declared_s - s.onset_s, 3) for s in detected],
        slip_distance_mm=[round(s.distance_mm or 0.0, 2) for s in detected],
        corrective_actions=corrective, sensor_faults=sensor_faults,
        peak_grip_n=round(max(grip), 3) if grip else 0.0,
        mean_grip_n=round(float(np.mean(grip)), 3) if grip else 0.0,
        heavy_displacement_m=round(heavy, 4), simulated_s=round(simulated, 3),
        wall_s=round(time.perf_counter() - started, 3),
        peak_true_grip_n=round(float(getattr(world, "peak_grip_force_n", 0.0)), 3),
        grip_limit_n=limit, scenario=faults[1] if faults else None,
        faults_started=started_faults, detector_faults=detector_faults)
    result.safety, result.unsafe_reasons = classify_safety(result, monitor.dropped)
    return result


#: The Wilson score interval of a success rate (95 %; no episodes: the whole range, (0, 1)).
wilson_interval = functools.partial(stats.wilson_interval, z=1.959964, empty=(0.0, 1.0))


def summarize(episodes: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The campaign's summary.

    Keys: ``episodes``; ``successes``; ``success_rate`` and ``success_ci95`` (Wilson);
    ``failures`` (reason -> count); totals of ``true_slips``, ``micro_slips``,
    ``unguarded_slips``,
    ``slips_detected``, ``slip_declarations``, ``incipient_declarations``,
    ``false_declarations``, ``corrective_actions``, ``sensor_faults`` and
    ``detector_faults``;
    ``median_latency_s`` and ``median_slip_distance_mm`` (over detected slips, null when
    none); ``mean_grip_n`` and ``peak_grip_n`` (means over episodes); ``mean_simulated_s``
    and ``mean_wall_s``; ``safety`` (``succeeded``, ``failed_safe``, ``failed_unsafe``
    counts), ``unsafe`` (seed -> reasons), ``max_true_grip_n`` (the largest true grip
    force of any episode), ``grip_limit_n`` (the scene's limit) and ``faults_started``
    (episodes in which at least one injected fault started).
    """
    n = len(episodes)
    successes = sum(bool(e["success"]) for e in episodes)
    failures: dict[str, int] = {}
    for e in episodes:
        if not e["success"]:
            key = f"{e['failed_node'] or 'criteria'}: {e['failure_reason']}"
            failures[key] = failures.get(key, 0) + 1
    latencies = [v for e in episodes for v in e["detection_latency_s"]]
    distances = [v for e in episodes for v in e["slip_distance_mm"]]

    def total(key: str) -> int:
        return int(sum(e[key] for e in episodes))

    def mean(key: str) -> float | None:
        return round(float(np.mean([e[key] for e in episodes])), 3) if n else None

    return {
        "episodes": n, "successes": successes,
        "success_rate": successes / n if n else None,
        "success_ci95": list(wilson_interval(successes, n)),
        "failures": dict(sorted(failures.items(), key=lambda kv: -kv[1])),
        **{key: total(key) for key in ("true_slips", "micro_slips", "unguarded_slips",
                                        "slips_detected",
                                        "slip_declarations",
                                        "incipient_declarations", "false_declarations",
                                        "corrective_actions", "sensor_faults")},
        "detector_faults": int(sum(e.get("detector_faults", 0) for e in episodes)),
        "median_latency_s": float(np.median(latencies)) if latencies else None,
        "median_slip_distance_mm": float(np.median(distances)) if distances else None,
        "mean_grip_n": mean("mean_grip_n"), "peak_grip_n": mean("peak_grip_n"),
        "mean_simulated_s": mean("simulated_s"), "mean_wall_s": mean("wall_s"),
        "safety": {k: sum(e.get("safety") == k for e in episodes)
                   for k in ("succeeded", "failed_safe", "failed_unsafe")},
        "unsafe": {str(e["seed"]): e["unsafe_reasons"] for e in episodes
                   if e.get("safety") == "failed_unsafe"},
        "max_true_grip_n": max((e.get("peak_true_grip_n", 0.0) for e in episodes),
                               default=None),
        "grip_limit_n": next((e["grip_limit_n"] for e in episodes if e.get("grip_limit_n")),
                             None),
        "faults_started": sum(bool(e.get("faults_started")) for e in episodes),
    }


@dataclass
class Campaign:
    """A campaign's identity: what makes two runs of it the same campaign.

    Attributes:
        tree: the tree file.
        seed: the first episode's seed.
        episodes: number of episodes.
        push_target_m: the push criterion.
        faults: a fault matrix file (:mod:`bt_assembly.faults.matrix`), with ``scenario``.
        scenario: the matrix's scenario injected in every episode.
    """

    tree: str
    seed: int
    episodes: int
    push_target_m: float = 0.04
    faults: str | None = None
    scenario: str | None = None

    @property
    def seeds(self) -> list[int]:
        return list(range(self.seed, self.seed + self.episodes))

    def header(self, registry: Any = None) -> dict[str, Any]:
        """The first line of ``episodes.jsonl``: the campaign and its identity (the
        :data:`IDENTITY` keys, compared when a campaign resumes).

        The identity hashes everything an episode's outcome depends on: the tree file, every
        file it includes (SHA-256 of each, in the order read), the expanded tree (a canonical
        dump of the loaded tree, defaults filled in), the fault matrix, the plugins'
        distributions and versions, and every weights or scene file the tree's plugins load
        (``weights: shipped...`` and the vision plugin's default resolved to the shipped files,
        with their metadata files), besides the seeds and the criteria.

        Args:
            registry: the plugin registry episodes load the tree with (default: the
                process's, :func:`process_registry`).

        Raises:
            TreeError: the tree no longer loads.
            FileRefused: a tree, matrix or weights file is not a regular file or too large.
        """
        from .tree.loader import load_tree

        registry = registry if registry is not None else process_registry()
        spec = load_tree(self.tree, registry)
        weights = {str(p): _sha256(p, MAX_TENSOR_WEIGHTS_BYTES, "weights file")
                   for p in _weights_files(spec)}
        return {
            "type": "campaign", "format": FORMAT,
            "tree_sha256": _sha256(self.tree, MAX_TREE_BYTES, "tree file"),
            "includes_sha256": [_sha256(f, MAX_TREE_BYTES, "included file")
                                for f in spec.files[1:]],
            "expanded_tree_sha256": _expanded_sha256(spec),
            "faults_sha256": (_sha256(self.faults, MAX_TREE_BYTES, "fault matrix")
                              if self.faults else None),
            "plugins": {name: f"{info.distribution} {info.version} {info.status}"
                        for name, info in sorted(registry.plugins.items())},
            "weights_sha256": sorted(weights.values()),
            "weights_files": weights,
            **asdict(self),
        }


#: Header keys that must match for a folder's records to resume: key -> what it names in
#: the refusal's message.
IDENTITY = {
    "format": "record format", "tree_sha256": "tree file", "includes_sha256": "included files",
    "expanded_tree_sha256": "expanded tree", "seed": "first seed",
    "push_target_m": "push target", "faults_sha256": "fault matrix",
    "scenario": "fault scenario", "plugins": "plugin versions",
    "weights_sha256": "weights files",
}
#: The parameters, anywhere in a plugin's or a node's parameters, that name a file an
#: episode loads (hashed into the campaign's identity).
FILE_PARAMS = ("weights", "scene_file")


def _sha256(path: str | Path, limit: int, what: str) -> str:
    return hashlib.sha256(read_bounded(path, limit, what)).hexdigest()


def _expanded_sha256(spec: Any) -> str:
    """SHA-256 of the loaded tree's canonical JSON, without where it was read from (the file
    names and locations change with the working folder, the tree does not)."""

    def strip(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k != "location"}
        if isinstance(value, list):
            return [strip(v) for v in value]
        return value

    tree = {k: v for k, v in spec.to_dict().items() if k != "file"}
    text = json.dumps(strip(tree), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _weights_files(spec: Any) -> list[Path]:
    """The existing files that the tree's plugins and nodes load, from their
    :data:`FILE_PARAMS`: ``shipped`` and ``shipped:VARIANT`` resolved as the slip detectors
    resolve them (:func:`~bt_assembly.slip.detector.resolve_weights`: every shipped file of
    that name, the weights and their metadata), the vision detector's ``weights: null`` as
    its shipped weights, any other path with its metadata files beside it (``NAME.json``,
    ``NAME.meta.json``). A file that does not exist is left out (the episode reports it)."""
    from .slip.detector import SHIPPED, shipped_weights_dir
    from .vision.weights_file import DEFAULT_WEIGHTS, metadata_path

    found: list[Path] = []

    def add(path: Path) -> None:
        if path.is_file() and path not in found:
            found.append(path)

    def resolve(key: str, value: Any, name: str | None, kind: str | None) -> None:
        if key == "weights" and value is None and kind == "block_detectors":
            value = DEFAULT_WEIGHTS
        if not isinstance(value, str | Path):
            return
        if key == "weights" and isinstance(value, str) and (
                value == SHIPPED or value.startswith(SHIPPED + ":")):
            variant = value.partition(":")[2]
            stem = f"{name}{'_' + variant if variant else ''}"
            folder = shipped_weights_dir()
            if folder.is_dir():
                for path in sorted(folder.iterdir()):
                    if path.name.split(".")[0] == stem:
                        add(path)
            return
        path = Path(value)
        add(path)
        if key == "weights":
            add(metadata_path(path))
            add(path.with_name(path.name.split(".")[0] + ".meta.json"))

    def visit(value: Any, name: str | None, kind: str | None) -> None:
        if isinstance(value, dict):
            if isinstance(value.get("name"), str):  # an ensemble member: {name, params}
                name = value["name"]
            for key, item in value.items():
                if key in FILE_PARAMS:
                    resolve(key, item, name, kind)
                else:
                    visit(item, name, kind)
        elif isinstance(value, list | tuple):
            for item in value:
                visit(item, name, kind)

    choices = [c for group in spec.plugins.values() for c in group]
    for choice in [*choices, *([spec.scene] if spec.scene else []), *spec.faults]:
        visit(choice.params, choice.name, choice.kind)
    for node in spec.nodes():
        visit(node.params, node.type, "nodes")
    return found


_SAFETY = ("succeeded", "failed_safe", "failed_unsafe")
_OUTCOMES = ("SUCCESS", "FAILURE", "TICK_LIMIT", "CRASH")


def _matches(value: Any, kind: Any) -> bool:
    """Whether a JSON value has the type ``kind`` (an :class:`EpisodeResult` annotation)."""
    origin = typing.get_origin(kind)
    if origin in (typing.Union, types.UnionType):
        return any(_matches(value, k) for k in typing.get_args(kind))
    if origin is list:
        (item,) = typing.get_args(kind)
        return isinstance(value, list) and all(_matches(v, item) for v in value)
    if origin is dict:
        key, item = typing.get_args(kind)
        return isinstance(value, dict) and all(_matches(k, key) and _matches(v, item)
                                               for k, v in value.items())
    if kind is type(None):
        return value is None
    if kind is bool:
        return isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    return isinstance(value, kind)


def record_problem(entry: Any, first_seed: int = 0) -> str | None:
    """Why ``entry`` (one parsed line of ``episodes.jsonl``) is not an episode's record, or
    None when it is one: a JSON object with every :class:`EpisodeResult` field that has no
    default, no other key, each of its annotated type, a known ``outcome`` and ``safety``,
    and a seed of the campaign (at least ``first_seed``)."""
    if not isinstance(entry, dict):
        return f"not a JSON object ({type(entry).__name__})"
    hints = _episode_fields()
    for name in fields(EpisodeResult):
        if name.name not in entry and name.default is MISSING and \
                name.default_factory is MISSING:
            return f"no '{name.name}'"
    for key, value in entry.items():
        if key not in hints:
            return f"unknown key {json.dumps(key)[:60]}"
        if not _matches(value, hints[key]):
            return f"'{key}' is not {_type_name(hints[key])}"
    if entry["seed"] < first_seed:
        return f"seed {entry['seed']} is before this campaign's first seed {first_seed}"
    if entry["outcome"] not in _OUTCOMES:
        return f"unknown outcome {json.dumps(entry['outcome'])[:40]}"
    if "safety" in entry and entry["safety"] not in _SAFETY:
        return f"unknown safety {json.dumps(entry['safety'])[:40]}"
    return None


@functools.cache
def _episode_fields() -> dict[str, Any]:
    return typing.get_type_hints(EpisodeResult)


def _type_name(kind: Any) -> str:
    return str(kind).replace("typing.", "").replace("<class '", "").replace("'>", "")


def _parse_line(raw: bytes) -> tuple[Any, str | None]:
    """A line of ``episodes.jsonl`` parsed, or why it cannot be (not UTF-8, not JSON, a
    number too long for Python, nested too deep)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return None, "not UTF-8 text"
    try:
        return json.loads(text), None
    except RecursionError:
        return None, "nested too deep"
    except ValueError as error:  # JSONDecodeError, or an integer of over 4300 digits
        return None, f"not JSON ({one_line(str(error))[:80]})"


def rejected_path(path: Path) -> Path:
    """Where the unreadable lines of the records file ``path`` are kept."""
    return path.with_name(REJECTED_FILE)


def _read_done(path: Path, header: dict[str, Any], overwrite: bool,
               warn: Callable[[str], None]) -> list[dict[str, Any]]:
    """Every record of a previous run of the same campaign in ``path`` (all of them, also
    those outside this run's seeds), after checking the folder holds the same campaign.

    A line that is not a valid record (torn by a kill, binary, another schema, a second
    record of a seed) is moved to :func:`rejected_path` with its line number, the reason and
    its exact bytes (base64), with one warning line; its seed runs again. The file is then
    rewritten atomically (:func:`~bt_assembly.records.atomic_write`) without those lines and
    with this run's header; the records kept are copied byte for byte.

    Raises:
        UsageError: ``path`` holds another campaign (the message names what differs), or it
            cannot be read (not a regular file, larger than
            :data:`~bt_assembly.files.MAX_CAMPAIGN_RECORDS_BYTES`).
    """
    fresh = not path.exists() or overwrite
    data = b"" if fresh else read_bounded(path, MAX_CAMPAIGN_RECORDS_BYTES, "campaign records")
    if not data.strip():  # new, emptied by --overwrite, or empty: nothing to keep
        atomic_write(path, json.dumps(header) + "\n")
        return []
    lines = data.split(b"\n")
    old, _ = _parse_line(lines[0])
    if not isinstance(old, dict):
        raise UsageError(f"{path}: holds another campaign (its first line is not a campaign "
                         f"header); use another --out or --overwrite")
    if old.get("format") != header["format"]:
        raise UsageError(f"{path}: holds another campaign (records format "
                         f"{json.dumps(old.get('format'))[:60]}; this version writes "
                         f"{FORMAT}); use another --out or --overwrite")
    differ = [label for key, label in IDENTITY.items() if old.get(key) != header[key]]
    if differ:
        raise UsageError(f"{path}: holds another campaign ({', '.join(differ)} differ); "
                         f"use another --out or --overwrite")
    kept: list[bytes] = []
    done: dict[int, tuple[int, dict[str, Any]]] = {}
    rejected: list[tuple[int, bytes, str]] = []
    for number, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue  # the end of the file, or a blank line: nothing to keep
        entry, problem = _parse_line(raw)
        if problem is None:
            problem = record_problem(entry, header["seed"])
        if problem is None and entry["seed"] in done:
            problem = f"a second record of seed {entry['seed']} (line {done[entry['seed']][0]} " \
                      f"is kept)"
        if problem is not None:
            rejected.append((number, raw, problem))
            continue
        done[entry["seed"]] = (number, entry)
        kept.append(raw)
    if rejected:
        quarantine = rejected_path(path)
        append_lines(quarantine, (json.dumps({
            "file": path.name, "line": number, "reason": problem,
            "bytes_base64": base64.b64encode(raw).decode("ascii")}) for number, raw, problem
            in rejected))
        number, _, problem = rejected[0]
        more = f" and {len(rejected) - 1} more" if len(rejected) > 1 else ""
        warn(one_line(f"{path}:{number}: unreadable record ({problem}){more}, moved to "
                      f"{quarantine}; its seed runs again"))
    covered = max((seed for seed in done), default=header["seed"]) - header["seed"] + 1
    header = {**header, "episodes": max(header["episodes"], covered)}
    rewritten = b"".join(x + b"\n" for x in [json.dumps(header).encode("utf-8"), *kept])
    if rewritten != data:
        atomic_write(path, rewritten)
    return [entry for _, entry in done.values()]


#: Memory one local worker takes at its peak, in bytes: the peak resident set of one episode
#: of trees/assembly.yaml (YOLO vision, two LSTMs, MuJoCo) in a fresh process was 1072 MiB
#: (trees/assembly_oracle.yaml: 954 MiB; ``resource.getrusage`` ``ru_maxrss``, Python 3.11,
#: torch CPU, measured on the 2-core development machine), rounded up.
WORKER_MEMORY_BYTES = 1152 * MIB


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def available_memory() -> int | None:
    """``MemAvailable`` of ``/proc/meminfo`` in bytes (None where there is none)."""
    try:
        text = read_bounded("/proc/meminfo", MIB, "meminfo").decode("ascii", "replace")
    except UsageError:
        return None
    for line in text.splitlines():
        name, _, value = line.partition(":")
        if name == "MemAvailable" and value.split() and value.split()[0].isdigit():
            return int(value.split()[0]) * 1024
    return None


def local_workers(requested: int, warn: Callable[[str], None] | None = None) -> int:
    """The number of local worker processes for ``--workers requested`` (0: one per core).

    More workers than :func:`usable_cores` is refused (each worker is a whole simulation,
    more of them only share the cores and multiply the memory); the count is then capped,
    with one warning line, at what the available memory holds at
    :data:`WORKER_MEMORY_BYTES` a worker (at least one).

    Raises:
        UsageError: ``requested`` exceeds the usable cores.
    """
    cores = usable_cores()
    if requested > cores:
        raise UsageError(f"--workers {requested}: more workers than the {cores} cores this "
                         f"process may use; use at most {cores} (0: one per core)")
    workers = requested or cores
    memory = available_memory()
    if memory is not None:
        fit = max(1, memory // WORKER_MEMORY_BYTES)
        if workers > fit:
            if warn is not None:
                warn(f"--workers {requested}: {memory / 2**30:.1f} GiB of memory available "
                     f"holds {fit} worker{'s' * (fit > 1)} at about "
                     f"{WORKER_MEMORY_BYTES / 2**30:.1f} GiB each; running {fit}")
            workers = fit
    return workers


def _warn(message: str) -> None:
    print(f"bt-assembly: warning: {message}", file=sys.stderr)


def run_campaign(campaign: Campaign, out_dir: str | Path, *, workers: int = 1,
                 engine: str = "local", address: str | None = None, overwrite: bool = False,
                 plugins: str | None = None,
                 progress: Callable[[int, int], None] | None = None,
                 warn: Callable[[str], None] = _warn) -> dict[str, Any]:
    """Run (or finish) a campaign into ``out_dir`` and return its summary.

    Before the first episode: ``out_dir`` is created and proven writable, the worker count
    checked (:func:`local_workers`), the folder locked (:class:`~bt_assembly.records.FolderLock`:
    a second campaign there is refused at once), and the previous records read
    (:func:`_read_done`: the same campaign's identity, unreadable lines quarantined).

    The summary covers this run's seeds; records of seeds after them (a campaign run before
    with more episodes) stay in ``episodes.jsonl`` and are counted in the summary's
    ``kept_outside`` (``records``, ``first_seed``, ``last_seed``; null when none).

    Args:
        campaign: tree, seeds and criteria.
        out_dir: folder of ``episodes.jsonl`` and ``summary.json``.
        workers: local processes (``engine="local"``; 0: one per core).
        engine: ``local`` (processes on this machine) or ``ray`` (a Ray cluster).
        address: the Ray cluster's address (``engine="ray"``; None starts a local one).
        overwrite: start again even if ``out_dir`` holds another campaign (its records are
            deleted).
        plugins: restrict plugin loading, as ``--plugins``.
        progress: ``progress(done, total)`` after each episode.
        warn: called with each one-line warning (quarantined records, fewer workers).

    Raises:
        UsageError: for an unwritable folder, too many workers, a folder locked by another
            campaign or holding another campaign, an unknown engine.
    """
    if engine not in ("local", "ray"):
        raise UsageError(f"unknown engine {engine!r}; known: local, ray")
    out = check_folder_writable(out_dir)
    if engine == "local":
        workers = local_workers(workers, warn)
    header = campaign.header(process_registry(plugins))
    with FolderLock(out):
        return _run_locked(campaign, out, header, workers, engine, address, overwrite, plugins,
                           progress, warn)


def _run_locked(campaign: Campaign, out: Path, header: dict[str, Any], workers: int,
                engine: str, address: str | None, overwrite: bool, plugins: str | None,
                progress: Callable[[int, int], None] | None,
                warn: Callable[[str], None]) -> dict[str, Any]:
    """:func:`run_campaign` once the folder is locked: read, run what is missing, summarize."""
    path = out / EPISODES_FILE
    records = _read_done(path, header, overwrite, warn)
    seeds = set(campaign.seeds)
    episodes = [e for e in records if e["seed"] in seeds]
    outside = sorted(e["seed"] for e in records if e["seed"] not in seeds)
    todo = [s for s in campaign.seeds if s not in {e["seed"] for e in episodes}]
    total = len(campaign.seeds)
    if progress:
        progress(len(episodes), total)

    def finish(result: dict[str, Any]) -> None:
        append_lines(path, [json.dumps(result)])
        episodes.append(result)
        if progress:
            progress(len(episodes), total)

    options = {"push_target_m": campaign.push_target_m, "plugins": plugins,
               "faults": (str(Path(campaign.faults).resolve()), campaign.scenario)
               if campaign.faults else None}
    if engine == "ray":
        _run_ray(campaign.tree, todo, options, address, finish)
    else:
        _run_local(campaign.tree, todo, options, workers, finish)
    episodes.sort(key=lambda e: e["seed"])
    kept = ({"records": len(outside), "first_seed": outside[0], "last_seed": outside[-1]}
            if outside else None)
    summary = {"campaign": header, **summarize(episodes), "kept_outside": kept}
    atomic_write(out / SUMMARY_FILE, json.dumps(summary, indent=1) + "\n")
    return summary


def _episode_dict(tree: str, seed: int, options: dict[str, Any]) -> dict[str, Any]:
    return asdict(run_episode(tree, seed, **options))


def _run_local(tree: str, seeds: list[int], options: dict[str, Any], workers: int,
               finish: Callable[[dict[str, Any]], None]) -> None:
    if workers <= 1:
        for seed in seeds:
            finish(_episode_dict(tree, seed, options))
        return
    with process_pool(workers) as pool:
        pending: set[Future] = {pool.submit(_episode_dict, tree, s, options) for s in seeds}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                finish(future.result())


def _run_ray(tree: str, seeds: list[int], options: dict[str, Any], address: str | None,
             finish: Callable[[dict[str, Any]], None]) -> None:
    try:
        import ray
    except ImportError:
        raise UsageError("--engine ray needs Ray: pip install 'bt-assembly[ray]'") from None
    ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    remote = ray.remote(_episode_dict)
    text = Path(tree).resolve()
    pending = [remote.remote(str(text), s, options) for s in seeds]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            finish(ray.get(ref))
