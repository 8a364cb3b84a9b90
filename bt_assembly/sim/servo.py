"""The arm's servo controller: holds the current move and writes the seven servos' commands.

Nothing here steps the simulation: the caller steps it and calls :meth:`ArmController.apply`
(and the gripper's ``apply``) before each ``mj_step``.

Control rate: :meth:`ArmController.apply` may be called once per control period (20 Hz) or
before every physics substep (2 ms); per-substep calls are recommended, because the servo
targets then move continuously instead of in 50 ms steps. Measured on 8 cm moves at 0.1 m/s
with gravity: the TCP stays within 0.4 mm of the straight line either way, but it follows the
planned pose along the path within about 1 mm per substep versus about 3.4 mm at 20 Hz (and
10-13 mm without the velocity feedforward). A Cartesian move solves its IK on 20 ms knots and
interpolates between them, so the cost per call is small.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from .kinematics import ArmKinematics
from .trajectory import JointMove, Move


class ArmController:
    """Turns the current move's joint references into the arm's servo commands.

    Call :meth:`apply` before every physics step (recommended) or once per control period,
    or take a whole period's commands at once with :meth:`commands` and :meth:`write` each row
    before its step (what the world does). It writes ``data.ctrl`` of act1..act7 only:

        ctrl = q_ref + ((kv + damping) / kp) * qdot_ref

    the velocity feedforward that cancels the servo's velocity gain and the joint damping
    when the arm follows the reference (xarm7-kinematics.md: without it the arm lags by about
    kv / kp = 0.1 s). Gravity is compensated in the model (``gravcomp``), not here. Commands
    are clipped to the actuators' ctrlrange.

    When no move is running the controller holds its last reference (initially the measured
    joint angles), so a finished or preempted move keeps the arm still.

    Args:
        kinematics: the arm's kinematics.
        data: the live data; its current joint angles become the held reference.

    Attributes:
        kinematics: the kinematics.
        move: the running move, or None.
        q_ref: the current joint reference (rad).
        qdot_ref: the current joint velocity reference (rad/s).
    """

    def __init__(self, kinematics: ArmKinematics, data: mujoco.MjData):
        self.kinematics = kinematics
        self.move: Move | None = None
        self._ff = (kinematics.kv + kinematics.damping) / kinematics.kp
        model = kinematics.model
        ids = kinematics.actuator_ids
        self._ctrl_lo = model.actuator_ctrlrange[ids, 0].copy()
        self._ctrl_hi = model.actuator_ctrlrange[ids, 1].copy()
        # act1..act7 are usually consecutive: a slice of ctrl is written without fancy indexing
        consecutive = len(ids) > 0 and (np.diff(ids) == 1).all()
        self._ctrl_at = slice(int(ids[0]), int(ids[-1]) + 1) if consecutive else ids
        self.reset(data)

    def reset(self, data: mujoco.MjData) -> None:
        """Drop any move and hold the measured joint angles of ``data`` (after a reset)."""
        self.move = None
        self.q_ref = self.kinematics.arm_q(data)
        self.qdot_ref = np.zeros(7)

    def start(self, move: Move) -> None:
        """Start ``move`` from the current reference, replacing any running move.

        The move's clock starts at the next :meth:`apply`. Raises what ``move.begin`` raises
        (:class:`UnreachableTarget` for a Cartesian target out of reach), leaving the current
        move running.
        """
        if isinstance(move, JointMove) and move.kinematics is None:
            move.kinematics = self.kinematics
        move.begin(self.q_ref)
        self.move = move

    def preempt(self) -> None:
        """Stop the running move where its reference is now and hold that pose."""
        self.move = None
        self.qdot_ref = np.zeros(7)

    @property
    def busy(self) -> bool:
        """True while a move is running."""
        return self.move is not None and not self.move.done

    def commands(self, times_s: Sequence[float]) -> np.ndarray:
        """The servo commands of act1..act7 for physics steps that start at ``times_s``, as
        an (n, 7) array: what :meth:`apply` would write before each of them (the move advanced
        to each time in turn, the same values bit for bit), for a caller that steps a whole
        control period and writes row ``k`` into ``data.ctrl`` (:meth:`write`) before step
        ``k``. Leaves the references where the last time puts them. A move without
        ``advance_many`` (the two of :mod:`.trajectory` have it) is advanced time by time.
        """
        if self.move is None or not len(times_s):
            return np.tile(self._command_of(self.q_ref, self.qdot_ref), (len(times_s), 1))
        many = getattr(self.move, "advance_many", None)
        if many is not None:
            q_ref, qdot_ref = many(times_s)
        else:  # a move with advance only: called at each time
            q_ref, qdot_ref = (np.array(v) for v in zip(*(self.move.advance(t) for t in times_s),
                                                        strict=True))
        self.q_ref, self.qdot_ref = q_ref[-1].copy(), qdot_ref[-1].copy()
        if self.move.done:
            self.qdot_ref = np.zeros(7)
        return self._command_of(q_ref, qdot_ref)

    def write(self, data: mujoco.MjData, command: np.ndarray) -> None:
        """Write one row of :meth:`commands` into ``data.ctrl``."""
        data.ctrl[self._ctrl_at] = command

    def _command_of(self, q_ref: np.ndarray, qdot_ref: np.ndarray) -> np.ndarray:
        """``clip(q_ref + ff * qdot_ref)`` of one reference or of rows of them (to the
        actuators' ctrlrange; ``np.clip``'s arithmetic, bit for bit)."""
        command = np.multiply(self._ff, qdot_ref)
        np.add(q_ref, command, out=command)
        np.maximum(command, self._ctrl_lo, out=command)
        return np.minimum(command, self._ctrl_hi, out=command)

    def apply(self, data: mujoco.MjData, t_s: float) -> None:
        """Advance the move to time ``t_s`` (normally ``data.time``) and write the commands."""
        if self.move is not None:
            self.q_ref, self.qdot_ref = self.move.advance(t_s)
            if self.move.done:
                self.qdot_ref = np.zeros(7)
        data.ctrl[self._ctrl_at] = self._command_of(self.q_ref, self.qdot_ref)


