"""The simulated xArm-7 (scenes/xarm7.xml) and its controller (bt_assembly.sim: kinematics,
rotations, trajectory, servo, gripper_device).

Numbers checked against /work/shared/reference/xarm7-kinematics.md: the chain's masses and joint
ranges, the zero-pose flange, the home TCP; then IK accuracy through the simulated servos, a
straight-line move, and the gripper's force against how far it closes past contact.
"""

from __future__ import annotations

import itertools
import math

import mujoco
import numpy as np
import pytest

from bt_assembly.sim.gripper_device import Gripper
from bt_assembly.sim.kinematics import HOME_Q, ArmKinematics, UnreachableTarget
from bt_assembly.sim.rotations import rotation_angle_rad, tilted_rotation, top_down_rotation
from bt_assembly.sim.servo import ArmController
from bt_assembly.sim.trajectory import CartesianMove, JointMove, minimum_jerk

from conftest import REPO

SCENE = REPO / "tests" / "fixtures" / "arm_scene.xml"
XARM7 = REPO / "scenes" / "xarm7.xml"

# body: (mass kg, COM m) from the reference's chain table
REFERENCE_BODIES = {
    "link_base": (0.88556, (-0.0211, -0.0016, 0.0565)),
    "link1": (2.382, (-0.0002, 0.02905, -0.01233)),
    "link2": (1.869, (0.00022, -0.12856, 0.01735)),
    "link3": (1.6383, (0.0466, -0.02463, -0.00768)),
    "link4": (1.7269, (0.07047, -0.11575, 0.012)),
    "link5": (1.3203, (-0.00032, 0.01604, -0.026)),
    "link6": (1.325, (0.06469, 0.03278, 0.02141)),
    "link7": (0.17, (0.0, -0.00677, -0.01098)),
    "gripper_base": (0.54156, (-0.00065, -0.00185, 0.04803)),
}
REFERENCE_RANGES = {
    "joint1": (-6.28319, 6.28319), "joint2": (-2.059, 2.0944), "joint3": (-6.28319, 6.28319),
    "joint4": (-0.19198, 3.927), "joint5": (-6.28319, 6.28319), "joint6": (-1.69297, 3.14159),
    "joint7": (-6.28319, 6.28319),
}
BLOCK_WIDTH_M = 0.04


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(SCENE))


@pytest.fixture(scope="module")
def kin(model):
    return ArmKinematics(model)


@pytest.fixture
def data(model):
    return mujoco.MjData(model)


def _place_arm(kin, data, q):
    mujoco.mj_resetData(kin.model, data)
    data.qpos[kin.qpos_adr] = q
    data.ctrl[kin.actuator_ids] = q
    mujoco.mj_forward(kin.model, data)


def _current_tcp(kin, data):
    """TCP pose of the current joint angles (data.site_xpos is one step stale after mj_step)."""
    return kin.forward(kin.arm_q(data))


# ----------------------------------------------------------------------------- the model


def test_model_compiles_with_the_documented_names(model):
    names = {
        mujoco.mjtObj.mjOBJ_JOINT: [f"joint{i}" for i in range(1, 8)]
        + ["left_finger", "right_finger", "left_pad_slide", "right_pad_slide"],
        mujoco.mjtObj.mjOBJ_ACTUATOR: [f"act{i}" for i in range(1, 8)] + ["gripper"],
        mujoco.mjtObj.mjOBJ_SITE: ["tcp", "flange", "load_cell_site"],
        mujoco.mjtObj.mjOBJ_SENSOR: ["load_cell"],
        mujoco.mjtObj.mjOBJ_CAMERA: ["wrist_cam"],
        mujoco.mjtObj.mjOBJ_TENDON: ["gripper_opening"],
        mujoco.mjtObj.mjOBJ_EQUALITY: ["finger_coupling"],
        mujoco.mjtObj.mjOBJ_GEOM: ["left_pad", "right_pad", "gripper_housing"],
    }
    for kind, wanted in names.items():
        for name in wanted:
            assert mujoco.mj_name2id(model, kind, name) >= 0, name
    arm_root = model.body("link_base").id
    for body in range(model.nbody):
        if model.body_rootid[body] == arm_root and model.body_weldid[body] != 0:
            assert model.body_gravcomp[body] == 1.0, model.body(body).name


