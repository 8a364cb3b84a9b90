"""The arm's moves: non-blocking Cartesian and joint-space moves with a minimum-jerk time profile.

Each move yields joint references (position and velocity) for any time; the
:class:`~bt_assembly.sim.servo.ArmController` starts one from its held reference and turns its
references into servo commands. A :class:`CartesianMove` solves its IK (with
:class:`~bt_assembly.sim.kinematics.ArmKinematics`) on 20 ms knots and interpolates between
them, so the cost per call is small.

Units: world frame, metres, radians, seconds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .kinematics import ArmKinematics, UnreachableTarget
from .rotations import rotation_from_vector, rotation_vector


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
        t = self._interpolation_time(t_s)
        if t is None:
            return self._prev[1].copy(), np.zeros(7)
        return _hermite(self._prev, self._next, t)

    def advance_many(self, times_s: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`advance` at each of ``times_s`` in turn, as (n, 7) arrays of q_ref and
        qdot_ref: the same values, bit for bit, with the knots' IK run as the times pass
        them and the interpolation between knots done for all the times at once (one
        control period's physics steps: per-step numpy calls on 7-vectors cost more than
        their arithmetic)."""
        n = len(times_s)
        q, qdot = np.empty((n, 7)), np.zeros((n, 7))
        segments: dict[int, tuple[tuple, tuple, list[int], list[float]]] = {}
        for row, t_s in enumerate(times_s):
            t = self._interpolation_time(t_s)
            if t is None:
                q[row] = self._prev[1]
                continue
            key = id(self._next)
            if key not in segments:
                segments[key] = (self._prev, self._next, [], [])
            segments[key][2].append(row)
            segments[key][3].append(t)
        for knot_a, knot_b, rows, ts in segments.values():
            q[rows], qdot[rows] = _hermite_many(knot_a, knot_b, np.array(ts))
        return q, qdot

    def _interpolation_time(self, t_s: float) -> float | None:
        """Bring the knots up to simulation time ``t_s``: the time since the start at which
        to interpolate between the knots before and after it, or None once the move has
        ended (its reference is then the last knot's, at rest)."""
        if self._t0 is None:
            self._t0 = t_s
        t = min(self.duration_s, max(0.0, t_s - self._t0))
        while not self._done and self._next[0] < t:
            self._add_knot()
        if self._done:
            return None
        if t >= self.duration_s:
            self._done = True
            self._prev = self._next
            return None
        return t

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


def _hermite_many(knot_a: tuple[float, np.ndarray, np.ndarray],
                  knot_b: tuple[float, np.ndarray, np.ndarray],
                  t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_hermite` at each of the times ``t`` (shape (n,)), as (n, 7) arrays: the same
    operations in the same order, element by element, so the same values bit for bit."""
    ta, qa, va = knot_a
    tb, qb, vb = knot_b
    h = tb - ta
    if h <= 0:
        return np.tile(qb, (len(t), 1)), np.tile(vb, (len(t), 1))
    u = (t - ta) / h
    u2, u3 = u * u, u * u * u
    q = (((2 * u3 - 3 * u2 + 1)[:, None] * qa + ((u3 - 2 * u2 + u) * h)[:, None] * va)
         + (-2 * u3 + 3 * u2)[:, None] * qb) + ((u3 - u2) * h)[:, None] * vb
    qdot = ((((6 * u2 - 6 * u)[:, None] * qa / h + (3 * u2 - 4 * u + 1)[:, None] * va)
             + (-6 * u2 + 6 * u)[:, None] * qb / h) + (3 * u2 - 2 * u)[:, None] * vb)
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
        profile = self._profile_at(t_s)
        if profile is None:
            return self.target_q.copy(), np.zeros(7)
        s, rate = profile
        return self._q0 + s * self._delta, rate * self._delta

    def advance_many(self, times_s: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`advance` at each of ``times_s`` in turn, as (n, 7) arrays (the same values,
        bit for bit: the profile per time in floats, the joint arithmetic for all at once)."""
        n = len(times_s)
        q, qdot = np.empty((n, 7)), np.zeros((n, 7))
        moving, s_values, rates = [], [], []
        for row, t_s in enumerate(times_s):
            profile = self._profile_at(t_s)
            if profile is None:
                q[row] = self.target_q
                continue
            moving.append(row)
            s_values.append(profile[0])
            rates.append(profile[1])
        if moving:
            q[moving] = self._q0 + np.array(s_values)[:, None] * self._delta
            qdot[moving] = np.array(rates)[:, None] * self._delta
        return q, qdot

    def _profile_at(self, t_s: float) -> tuple[float, float] | None:
        """The profile at time ``t_s``: ``(s, ds/dt)``, or None once the move has ended (the
        first call fixes the start time)."""
        if self._t0 is None:
            self._t0 = t_s
        tau = min(1.0, max(0.0, (t_s - self._t0) / self.duration_s)) if self.duration_s else 1.0
        if tau >= 1.0:
            self._done = True
            return None
        s, ds, _ = minimum_jerk(tau)
        return s, ds / self.duration_s

    @property
    def done(self) -> bool:
        """True once the move has reached its end."""
        return self._done


#: Either kind of move: what :class:`~bt_assembly.sim.servo.ArmController` runs.
Move = CartesianMove | JointMove
