"""The position-controlled parallel gripper of ``scenes/xarm7.xml``, as a device.

:class:`Gripper` commands one jaw's opening (rate-limited), limits the grip force, and reads the
measured opening, the pads' gap and the raw load-cell force. It is apart from the arm's
kinematics and controller because it is a separate actuator with its own units (the opening of
one jaw, in metres); like the arm controller, the caller steps the simulation and calls
:meth:`Gripper.apply` before each ``mj_step``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from .kinematics import model_id

#: Share of the grip force limit kept in reserve for the pads' dynamic overshoot when the
#: servo saturates (measured: 0.6 % over the servo's limit at the end of a fast close).
GRIP_LIMIT_MARGIN = 0.03


class Gripper:
    """The position-controlled parallel gripper of ``scenes/xarm7.xml``.

    Units: an *opening* is the distance (m) of ONE jaw's pad face from the tool axis, 0 = fully
    closed (pads touching) to 0.0425 m = fully open (85 mm between the pads). The actuator is a
    position servo on the mean jaw opening, so the force with which the pads squeeze an object
    comes from how far the command closes past contact: per jaw, about 750 N/m times the
    closure (1000 N/m servo in series with the 3000 N/m pad spring), up to 25 N per jaw.

    The command is rate-limited: :meth:`apply` moves the actuator's ctrl towards the target at
    ``speed_m_s`` per jaw, so the jaws close gently instead of slamming.

    Args:
        model: the compiled scene.
        speed_m_s: largest rate of change of the commanded opening (m/s per jaw); None for an
            immediate step. The default 0.05 m/s closes fully open jaws in 0.85 s.

    Attributes:
        max_opening_m: the largest opening (m).
        target_opening_m: the last commanded opening (m).
    """

    ACTUATOR = "gripper"
    JOINTS = ("left_finger", "right_finger")
    PAD_SLIDES = ("left_pad_slide", "right_pad_slide")
    LOAD_CELL = "load_cell"

    def __init__(self, model: mujoco.MjModel, speed_m_s: float | None = 0.05):
        self.model = model
        self.actuator_id = model_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, self.ACTUATOR)
        joints = [model_id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.JOINTS]
        pads = [model_id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.PAD_SLIDES]
        self._finger_adr = np.array([model.jnt_qposadr[j] for j in joints])
        self._pad_adr = np.array([model.jnt_qposadr[j] for j in pads])
        sensor = model_id(model, mujoco.mjtObj.mjOBJ_SENSOR, self.LOAD_CELL)
        self._sensor_adr = model.sensor_adr[sensor]
        self.max_opening_m = float(model.actuator_ctrlrange[self.actuator_id, 1])
        self.speed_m_s = speed_m_s
        self.target_opening_m = self.max_opening_m
        self._ctrl: float | None = None
        self._t_last: float | None = None

    def limit_force_n(self, per_jaw_n: float) -> None:
        """Limit the servo's closing force so that each jaw squeezes at most ``per_jaw_n``.

        The tendon's force is shared by the two coupled jaws, so the actuator's closing force
        range becomes ``2 * per_jaw_n`` less a :data:`GRIP_LIMIT_MARGIN` for the pads' dynamic
        overshoot (opening stays at the model's range). The limit holds whatever opening is
        commanded: a position servo past contact saturates there.
        """
        if not per_jaw_n > 0:
            raise ValueError(f"grip force limit must be > 0 N, got {per_jaw_n!r}")
        lower, upper = self.model.actuator_forcerange[self.actuator_id]
        self.model.actuator_forcerange[self.actuator_id] = (
            max(lower, -2.0 * per_jaw_n * (1.0 - GRIP_LIMIT_MARGIN)), upper)
        self.model.actuator_forcelimited[self.actuator_id] = 1

    def command_opening_m(self, opening_m: float) -> None:
        """Command one jaw's opening (m), clipped to [0, max_opening_m]."""
        self.target_opening_m = min(self.max_opening_m, max(0.0, float(opening_m)))

    def command_closure(self, object_width_m: float, closure_m: float) -> None:
        """Squeeze an object of width ``object_width_m`` (m, across the jaws).

        Commands the opening ``object_width_m / 2 - closure_m``: each jaw closes ``closure_m``
        past contact, for a grip force of about 750 N/m * ``closure_m`` per jaw.
        """
        self.command_opening_m(object_width_m / 2.0 - closure_m)

    def open(self) -> None:
        """Command fully open jaws."""
        self.command_opening_m(self.max_opening_m)

    def apply(self, data: mujoco.MjData, t_s: float) -> None:
        """Move the actuator's ctrl towards the target (rate-limited) at time ``t_s``."""
        self._advance(data, t_s)
        data.ctrl[self.actuator_id] = self._ctrl

    def _advance(self, data: mujoco.MjData, t_s: float) -> None:
        """The ramp's ctrl at time ``t_s`` (``_ctrl``)."""
        if self._ctrl is None:
            # ramp from where the jaws are, not from whatever ctrl held
            self._ctrl = self.opening_m(data)
        if self.speed_m_s is None or self._t_last is None:
            step = math.inf if self.speed_m_s is None else 0.0
        else:
            step = self.speed_m_s * max(0.0, t_s - self._t_last)
        self._t_last = t_s
        delta = self.target_opening_m - self._ctrl
        self._ctrl += max(-step, min(step, delta))

    def commands(self, data: mujoco.MjData, times_s: Sequence[float]) -> list[float]:
        """The ctrl values :meth:`apply` would write before physics steps that start at
        ``times_s`` (the ramp advanced to each in turn; bit for bit), for a caller that writes
        them itself (:meth:`write`) before each step."""
        values = []
        for t_s in times_s:
            self._advance(data, t_s)
            values.append(self._ctrl)
        return values

    def write(self, data: mujoco.MjData, ctrl: float) -> None:
        """Write one value of :meth:`commands` into ``data.ctrl``."""
        data.ctrl[self.actuator_id] = ctrl

    def reset(self, data: mujoco.MjData) -> None:
        """Forget the ramp state; the target becomes the measured opening of ``data``."""
        self._ctrl = None
        self._t_last = None
        self.target_opening_m = self.opening_m(data)
        data.ctrl[self.actuator_id] = self.target_opening_m

    @property
    def commanded_opening_m(self) -> float | None:
        """The ctrl value currently applied (m), None before the first :meth:`apply`."""
        return self._ctrl

    def opening_m(self, data: mujoco.MjData) -> float:
        """Measured finger opening (m): mean of the two jaw joints (pads unloaded)."""
        return float(np.mean(data.qpos[self._finger_adr]))

    def pad_gap_m(self, data: mujoco.MjData) -> float:
        """Measured distance between the two pads' contact faces (m), pad compression included.

        Holding a rigid object, this is the object's width.
        """
        return float(np.sum(data.qpos[self._finger_adr]) + np.sum(data.qpos[self._pad_adr]))

    def load_cell_n(self, data: mujoco.MjData) -> float:
        """The raw (noise-free) left-pad normal force (N) from the ``load_cell`` touch sensor.

        Valid after ``mj_forward``/``mj_step``; add the load cell's noise model elsewhere.
        """
        return float(data.sensordata[self._sensor_adr])