def test_collision_bits_keep_the_arm_out_and_the_gripper_in(model):
    arm_root = model.body("link_base").id
    gripper = {model.body(n).id for n in ("gripper_base", "left_finger", "right_finger",
                                          "left_pad_body", "right_pad_body")}
    for geom in range(model.ngeom):
        body = model.geom_bodyid[geom]
        if model.body_rootid[body] != arm_root:
            continue
        contype, conaffinity = model.geom_contype[geom], model.geom_conaffinity[geom]
        if contype or conaffinity:
            # collides with default (bit 0) objects only, never with another arm geom
            assert body in gripper, model.geom(geom).name
            assert (contype, conaffinity) == (2, 1), model.geom(geom).name
    for pad in ("left_pad", "right_pad"):
        assert model.geom(pad).condim[0] == 4
        assert 0.6 <= model.geom(pad).friction[0] <= 1.0


def test_masses_coms_and_joint_ranges_match_the_reference(model):
    for body, (mass, com) in REFERENCE_BODIES.items():
        assert model.body(body).mass[0] == pytest.approx(mass, rel=1e-6), body
        np.testing.assert_allclose(model.body(body).ipos, com, atol=1e-4, err_msg=body)
    for joint, limits in REFERENCE_RANGES.items():
        np.testing.assert_allclose(model.joint(joint).range, limits, atol=1e-9, err_msg=joint)
        assert model.joint(joint).armature[0] == pytest.approx(0.1)
        assert model.joint(joint).frictionloss[0] == pytest.approx(1.0)
    damping = [model.joint(f"joint{i}").damping[0] for i in range(1, 8)]
    assert damping == [10, 10, 5, 5, 5, 2, 2]
    kp = [model.actuator(f"act{i}").gainprm[0] for i in range(1, 8)]
    kv = [-model.actuator(f"act{i}").biasprm[2] for i in range(1, 8)]
    force = [model.actuator(f"act{i}").forcerange[1] for i in range(1, 8)]
    assert kp == [1500, 1500, 1000, 1000, 1000, 800, 800]
    assert kv == [150, 150, 100, 100, 100, 80, 80]
    assert force == [50, 50, 30, 30, 30, 20, 20]
    np.testing.assert_allclose(model.joint("left_finger").range, (0, 0.0425))
    np.testing.assert_allclose(model.actuator("gripper").ctrlrange, (0, 0.0425))


def test_zero_pose_flange_matches_the_reference(kin, data):
    _place_arm(kin, data, np.zeros(7))
    # reference: "Zero pose: the tool points straight down, flange at (0.206, 0, 0.1205)"
    np.testing.assert_allclose(data.site("flange").xpos, (0.206, 0.0, 0.1205), atol=1e-9)
    pos, rot = kin.tcp_pose(data)
    np.testing.assert_allclose(pos, (0.206, 0.0, 0.1205 - 0.172), atol=1e-9)
    assert rotation_angle_rad(rot, top_down_rotation(0.0)) < 1e-9


def test_home_tcp_pose(kin):
    pos, rot = kin.forward(HOME_Q)
    # reference: "about (0.40, 0, 0.228), pointing down"; exactly (0.39984, 0, 0.22781)
    np.testing.assert_allclose(pos, (0.39984, 0.0, 0.22781), atol=1e-5)
    assert math.degrees(rotation_angle_rad(rot, top_down_rotation(0.0))) < 0.03


def test_scene_compiled_in_degrees_is_refused(tmp_path):
    scene = tmp_path / "degrees.xml"
    scene.write_text(f'<mujoco><include file="{XARM7}"/></mujoco>')
    with pytest.raises(ValueError, match="radian"):
        ArmKinematics(mujoco.MjModel.from_xml_path(str(scene)))


