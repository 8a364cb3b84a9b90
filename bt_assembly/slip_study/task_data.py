"""The "task" slip set: the fingertip force during the push of recorded task episodes.

The rig teaches what slip looks like on a lever press; the guard runs on a gripper pushing a
heavy object. :func:`generate_task_dataset` records what the guard would see there: it runs
the built-in baselines ``assembly_no_guard`` (gentle grip: the block slips in the fingers) and
``assembly_firm`` (firm grip: it holds) for ``episodes`` seeds each, starting at ``seed``
(use seeds the campaigns do not use: the default 10000), optionally (``tugs``) as many again
of each with a tug on the block at a random moment of the push (:func:`random_tug`: slips
a disturbance starts, which the fault campaign's ``tug`` scenario tests), and keeps, for
every episode that
reached its push, the 20 Hz load-cell stream from the push's start to its end (exactly the
samples a ``slip_guard`` beside the push is fed), with the held block's speed in the fingers
(ground truth) at each sample. Each trace begins with up to ``pre_s`` (2 s) of the stream
before the push, from after the grasp settled (the samples a guard with ``history_s`` fills
its first window with), so a detector trained on the set has seen windows that span the
push's start; ``pre_samples`` says how many samples precede the push. It plays the role of
the paper's recordings on the real robot (its Table II "trained on experimental data"); the
report keeps rig-trained and task-trained models apart.

Labels: relative-motion slip when the block moves in the fingers faster than
:data:`TASK_SLIP_SPEED_M_S` (5 mm/s: a settled grasp creeps at 1-2.5 mm/s in MuJoCo's soft
contact, a slipping one at 20-40 mm/s), so :func:`~bt_assembly.slip_study.training.windowed` works
on it as on the rig set.

Folder layout (format ``bt-assembly-task-slip/2``): ``manifest.json`` (format, seed, episodes,
trees with their SHA-256, ``tugs`` and ``tug_ranges``, ``pre_s``, ``fingerprint`` (the traces'
SHA-256), per-episode ``seed``, ``grip``, ``faults``, ``samples``, ``pre_samples``,
``slip_samples``) and
``traces.npz`` (``t_<i>``, ``force_<i>``, ``speed_<i>`` per kept episode ``i``; no object
arrays). Sets of format ``/1`` (the push only) still load, with ``pre_samples`` 0.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError
from ..workers import process_pool, process_registry

FORMAT = "bt-assembly-task-slip/2"
#: Earlier formats :func:`load_task_dataset` reads: ``/1`` has no samples before the push.
READABLE_FORMATS = (FORMAT, "bt-assembly-task-slip/1")
#: Seconds of the settled grasp's stream kept before the push's start (``pre_s``).
PRE_PUSH_S = 2.0
#: Relative speed of the block in the fingers above which a sample is slip, in m/s.
TASK_SLIP_SPEED_M_S = 0.005
#: The baselines recorded: grip name -> built-in tree.
TREES = {"gentle": "assembly_no_guard", "firm": "assembly_firm"}
#: Ranges of the tug recorded in the ``*_tug`` variants (:func:`random_tug`): magnitude (N),
#: delay after the push starts (s), duration (s).
TUG_RANGES = {"force_n": (3.0, 8.0), "after_s": (0.2, 4.0), "duration_s": (0.15, 0.5)}


def random_tug(seed: int) -> dict[str, Any]:
    """The tug fault of a ``*_tug`` episode, drawn from :data:`TUG_RANGES` with ``seed``: a
    pull against the push at a random moment of it, so that the set holds slips that begin
    when a disturbance, not the push's own load, overcomes the grip."""
    rng = np.random.default_rng([seed, 0x7A6])
    params = {key: round(float(rng.uniform(*bounds)), 3) for key, bounds in TUG_RANGES.items()}
    return {"tug": {"when": "push_direction", **params}}


