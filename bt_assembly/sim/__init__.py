"""The simulated world: scenes, arm and gripper control, sensors, magnets."""