def test_wrist_camera_looks_along_the_tool_axis(model, kin, data):
    _place_arm(kin, data, HOME_Q)
    cam = data.camera("wrist_cam")
    assert model.camera("wrist_cam").fovy[0] == pytest.approx(
        math.degrees(2 * math.atan(240 / 615)), abs=1e-3)
    tool_rot = kin.tcp_pose(data)[1]
    view_dir = -cam.xmat.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(view_dir, tool_rot[:, 2], atol=1e-9)
    assert view_dir[2] < -0.999  # looking down at home
    offset = cam.xpos - data.site("tcp").xpos
    lateral = offset - np.dot(offset, tool_rot[:, 2]) * tool_rot[:, 2]
    assert 0.06 <= np.linalg.norm(lateral) <= 0.08


# ----------------------------------------------------------------------------- helpers


def test_rotation_helpers():
    assert minimum_jerk(0.0) == (0.0, 0.0, 0.0)
    assert minimum_jerk(1.0)[0] == pytest.approx(1.0)
    assert minimum_jerk(0.5)[1] == pytest.approx(1.875)
    yaw = 0.7
    rot = top_down_rotation(yaw)
    np.testing.assert_allclose(rot[:, 2], (0, 0, -1), atol=1e-12)
    # jaws open perpendicular to a block of that yaw
    np.testing.assert_allclose(rot[:, 1], (-math.sin(yaw), math.cos(yaw), 0), atol=1e-12)
    tilted = tilted_rotation(yaw, 0.3)
    expected_axis = (math.sin(0.3) * math.cos(yaw), math.sin(0.3) * math.sin(yaw),
                     -math.cos(0.3))
    np.testing.assert_allclose(tilted[:, 2], expected_axis, atol=1e-12)
    np.testing.assert_allclose(tilted[:, 1], rot[:, 1], atol=1e-12)


# ----------------------------------------------------------------------------- IK


def test_ik_grid_reaches_top_down_poses_through_the_servos(kin, data):
    """4 x 5 x 3 positions x 5 yaws over the block area, each commanded and settled 1 s."""
    xs = np.linspace(0.30, 0.55, 4)
    ys = np.linspace(-0.25, 0.25, 5)
    zs = (0.02, 0.11, 0.20)  # TCP heights above the table top (z = 0 here)
    yaws = np.radians((-90, -45, 0, 45, 90))
    pos_err_mm, ang_err_deg = [], []
    for x, y, z, yaw in itertools.product(xs, ys, zs, yaws):
        target, rot = np.array((x, y, z)), top_down_rotation(yaw)
        result = kin.solve_ik(target, rot)
        assert result.converged, (x, y, z, yaw)
        assert kin.within_limits(result.q)
        mujoco.mj_resetData(kin.model, data)
        data.qpos[kin.qpos_adr] = HOME_Q  # start at home: the servos drive it there
        data.ctrl[kin.actuator_ids] = result.q
        mujoco.mj_step(kin.model, data, nstep=500)
        pos, meas_rot = _current_tcp(kin, data)
        pos_err_mm.append(1000 * np.linalg.norm(pos - target))
        ang_err_deg.append(math.degrees(rotation_angle_rad(meas_rot, rot)))
    assert max(pos_err_mm) < 2.0
    assert max(ang_err_deg) < 1.0


def test_ik_reports_unreachable_targets(kin, data):
    result = kin.solve_ik((1.0, 0.0, 0.3), top_down_rotation(0.0))
    assert not result.converged
    assert result.pos_error_m > 0.1
    assert kin.within_limits(result.q)
    _place_arm(kin, data, HOME_Q)
    controller = ArmController(kin, data)
    with pytest.raises(UnreachableTarget):
        controller.start(CartesianMove(kin, (1.0, 0.0, 0.3), top_down_rotation(0.0)))
    assert controller.move is None


