"""The simulated xArm-7's kinematics, motion generation and servo commands, and its gripper.

Works on a plain ``mujoco.MjModel`` / ``mujoco.MjData`` pair of a scene that includes
``scenes/xarm7.xml`` (a dm_control ``Physics`` gives them as ``physics.model.ptr`` and
``physics.data.ptr``). Nothing here steps the simulation: the caller steps it and calls
:meth:`ArmController.apply` and :meth:`Gripper.apply` before each ``mj_step``.

- :class:`ArmKinematics`: names to ids, tool (TCP) pose, forward kinematics and damped-least-
  squares inverse kinematics on a private scratch ``MjData`` (the live data is never touched).
- :class:`CartesianMove`, :class:`JointMove`: non-blocking moves with a minimum-jerk time
  profile; each yields joint references (position and velocity) for any time.
- :class:`ArmController`: holds the current move, turns references into servo commands with a
  velocity feedforward, holds the pose when idle or preempted.
- :class:`Gripper`: the position-controlled parallel gripper (opening of one jaw, in metres).

Frames and units: world frame, metres, radians, seconds. The tool frame is the ``tcp`` site:
z along the tool axis (out of the gripper), y along the jaw opening direction, x = y cross z.

Control rate: :meth:`ArmController.apply` may be called once per control period (20 Hz) or
before every physics substep (2 ms); per-substep calls are recommended, because the servo
targets then move continuously instead of in 50 ms steps. Measured on 8 cm moves at 0.1 m/s
with gravity: the TCP stays within 0.4 mm of the straight line either way, but it follows the
planned pose along the path within about 1 mm per substep versus about 3.4 mm at 20 Hz (and
10-13 mm without the velocity feedforward). A Cartesian move solves its IK on 20 ms knots and
interpolates between them, so the cost per call is small.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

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


# ----------------------------------------------------------------------------- rotations


def rot_z(angle_rad: float) -> np.ndarray:
    """Rotation matrix about z by ``angle_rad``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle_rad: float) -> np.ndarray:
    """Rotation matrix about y by ``angle_rad``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def tilted_rotation(yaw_rad: float, tilt_rad: float) -> np.ndarray:
    """Tool orientation ``Rz(yaw) @ Ry(pi - tilt)`` (world from tool).

    With ``tilt_rad = 0`` the tool points straight down (see :func:`top_down_rotation`). A
    positive tilt leans the tool axis away from vertical, about the jaw (tool y) axis, so that
    the tool points down and towards ``(cos yaw, sin yaw, 0)``: the jaws stay horizontal.

    Args:
        yaw_rad: rotation about world z (rad).
        tilt_rad: angle between the tool axis and straight down (rad).

    Returns:
        A 3x3 rotation matrix whose columns are the tool axes in the world frame.
    """
    return rot_z(yaw_rad) @ rot_y(math.pi - tilt_rad)


def top_down_rotation(yaw_rad: float) -> np.ndarray:
    """Tool pointing straight down, rotated ``yaw_rad`` about world z: ``Rz(yaw) @ Ry(pi)``.

    The jaws then open along ``(-sin yaw, cos yaw, 0)``, so a block whose long axis has yaw
    ``yaw_rad`` (as :class:`bt_assembly.protocols.BlockPose` defines it) fits between them.
    At the zero joint pose the tool has yaw 0.

    Args:
        yaw_rad: rotation about world z (rad).

    Returns:
        A 3x3 rotation matrix (world from tool).
    """
    return tilted_rotation(yaw_rad, 0.0)


def rotation_vector(rot: np.ndarray) -> np.ndarray:
    """Axis times angle (rad) of a rotation matrix; angle in [0, pi]."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=float).reshape(9))
    if quat[0] < 0.0:
        quat = -quat
    sin_half = np.linalg.norm(quat[1:])
    if sin_half < 1e-12:
        return np.zeros(3)
    angle = 2.0 * math.atan2(sin_half, quat[0])
    return quat[1:] / sin_half * angle


def rotation_from_vector(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrix of an axis-times-angle vector (Rodrigues' formula)."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.eye(3)
    k = np.asarray(rotvec, dtype=float) / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def rotation_angle_rad(rot_a: np.ndarray, rot_b: np.ndarray) -> float:
    """The angle (rad) of the rotation that takes ``rot_a`` to ``rot_b``, in [0, pi]."""
    # via the quaternion (atan2), not acos of the trace, which loses precision near 0
    return float(np.linalg.norm(rotation_vector(rot_a.T @ rot_b)))


# ----------------------------------------------------------------------------- kinematics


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
        joint_ids = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in ARM_JOINTS]
        self.qpos_adr = np.array([model.jnt_qposadr[j] for j in joint_ids])
        self.dof_adr = np.array([model.jnt_dofadr[j] for j in joint_ids])
        self.actuator_ids = np.array(
            [_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name) for name in ARM_ACTUATORS])
        self.site_id = _id(model, mujoco.mjtObj.mjOBJ_SITE, tcp_site)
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
    rows = jac.shape[0]
    return jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(rows), err)


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise ValueError(f"the model has no {kind.name[6:].lower()} named {name!r} "
                         "(does the scene include scenes/xarm7.xml?)")
    return index


