"""The layers hold: which package imports which (README, "Architecture").

    cases -> geometry, dem, fem_reference, materials, solvers      (the only place DEM meets FEM)
    geometry -> dem (its containers), gmsh                          (gmsh lives here only)
    dem -> solvers, materials        fem_reference -> solvers, materials
    solvers, materials -> numpy, scipy (pyamg, threadpoolctl)

Checked twice: statically, every ``import`` in every module of a package (also the ones inside functions,
which an import at start-up would not see), and dynamically, in a fresh interpreter, what importing an
engine loads.  And no module imports itself back through others: the graph of imports between the project's
modules (at module level and inside functions) has no cycle.
"""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROJECT = ("common", "solvers", "materials", "geometry", "dem", "fem_reference", "workbench", "cases")
#: the packages whose modules must not import each other in a cycle (the project and its benchmarks)
ACYCLIC = PROJECT + ("benchmarks",)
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


# --- import cycles -------------------------------------------------------------------------------------------


def module_names(root: Path, packages) -> dict[str, Path]:
    """Every module of ``packages`` under ``root``, dotted name -> file (a package is its ``__init__.py``)."""
    out = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _statements(tree: ast.AST):
    """Every import statement of ``tree``, inside functions too, but not under ``if TYPE_CHECKING:`` (never run)."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            yield from _statements(ast.Module(body=node.orelse, type_ignores=[]))
        else:
            yield from _statements(node)


def import_graph(root: Path, packages) -> dict[str, dict[str, int]]:
    """Which module of ``packages`` imports which, ``{importer: {imported: line of the first import}}``.

    An edge goes to the most specific module a statement names: ``import a.b.c`` and ``from a.b import c``
    (``c`` a module) are edges to ``a.b.c``, not to the packages ``a`` and ``a.b`` that Python runs first (a
    package's ``__init__`` re-exporting its submodules closes no cycle unless a submodule imports the package
    itself back); ``from a.b import name`` (``name`` not a module) is an edge to ``a.b``.  Relative imports are
    resolved against the importer's package."""
    modules = module_names(root, packages)
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = graph.setdefault(name, {})
        for node in _statements(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                base = node.module or ""
                if node.level:
                    up = package.split(".")
                    up = up[:len(up) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for target in targets:
                while target and target not in modules:  # an object of a module, or outside the project
                    target = target.rpartition(".")[0]
                if target and target != name:
                    edges.setdefault(target, node.lineno)
    return graph


def import_cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components of ``graph`` with more than one module (Tarjan's algorithm): each a
    sorted list of modules that import one another round in a loop."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []
    counter = iter(range(len(graph) + 1))

    def visit(v):  # recursion depth: the longest import chain, a few dozen modules at most
        index[v] = low[v] = next(counter)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def describe_cycle(graph: dict[str, dict[str, int]], component: list[str], modules: dict[str, Path],
                   root: Path) -> str:
    """One loop through ``component`` (its first module back to itself), each step with the import's line."""
    members, start = set(component), component[0]
    path, seen = [start], {start}

    def walk(v):
        for w in sorted(graph[v]):
            if w == start and len(path) > 1:
                return True
            if w in members and w not in seen:
                seen.add(w)
                path.append(w)
                if walk(w):
                    return True
                path.pop()
        return False

    walk(start)
    steps = [f"{modules[a].relative_to(root)}:{graph[a][b]} imports {b}"
             for a, b in zip(path, path[1:] + [start], strict=True)]
    return f"cycle of {len(component)} modules ({', '.join(component)}):\n    " + "\n    ".join(steps)


def cycles_report(root: Path, packages) -> list[str]:
    graph, modules = import_graph(root, packages), module_names(root, packages)
    return [describe_cycle(graph, c, modules, root) for c in import_cycles(graph)]


def test_no_module_imports_itself_back():
    cycles = cycles_report(ROOT, ACYCLIC)
    assert not cycles, "import cycles (imports inside functions count):\n" + "\n".join(cycles)


def _fake_package(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return root


def test_the_cycle_checker_finds_a_cycle_through_a_function_level_import(tmp_path):
    _fake_package(tmp_path, {
        "pkg/__init__.py": "from .a import f\n",
        "pkg/a.py": "def f():\n    from . import b\n",
        "pkg/b.py": "from pkg.sub.c import g\n",
        "pkg/sub/__init__.py": "",
        "pkg/sub/c.py": "import pkg.a\n\ndef g():\n    pass\n",
        "pkg/free.py": "import pkg.sub\n",
    })
    graph = import_graph(tmp_path, ["pkg"])
    assert graph["pkg.a"] == {"pkg.b": 2} and graph["pkg.b"] == {"pkg.sub.c": 1} and graph["pkg.free"] == {"pkg.sub": 1}
    assert import_cycles(graph) == [["pkg.a", "pkg.b", "pkg.sub.c"]]
    text = cycles_report(tmp_path, ["pkg"])[0]
    assert "pkg/a.py:2 imports pkg.b" in text and "pkg/sub/c.py:1 imports pkg.a" in text


def test_the_cycle_checker_passes_a_package_that_re_exports_its_modules(tmp_path):
    _fake_package(tmp_path, {
        "pkg/__init__.py": "from .a import f\nfrom .b import g\nfrom . import c\n",
        "pkg/a.py": "from . import b\nfrom .b import g\n\ndef f():\n    import pkg.c\n    return g()\n",
        "pkg/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .a import f\n\ndef g():\n"
                    "    pass\n",
        "pkg/c.py": "import os\n",
    })
    assert import_cycles(import_graph(tmp_path, ["pkg"])) == []
    _fake_package(tmp_path, {"pkg/c.py": "from pkg import f\n"})  # back into the package: a real cycle
    assert import_cycles(import_graph(tmp_path, ["pkg"])) == [["pkg", "pkg.a", "pkg.c"]]


def test_every_folder_of_modules_is_a_package_the_install_ships():
    """A folder of modules without ``__init__.py`` imports in a checkout (a namespace package) but is left out of
    a wheel by setuptools' package search: every folder of each layer must be a package it finds."""
    import tomllib

    from setuptools import find_packages

    include = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]
    found = set(find_packages(str(ROOT), include=include["include"]))
    folders = {".".join(p.parent.relative_to(ROOT).parts) for pkg in PROJECT for p in (ROOT / pkg).rglob("*.py")}
    assert set(PROJECT) <= found
    assert folders <= found, f"folders of modules the install leaves out: {sorted(folders - found)}"