def test_ik_respects_joint_limits_from_a_start_at_the_limits(kin):
    for start in (kin.upper_rad, kin.lower_rad):
        result = kin.solve_ik((0.45, -0.1, 0.1), top_down_rotation(0.4), q_start=start)
        assert kin.within_limits(result.q)
        if result.converged:
            assert result.pos_error_m <= 1e-4


def test_ik_leaves_the_live_data_alone(kin, data):
    _place_arm(kin, data, HOME_Q)
    qpos, xpos = data.qpos.copy(), data.site_xpos.copy()
    kin.solve_ik((0.5, 0.2, 0.05), top_down_rotation(1.0))
    np.testing.assert_array_equal(data.qpos, qpos)
    np.testing.assert_array_equal(data.site_xpos, xpos)


# ----------------------------------------------------------------------------- moves


def test_straight_line_move_tracks_the_line(kin, data):
    start, end = np.array((0.40, -0.04, 0.15)), np.array((0.40, 0.04, 0.15))
    rot = top_down_rotation(0.0)
    _place_arm(kin, data, kin.solve_ik(start, rot).q)
    controller = ArmController(kin, data)
    move = CartesianMove(kin, end, rot, speed_m_s=0.1)
    controller.start(move)
    assert move.duration_s == pytest.approx(1.875 * 0.08 / 0.1)
    direction = (end - start) / np.linalg.norm(end - start)
    off_line, off_plan = [], []
    while controller.busy:
        controller.apply(data, data.time)
        mujoco.mj_step(kin.model, data)
        pos, _ = _current_tcp(kin, data)
        rel = pos - start
        off_line.append(np.linalg.norm(rel - np.dot(rel, direction) * direction))
        off_plan.append(np.linalg.norm(pos - move.pose_at(data.time)[0]))
    for _ in range(250):
        controller.apply(data, data.time)
        mujoco.mj_step(kin.model, data)
    assert not move.failed
    assert 1000 * max(off_line) < 2.0
    assert 1000 * max(off_plan) < 2.0  # the velocity feedforward removes the 0.1 s lag
    pos, meas_rot = _current_tcp(kin, data)
    assert 1000 * np.linalg.norm(pos - end) < 1.0
    assert math.degrees(rotation_angle_rad(meas_rot, rot)) < 0.2


def test_joint_move_home_and_preempt_holds(kin, data):
    _place_arm(kin, data, np.zeros(7))
    controller = ArmController(kin, data)
    controller.start(JointMove(HOME_Q, speed_rad_s=1.0))
    while controller.busy:
        controller.apply(data, data.time)
        mujoco.mj_step(kin.model, data)
    np.testing.assert_allclose(controller.q_ref, HOME_Q)
    mujoco.mj_step(kin.model, data, nstep=250)
    np.testing.assert_allclose(kin.arm_q(data), HOME_Q, atol=2e-3)

    home_tcp = kin.forward(HOME_Q)[0]
    controller.start(CartesianMove(kin, home_tcp - np.array((0.0, 0.0, 0.1)), speed_m_s=0.1))
    t_stop = data.time + 0.8
    while data.time < t_stop:
        controller.apply(data, data.time)
        mujoco.mj_step(kin.model, data)
    controller.preempt()
    held = kin.forward(controller.q_ref)[0]
    for _ in range(500):
        controller.apply(data, data.time)
        mujoco.mj_step(kin.model, data)
    assert not controller.busy
    assert 0.03 < home_tcp[2] - held[2] < 0.08  # stopped part-way down
    assert 1000 * np.linalg.norm(_current_tcp(kin, data)[0] - held) < 1.0


