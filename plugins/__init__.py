"""bt-assembly's built-in plugins (installed as ``bt_assembly.builtin_plugins``).

Each module is one plugin, registered through the ``bt_assembly.plugins`` entry-point group in
``pyproject.toml``, exactly as a third-party plugin is.
"""
