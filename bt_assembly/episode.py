"""One episode of a campaign, judged from the simulator's ground truth.

:func:`run_episode` runs ``bt-assembly run TREE --seed S`` in this process and turns what the
world did into an :class:`EpisodeResult`: the criteria are checked every tick by a
:class:`TaskMonitor` (never from what the tree believes), the safety of a failure by
:func:`classify_safety`. It lives apart from the campaign (:mod:`bt_assembly.campaign`: many
episodes, their records file and summary) because it is the one place that says what an
episode's success, a slip and a catch are: the campaign, the fault campaign and the benches
(``bench/guard_replay.py`` reuses the slip thresholds) all judge by it.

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

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UsageError
from .runner import WORLD_PATH
from .workers import process_registry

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


def with_randomization(spec: Any, profile: str) -> None:
    """Give ``spec``'s scene the randomization ``profile`` (``eval --randomization``), in
    place.

    Raises:
        UsageError: an unknown profile, a tree without a scene that takes a
            ``randomization`` parameter, or a scene the tree fixes (``randomize: false``)
            given a profile that draws.
    """
    from .sim.randomization import check_profile

    try:
        check_profile(profile)
    except ValueError as error:
        raise UsageError(f"--randomization: {error}") from None
    scene = spec.scene
    if scene is None or "randomization" not in scene.params:
        raise UsageError(f"{spec.file}: --randomization needs a scene with a 'randomization' "
                         f"parameter (the assembly scene)")
    if profile != "nominal" and scene.params.get("randomize") is False:
        raise UsageError(f"{spec.file}: --randomization {profile} draws on reset, but the "
                         f"tree's scene sets randomize: false")
    spec.scene = replace(scene, params={**scene.params, "randomization": profile})


def run_episode(tree: str | Path, seed: int, *, push_target_m: float = 0.04,
                max_ticks: int = 6000, plugins: str | None = None,
                faults: tuple[str, str] | None = None,
                log_path: str | Path | None = None,
                randomization: str | None = None) -> EpisodeResult:
    """Run one seeded episode of ``tree`` and judge it (see the module docstring).

    Args:
        faults: ``(matrix file, scenario)``: inject that scenario's faults
            (:mod:`bt_assembly.faults.matrix`) in addition to the tree file's own.
        randomization: the scene's randomization profile instead of the tree's
            (:func:`with_randomization`).
        log_path: write the episode's run log there (``bt-assembly eval --logs``, what
            ``bt-assembly view`` opens from a campaign's page).
    """
    from .faults.matrix import cached_matrix
    from .runlog import JsonlLog
    from .runner import Runner
    from .tree.loader import load_tree

    started = time.perf_counter()
    registry = process_registry(plugins)
    spec = load_tree(tree, registry)
    if randomization is not None:
        with_randomization(spec, randomization)
    if faults is not None:
        matrix = cached_matrix(str(faults[0]), registry)
        spec.faults = [*spec.faults, *matrix.scenarios[faults[1]].faults]
    log = JsonlLog(str(log_path)) if log_path is not None else None
    if log is not None:
        log.open()
    runner = Runner(spec, registry, seed=seed, observers=[log] if log is not None else [])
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
        if log is not None:
            log.on_end(runner.end_record(outcome))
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
