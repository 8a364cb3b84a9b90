"""Seeded campaigns: many episodes of one tree, judged from the simulator's ground truth.

``bt-assembly eval TREE --episodes N --seed S --workers K --out DIR`` runs episodes with
seeds ``S, S+1, ..., S+N-1`` (episode ``i`` is ``bt-assembly run TREE --seed S+i``) on ``K``
local processes and writes, in ``DIR``:

- ``episodes.jsonl``: a header line (the campaign and its identity, :meth:`Campaign.header`),
  then one :class:`~bt_assembly.episode.EpisodeResult` per line, appended (and ``fsync``-ed)
  as each episode ends, in completion order. An interrupted campaign started again with
  the same identity keeps every valid record and runs only the seeds that are missing: no
  episode lost or counted twice. Records are never deleted (only ``--overwrite`` starts the
  file again): a run with fewer episodes than a previous one keeps the later seeds' records
  (its summary covers its own seeds and counts the others in ``kept_outside``); a line that
  is not a valid record (a line torn by a kill, garbage, another schema, a second record of
  a seed) is moved, bytes and reason, to ``episodes.rejected.jsonl`` with a one-line
  warning, and its seed runs again; the file is rewritten only atomically
  (:func:`bt_assembly.records.atomic_write`).
  Another campaign's folder (any :data:`~bt_assembly.campaign_records.IDENTITY` key
  differs: the tree file, an included file, the expanded tree, the fault matrix, the
  plugins' versions, a weights file, the first seed or the criteria) is refused unless
  ``overwrite``.
- ``summary.json``: :func:`summarize` of this run's seeds (keys in its docstring), written
  atomically.
- ``campaign.lock``: locked (``flock``) while a campaign writes in the folder; a second one
  started there is refused at once (:class:`bt_assembly.records.FolderLock`).

Where the parts live: an episode and how it is judged from ground truth (the success
criteria, slips, safety) in :mod:`bt_assembly.episode`; the records file (its identity,
schema, reading and quarantine) in :mod:`bt_assembly.campaign_records`; here, the campaign
itself: its seeds and header (:class:`Campaign`), running the missing episodes on local
processes or a Ray cluster (:func:`run_campaign`, the worker count :func:`local_workers`)
and the summary (:func:`summarize`).
"""

from __future__ import annotations

import functools
import json
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import stats
from .campaign_records import EPISODES_FILE, FORMAT, identity, read_done
from .episode import run_episode
from .errors import UsageError
from .files import MIB, read_bounded
from .records import FolderLock, append_lines, atomic_write, check_folder_writable
from .workers import process_pool, process_registry

SUMMARY_FILE = "summary.json"
#: The folder of a campaign's episode run logs (``eval --logs``).
LOGS_DIR = "logs"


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
        randomization: the scene's randomization profile for every episode
            (:mod:`bt_assembly.sim.randomization`, ``eval --randomization``); None: the
            tree's own.
    """

    tree: str
    seed: int
    episodes: int
    push_target_m: float = 0.04
    faults: str | None = None
    scenario: str | None = None
    randomization: str | None = None

    @property
    def seeds(self) -> list[int]:
        return list(range(self.seed, self.seed + self.episodes))

    def header(self, registry: Any = None) -> dict[str, Any]:
        """The first line of ``episodes.jsonl``: the campaign and its identity (the
        :data:`~bt_assembly.campaign_records.IDENTITY` keys, compared when a campaign resumes;
        :func:`~bt_assembly.campaign_records.identity`).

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
        registry = registry if registry is not None else process_registry()
        return {"type": "campaign", "format": FORMAT,
                **identity(self.tree, self.faults, registry), **asdict(self)}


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
                 warn: Callable[[str], None] = _warn, logs: bool = False) -> dict[str, Any]:
    """Run (or finish) a campaign into ``out_dir`` and return its summary.

    Before the first episode: ``out_dir`` is created and proven writable, the worker count
    checked (:func:`local_workers`), the folder locked (:class:`~bt_assembly.records.FolderLock`:
    a second campaign there is refused at once), and the previous records read
    (:func:`~bt_assembly.campaign_records.read_done`: the same campaign's identity,
    unreadable lines quarantined).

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
        logs: also write each episode run this time as a run log,
            ``out_dir/logs/seed_SEED.jsonl`` (``bt-assembly view out_dir`` opens them); the
            campaign's identity and records do not change.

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
                           progress, warn, logs)


def _run_locked(campaign: Campaign, out: Path, header: dict[str, Any], workers: int,
                engine: str, address: str | None, overwrite: bool, plugins: str | None,
                progress: Callable[[int, int], None] | None,
                warn: Callable[[str], None], logs: bool = False) -> dict[str, Any]:
    """:func:`run_campaign` once the folder is locked: read, run what is missing, summarize."""
    path = out / EPISODES_FILE
    records = read_done(path, header, overwrite, warn)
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
               if campaign.faults else None, "randomization": campaign.randomization}
    if logs:
        (out / LOGS_DIR).mkdir(exist_ok=True)
        options["log_dir"] = str((out / LOGS_DIR).resolve())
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


def episode_log(folder: str | Path, seed: int) -> Path:
    """Where ``eval --logs`` writes episode ``seed``'s run log in a campaign's folder."""
    return Path(folder) / LOGS_DIR / f"seed_{int(seed)}.jsonl"


def _episode_dict(tree: str, seed: int, options: dict[str, Any]) -> dict[str, Any]:
    options = dict(options)
    log_dir = options.pop("log_dir", None)
    if log_dir is not None:
        options["log_path"] = episode_log(Path(log_dir).parent, seed)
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
