"""The package's version, in a module of its own so that any module (the runner's run-log
header, the command line's ``--version``) can read it without importing the package's
``__init__``, which imports the runner."""

__version__ = "0.1.0"
