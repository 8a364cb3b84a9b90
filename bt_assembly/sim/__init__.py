"""The simulated world: scenes, arm and gripper control, sensors, magnets.

Offscreen rendering uses EGL unless the user chose a backend (``MUJOCO_GL``); the variable is
set when :mod:`bt_assembly` is imported, before MuJoCo is.
"""