# ----------------------------------------------------------------------------- moves


def minimum_jerk(tau: float) -> tuple[float, float, float]:
    """Minimum-jerk profile at normalized time ``tau`` in [0, 1].

    Returns:
        (s, ds/dtau, d2s/dtau2) with s = 10 tau^3 - 15 tau^4 + 6 tau^5; s goes 0 -> 1 with zero
        velocity and acceleration at both ends. Its peak ds/dtau is 1.875 (at tau = 0.5).
    """
    tau = min(1.0, max(0.0, tau))
    t2, t3 = tau * tau, tau * tau * tau
    s = 10 * t3 - 15 * t3 * tau + 6 * t3 * t2
    ds = 30 * t2 - 60 * t3 + 30 * t2 * t2
    dds = 60 * tau - 180 * t2 + 120 * t3
    return s, ds, dds


#: Peak of the minimum-jerk velocity profile relative to the mean velocity.
_MIN_JERK_PEAK = 1.875


class CartesianMove:
    """A straight-line TCP move with a minimum-jerk time profile, solved by IK as it runs.

    The position moves along the straight segment from the start pose to the target, and the
    orientation turns about one fixed axis (the geodesic); both follow the same
    minimum-jerk profile ``s(t)``. The start pose is the forward kinematics of the joint
    reference the controller holds when the move begins (see :meth:`ArmController.start`), so
    references stay continuous.

    The IK runs on knots every ``ik_period_s`` along the path (and at the end), each
    warm-started from the previous knot's solution and within joint limits; the joint path is
    the continuous, least-norm one plus a slow nullspace drift towards home. A knot's velocity
    is the joint velocity of the profile's TCP twist there (plus that drift). Between knots,
    :meth:`advance` interpolates with cubic Hermite splines on (q, qdot), so calling it every
    2 ms physics substep gives a smooth reference at the cost of 50 IK solves per second of
    motion (20 ms knots). The interpolated reference stays within 0.01 mm and 0.01 deg of the
    planned pose (the knots' IK tolerance; measured for 5 to 50 ms knots on 8 cm moves).

    When the IK fails at a knot (a target behind a singularity or a joint limit), the move
    stops at the last good knot and :attr:`failed` is set.

    Args:
        kinematics: the arm's kinematics.
        target_pos_m: target TCP position (m, world frame).
        target_rot: target tool orientation (3x3, world from tool); None keeps the start one.
            Build it with :func:`top_down_rotation` or :func:`tilted_rotation`.
        speed_m_s: peak TCP speed (m/s) that sets the duration when ``duration_s`` is None.
        angular_speed_rad_s: peak tool angular speed (rad/s), likewise.
        duration_s: the move's duration (s); overrides the speeds.
        min_duration_s: floor on the computed duration (s).
        ik_period_s: time between IK knots (s).
        nullspace_rate_per_s: how fast the redundant degree of freedom (the elbow's swivel)
            relaxes towards the kinematics' ``home_q`` during the move, at the profile's peak
            speed (1/s; scaled down with the profile so it starts and ends at rest). Without it,
            repeated moves let the joints drift (0.03 rad per pick-and-place cycle measured).

    Attributes:
        duration_s: set when the move begins.
        failed: True when the IK failed during the move.
    """

    def __init__(self, kinematics: ArmKinematics, target_pos_m: Sequence[float],
                 target_rot: np.ndarray | None = None, *, speed_m_s: float = 0.1,
                 angular_speed_rad_s: float = 0.5, duration_s: float | None = None,
                 min_duration_s: float = 0.2, ik_period_s: float = 0.02,
                 nullspace_rate_per_s: float = 1.0):
        if duration_s is None and (speed_m_s <= 0 or angular_speed_rad_s <= 0):
            raise ValueError("speeds must be positive")
        if ik_period_s <= 0:
            raise ValueError("ik_period_s must be positive")
        self.kinematics = kinematics
        self.target_pos_m = np.asarray(target_pos_m, dtype=float)
        self.target_rot = None if target_rot is None else np.asarray(target_rot, dtype=float)
        self.speed_m_s = speed_m_s
        self.angular_speed_rad_s = angular_speed_rad_s
        self.duration_s = duration_s
        self.min_duration_s = min_duration_s
        self.ik_period_s = ik_period_s
        self.nullspace_rate_per_s = nullspace_rate_per_s
        self.failed = False
        self._t0: float | None = None
        self._done = False

    def begin(self, q_start: Sequence[float]) -> None:
        """Plan from joint reference ``q_start`` (rad); the clock starts at the next advance.

        Raises:
            UnreachableTarget: the IK finds no solution within limits for the target pose.
        """
        kin = self.kinematics
        q0 = np.array(q_start, dtype=float)
        self._p0, self._r0 = kin.forward(q0)
        if self.target_rot is None:
            self.target_rot = self._r0.copy()
        goal = kin.solve_ik(self.target_pos_m, self.target_rot, q0)
        if not goal.converged:
            raise UnreachableTarget(
                f"no IK solution for TCP target {np.round(self.target_pos_m, 4).tolist()} m "
                f"(best: {goal.pos_error_m * 1000:.1f} mm, "
                f"{math.degrees(goal.angle_error_rad):.2f} deg off)", goal)
        self._delta_p = self.target_pos_m - self._p0
        self._delta_r = rotation_vector(self.target_rot @ self._r0.T)
        if self.duration_s is None:
            self.duration_s = max(
                self.min_duration_s,
                _MIN_JERK_PEAK * float(np.linalg.norm(self._delta_p)) / self.speed_m_s,
                _MIN_JERK_PEAK * float(np.linalg.norm(self._delta_r)) / self.angular_speed_rad_s)
        # knots (time since start (s), q (rad), qdot (rad/s)): the one before and after "now"
        self._prev = (0.0, q0, np.zeros(7))
        self._next = self._prev

    def pose_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The planned TCP pose at time ``t_s`` (after :meth:`begin`; before the first
        :meth:`advance`, the start pose)."""
        return self._pose(self._tau(t_s))

    def advance(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint references at simulation time ``t_s``: (q_ref (rad), qdot_ref (rad/s)).

        The first call fixes the start time; ``t_s`` must not decrease between calls.
        """
        if self._t0 is None:
            self._t0 = t_s
        t = min(self.duration_s, max(0.0, t_s - self._t0))
        while not self._done and self._next[0] < t:
            self._add_knot()
        if self._done:
            return self._prev[1].copy(), np.zeros(7)
        if t >= self.duration_s:
            self._done = True
            self._prev = self._next
            return self._next[1].copy(), np.zeros(7)
        return _hermite(self._prev, self._next, t)

    @property
    def done(self) -> bool:
        """True once the move has reached its end (or failed)."""
        return self._done

    def _add_knot(self) -> None:
        self._prev = self._next
        t_prev, q_prev, _ = self._prev
        t = min(self.duration_s, t_prev + self.ik_period_s)
        tau = t / self.duration_s
        pos, rot = self._pose(tau)
        kin = self.kinematics
        s_rate = minimum_jerk(tau)[1] / self.duration_s  # ds/dt (1/s)
        # the redundant DOF relaxes towards home at nullspace_rate_per_s, scaled by the profile
        # so that it starts and ends at rest with the TCP
        null_rate = self.nullspace_rate_per_s * minimum_jerk(tau)[1] / _MIN_JERK_PEAK
        secondary = null_rate * (kin.home_q - q_prev)
        q_guess = q_prev + (t - t_prev) * kin.joint_velocity(q_prev, np.zeros(3), np.zeros(3),
                                                             secondary)
        # warm start from the previous knot: usually 1-2 iterations; tolerances far below the
        # servos' tracking error
        res = kin.solve_ik(pos, rot, q_guess, pos_tol_m=1e-5, angle_tol_rad=1e-4,
                           max_iterations=20, nullspace_gain=0.0)
        if not res.converged:
            self.failed = True
            self._done = True
            return
        qdot = (np.zeros(7) if t >= self.duration_s else
                kin.joint_velocity(res.q, s_rate * self._delta_p, s_rate * self._delta_r,
                                   null_rate * (kin.home_q - res.q)))
        self._next = (t, res.q, qdot)

    def _pose(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        s = minimum_jerk(tau)[0]
        return self._p0 + s * self._delta_p, rotation_from_vector(s * self._delta_r) @ self._r0

    def _tau(self, t_s: float) -> float:
        if self._t0 is None:
            return 0.0
        if self.duration_s <= 0:
            return 1.0
        return min(1.0, max(0.0, (t_s - self._t0) / self.duration_s))


def _hermite(knot_a: tuple[float, np.ndarray, np.ndarray],
             knot_b: tuple[float, np.ndarray, np.ndarray],
             t: float) -> tuple[np.ndarray, np.ndarray]:
    """Cubic Hermite interpolation of (q, qdot) between two (t, q, qdot) knots."""
    ta, qa, va = knot_a
    tb, qb, vb = knot_b
    h = tb - ta
    if h <= 0:
        return qb.copy(), vb.copy()
    u = (t - ta) / h
    u2, u3 = u * u, u * u * u
    q = ((2 * u3 - 3 * u2 + 1) * qa + (u3 - 2 * u2 + u) * h * va + (-2 * u3 + 3 * u2) * qb
         + (u3 - u2) * h * vb)
    qdot = ((6 * u2 - 6 * u) * qa / h + (3 * u2 - 4 * u + 1) * va + (-6 * u2 + 6 * u) * qb / h
            + (3 * u2 - 2 * u) * vb)
    return q, qdot


class JointMove:
    """A joint-space move with a minimum-jerk profile (e.g. back to :data:`HOME_Q`).

    Args:
        target_q: the 7 target joint angles (rad); clamped to the joint limits at begin.
        speed_rad_s: peak speed (rad/s) of the joint that moves farthest, setting the duration
            when ``duration_s`` is None.
        duration_s: the move's duration (s); overrides the speed.
        min_duration_s: floor on the computed duration (s).
        kinematics: only needed to clamp ``target_q`` to the limits; the controller passes its
            own when the move begins.

    Attributes:
        duration_s: set when the move begins.
        failed: always False (a joint move cannot fail).
    """

    def __init__(self, target_q: Sequence[float], *, speed_rad_s: float = 0.5,
                 duration_s: float | None = None, min_duration_s: float = 0.2,
                 kinematics: ArmKinematics | None = None):
        if len(target_q) != 7:
            raise ValueError(f"target_q needs 7 joint angles, got {len(target_q)}")
        if duration_s is None and speed_rad_s <= 0:
            raise ValueError("speed_rad_s must be positive")
        self.target_q = np.asarray(target_q, dtype=float)
        self.speed_rad_s = speed_rad_s
        self.duration_s = duration_s
        self.min_duration_s = min_duration_s
        self.kinematics = kinematics
        self.failed = False
        self._t0: float | None = None
        self._done = False

    def begin(self, q_start: Sequence[float]) -> None:
        """Plan from joint reference ``q_start`` (rad); the clock starts at the next advance."""
        if self.kinematics is not None:
            self.target_q = np.clip(self.target_q, self.kinematics.lower_rad,
                                    self.kinematics.upper_rad)
        self._q0 = np.array(q_start, dtype=float)
        self._delta = self.target_q - self._q0
        if self.duration_s is None:
            self.duration_s = max(
                self.min_duration_s,
                _MIN_JERK_PEAK * float(np.max(np.abs(self._delta))) / self.speed_rad_s)

    def advance(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint references at time ``t_s``: (q_ref (rad), qdot_ref (rad/s))."""
        if self._t0 is None:
            self._t0 = t_s
        tau = min(1.0, max(0.0, (t_s - self._t0) / self.duration_s)) if self.duration_s else 1.0
        s, ds, _ = minimum_jerk(tau)
        if tau >= 1.0:
            self._done = True
            return self.target_q.copy(), np.zeros(7)
        return self._q0 + s * self._delta, (ds / self.duration_s) * self._delta

    @property
    def done(self) -> bool:
        """True once the move has reached its end."""
        return self._done


Move = CartesianMove | JointMove


class ArmController:
    """Turns the current move's joint references into the arm's servo commands.

    Call :meth:`apply` before every physics step (recommended) or once per control period.
    It writes ``data.ctrl`` of act1..act7 only:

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
        self._ctrl_lo = model.actuator_ctrlrange[kinematics.actuator_ids, 0].copy()
        self._ctrl_hi = model.actuator_ctrlrange[kinematics.actuator_ids, 1].copy()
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

    def apply(self, data: mujoco.MjData, t_s: float) -> None:
        """Advance the move to time ``t_s`` (normally ``data.time``) and write the commands."""
        if self.move is not None:
            self.q_ref, self.qdot_ref = self.move.advance(t_s)
            if self.move.done:
                self.qdot_ref = np.zeros(7)
        ctrl = self.q_ref + self._ff * self.qdot_ref
        data.ctrl[self.kinematics.actuator_ids] = np.clip(ctrl, self._ctrl_lo, self._ctrl_hi)


# ----------------------------------------------------------------------------- gripper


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
        self.actuator_id = _id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, self.ACTUATOR)
        joints = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.JOINTS]
        pads = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.PAD_SLIDES]
        self._finger_adr = np.array([model.jnt_qposadr[j] for j in joints])
        self._pad_adr = np.array([model.jnt_qposadr[j] for j in pads])
        sensor = _id(model, mujoco.mjtObj.mjOBJ_SENSOR, self.LOAD_CELL)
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
        data.ctrl[self.actuator_id] = self._ctrl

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
