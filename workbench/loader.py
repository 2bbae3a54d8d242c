"""Making a case: by name from the case library's registry, from a scene file (``.toml``), from a user's
``.py`` file defining ``CASE``, or a case object itself; and the forms a case travels in to a worker process
(the source text of a user's file, or the pickled object of a scene made in Python), made again there once per
process.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path

from .case import Case, as_case

#: the case library's registry, imported by name: the workbench imports no particular case
LIBRARY = "cases.registry"

_SOURCE_CASES: dict = {}  # sha256 of a shipped case source -> its CASE, per process
_PICKLED_CASES: dict = {}  # sha256 of a case object's bytes -> the case, per process


def builtin_cases() -> dict[str, str]:
    """The built-in cases, name -> module defining ``CASE``, in the order ``report`` runs them."""
    return {name: module for name, (module, _) in importlib.import_module(LIBRARY).CASES.items()}


def load_case(spec) -> Case:
    """A built-in case by name, a scene file (``.toml``), a user's ``.py`` file defining ``CASE``, or a case
    object itself (a :class:`workbench.scene.Scene` made in Python); seen through the contract of
    :class:`workbench.case.Case` (:func:`workbench.case.as_case`)."""
    if not isinstance(spec, (str, Path)):
        if not hasattr(spec, "run_point"):
            raise ValueError(f"expected a case name, a .toml or .py file, or a case object; got {type(spec).__name__}")
        return as_case(spec)
    spec = str(spec)
    builtin = builtin_cases()
    if spec in builtin:
        return as_case(importlib.import_module(builtin[spec]).CASE)
    path = Path(spec)
    if path.suffix == ".toml":
        from .scene.file import read

        return as_case(read(path))
    if path.suffix == ".py":
        if not path.is_file():
            raise FileNotFoundError(f"case file {spec!r} does not exist")
        mod_name = f"user_case_{path.stem}"
        module_spec = importlib.util.spec_from_file_location(mod_name, path.resolve())
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[mod_name] = module
        module_spec.loader.exec_module(module)
        if not hasattr(module, "CASE"):
            raise ValueError(f"case file {spec!r} defines no CASE object")
        return as_case(module.CASE)
    raise ValueError(f"unknown case {spec!r}; built-in cases: {', '.join(builtin)}; or give a scene file (.toml) or a "
                     "case file (.py)")


def user_case_source(spec) -> str | None:
    """The source text of a user's case file (sent with each task), None for a built-in case or an object."""
    if not isinstance(spec, str) or spec in builtin_cases() or spec.endswith(".toml"):
        return None
    return Path(spec).read_text()


def case_from_source(spec: str, source: str):
    """A user's CASE from its source text, as :func:`load_case` makes it from the file (cached per process)."""
    digest = hashlib.sha256(source.encode()).hexdigest()
    if digest not in _SOURCE_CASES:
        path = Path(spec)
        mod_name = f"user_case_{path.stem}"
        module = type(sys)(mod_name)
        module.__file__ = str(path)  # the client's path: may not exist here
        sys.modules[mod_name] = module
        exec(compile(source, str(path), "exec"), module.__dict__)
        if not hasattr(module, "CASE"):
            raise ValueError(f"case file {spec!r} defines no CASE object")
        _SOURCE_CASES[digest] = as_case(module.CASE)
    return _SOURCE_CASES[digest]


def case_bytes(case) -> bytes:
    """A case object as bytes for a worker process (cloudpickle: a scene's face predicates may be lambdas)."""
    import cloudpickle

    try:
        return cloudpickle.dumps(case)
    except Exception as exc:
        raise ValueError(f"case {case.name!r} cannot be sent to worker processes ({exc}): run it "
                         "with jobs=1, or declare it in a scene file") from exc


def case_from_bytes(data: bytes):
    """The case :func:`case_bytes` sent (unpickled once per process)."""
    import cloudpickle

    digest = hashlib.sha256(data).hexdigest()
    if digest not in _PICKLED_CASES:
        _PICKLED_CASES[digest] = cloudpickle.loads(data)
    return _PICKLED_CASES[digest]
