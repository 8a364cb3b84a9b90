"""Worker processes and progress: the one process pool and the one progress bar.

Every pool of bt-assembly (campaign episodes, rig and experimental dataset cases, task-data
episodes) comes from :func:`process_pool`: its processes start with :data:`MP_START_METHOD`
(never fork) and watch their parent (:func:`watch_parent`), so a killed parent leaves no
orphans; :func:`run_bounded` keeps a bounded number of jobs in flight and hands results back in
key order. Long runs report through a :class:`ProgressBar` (tqdm, drawn on stderr), and the
processes of a campaign share one plugin registry each (:func:`process_registry`).

This module sits under the campaign, the slip study and the commands that use it, so none of
them imports another for these helpers.
"""

from __future__ import annotations

import functools
import multiprocessing
import multiprocessing.connection
import os
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from typing import IO, Any

from tqdm import tqdm

#: How the worker pools start their processes. Measured on 2 cores: spawn and forkserver both
#: take about 0.35 s longer than fork to start the pool (each worker imports bt-assembly and
#: MuJoCo), under 0.5 % of a full 3000-case run, and the simulation runs at the same speed;
#: fork is avoided because the parent may already hold MuJoCo, GL, torch or threads (a forked
#: copy of such a parent can deadlock).
MP_START_METHOD = ("forkserver" if "forkserver" in multiprocessing.get_all_start_methods()
                   else "spawn")

#: Progress callback: ``progress(completed, total)``, called once at the start (with the work
#: kept from an earlier run) and after every job done.
ProgressFn = Callable[[int, int], None]


def watch_parent() -> None:
    """Worker initializer: exit when the parent process dies.

    A killed parent (SIGKILL, OOM) cannot shut its pool down, and idle workers would wait on
    the call queue forever; multiprocessing gives each worker a sentinel of its parent.
    """
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


@contextmanager
def process_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``workers`` processes started with :data:`MP_START_METHOD`, each watching its
    parent (:func:`watch_parent`). On leaving, work not started yet is cancelled (an error or
    an interrupt stops the run instead of finishing every queued job) and the workers are
    waited for."""
    context = multiprocessing.get_context(MP_START_METHOD)
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=watch_parent)
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def run_bounded(submit: Callable[[int], Future[Any]], keys: Iterable[int], in_flight: int,
                finish: Callable[[int, Any], None]) -> None:
    """Run ``submit(key)`` for every key with at most ``in_flight`` futures pending, and hand
    each result to ``finish(key, result)`` in the parent, the finished ones of a wait in key
    order. Results so arrive close to submission order, and few wait in memory for the rest
    of their shard."""
    pending: dict[Future[Any], int] = {}
    queue = iter(keys)
    for key in queue:
        pending[submit(key)] = key
        if len(pending) == in_flight:
            break
    while pending:
        finished, _ = wait(pending, return_when=FIRST_COMPLETED)
        for future in sorted(finished, key=pending.__getitem__):
            key = pending.pop(future)
            finish(key, future.result())
            for following in queue:
                pending[submit(following)] = following
                break


@functools.lru_cache(maxsize=4)
def process_registry(plugins: str | None = None) -> Any:
    """One plugin registry per process and plugin selection, shared by its episodes (loading
    the entry points costs about a second)."""
    from .plugins import load_registry

    return load_registry(plugins)


class _Tqdm(tqdm):
    """tqdm with the bar's own ETA text (``, ETA 30 s``; none once done)."""

    monitor_interval = 0  # no monitor thread: the bar is redrawn on every call anyway

    @property
    def format_dict(self) -> dict[str, Any]:
        values = super().format_dict
        done, total = values["n"], values["total"]
        counted, elapsed = done - values["initial"], values["elapsed"]
        if done >= total:
            eta = ""
        elif counted > 0 and elapsed > 0:
            eta = f", ETA {(total - done) * elapsed / counted:.0f} s"
        else:
            eta = ", ETA ?"
        return {**values, "eta_text": eta}


class ProgressBar:
    """A progress bar for a ``progress(completed, total)`` callback (:data:`ProgressFn`).

    Draws ``\\r[#####.....] 1234/3000 cases, 45 s, ETA 30 s`` on ``stream`` (stderr by
    default) through tqdm, at most ``max_rate_hz`` times a second, and ends the line when all
    is done. The rate (and so the ETA) counts only the work done since the first call.

    Args:
        stream: where to draw.
        width: characters between the brackets.
        max_rate_hz: redraw limit.
        unit: what is counted (``cases``, ``episodes``, ``images``).
    """

    def __init__(self, stream: IO[str] | None = None, width: int = 30,
                 max_rate_hz: float = 10.0, unit: str = "cases") -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.unit = unit
        self.width = width
        self.min_interval_s = 1.0 / max_rate_hz
        self._bar: _Tqdm | None = None

    def __call__(self, completed: int, total: int) -> None:
        """Draw the bar for ``completed`` of ``total``."""
        if self._bar is None:
            self._bar = _Tqdm(
                total=total, initial=completed, file=self.stream, unit=self.unit,
                ascii=".#", mininterval=self.min_interval_s, miniters=1, smoothing=0,
                bar_format=f"[{{bar:{self.width}}}] {{n}}/{{total}} {{unit}}, "
                           "{elapsed_s:.0f} s{eta_text}")
            if completed < total:
                return
        bar = self._bar
        if bar.disable:  # closed: done
            return
        bar.total = total
        if completed >= total:
            bar.n = completed
            bar.clear()  # the final line is shorter (no ETA): blank the last one first
            bar.close()  # draws the final line and ends it
        else:
            bar.update(completed - bar.n)
