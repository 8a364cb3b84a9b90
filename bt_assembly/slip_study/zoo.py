"""The zoo of slip domains: every slip set of the project read as :class:`SlipTrace` records.

A *domain* is one way slip comes about and reaches the load cell: its mechanics, its sensor
chain and its situations. Scoring a detector on a domain it was not trained on
(leave-one-domain-out, :mod:`bt_assembly.slip_study.transfer`) is the closest the project can
come to a gripper it has never seen. The domains:

=================  ==========================================================================
``rig``            the paper's slip rig (:mod:`.datasets`): a lever presses a pad onto a
                   block that is driven to slide at 5-40 mm/s, then stopped
``xarm``           the "experimental" set (:mod:`.experimental`): the xArm scene's gripper
                   holds a clamped block, the arm moves so the fingers slide
``task``           the push of recorded task episodes (:mod:`.task_data`): gentle and firm
                   pushes, half of them tugged
``load_ramp``,     the lumped grasp models of :mod:`bt_assembly.slip_study.domains`: a held
``bursts``,        object loaded until it slips; lifts and stops that cause short bursts;
``vibration``,     vibration of the hold; stable holds under disturbances that are not slip
``disturbed_hold``
=================  ==========================================================================

:func:`load_domain` reads a domain's folder (made by ``bt-assembly slip generate NAME``) into
a list of traces; :func:`load_zoo` reads every domain found under one folder (``data/NAME``).
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..slip.envelope import GraspEnvelope, common_resolution, measure_envelope, quiet_state
from ..slip.windows import WINDOW
from .traces import SlipTrace

#: The sets made by the earlier generators, read through their own loaders.
RECORDED_DOMAINS = ("rig", "xarm", "task")
#: The lumped grasp-model domains (:mod:`bt_assembly.slip_study.domains`).
MODEL_DOMAINS = ("load_ramp", "bursts", "vibration", "disturbed_hold")
#: Every domain, in the report's order.
DOMAIN_NAMES = RECORDED_DOMAINS + MODEL_DOMAINS


def rig_traces(directory: str | Path, domain: str = "rig") -> list[SlipTrace]:
    """The rig set's cases (or, with ``domain="xarm"``, the experimental set's instances).

    Both records begin with the pad pressed and settled (the rig's frictionless settle phase
    and the xArm's grasp lie before ``t = 0``), so a guard is fed from the first sample.
    """
    if domain == "rig":
        from .datasets import load_rig_dataset
        data = load_rig_dataset(directory, verify=False)
        params = {"normal_force_n": data.normal_force_n, "mu": data.mu}
    else:
        from .experimental import load_experimental_dataset
        data = load_experimental_dataset(directory, verify=False)
        params = {"normal_force_n": data.normal_force_n, "mu": data.mu,
                  "grip_level_mm": data.grip_level_mm}
    return [SlipTrace(domain=domain, trace_id=int(data.case_id[i]), t_s=data.t_20hz_s[i],
                      force_n=np.asarray(data.force_20hz_n[i], dtype=float),
                      rel_speed_m_s=np.abs(np.asarray(data.rel_speed_20hz_m_s[i], dtype=float)),
                      rel_disp_m=np.asarray(data.rel_disp_20hz_m[i], dtype=float),
                      params={k: float(v[i]) for k, v in params.items()})
            for i in range(len(data.case_id))]


def task_traces(directory: str | Path) -> list[SlipTrace]:
    """The task set's pushes, each with the settled grasp before it (fed from its start)."""
    from .task_data import load_task_dataset
    data = load_task_dataset(directory)
    kept = data.manifest["kept"]
    return [SlipTrace(domain="task", trace_id=i, t_s=np.asarray(data.t_20hz_s[i], dtype=float),
                      force_n=np.asarray(data.force_20hz_n[i], dtype=float),
                      rel_speed_m_s=np.abs(np.asarray(data.rel_speed_20hz_m_s[i], dtype=float)),
                      slip_speed_m_s=data.slip_speed_m_s,
                      params={"grip": kept[i].get("grip"), "seed": kept[i].get("seed"),
                              "tugged": bool(kept[i].get("faults")),
                              "pre_samples": int(kept[i].get("pre_samples", 0))})
            for i in range(len(data))]


def load_domain(name: str, directory: str | Path) -> list[SlipTrace]:
    """The traces of domain ``name`` from its set in ``directory``.

    Raises:
        UsageError: an unknown domain, or a folder that holds no set of it.
    """
    if name not in DOMAIN_NAMES:
        raise UsageError(f"unknown slip domain {name!r}; known: {', '.join(DOMAIN_NAMES)}")
    if not (Path(directory) / "manifest.json").is_file():
        raise UsageError(f"{directory}: no {name} set (bt-assembly slip generate {name} --out "
                         f"{directory})")
    if name in ("rig", "xarm"):
        return rig_traces(directory, name)
    if name == "task":
        return task_traces(directory)
    module = importlib.import_module("bt_assembly.slip_study.domains.domain_set")
    return module.load_domain_set(directory, verify=False)


def load_zoo(root: str | Path, names: Sequence[str] = DOMAIN_NAMES, *,
             missing_ok: bool = False) -> dict[str, list[SlipTrace]]:
    """Every domain of ``names`` from ``root/NAME``; with ``missing_ok`` the absent ones are
    left out instead of raising."""
    zoo: dict[str, list[SlipTrace]] = {}
    for name in names:
        folder = Path(root) / name
        if missing_ok and not (folder / "manifest.json").is_file():
            continue
        zoo[name] = load_domain(name, folder)
    return zoo


def first_window(trace: SlipTrace, window: int = WINDOW) -> np.ndarray:
    """The ``window`` readings an ensemble with an envelope reads the grasp's quiet state from
    when a guard watches ``trace``'s grasp: its first ones from ``start``; on a task trace
    (which begins 2 s before its push, ``pre_samples``), the last ones before the push, which
    the live guard of ``trees/assembly.yaml`` fills its first window with (``history_s: 1``):
    the grasp has settled there, while its first second still rings."""
    force = np.asarray(trace.force_n, dtype=float)
    pre = int(trace.params.get("pre_samples") or 0)
    if trace.domain == "task" and pre >= window:
        return force[pre - window:pre]
    return force[trace.start:trace.start + window]


def traces_envelope(traces: Sequence[SlipTrace]) -> GraspEnvelope:
    """The envelope (:func:`~bt_assembly.slip.envelope.measure_envelope`) of the grasps of
    ``traces``, each read on the window its guard calibrates on (:func:`first_window`;
    ``bt-assembly slip envelope``), with the load cell's step when all those readings share
    one (:func:`~bt_assembly.slip.envelope.common_resolution`).

    Raises:
        UsageError: no trace has a full first window.
    """
    windows = [first for first in map(first_window, traces)
               if first.shape[0] == WINDOW and np.isfinite(first).all()]
    if not windows:
        raise UsageError("no trace has a full first window to measure an envelope on")
    return measure_envelope([quiet_state(first) for first in windows],
                            resolution_n=common_resolution(windows))
