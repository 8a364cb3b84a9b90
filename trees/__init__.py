"""The built-in tree files (installed as ``bt_assembly.trees``); see README.md beside it."""