def test_repeated_moves_do_not_wind_the_redundant_joint(kin):
    """Pick-and-place-like cycles return to the same joint angles (no nullspace drift)."""
    poses = [((0.40, 0.0, 0.228), 0.0), ((0.50, 0.2, 0.05), 1.2), ((0.35, -0.2, 0.1), -1.0),
             ((0.55, -0.1, 0.03), 0.4)]
    q = np.array(HOME_Q)
    ends = []
    for _ in range(3):
        for pos, yaw in poses:
            move = CartesianMove(kin, pos, top_down_rotation(yaw))
            move.begin(q)
            t = 0.0
            while not move.done:
                q, _ = move.advance(t)
                t += 0.02
            assert not move.failed
            assert kin.within_limits(q)
        ends.append(q.copy())
    np.testing.assert_allclose(ends[2], ends[1], atol=2e-3)


def test_move_through_an_unreachable_stretch_stops_and_fails(kin, data):
    """A line from a reachable pose towards one just out of reach is refused up front."""
    _place_arm(kin, data, HOME_Q)
    controller = ArmController(kin, data)
    with pytest.raises(UnreachableTarget) as info:
        controller.start(CartesianMove(kin, (0.9, 0.0, 0.05), top_down_rotation(0.0)))
    assert not info.value.result.converged
    assert not controller.busy
    np.testing.assert_allclose(controller.q_ref, HOME_Q)


# ----------------------------------------------------------------------------- gripper


def test_gripper_opening_follows_the_command(kin, data):
    _place_arm(kin, data, HOME_Q)
    controller, gripper = ArmController(kin, data), Gripper(kin.model)
    gripper.reset(data)
    for opening in (0.03, 0.0, 0.0425):
        gripper.command_opening_m(opening)
        for _ in range(750):
            controller.apply(data, data.time)
            gripper.apply(data, data.time)
            mujoco.mj_step(kin.model, data)
        assert gripper.opening_m(data) == pytest.approx(opening, abs=5e-4)
        left, right = data.joint("left_finger").qpos[0], data.joint("right_finger").qpos[0]
        assert left == pytest.approx(right, abs=2e-4)  # coupled jaws


def test_gripper_command_is_rate_limited(kin, data):
    _place_arm(kin, data, HOME_Q)
    data.joint("left_finger").qpos = data.joint("right_finger").qpos = 0.04
    gripper = Gripper(kin.model, speed_m_s=0.05)
    gripper.reset(data)
    gripper.command_opening_m(0.0)
    gripper.apply(data, 0.0)
    gripper.apply(data, 0.1)  # 0.1 s at 0.05 m/s: 5 mm of the 40 mm
    assert gripper.commanded_opening_m == pytest.approx(0.035)
    gripper.command_opening_m(0.5)  # clipped to the stroke
    assert gripper.target_opening_m == pytest.approx(0.0425)


def test_grip_force_grows_with_closure_past_contact(kin, data):
    """A 0.1 kg, 0.04 m wide block on the table, squeezed 5, 10, 15 mm past contact per jaw."""
    model = kin.model
    block = model.joint("test_block").qposadr[0]
    target = np.array((0.45, 0.0, BLOCK_WIDTH_M / 2))
    q = kin.solve_ik(target, top_down_rotation(0.0)).q
    gripper = Gripper(model)
    forces = []
    for closure_m in (0.005, 0.010, 0.015):
        _place_arm(kin, data, q)
        data.joint("left_finger").qpos = data.joint("right_finger").qpos = 0.0425
        data.qpos[block:block + 7] = (*target, 1, 0, 0, 0)
        mujoco.mj_forward(model, data)
        controller = ArmController(kin, data)
        gripper.reset(data)
        gripper.command_closure(BLOCK_WIDTH_M, closure_m)
        samples = []
        while data.time < 1.5:
            controller.apply(data, data.time)
            gripper.apply(data, data.time)
            mujoco.mj_step(model, data)
            if data.time > 1.3:
                samples.append(gripper.load_cell_n(data))
        forces.append(float(np.mean(samples)))
        # the pads' soft contact sinks about 0.07 mm/N into the block on each side
        assert gripper.pad_gap_m(data) == pytest.approx(BLOCK_WIDTH_M, abs=1.6e-3)
        # 1000 N/m servo in series with the 3000 N/m pad: about 750 N/m per jaw
        assert forces[-1] == pytest.approx(750 * closure_m, rel=0.2)
    assert forces[0] < forces[1] < forces[2]


