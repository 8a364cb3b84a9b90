"""The paper's Fig. 9 from a run log: normal force, the TCP's Y coordinate and the slip flag,
with the task's phases shaded.

Phases (from the log alone, so any run of a tree with a ``slip_guard`` can be plotted):

- **Normal operation**: from the start to the first tick the guard flagged slip in the window
  that ended in a declaration;
- **Slip detection**: from that first flag to the guard's ``slip`` event (the aggregator's
  latency);
- **Corrective action**: from the declaration to the first tick a new grasp has settled
  (blackboard ``grasp_settled``: release, back off, regrip);
- **Task completion**: from there to the end.

A run without a slip declaration is one "Normal operation" phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import UsageError
from .runlog import MALFORMED, malformed_record, numbered_records

PHASE_COLORS = {
    "Normal operation": "#d9f0d3",
    "Slip detection": "#fde0ae",
    "Corrective action": "#f4b6b6",
    "Task completion": "#c6dbef",
}


@dataclass
class RunSeries:
    """Per-tick series of a run log.

    Attributes:
        time_s: tick instants (simulated).
        force_n: load-cell reading after each tick.
        tcp_y_m: the TCP's Y coordinate.
        slip_probability: the guard's latest probability (NaN when inactive).
        slip_flag: the guard's flag.
        guard_active: whether the guard was feeding the detector.
        grasp_settled: whether a settled grasp was held.
        slip_times_s: instants of ``slip`` events.
        outcome: the run's outcome.
    """

    time_s: list[float] = field(default_factory=list)
    force_n: list[float] = field(default_factory=list)
    tcp_y_m: list[float] = field(default_factory=list)
    slip_probability: list[float] = field(default_factory=list)
    slip_flag: list[bool] = field(default_factory=list)
    guard_active: list[bool] = field(default_factory=list)
    grasp_settled: list[bool] = field(default_factory=list)
    slip_times_s: list[float] = field(default_factory=list)
    outcome: str = ""


def read_series(path: str | Path) -> RunSeries:
    """The series of a run log written with the ``jsonl`` observer (or ``run --log``).

    Raises:
        UsageError: when the file is not a run log (see :func:`~bt_assembly.runlog.read_log`).
        ValueError: naming the file and line of a tick record that cannot be plotted.
    """
    series = RunSeries()
    board: dict[str, Any] = {"slip_probability": math.nan, "slip_flag": False,
                             "slip_guard_active": False, "grasp_settled": False}
    for number, record in numbered_records(path):
        kind = record.get("type")
        if kind == "end":
            series.outcome = str(record.get("outcome", ""))
        elif kind == "tick":
            try:
                _add_tick(series, board, record)
            except MALFORMED as error:
                raise ValueError(malformed_record(path, number, error)) from None
    return series


def _add_tick(series: RunSeries, board: dict[str, Any], record: dict[str, Any]) -> None:
    """Append a tick record to ``series`` (``board``: the guard's blackboard keys so far);
    raises one of MALFORMED where the record is not one the runner writes."""
    board.update({k: v for k, v in record.get("blackboard", {}).items() if k in board})
    world = record.get("world")
    if not world:
        return
    series.time_s.append(_finite(world["time_s"], "world time_s"))
    series.force_n.append(_number(world.get("load_cell_n")))
    series.tcp_y_m.append(_finite(world["tcp_m"][1], "world tcp_m[1]"))
    slips = [_finite(e["time_s"], "slip event time_s") for e in record.get("events", [])
             if e.get("kind") == "slip"]
    watching = bool(board["slip_guard_active"]) or bool(slips)
    series.slip_probability.append(_number(board["slip_probability"]) if watching
                                   else math.nan)
    series.slip_flag.append(bool(board["slip_flag"]) and watching)
    series.guard_active.append(bool(board["slip_guard_active"]))
    series.grasp_settled.append(bool(board["grasp_settled"]))
    series.slip_times_s.extend(slips)


def _number(value: Any) -> float:
    """``value`` as a float, NaN (a gap in the plot) where it is not a number."""
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return math.nan


def _finite(value: Any, name: str) -> float:
    """``value``, the field ``name`` of a tick record, as a float; ValueError unless it is a
    finite number (times and the TCP place the plot: they cannot be gaps)."""
    number = _number(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} is not a finite number")
    return number


def phases(series: RunSeries) -> list[tuple[str, float, float]]:
    """``(name, start_s, end_s)`` of each phase (see the module docstring)."""
    if not series.time_s:
        return []
    start, end = series.time_s[0], series.time_s[-1]
    if not series.slip_times_s:
        return [("Normal operation", start, end)]
    declared = series.slip_times_s[0]
    index = min(range(len(series.time_s)), key=lambda i: abs(series.time_s[i] - declared))
    first_flag = index
    while first_flag > 0 and series.slip_flag[first_flag - 1]:
        first_flag -= 1
    released = next((i for i in range(index, len(series.time_s))
                     if not series.grasp_settled[i]), index)
    resumed = next((i for i in range(released, len(series.time_s))
                    if series.grasp_settled[i]), len(series.time_s) - 1)
    t = series.time_s
    return [("Normal operation", start, t[first_flag]),
            ("Slip detection", t[first_flag], t[index]),
            ("Corrective action", t[index], t[resumed]),
            ("Task completion", t[resumed], end)]


def plot_run(log: str | Path, out: str | Path, title: str | None = None) -> Path:
    """Draw the Fig. 9 plot of a run log into ``out`` (PNG, or the format its suffix names) and
    return its path.

    Raises:
        UsageError: when the log cannot be read or ``out`` cannot be written.
        ValueError: when the log has nothing to plot or a tick record that cannot be plotted.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = read_series(log)
    if not series.time_s:
        raise ValueError(f"{log}: the log has no world telemetry to plot (a run without a "
                         f"scene?)")
    figure, axes = plt.subplots(3, 1, sharex=True, figsize=(9, 6.5))
    rows = ((series.force_n, "normal force (N)"),
            ([1000 * y for y in series.tcp_y_m], "TCP y (mm)"),
            ([float(f) for f in series.slip_flag], "slip flag"))
    for axis, (values, label) in zip(axes, rows, strict=True):
        for name, start, end in phases(series):
            axis.axvspan(start, end, color=PHASE_COLORS[name], lw=0,
                         label=name if axis is axes[0] else None)
        axis.plot(series.time_s, values, color="black", lw=1)
        axis.set_ylabel(label)
    for t in series.slip_times_s:
        for axis in axes:
            axis.axvline(t, color="red", lw=0.8, ls="--")
    axes[2].plot(series.time_s, [p if p == p else 0.0 for p in series.slip_probability],
                 color="tab:orange", lw=0.8, label="slip probability")
    axes[2].set_ylim(-0.05, 1.05)
    axes[2].set_xlabel("simulated time (s)")
    axes[0].legend(loc="upper left", fontsize=7, ncol=4)
    axes[2].legend(loc="upper left", fontsize=7)
    # the file's name and the log's outcome as written: no "$...$" read as mathtext
    axes[0].set_title(title or f"{Path(log).name}: {series.outcome}", parse_math=False)
    figure.tight_layout()
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        # the format named: else matplotlib would write OUT.png for an OUT without a suffix
        figure.savefig(out, dpi=110, format=out.suffix[1:] or "png")
    except OSError as error:
        raise UsageError(f"{out}: cannot write: {error.strerror or error}") from None
    except ValueError as error:  # a format matplotlib does not know
        raise ValueError(f"{out}: cannot write: {error}") from None
    finally:
        plt.close(figure)
    return out