def record_push(tree: str, seed: int, faults: list[dict[str, Any]] = (),
                pre_s: float = PRE_PUSH_S) -> dict[str, Any] | None:
    """Run one episode of ``tree`` (with ``faults``, :mod:`bt_assembly.faults` entries) and
    return its push-phase stream, preceded by up to ``pre_s`` of the settled grasp's stream
    (``pre_samples`` of them), or None if it never pushed (a failed detection or mate)."""
    from ..faults.matrix import faults_from_entries
    from ..resources import resolve_tree
    from ..runner import Runner
    from ..tree.loader import load_tree

    registry = process_registry("builtin")
    spec = load_tree(resolve_tree(tree), registry)
    spec.faults = faults_from_entries(list(faults), registry)
    runner = Runner(spec, registry, seed=seed, record_blackboard=False)
    runner.start()
    world = runner.context.world
    period = runner.context.clock.period_s
    samples: list[tuple[float, float, float]] = []
    before: deque[tuple[float, float, float]] = deque(maxlen=max(0, round(pre_s / period)))
    pre_samples, pushing, previous = 0, False, None
    try:
        for _ in range(4000):
            record = runner.tick()
            for path, status in record["changed"].items():
                if path.rsplit("/", 1)[-1] == "push":
                    if status == "RUNNING" and not pushing and not samples:
                        samples = _settled(before)
                        pre_samples = len(samples)
                    pushing = status == "RUNNING"
            held = "black" in world.blocks_between_pads()
            here = np.asarray(world.block_in_tcp("black"))
            moved = float(np.linalg.norm(here - previous)) / period \
                if held and previous is not None else 0.0
            previous = here if held else None
            reading = float(world.load_cell_n())
            if math.isfinite(reading):
                sample = (float(world.time_s), reading, moved)
                if pushing:
                    samples.append(sample)
                elif held and before.maxlen:
                    before.append(sample)
            if record["status"] in ("SUCCESS", "FAILURE"):
                break
    finally:
        runner.close()
    if len(samples) - pre_samples < 20:
        return None
    times, force, speed = zip(*samples, strict=True)
    return {"t": np.asarray(times), "force": np.asarray(force, dtype=np.float32),
            "speed": np.asarray(speed, dtype=np.float32), "pre_samples": pre_samples}


def _settled(before: deque[tuple[float, float, float]]) -> list[tuple[float, float, float]]:
    """The samples of ``before`` stamped after the grasp settled (``grasp_settled_at_s`` on
    the blackboard; none when no grasp has settled)."""
    import py_trees

    settled_at = py_trees.blackboard.Blackboard.storage.get("/grasp_settled_at_s")
    if settled_at is None:
        return []
    return [sample for sample in before if sample[0] > float(settled_at)]


def _job(job: tuple[str, str, int, list]) -> tuple[str, int, list, dict[str, Any] | None]:
    grip, tree, seed, faults = job
    return grip, seed, faults, record_push(tree, seed, faults)


