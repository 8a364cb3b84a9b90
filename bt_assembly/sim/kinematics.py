"""The simulated xArm-7's kinematics: names to ids, tool (TCP) pose, forward kinematics and
damped-least-squares inverse kinematics.

Works on a plain ``mujoco.MjModel`` / ``mujoco.MjData`` pair of a scene that includes
``scenes/xarm7.xml`` (a dm_control ``Physics`` gives them as ``physics.model.ptr`` and
``physics.data.ptr``). :class:`ArmKinematics` computes on a private scratch ``MjData``, so the
live data is never touched; nothing here steps the simulation.

The rest of the arm lives beside it, one concept a module: :mod:`.rotations` (tool-orientation
geometry), :mod:`.trajectory` (the minimum-jerk Cartesian and joint moves), :mod:`.servo` (the
controller that turns a move into servo commands) and :mod:`.gripper_device` (the gripper).

Frames and units: world frame, metres, radians, seconds. The tool frame is the ``tcp`` site:
z along the tool axis (out of the gripper), y along the jaw opening direction, x = y cross z.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from .rotations import rotation_vector

#: Home posture (rad): TCP at about (0.400, 0.000, 0.228) m above the base, tool pointing down
#: (measured on scenes/xarm7.xml: (0.39984, 0.0, 0.22781), tool axis 0.4 mrad off vertical).
#: The same posture as the public model's "home" keyframe.
HOME_Q: tuple[float, ...] = (0.0, -0.247, 0.0, 0.909, 0.0, 1.15644, 0.0)

#: Names in scenes/xarm7.xml.
ARM_JOINTS: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, 8))
ARM_ACTUATORS: tuple[str, ...] = tuple(f"act{i}" for i in range(1, 8))
TCP_SITE = "tcp"

#: Length that converts rotation errors (rad) to the same footing as position errors (m) in
#: the IK's least-squares problem: 1 rad of tool rotation weighs like 0.2 m of TCP motion
#: (about the gripper's length), so neither error dominates the step.
_ROTATION_WEIGHT_M = 0.2


class UnreachableTarget(ValueError):
    """The IK found no joint configuration within limits for a target pose.

    Attributes:
        result: the best :class:`IkResult` found.
    """

    def __init__(self, message: str, result: IkResult):
        super().__init__(message)
        self.result = result


@dataclass(frozen=True)
class IkResult:
    """The outcome of :meth:`ArmKinematics.solve_ik`.

    Attributes:
        q: the 7 arm joint angles (rad), within the joint limits; the best found when not
            converged.
        converged: True when both errors are within the requested tolerances.
        pos_error_m: distance from the TCP at ``q`` to the target position (m).
        angle_error_rad: angle between the tool orientation at ``q`` and the target (rad).
        iterations: DLS iterations used.
    """

    q: np.ndarray
    converged: bool
    pos_error_m: float
    angle_error_rad: float
    iterations: int


class ArmKinematics:
    """Kinematics of the xArm-7 in a compiled scene that includes ``scenes/xarm7.xml``.

    Forward kinematics, Jacobians and IK run on a private scratch ``MjData``, so they never
    disturb the live simulation; only the arm's seven joints are written there (the other bodies
    do not affect the arm chain).

    Args:
        model: the compiled scene.
        tcp_site: the site whose pose is the tool pose.
        home_q: the posture that the IK's nullspace bias pulls towards (rad).

    Raises:
        ValueError: a name is missing from the model, or the joint ranges show that the scene
            was compiled with degrees (``<compiler angle="radian"/>`` is required).

    Attributes:
        model: the model.
        qpos_adr: qpos indices of joint1..joint7.
        dof_adr: dof (qvel) indices of joint1..joint7.
        actuator_ids: actuator ids of act1..act7.
        site_id: the TCP site id.
        lower_rad, upper_rad: joint limits.
        kp, kv: the position servos' gains (N m/rad, N m s/rad).
        damping: joint damping (N m s/rad).
        home_q: the nullspace bias posture.
    """

    def __init__(self, model: mujoco.MjModel, tcp_site: str = TCP_SITE,
                 home_q: Sequence[float] = HOME_Q):
        self.model = model
        joint_ids = [model_id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in ARM_JOINTS]
        self.qpos_adr = np.array([model.jnt_qposadr[j] for j in joint_ids])
        self.dof_adr = np.array([model.jnt_dofadr[j] for j in joint_ids])
        self.actuator_ids = np.array(
            [model_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name) for name in ARM_ACTUATORS])
        self.site_id = model_id(model, mujoco.mjtObj.mjOBJ_SITE, tcp_site)
        self.lower_rad = model.jnt_range[joint_ids, 0].copy()
        self.upper_rad = model.jnt_range[joint_ids, 1].copy()
        # joint2's upper limit is 2.0944 rad; compiled as degrees it would read 0.0366.
        if not 2.0 < self.upper_rad[1] < 2.2:
            raise ValueError(
                "xarm7.xml joint ranges are not in radians: the including scene must set "
                '<compiler angle="radian"/>')
        self.kp = model.actuator_gainprm[self.actuator_ids, 0].copy()
        self.kv = -model.actuator_biasprm[self.actuator_ids, 2].copy()
        self.damping = model.dof_damping[self.dof_adr].copy()
        self.home_q = np.asarray(home_q, dtype=float)
        self._scratch = mujoco.MjData(model)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    # -- live data

    def arm_q(self, data: mujoco.MjData) -> np.ndarray:
        """The arm's 7 joint angles (rad) in ``data``."""
        return data.qpos[self.qpos_adr].copy()

    def arm_qdot(self, data: mujoco.MjData) -> np.ndarray:
        """The arm's 7 joint velocities (rad/s) in ``data``."""
        return data.qvel[self.dof_adr].copy()

    def tcp_pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """The TCP pose in ``data``: (position (m), 3x3 rotation world-from-tool).

        Read from ``data.site_xpos``/``site_xmat``, i.e. as of the last ``mj_forward`` or the
        start of the last ``mj_step`` (one step stale after ``mj_step``); use :meth:`forward`
        with :meth:`arm_q` for the pose of the current joint angles.
        """
        return (data.site_xpos[self.site_id].copy(),
                data.site_xmat[self.site_id].reshape(3, 3).copy())

    # -- scratch computations

    def forward(self, q: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """TCP pose at arm joint angles ``q`` (rad): (position (m), 3x3 rotation)."""
        self._set(q)
        return self._pose()

    def jacobian(self, q: Sequence[float]) -> np.ndarray:
        """The TCP's 6x7 world-frame Jacobian at ``q``: rows (linear m/rad, angular rad/rad)."""
        self._set(q)
        return self._jac()

    def joint_velocity(self, q: Sequence[float], linear_m_s: Sequence[float],
                       angular_rad_s: Sequence[float],
                       secondary_rad_s: Sequence[float] | None = None) -> np.ndarray:
        """Joint velocities (rad/s) that give a TCP twist at ``q``.

        The least-norm solution ``J^+ twist``, plus ``secondary_rad_s`` projected into the
        Jacobian's nullspace (joint motion that leaves the TCP still) when given.

        Args:
            q: arm joint angles (rad).
            linear_m_s: TCP linear velocity in the world frame (m/s).
            angular_rad_s: tool angular velocity in the world frame (rad/s).
            secondary_rad_s: a desired joint velocity for the redundant degree of freedom.
        """
        jac = self.jacobian(q)
        twist = np.concatenate([linear_m_s, angular_rad_s])
        # tiny damping: only guards against exact singularity, no task error to speak of
        qdot = _dls(jac, twist, 1e-4)
        if secondary_rad_s is not None:
            secondary = np.asarray(secondary_rad_s, dtype=float)
            qdot += secondary - _dls(jac, jac @ secondary, 1e-4)
        return qdot

    def within_limits(self, q: Sequence[float], tol_rad: float = 1e-9) -> bool:
        """True when every joint of ``q`` is inside its range (with ``tol_rad`` slack)."""
        q = np.asarray(q)
        return bool(np.all(q >= self.lower_rad - tol_rad) and np.all(q <= self.upper_rad + tol_rad))

    def solve_ik(self, target_pos_m: Sequence[float], target_rot: np.ndarray,
                 q_start: Sequence[float] | None = None, *, pos_tol_m: float = 1e-4,
                 angle_tol_rad: float = 1e-3, max_iterations: int = 200,
                 nullspace_gain: float = 0.05, damping_m: float = 1e-3,
                 max_step_rad: float = 0.3) -> IkResult:
        """Joint angles that put the TCP at a target pose: damped least squares.

        Each iteration solves ``J dq = e`` by damped least squares (``e`` = position error and
        rotation error weighted by 0.2 m/rad), adds ``nullspace_gain * (home_q - q)`` projected
        into the Jacobian's nullspace (so redundant joints do not wind up), and clamps the step
        to the joint limits: a joint that would cross its limit is put on the limit and the
        step is re-solved with that joint fixed. The nullspace bias is switched off once the
        error is within 10x the tolerances, so it cannot hold the solution off the target.

        Args:
            target_pos_m: TCP position (m, world frame).
            target_rot: 3x3 tool orientation (world from tool).
            q_start: initial guess (rad); defaults to ``home_q``. Clamped to the limits.
            pos_tol_m: position tolerance (m).
            angle_tol_rad: orientation tolerance (rad).
            max_iterations: iteration budget.
            nullspace_gain: fraction of ``home_q - q`` applied per iteration in the nullspace.
            damping_m: DLS damping (in the position units of the weighted error, m).
            max_step_rad: largest joint change per iteration (rad).

        Returns:
            The result; ``converged`` is False for unreachable targets (out of reach or only
            reachable outside the joint limits), with the best configuration found.
        """
        target_pos = np.asarray(target_pos_m, dtype=float)
        target_rot = np.asarray(target_rot, dtype=float)
        q = np.array(self.home_q if q_start is None else q_start, dtype=float)
        q = np.clip(q, self.lower_rad, self.upper_rad)
        best = None
        pos_err = ang_err = math.inf
        iteration = 0
        for iteration in range(max_iterations + 1):
            self._set(q)
            pos, rot = self._pose()
            err_pos = target_pos - pos
            err_rot = rotation_vector(target_rot @ rot.T)
            pos_err, ang_err = float(np.linalg.norm(err_pos)), float(np.linalg.norm(err_rot))
            score = pos_err + _ROTATION_WEIGHT_M * ang_err
            if best is None or score < best[0]:
                best = (score, q.copy(), pos_err, ang_err)
            if pos_err <= pos_tol_m and ang_err <= angle_tol_rad:
                return IkResult(q, True, pos_err, ang_err, iteration)
            if iteration == max_iterations:
                break
            jac = self._jac()
            jac[3:] *= _ROTATION_WEIGHT_M
            err = np.concatenate([err_pos, _ROTATION_WEIGHT_M * err_rot])
            near = pos_err < 10 * pos_tol_m and ang_err < 10 * angle_tol_rad
            bias = None if near or nullspace_gain == 0 else nullspace_gain * (self.home_q - q)
            q = q + self._limited_step(q, jac, err, bias, damping_m, max_step_rad)
        _, q_best, pos_err, ang_err = best
        return IkResult(q_best, False, pos_err, ang_err, iteration)

    def _limited_step(self, q: np.ndarray, jac: np.ndarray, err: np.ndarray,
                      bias: np.ndarray | None, damping: float, max_step: float) -> np.ndarray:
        """One DLS step with joints that would cross a limit fixed on the limit."""
        free = np.ones(7, dtype=bool)
        fixed_step = np.zeros(7)
        for _ in range(7):
            jf = jac[:, free]
            residual = err - jac[:, ~free] @ fixed_step[~free]
            step_free = _dls(jf, residual, damping)
            if bias is not None:
                # nullspace projector of the damped pseudo-inverse
                pinv = jf.T @ np.linalg.inv(jf @ jf.T + damping**2 * np.eye(6))
                step_free += bias[free] - pinv @ (jf @ bias[free])
            largest = np.max(np.abs(step_free)) if step_free.size else 0.0
            if largest > max_step:
                step_free *= max_step / largest
            step = fixed_step.copy()
            step[free] = step_free
            new_q = q + step
            crossing = free & ((new_q < self.lower_rad) | (new_q > self.upper_rad))
            if not crossing.any():
                return step
            fixed_step[crossing] = np.clip(new_q, self.lower_rad, self.upper_rad)[crossing] - \
                q[crossing]
            free &= ~crossing
            if not free.any():
                return fixed_step
        return np.clip(q + step, self.lower_rad, self.upper_rad) - q

    def _set(self, q: Sequence[float]) -> None:
        self._scratch.qpos[self.qpos_adr] = q
        mujoco.mj_kinematics(self.model, self._scratch)
        mujoco.mj_comPos(self.model, self._scratch)

    def _pose(self) -> tuple[np.ndarray, np.ndarray]:
        return (self._scratch.site_xpos[self.site_id].copy(),
                self._scratch.site_xmat[self.site_id].reshape(3, 3).copy())

    def _jac(self) -> np.ndarray:
        mujoco.mj_jacSite(self.model, self._scratch, self._jacp, self._jacr, self.site_id)
        return np.vstack([self._jacp[:, self.dof_adr], self._jacr[:, self.dof_adr]])


def _dls(jac: np.ndarray, err: np.ndarray, damping: float) -> np.ndarray:
    """Damped least squares: J^T (J J^T + damping^2 I)^-1 err."""
    return jac.T @ np.linalg.solve(jac @ jac.T + _damping_matrix(jac.shape[0], damping), err)


@functools.lru_cache(maxsize=16)
def _damping_matrix(rows: int, damping: float) -> np.ndarray:
    """``damping^2 I`` of ``rows`` rows, made once (read-only): the IK solves thousands of
    small systems per episode, and building it each time cost as much as the solve."""
    matrix = damping**2 * np.eye(rows)
    matrix.flags.writeable = False
    return matrix


def model_id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    """The id of the object ``name`` of type ``kind`` in ``model``; ValueError when absent."""
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise ValueError(f"the model has no {kind.name[6:].lower()} named {name!r} "
                         "(does the scene include scenes/xarm7.xml?)")
    return index