# ------------------------------------------------------ a control period's commands at once


def _period_times(start_s: float, steps: int, timestep_s: float) -> list[float]:
    times, now = [], start_s
    for _ in range(steps):
        times.append(now)
        now += timestep_s
    return times


@pytest.mark.parametrize("make_move", [
    lambda kin: CartesianMove(kin, kin.forward(HOME_Q)[0] + np.array((0.05, -0.03, -0.08)),
                              speed_m_s=0.1),
    lambda kin: JointMove(HOME_Q + np.array((0.3, -0.2, 0.1, 0.2, -0.1, 0.1, 0.4)),
                          speed_rad_s=0.8),
], ids=["cartesian", "joint"])
def test_a_periods_commands_equal_a_command_per_step_bit_for_bit(kin, data, make_move):
    """``ArmController.commands`` (the world's path) writes exactly what ``apply`` before each
    physics step writes, through knots, the move's end and the hold after it."""
    _place_arm(kin, data, HOME_Q)
    per_step, per_period = ArmController(kin, data), ArmController(kin, data)
    per_step.start(make_move(kin))
    per_period.start(make_move(kin))
    timestep, steps = 0.002, 25
    expected, got = [], []
    start = 0.0
    while per_step.busy or len(expected) < 3 * steps or len(expected) % steps:
        for t_s in _period_times(start, steps, timestep):
            per_step.apply(data, t_s)
            expected.append(data.ctrl[kin.actuator_ids].copy())
        got.extend(per_period.commands(_period_times(start, steps, timestep)))
        start = _period_times(start, steps + 1, timestep)[-1]
        if len(expected) > 5000:
            break
    np.testing.assert_array_equal(np.array(got), np.array(expected))
    np.testing.assert_array_equal(per_period.q_ref, per_step.q_ref)
    np.testing.assert_array_equal(per_period.qdot_ref, per_step.qdot_ref)
    assert not per_period.busy


def test_a_held_pose_commands_the_held_reference_every_step(kin, data):
    _place_arm(kin, data, HOME_Q)
    controller = ArmController(kin, data)
    rows = controller.commands(_period_times(0.0, 25, 0.002))
    controller.apply(data, 0.0)
    assert rows.shape == (25, 7)
    np.testing.assert_array_equal(rows, np.tile(data.ctrl[kin.actuator_ids], (25, 1)))


def test_the_grippers_period_of_commands_equals_its_ramp_per_step(kin, data):
    _place_arm(kin, data, HOME_Q)
    per_step, per_period = Gripper(kin.model), Gripper(kin.model)
    for gripper in (per_step, per_period):
        gripper.reset(data)
        gripper.command_opening_m(0.004)
    times = _period_times(0.0, 500, 0.002)
    expected = []
    for t_s in times:
        per_step.apply(data, t_s)
        expected.append(float(data.ctrl[per_step.actuator_id]))
    got = per_period.commands(data, times[:250]) + per_period.commands(data, times[250:])
    assert got == expected
    assert got[-1] == pytest.approx(0.004)


def test_a_move_with_advance_only_is_commanded_time_by_time(kin, data):
    """A move type of a caller's own, with ``advance`` alone, still runs in the world's
    period-at-once path: it is advanced at each step's time."""
    _place_arm(kin, data, HOME_Q)

    class Wave:
        done = False

        def begin(self, q_start):
            self.q0 = np.array(q_start)

        def advance(self, t_s):
            return self.q0 + 0.01 * t_s, np.full(7, 0.01)

    controller = ArmController(kin, data)
    controller.start(Wave())
    times = _period_times(0.0, 25, 0.002)
    rows = controller.commands(times)
    for t_s, row in zip(times, rows, strict=True):
        controller.apply(data, t_s)
        np.testing.assert_array_equal(row, data.ctrl[kin.actuator_ids])
