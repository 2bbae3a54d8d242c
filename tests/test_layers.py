"""The layers hold: which package imports which (README, "Architecture").

    cases -> geometry, dem, fem_reference, materials, solvers      (the only place DEM meets FEM)
    geometry -> dem (its containers), gmsh                          (gmsh lives here only)
    dem -> solvers, materials        fem_reference -> solvers, materials
    solvers, materials -> numpy, scipy (pyamg, threadpoolctl)

Checked twice: statically, every ``import`` in every module of a package (also the ones inside functions,
which an import at start-up would not see), and dynamically, in a fresh interpreter, what importing an
engine loads.
"""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROJECT = ("common", "solvers", "materials", "geometry", "dem", "fem_reference", "workbench", "cases")
#: the project's packages each one may import (itself aside)
ALLOWED = {
    "common": set(),
    "solvers": {"common"},
    "materials": {"common"},
    "dem": {"common", "solvers", "materials"},
    "fem_reference": {"common", "solvers", "materials"},
    "geometry": {"common", "dem"},
    "workbench": {"common", "solvers", "materials", "geometry", "dem", "fem_reference"},
    "cases": {"common", "solvers", "materials", "geometry", "dem", "fem_reference", "workbench"},
}
#: third-party packages a layer must not reach for (each has one home: gmsh in geometry, matplotlib in
#: workbench.plots, scikit-fem and meshio in fem_reference, pyvista in dem.io (VTK files, imported when one is
#: written) and workbench.render (pictures))
FORBIDDEN = {
    "common": {"gmsh", "skfem", "meshio", "matplotlib", "pyvista", "pandas", "numba", "scipy", "pyamg"},
    "solvers": {"gmsh", "skfem", "meshio", "matplotlib", "pyvista", "pandas", "numba"},
    "materials": {"gmsh", "skfem", "meshio", "matplotlib", "pyvista", "pandas", "numba", "scipy"},
    "dem": {"gmsh", "skfem", "meshio", "matplotlib", "pandas"},
    "fem_reference": {"gmsh", "matplotlib", "pyvista", "pandas", "numba"},
    "geometry": {"skfem", "meshio", "matplotlib", "pyvista", "pandas"},
    "workbench": {"gmsh"},
    "cases": {"gmsh"},
}


def imports_of(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports, wherever the import statement stands."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("package", PROJECT)
def test_every_module_imports_only_what_its_layer_may(package):
    bad = []
    for path in sorted((ROOT / package).rglob("*.py")):
        names = imports_of(path)
        project = {n for n in names if n in PROJECT} - {package}
        for name in sorted(project - ALLOWED[package]):
            bad.append(f"{path.relative_to(ROOT)} imports {name}")
        for name in sorted(names & FORBIDDEN[package]):
            bad.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not bad, "\n".join(bad)


def test_the_checker_sees_imports_inside_functions(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import numpy\n\ndef f():\n    from cases import runner\n    import gmsh.model\n")
    assert imports_of(f) == {"numpy", "cases", "gmsh"}


@pytest.mark.parametrize("engine, absent", [
    ("dem", ("gmsh", "cases", "geometry", "fem_reference", "skfem", "meshio", "matplotlib", "pandas")),
    ("fem_reference", ("gmsh", "cases", "geometry", "dem", "matplotlib", "numba")),
    ("solvers", ("dem", "fem_reference", "cases", "geometry", "materials", "skfem", "gmsh", "numba")),
])
def test_an_engine_loads_neither_the_cad_nor_the_other_engine(engine, absent):
    code = f"import json, sys; import {engine}; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    loaded = {m.split(".")[0] for m in json.loads(out.stdout.strip().splitlines()[-1])}
    assert not loaded & set(absent), f"importing {engine} loaded {sorted(loaded & set(absent))}"