def generate_task_dataset(out_dir: str | Path, seed: int = 10000, episodes: int = 40,
                          workers: int = 2, tugs: bool = False,
                          grips: tuple[str, ...] = tuple(TREES),
                          progress: Callable[[int, int], None] | None = None) -> Path:
    """Record ``episodes`` seeds of each baseline into ``out_dir`` (module docstring); with
    ``tugs``, also ``episodes`` seeds of each baseline with a :func:`random_tug` (grips
    ``gentle_tug`` and ``firm_tug``, seeds after the undisturbed ones). ``grips`` restricts
    the baselines (for a validation set of gentle pushes only, for example)."""
    from ..resources import resolve_tree

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    chosen = {grip: tree for grip, tree in TREES.items() if grip in grips}
    jobs = [(grip, tree, seed + i, []) for i in range(episodes) for grip, tree in chosen.items()]
    if tugs:
        jobs += [(f"{grip}_tug", tree, seed + episodes + i, [random_tug(seed + episodes + i)])
                 for i in range(episodes) for grip, tree in chosen.items()]
    results = []
    with process_pool(max(1, workers)) as pool:  # not forked: see MP_START_METHOD
        for done, result in enumerate(pool.map(_job, jobs), start=1):
            results.append(result)
            if progress:
                progress(done, len(jobs))
    arrays: dict[str, np.ndarray] = {}
    kept = []
    for grip, episode_seed, faults, trace in results:
        if trace is None:
            continue
        i = len(kept)
        arrays.update({f"t_{i}": trace["t"], f"force_{i}": trace["force"],
                       f"speed_{i}": trace["speed"]})
        kept.append({"seed": episode_seed, "grip": grip, "faults": faults,
                     "samples": len(trace["force"]), "pre_samples": trace["pre_samples"],
                     "slip_samples": int((trace["speed"] > TASK_SLIP_SPEED_M_S).sum())})
    np.savez_compressed(out / "traces.npz", **arrays)
    trees = {grip: {"tree": name, "sha256": hashlib.sha256(
        resolve_tree(name).read_bytes()).hexdigest()} for grip, name in TREES.items()}
    fingerprint = hashlib.sha256((out / "traces.npz").read_bytes()).hexdigest()
    manifest = {"format": FORMAT, "seed": seed, "episodes": episodes, "tugs": tugs,
                "tug_ranges": TUG_RANGES if tugs else None, "pre_s": PRE_PUSH_S, "trees": trees,
                "fingerprint": fingerprint,
                "slip_speed_m_s": TASK_SLIP_SPEED_M_S, "kept": kept}
    (out / "manifest.json").write_text(json.dumps(manifest, indent=1) + "\n",
                                       encoding="utf-8")
    return out


@dataclass
class TaskDataset:
    """A loaded task set, with the attributes :func:`~bt_assembly.slip_study.training.windowed`
    reads (ragged: one array per episode)."""

    directory: Path
    manifest: dict[str, Any]
    t_20hz_s: list[np.ndarray] = field(repr=False)
    force_20hz_n: list[np.ndarray] = field(repr=False)
    rel_speed_20hz_m_s: list[np.ndarray] = field(repr=False)
    onset_s: np.ndarray = field(repr=False)
    slip_speed_m_s: float = TASK_SLIP_SPEED_M_S

    def __len__(self) -> int:
        return len(self.force_20hz_n)

    @property
    def seed(self) -> int:
        return int(self.manifest["seed"])

    @property
    def pre_samples(self) -> list[int]:
        """Per episode, how many samples of its trace precede the push (0 in a ``/1`` set)."""
        return [int(entry.get("pre_samples", 0)) for entry in self.manifest["kept"]]


def load_task_dataset(directory: str | Path) -> TaskDataset:
    """Read a folder written by :func:`generate_task_dataset`.

    Raises:
        UsageError: the folder holds no task set, or it is of another format or incomplete.
    """
    directory = Path(directory)
    try:
        manifest = json.loads((directory / "manifest.json").read_text(encoding="utf-8"))
        traces = np.load(directory / "traces.npz", allow_pickle=False)
    except (OSError, ValueError) as error:
        raise UsageError(f"{directory}: not a task slip set ({error})") from None
    if not isinstance(manifest, dict) or manifest.get("format") not in READABLE_FORMATS:
        raise UsageError(f"{directory}: not a task slip set of format {FORMAT}")
    n = len(manifest["kept"])
    try:
        t = [traces[f"t_{i}"] for i in range(n)]
        force = [traces[f"force_{i}"] for i in range(n)]
        speed = [traces[f"speed_{i}"] for i in range(n)]
    except KeyError as error:
        raise UsageError(f"{directory}/traces.npz: incomplete ({error})") from None
    threshold = float(manifest.get("slip_speed_m_s", TASK_SLIP_SPEED_M_S))
    onset = np.array([ti[np.argmax(s > threshold)] if (s > threshold).any() else np.nan
                      for ti, s in zip(t, speed, strict=True)])
    return TaskDataset(directory, manifest, t, force, speed, onset, threshold)
