"""The workbench: scenes, the sweep runner, reports and plots, the command line (``demfem``, ``python -m
cases``). It runs every case and every model through the same door and imports no particular case: the
built-in ones are listed in :mod:`cases.registry`, loaded by name."""
