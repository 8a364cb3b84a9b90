"""The simulated world: scenes, arm and gripper control, sensors, magnets.

The arm, one concept a module: :mod:`.rotations` (tool-orientation geometry),
:mod:`.kinematics` (names to ids, TCP pose, forward kinematics and IK), :mod:`.trajectory`
(minimum-jerk Cartesian and joint moves), :mod:`.servo` (the controller that turns a move into
servo commands); :mod:`.gripper_device` is the gripper, :mod:`.world` the assembled scene.
:mod:`.rig` is the slip rig; :mod:`.recording` the buffers of a load-cell record, shared by
the rig's and the experimental slip set's recording loops.

Offscreen rendering uses EGL unless the user chose a backend (``MUJOCO_GL``); the variable is
set when :mod:`bt_assembly` is imported, before MuJoCo is.
"""
