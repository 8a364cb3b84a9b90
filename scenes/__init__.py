"""The built-in MJCF scenes (installed as ``bt_assembly.scenes``); see README.md beside it."""
