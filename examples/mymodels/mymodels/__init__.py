"""A conductance model package of one's own, run by the workbench through the same door as its built-in models.

On ``PYTHONPATH`` (``PYTHONPATH=examples/mymodels``) its models are named by import path::

    .venv/bin/python -m cases run rod --models mymodels.bonds:cylinders,dem-paper --sizes 1000 --seeds 1

Installed (``.venv/bin/pip install -e examples/mymodels``), its ``pyproject.toml`` registers them under the
entry-point group ``demfem.models`` as ``my-cylinders`` and ``my-paper``, names a scene file's
``sweep.models`` and ``--models`` then take as they take ``dem-paper``.
"""
