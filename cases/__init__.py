"""The case library: the paper's validation cases and ours, each a scene (or a :class:`workbench.case.Case`)
plus its diagnostics. The cases are listed once, in :mod:`cases.registry`; the command line, the Makefile and
``make help`` all read that list."""
