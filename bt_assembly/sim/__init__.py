"""The simulated world: scenes, arm and gripper control, sensors, magnets.

Offscreen rendering uses EGL unless the user chose a backend: MuJoCo reads ``MUJOCO_GL`` when
it first creates a GL context, so it is set here, before anything in this package renders.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
