"""Bad input is refused at the door: by our code, with the parameter named and what would be valid.

Three tables: the Python API (engine, thermal, FEM reference, geometry, case runner), the files (domain
``.npz``, gmsh meshes, STEP), and the two command lines (``python -m cases pack``, ``python -m cases run``);
scene files, CAD surfaces and contacts are in ``tests/test_bad_scenes.py``. Every refusal must be an exception
of ours (ValueError, TypeError, KeyError, FileNotFoundError, PermissionError, NotADirectoryError) raised from a
frame of this repository, not from deep inside numpy, scipy, meshio or gmsh; a failed command leaves no results
file, no domain file and no temporary file.
"""

import json
import os
import re
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from refusals import no_outputs, raises_ours, run_cli

import dem
from dem import TransportGraph
from dem import thermal as th
from dem.beams import BeamParameters
from fem_reference.conduction import check_property, solve_conduction
from fem_reference.heat import solve_heat
from fem_reference.mesh import load_mesh
from geometry import from_step
from materials import STEEL_304L, Material

BOX = dem.Box((0, 0, 0), (1e-3, 1e-3, 2e-3))
ROD = dem.Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)


def chain(n=4):
    pairs = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
    return TransportGraph(pairs, np.full(n - 1, 1e-3), np.full(n, 1e-9), "chain")




@pytest.fixture(scope="module")
def small():
    d = dem.pack(BOX, n=60, seed=1).with_contacts()
    g = dem.build(d)
    ends = {"top": (dem.on_face(d, BOX, "zmax"), 1.0), "bottom": (dem.on_face(d, BOX, "zmin"), 0.0)}
    sol = dem.solve_network(g, 0.73e-6, ends, method="direct")
    return {"d": d, "g": g, "sol": sol, "ends": ends, "gl": dem.build(d, "dem-laguerre", BOX)}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Good, corrupt and hostile files in one folder."""
    p = tmp_path_factory.mktemp("files")
    d = dem.Domain(np.random.default_rng(0).random((5, 3)), np.full(5, 0.1)).with_contacts()
    d.save(p / "ok.npz")
    raw = (p / "ok.npz").read_bytes()
    (p / "truncated.npz").write_bytes(raw[: len(raw) // 2])
    (p / "empty.npz").write_bytes(b"")
    (p / "text.npz").write_text("not an archive at all\n")
    np.savez(p / "pickled.npz", meta_json=np.array("{}"), x=np.array([object()] * 3, dtype=object),
             r=np.ones(3))
    np.savez(p / "badjson.npz", meta_json=np.array("{oops"), x=np.zeros((2, 3)), r=np.ones(2))
    np.savez(p / "listjson.npz", meta_json=np.array("[1, 2]"), x=np.zeros((2, 3)), r=np.ones(2))
    np.savez(p / "nometa.npz", x=np.zeros((2, 3)), r=np.ones(2))
    np.savez(p / "noradii.npz", meta_json=np.array("{}"), x=np.zeros((2, 3)))
    np.savez(p / "xshape.npz", meta_json=np.array("{}"), x=np.zeros((2, 2)), r=np.ones(2))
    np.savez(p / "negradii.npz", meta_json=np.array("{}"), x=np.zeros((2, 3)), r=np.array([1e-3, -1e-3]))
    np.savez(p / "nanradii.npz", meta_json=np.array("{}"), x=np.zeros((2, 3)), r=np.array([1e-3, np.nan]))
    np.savez(p / "floatbonds.npz", meta_json=np.array("{}"), x=np.zeros((2, 3)), r=np.ones(2),
             bonds=np.array([[0.0, 1.0]]))
    np.savez(p / "strx.npz", meta_json=np.array("{}"), x=np.array([["a", "b", "c"]]), r=np.ones(1))
    np.save(p / "single.npy", np.zeros(3))
    (p / "garbage.msh").write_text("hello, I am no mesh\n")
    (p / "empty.msh").write_text("")
    (p / "bad.step").write_text("ISO-10303-21;\nthis is not a STEP file\n")
    (p / "a_file").write_text("I am a file, not a folder\n")
    from geometry import rod

    mesh = rod().mesh(2e-3, path=p / "rod.msh")
    raw = mesh.read_bytes()
    (p / "truncated.msh").write_bytes(raw[: len(raw) // 2])
    return p


@pytest.fixture(scope="module")
def user_case(tmp_path_factory):
    """A quick user case (a box of n elements, its resistance) for the runner's parameter checks."""
    p = tmp_path_factory.mktemp("case") / "tiny_case.py"
    p.write_text(
        "import dem\n"
        "from workbench.case import Case, row\n"
        "class Tiny(Case):\n"
        "    name = 'tiny'; sizes = (40,); seeds = (1,)\n"
        "    def run_point(self, model, n, seed, artifacts=None):\n"
        "        box = dem.Box((0, 0, 0), (1e-3, 1e-3, 2e-3))\n"
        "        d = dem.pack(box, n=n, seed=seed).with_contacts()\n"
        "        ends = {'a': (dem.on_face(d, box, 'zmax'), 1.0), 'b': (dem.on_face(d, box, 'zmin'), 0.0)}\n"
        "        sol = dem.solve_network(dem.build(d, model), 1e-6, ends, method='direct')\n"
        "        return [row('resistance_ohm', sol.resistance_ohm, n_elements=d.n)]\n"
        "CASE = Tiny()\n")
    return p




# -- the Python API --------------------------------------------------------------------------------------------
def _sweep(case, out, **kw):
    from workbench.runner import run_sweep

    return lambda: run_sweep(str(case), out=out, progress=False, **kw)


API = [
    # Domain arrays
    ("domain-x-wrong-shape", lambda s: dem.Domain(np.zeros((4, 2)), np.ones(4)), r"x must have shape \(n, 3\)"),
    ("domain-r-wrong-shape", lambda s: dem.Domain(np.zeros((4, 3)), np.ones(3)), r"r must have shape \(4,\)"),
    ("domain-nan-radius", lambda s: dem.Domain(np.zeros((2, 3)), [1e-3, np.nan]),
     r"r \(radii\) must be finite and positive"),
    ("domain-negative-radius", lambda s: dem.Domain(np.zeros((2, 3)), [1e-3, -1e-3]),
     r"r \(radii\) must be finite and positive"),
    ("domain-zero-radius", lambda s: dem.Domain(np.zeros((1, 3)), [0.0]), r"r \(radii\) must be finite and positive"),
    ("domain-nan-centre", lambda s: dem.Domain([[0, 0, np.nan]], [1e-3]), r"x \(element centres\) contains NaN"),
    ("domain-text-centres", lambda s: dem.Domain([["a", "b", "c"]], [1e-3]), r"x must be a numeric array"),
    ("domain-bond-out-of-range", lambda s: dem.Domain(np.eye(3), np.ones(3), np.array([[0, 5]])),
     r"bonds .*indices in \[0, n\)"),
    ("domain-self-bond", lambda s: dem.Domain(np.eye(3), np.ones(3), np.array([[1, 1]])),
     r"bonds must join two different"),
    ("contact-gap-negative", lambda s: s["d"].with_contacts(-0.1), r"gap .* must be a number in \[0, 1\)"),
    ("contact-gap-text", lambda s: s["d"].with_contacts("0.1"), r"gap .* must be a number in \[0, 1\)"),
    # containers
    ("box-inverted", lambda s: dem.Box((0, 0, 0), (1, -1, 1)), r"hi > lo on every axis"),
    ("box-two-coordinates", lambda s: dem.Box((0, 0), (1, 1)), r"lo must be 3 finite numbers"),
    ("cylinder-zero-radius", lambda s: dem.Cylinder((0, 0, 0), (0, 0, 1), 0.0, 1.0),
     r"radius must be a finite number > 0 \[m\]"),
    ("cylinder-text-length", lambda s: dem.Cylinder((0, 0, 0), (0, 0, 1), 1.0, "long"),
     r"length must be a finite number > 0 \[m\], got 'long'"),
    ("cylinder-zero-axis", lambda s: dem.Cylinder((0, 0, 0), (0, 0, 0), 1.0, 1.0), r"axis must be a non-zero vector"),
    # packing
    ("pack-not-a-container", lambda s: dem.pack("rod", n=10), r"container must be a dem container"),
    ("pack-size-cannot-fit", lambda s: dem.pack(BOX, n=1, seed=0), r"larger than the container.*do not fit"),
    ("pack-rbar-too-large", lambda s: dem.pack(BOX, rbar=1.0), r"rbar = 1 m is too large"),
    ("pack-rbar-nan", lambda s: dem.pack(BOX, rbar=float("nan")), r"rbar must be a finite number > 0 \[m\]"),
    ("pack-seed-float", lambda s: dem.pack(BOX, n=10, seed=1.5), r"seed must be an integer >= 0"),
    ("pack-max-iter-zero", lambda s: dem.pack(BOX, n=10, max_iter=0),
     r"max_iter \(iterations of the minimisation\) must be an integer >= 1 \[-\], got 0"),
    ("pack-seed-negative", lambda s: dem.pack(BOX, n=10, seed=-1), r"seed must be an integer >= 0"),
    ("pack-seed-bool", lambda s: dem.pack(BOX, n=10, seed=True), r"seed must be an integer >= 0"),
    ("pack-dispersion-nan", lambda s: dem.pack(BOX, n=10, dispersion=float("nan")),
     r"dispersion must be a number in \[0, 1\)"),
    ("pack-ftol-negative", lambda s: dem.pack(BOX, n=10, ftol=-1.0), r"ftol must be a finite number > 0 \[rbar\]"),
    ("pack-skin-nan", lambda s: dem.pack(BOX, n=10, skin=float("nan")), r"skin must be a finite number >= 0 \[rbar\]"),
    ("pack-etol-one", lambda s: dem.pack(BOX, n=10, etol=1.0), r"etol must be a number in \[0, 1\)"),
    ("mean-radius-zero-count", lambda s: dem.mean_radius(1e-9, 0), r"n must be an integer >= 1 \[-\]"),
    # electrodes and network
    ("face-unknown", lambda s: dem.on_face(s["d"], BOX, "top"), r"unknown face 'top'; valid faces: xmin"),
    ("face-tolerance", lambda s: dem.on_face(s["d"], BOX, "zmin", tol=2.0), r"tol .* must be a number in \[0, 1\)"),
    ("electrode-selects-nothing", lambda s: dem.where(s["d"], lambda x: x[:, 2] > 1.0),
     r"the predicate selects no element"),
    ("predicate-not-callable", lambda s: dem.where(s["d"], 3), r"predicate must be a function"),
    ("predicate-not-boolean", lambda s: dem.where(s["d"], lambda x: x[:, 2]),
     r"predicate must return a boolean array of shape"),
    ("electrode-selects-everything", lambda s: dem.solve_network(
        s["g"], 1e-6, {"a": (dem.where(s["d"], lambda x: x[:, 2] > -1), 1.0), "b": (s["ends"]["bottom"][0], 0.0)}),
     r"electrodes 'a' and 'b' share \d+ elements: an element can belong to one electrode only"),
    ("one-electrode-no-source", lambda s: dem.solve_network(chain(), 1.0, {"a": ([0], 1.0)}),
     r"potentials: one electrode \('a'\) and no current source drive nothing"),
    ("electrodes-overlap", lambda s: dem.solve_network(chain(), 1.0, {"a": ([0, 1], 1.0), "b": ([1, 3], 0.0)}),
     r"electrodes 'a' and 'b' share 1 elements"),
    ("electrode-float-indices", lambda s: dem.solve_network(chain(), 1.0, {"a": ([0.0], 1.0), "b": ([3], 0.0)}),
     r"electrode 'a': indices must be integers in \[0, 4\)"),
    ("resistivity-infinite", lambda s: dem.solve_network(chain(), float("inf"), {"a": ([0], 1.0), "b": ([3], 0.0)}),
     r"rho_e must be a finite positive resistivity in ohm m"),
    ("resistivity-text", lambda s: dem.solve_network(chain(), "1e-6", {"a": ([0], 1.0), "b": ([3], 0.0)}),
     r"rho_e must be a finite positive resistivity"),
    ("domain-in-mm", lambda s: dem.build(dem.Domain(s["d"].x * 1e3, s["d"].r * 1e3), "dem-laguerre", BOX),
     r"does not fill the solid: the packing spans .* m, the solid \[0, 0, 0\] to \[0.001, 0.001, 0.002\] m .*"
     r"1e\+03 times its size: are the packing and the solid in the same length unit\?"),
    ("domain-shifted", lambda s: dem.build(dem.Domain(s["d"].x + [0.3e-3, 0, 0], s["d"].r), "dem-paper", BOX),
     r"model 'dem-paper' does not fill the solid: \d+ of 60 element centres lie outside it"),
    ("domain-radii-large", lambda s: dem.build(dem.Domain(s["d"].x, s["d"].r * 10), "dem-paper", BOX),
     r"its spheres hold \d+ times the solid's volume \(2e-09 m\^3\).*radii, not diameters"),
    ("domain-radii-small", lambda s: dem.build(dem.Domain(s["d"].x, s["d"].r * 0.2), "dem-paper", BOX),
     r"its spheres hold 0.00\d+ times the solid's volume .* are the radii in the solid's length unit"),
    ("model-unknown", lambda s: dem.build(s["d"], "dem-magic"),
     r"unknown model 'dem-magic'; valid: a built-in name \(dem-paper, dem-laguerre\)"),
    ("face-electrode-twice", lambda s: dem.solve_network(
        s["gl"], 1e-6, {"a": (dem.face_electrode(s["gl"], "zmax"), 1.0),
                        "b": (dem.face_electrode(s["gl"], "zmax"), 0.0)}),
     r"electrodes 'a' and 'b' are both on face 'zmax': a face can carry one electrode only"),
    ("graph-nan-geometry", lambda s: dem.solve_network(
        TransportGraph(chain().pairs, np.array([1, np.nan, 1]), np.ones(4), "x"),
                                                       1.0, {"a": ([0], 1.0), "b": ([3], 0.0)}),
     r"branch geometric factors S_ij / l_ij must be finite and positive"),
    ("injected-wrong-shape", lambda s: dem.solve_network(chain(), 1.0, {"a": ([0], 1.0), "b": ([3], 0.0)},
                                                         injected_A=np.ones(3)),
     r"injected_A must be a finite array of shape \(4,\)"),
    # thermal
    ("material-zero-density", lambda s: Material("m", rho_c=0.0, c=500.0, lam=15.0),
     r"rho_c \(density\) must be a finite number > 0 \[kg/m\^3\]"),
    ("material-nan-conductivity", lambda s: Material("m", rho_c=7900.0, c=500.0, lam=float("nan")),
     r"lam \(thermal conductivity\) must be a finite number > 0 \[W/\(m K\)\]"),
    ("material-text-heat", lambda s: Material("m", rho_c=7900.0, c="500", lam=15.0),
     r"c \(specific heat capacity\) must be a finite number > 0 \[J/\(kg K\)\], got '500'"),
    ("material-poisson-above-half", lambda s: Material("m", nu=0.6), r"nu \(Poisson's ratio\) must be "
     r"a number in \(-1, 0.5\) \[-\]"),
    ("material-not-a-material", lambda s: th.simulate(s["g"], s["sol"], (7900, 500, 15), t_end_s=1e-3,
                                                      scheme="explicit"),
     r"simulate: material must be a materials.Material"),
    ("material-lacks-heat-capacity", lambda s: th.simulate(s["g"], s["sol"], Material("copper", rho_e=1.7e-8),
                                                           t_end_s=1e-3, scheme="explicit"),
     r"material 'copper' lacks rho_c \(density \[kg/m\^3\]\), c \(specific heat capacity"),
    ("time-step-zero", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=1e-3, dt_s=0.0, scheme="explicit"),
     r"dt_s \(time step\) must be a finite number > 0"),
    ("time-step-negative", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=1e-3, dt_s=-1e-4,
                                                 scheme="explicit"),
     r"dt_s \(time step\) must be a finite number > 0"),
    ("duration-negative", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=-1.0, scheme="explicit"),
     r"t_end_s must be a finite time >= 0"),
    ("duration-nan", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=float("nan"), scheme="explicit"),
     r"t_end_s must be a finite time >= 0"),
    ("fixed-temperature-text", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=1e-3, dt_s=1e-4,
                                                     fixed={"top": ([0], "300")}, scheme="explicit"),
     r"fixed\['top'\]: temperature must be finite"),
    ("fixed-sets-overlap", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=1e-3, dt_s=1e-4,
                                                 fixed={"a": ([0, 1], 300.0), "b": ([1], 300.0)}, scheme="explicit"),
     r"fixed\['b'\] repeats an element or shares"),
    ("fixed-selects-nothing", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=1e-3, dt_s=1e-4,
                                                    fixed={"a": ([], 300.0)}, scheme="explicit"),
     r"fixed\['a'\] selects no element"),
    ("initial-temperature-text", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=1e-3, dt_s=1e-4,
                                                       T0_K="hot", scheme="explicit"),
     r"T0_K \(initial temperature \[K\]\) must be numeric"),
    ("initial-temperature-negative", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=1e-3, dt_s=1e-4,
                                                           T0_K=-20.0, scheme="explicit"),
     r"T0_K is an absolute temperature and must be >= 0 K"),
    ("heat-source-nan", lambda s: th.simulate(s["g"], np.full(s["d"].n, np.nan), STEEL_304L, t_end_s=1e-3, dt_s=1e-4,
                                              scheme="explicit"),
     r"heat sources must be a finite array of shape"),
    ("conduction-flag-text", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=1e-3, dt_s=1e-4,
                                                   conduction="no", scheme="explicit"),
     r"conduction must be True or False"),
    ("efficiency-above-one", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=1e-3, eta=1.5,
                                                   scheme="explicit"),
     r"eta .* must be a number in \[0, 1\] \[-\]"),
    ("explicit-step-unstable", lambda s: th.simulate(s["g"], s["sol"], STEEL_304L, t_end_s=10.0, dt_s=10.0,
                                                     scheme="explicit"),
     r"explicit step dt = .* exceeds the stability bound dt_eigen = .*use dt_s <="),
    # mechanics, case materials, FEM reference
    ("beam-modulus-text", lambda s: BeamParameters("210e9"),
     r"E_mu \(beam Young's modulus\) must be a finite number > 0 \[Pa\], got '210e9'"),
    ("beam-radius-ratio", lambda s: BeamParameters(1e9, radius_ratio=3.0),
     r"radius_ratio .* must be a number in \(0, 2\] \[-\]"),
    ("material-negative", lambda s: Material("x", rho_e=-1.0), r"rho_e \(electrical resistivity\) must "
     r"be a finite number > 0 \[ohm m\]"),
    ("material-bool", lambda s: Material("x", rho_e=True),
     r"rho_e .* must be a finite number > 0 \[ohm m\], got True"),
    ("fem-resistivity-text", lambda s: check_property("a", "rho_e", "ohm m"),
     r"rho_e must be a finite number > 0 \(in ohm m\)"),
]


@pytest.mark.parametrize("call, match", [c[1:] for c in API], ids=[c[0] for c in API])
def test_api_refuses(small, call, match):
    raises_ours(lambda: call(small), match)


# -- files -----------------------------------------------------------------------------------------------------
def _load(name):
    return lambda p: dem.Domain.load(p / name)


FILES = [
    ("npz-missing", _load("nope.npz"), r"domain file .*nope.npz' does not exist"),
    ("npz-is-a-folder", lambda p: dem.Domain.load(p), r"does not exist \(it is a folder"),
    ("npz-pickled-object-array", _load("pickled.npz"),
     r"not a readable demfem .npz file.*Object arrays cannot be loaded"),
    ("npz-truncated", _load("truncated.npz"), r"truncated.npz' is not a readable demfem .npz file"),
    ("npz-empty", _load("empty.npz"), r"empty.npz' is not a readable demfem .npz file"),
    ("npz-text", _load("text.npz"), r"text.npz' is not a readable demfem .npz file"),
    ("npz-single-npy", _load("single.npy"), r"a single .npy array, not an .npz archive"),
    ("npz-bad-json", _load("badjson.npz"), r"meta_json is not valid JSON"),
    ("npz-json-not-object", _load("listjson.npz"), r"meta_json must hold a JSON object, got list"),
    ("npz-no-meta", _load("nometa.npz"), r"has no 'meta_json' entry: not a demfem domain file"),
    ("npz-no-radii", _load("noradii.npz"), r"lacks arrays \['r'\]"),
    ("npz-wrong-shape", _load("xshape.npz"), r"x must have shape \(n, 3\), got \(2, 2\)"),
    ("npz-negative-radius", _load("negradii.npz"), r"r \(radii\) must be finite and positive"),
    ("npz-nan-radius", _load("nanradii.npz"), r"r \(radii\) must be finite and positive"),
    ("npz-float-bonds", _load("floatbonds.npz"), r"bonds must be an integer array of shape \(m, 2\)"),
    ("npz-text-centres", _load("strx.npz"), r"x must be a numeric array"),
    ("save-into-missing-folder", lambda p: dem.Domain(np.zeros((1, 3)), [1.0]).save(p / "nope" / "d.npz"),
     r"output folder .*nope' does not exist"),
    ("save-under-a-file", lambda p: dem.Domain(np.zeros((1, 3)), [1.0]).save(p / "a_file" / "d.npz"),
     r"output folder .*a_file' is not a folder"),
    ("mesh-missing", lambda p: load_mesh(p / "nope.msh"),
     r"mesh file .*nope.msh' does not exist \(expected a gmsh MSH file\)"),
    ("mesh-garbage", lambda p: load_mesh(p / "garbage.msh"),
     r"garbage.msh' is not a readable gmsh MSH file"),
    ("mesh-empty", lambda p: load_mesh(p / "empty.msh"),
     r"empty.msh' is not a readable gmsh MSH file"),
    ("mesh-truncated", lambda p: load_mesh(p / "truncated.msh"),
     r"truncated.msh' is not a readable gmsh MSH file"),
    ("fem-unknown-electrode", lambda p: solve_conduction(
        p / "rod.msh", 1e-6, {"lid": ("lid", 1.0), "bottom": ("bottom", 0.0)}),
     r"no physical surface 'lid' .*valid names: bottom, side, top"),
    ("fem-text-potential", lambda p: solve_conduction(
        p / "rod.msh", 1e-6, {"top": ("top", "1"), "bottom": ("bottom", 0.0)}),
     r"potentials\['top'\]: the value must be a finite number"),
    ("fem-electrode-not-a-pair", lambda p: solve_conduction(p / "rod.msh", 1e-6, {"top": 1.0}),
     r"potentials\['top'\] must be a \(physical surface name\(s\), value\) pair"),
    ("fem-heat-negative-step", lambda p: solve_heat(
        solve_conduction(p / "rod.msh", 1e-6, {"top": ("top", 1.0), "bottom": ("bottom", 0.0)}),
        STEEL_304L, t_end_s=1e-3, dt_s=-1e-4), r"dt_s must be finite and > 0 \(in s\)"),
    ("fem-heat-negative-initial-temperature", lambda p: solve_heat(
        solve_conduction(p / "rod.msh", 1e-6, {"top": ("top", 1.0), "bottom": ("bottom", 0.0)}),
        STEEL_304L, t_end_s=1e-3, dt_s=1e-4, T0_K=-1.0), r"T0_K must be an absolute temperature >= 0 K"),
    ("step-missing", lambda p: from_step(p / "nope.step", faces={}),
     r"STEP file .*nope.step does not exist"),
    ("step-corrupt", lambda p: from_step(p / "bad.step", faces={}),
     r"STEP file .*bad.step could not be read"),
]


@pytest.mark.parametrize("call, match", [c[1:] for c in FILES], ids=[c[0] for c in FILES])
def test_files_refused(files, call, match):
    raises_ours(lambda: call(files), match)


def test_domain_files_load_without_pickle(files, monkeypatch):
    """The loader asks numpy for allow_pickle=False (whatever numpy's default), and a good file round-trips."""
    seen = []
    real = np.load

    def spy(*a, **kw):
        seen.append(kw.get("allow_pickle"))
        return real(*a, **kw)

    monkeypatch.setattr(np, "load", spy)
    d = dem.Domain.load(files / "ok.npz")
    assert seen == [False] and d.n == 5 and d.bonds is not None
    with zipfile.ZipFile(files / "ok.npz") as z:  # what we write holds plain arrays only
        for name in z.namelist():
            assert not np.lib.format.read_array(z.open(name), allow_pickle=False).dtype.hasobject


# -- the runner's parameters -----------------------------------------------------------------------------------
RUNS = [
    ("sweep-size-zero", {"sizes": [0]}, r"sizes must be positive integers, got 0"),
    ("sweep-size-cannot-fit", {"sizes": [1]}, r"elements are larger than the container.*do not fit"),
    ("sweep-seed-float", {"seeds": [1.5]}, r"seeds must be non-negative integers, got 1.5"),
    ("sweep-seed-negative", {"seeds": [-3]}, r"seeds must be non-negative integers, got -3"),
    ("sweep-model-unknown", {"models": ["dem-magic"]},
     r"unknown model 'dem-magic'; valid: a built-in name \(dem-paper, dem-laguerre\)"),
    ("sweep-jobs-zero", {"jobs": 0}, r"jobs must be a positive integer, got 0"),
]


@pytest.mark.parametrize("kw, match", [c[1:] for c in RUNS], ids=[c[0] for c in RUNS])
def test_sweep_parameters_refused(user_case, tmp_path, kw, match):
    out = tmp_path / "out"
    raises_ours(_sweep(user_case, out, **kw), match)
    no_outputs(out)


def test_sweep_output_folder_under_a_file(user_case, tmp_path):
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(OSError, match=r"cannot create the output folder .*a_file"):
        _sweep(user_case, tmp_path / "a_file" / "out")()


def test_sweep_unknown_case_and_missing_file(tmp_path):
    from workbench.loader import load_case

    raises_ours(lambda: load_case("no-such-case"), r"unknown case 'no-such-case'; built-in cases: rod, plate")
    raises_ours(lambda: load_case(str(tmp_path / "gone.py")), r"case file .*gone.py' does not exist")
    (tmp_path / "empty_case.py").write_text("x = 1\n")
    raises_ours(lambda: load_case(str(tmp_path / "empty_case.py")), r"defines no CASE object")


# -- the command lines -----------------------------------------------------------------------------------------


PACK = [  # python -m cases pack ... -o <tmp>/<out>: (id, extra argv, output path relative to tmp, match)
    ("pack-cli-n-zero", ["--shape", "rod", "--n", "0"], "d.npz", r"n must be an integer >= 1 \[-\], got 0"),
    ("pack-cli-n-text", ["--shape", "rod", "--n", "many"], "d.npz", r"argument --n: invalid int value: 'many'"),
    ("pack-cli-seed-float", ["--shape", "rod", "--n", "50", "--seed", "1.5"], "d.npz",
     r"argument --seed: invalid int value"),
    ("pack-cli-seed-negative", ["--shape", "rod", "--n", "50", "--seed", "-2"], "d.npz",
     r"seed must be an integer >= 0"),
    ("pack-cli-dispersion", ["--shape", "rod", "--n", "50", "--dispersion", "1.5"], "d.npz",
     r"dispersion must be a number in \[0, 1\)"),
    ("pack-cli-gap", ["--shape", "rod", "--n", "50", "--gap", "-1"], "d.npz", r"gap .* must be a number in \[0, 1\)"),
    ("pack-cli-rbar-nan", ["--shape", "rod", "--rbar", "nan"], "d.npz", r"rbar must be a finite number > 0 \[m\]"),
    ("pack-cli-cannot-fit", ["--shape", "rod", "--n", "1"], "d.npz", r"larger than the container.*do not fit"),
    ("pack-cli-unknown-shape", ["--shape", "cube.stl", "--n", "50"], "d.npz",
     r"unknown shape 'cube.stl'; valid: rod, plate"),
    ("pack-cli-missing-step", ["--shape", "{tmp}/none.step", "--n", "50"], "d.npz",
     r"STEP file .*none.step does not exist"),
    ("pack-cli-corrupt-step", ["--shape", "{tmp}/bad.step", "--n", "50"], "d.npz",
     r"STEP file .*bad.step could not be read"),
    ("pack-cli-output-suffix", ["--shape", "rod", "--n", "50"], "d.txt", r"--output must end in .npz"),
    ("pack-cli-output-missing-folder", ["--shape", "rod", "--n", "50"], "nope/d.npz",
     r"--output: output folder .*nope' does not exist"),
    ("pack-cli-output-under-a-file", ["--shape", "rod", "--n", "50"], "a_file/d.npz",
     r"--output: output folder .*a_file' does not exist or is not a folder"),
    ("pack-cli-output-unwritable", ["--shape", "rod", "--n", "50"], "/proc/d.npz",
     r"output folder '/proc' cannot be written"),
    ("pack-cli-vtp-missing-folder", ["--shape", "rod", "--n", "50", "--vtp", "{tmp}/nope/d.vtp"], "d.npz",
     r"--vtp: output folder .*nope' does not exist"),
]


@pytest.mark.parametrize("argv, out, match", [c[1:] for c in PACK], ids=[c[0] for c in PACK])
def test_pack_cli_refuses(tmp_path, argv, out, match):
    from workbench.cli import main

    (tmp_path / "bad.step").write_text("ISO-10303-21;\nnonsense\n")
    (tmp_path / "a_file").write_text("x")
    before = {q.name for q in tmp_path.rglob("*")}
    argv = ["pack", *[a.replace("{tmp}", str(tmp_path)) for a in argv], "-o", str(tmp_path / out), "--quiet"]
    rc, err = run_cli(main, argv)
    assert rc == 2, err
    assert re.search(match, err), err
    assert "Traceback" not in err
    assert {q.name for q in tmp_path.rglob("*")} == before  # nothing written: no domain, quality, vtp or .part


CASES_CLI = [  # python -m cases run ... --out <tmp>/out
    ("run-cli-unknown-case", ["run", "no-such-case"], r"unknown case 'no-such-case'; built-in cases"),
    ("run-cli-sizes-empty", ["run", "{case}", "--sizes", ","], r"argument --sizes: expected at least one integer"),
    ("run-cli-sizes-text", ["run", "{case}", "--sizes", "ten"], r"argument --sizes: expected comma-separated integers"),
    ("run-cli-seeds-negative", ["run", "{case}", "--seeds", "-1"], r"seeds must be non-negative integers, got -1"),
    ("run-cli-models-empty", ["run", "{case}", "--models", ","], r"argument --models: expected at least one name"),
    ("run-cli-jobs-negative", ["run", "{case}", "--jobs", "-2"], r"jobs must be a positive integer, got -2"),
    ("run-cli-models-fem", ["run", "plate", "--models", "fem-p2"],
     r"models: 'fem-p2' is a FEM reference, and a sweep's models are its DEM models"),
    ("run-cli-size-cannot-fit", ["run", "{case}", "--sizes", "1"], r"elements are larger than the container"),
    ("run-cli-case-syntax-error", ["run", "{tmp}/broken_case.py"],
     r"case file .*broken_case.py' could not be loaded: SyntaxError"),
    ("run-cli-case-not-py", ["run", "{tmp}/case.txt"],
     r"unknown case .*case.txt'.*or give a scene file \(.toml\) or a case file \(.py\)"),
    ("run-cli-out-under-a-file", ["run", "{case}", "--out", "{tmp}/a_file/out"],
     r"cannot create the output folder .*a_file"),
]


@pytest.mark.parametrize("argv, match", [c[1:] for c in CASES_CLI], ids=[c[0] for c in CASES_CLI])
def test_cases_cli_refuses(user_case, tmp_path, argv, match):
    from workbench.cli import main

    (tmp_path / "broken_case.py").write_text("CASE = (\n")
    (tmp_path / "case.txt").write_text("CASE = 1\n")
    (tmp_path / "a_file").write_text("x")
    argv = [a.replace("{case}", str(user_case)).replace("{tmp}", str(tmp_path)) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    rc, err = run_cli(main, argv + ["--quiet"])
    assert rc == 2, err
    assert re.search(match, err), err
    assert "Traceback" not in err
    no_outputs(tmp_path / "out")


def test_failed_point_leaves_no_results_and_keeps_good_points(user_case, tmp_path):
    """One point of a sweep cannot fit: the finished point is cached, no results.csv, no temporary file."""
    out = tmp_path / "out"
    raises_ours(_sweep(user_case, out, sizes=[40, 1], seeds=[1]), r"do not fit")
    no_outputs(out)
    cached = pd.read_csv(out / "cache" / "dem-paper_n40_s1.csv")
    assert np.isfinite(cached.value).all() and (cached.value > 0).all()


def test_no_nan_reaches_a_results_file(user_case, tmp_path):
    """The good path, for contrast: every number written is finite."""
    from workbench.runner import run_sweep

    df = run_sweep(str(user_case), sizes=[40], seeds=[1, 2], out=tmp_path / "out", progress=False)
    assert np.isfinite(df.value).all()
    on_disk = pd.read_csv(tmp_path / "out" / "results.csv")
    assert np.isfinite(on_disk.value).all() and len(on_disk) == 2
    assert json.dumps(on_disk.value.tolist())  # plain floats


# -- electrodes and sweeps (bugs found by this table, fixed in dem.network and workbench.runner) -----------------------
def test_electrode_potential_text_is_named():
    raises_ours(lambda: dem.solve_network(chain(), 1.0, {"a": ([0], "1"), "b": ([3], 0.0)}),
                r"electrode 'a': potential must be a finite number \[V\], got '1'")


def test_electrode_spec_not_a_pair_is_named():
    raises_ours(lambda: dem.solve_network(chain(), 1.0, {"a": [0], "b": ([3], 0.0)}),
                r"electrode 'a'.*\(indices, volts\)")


def test_potentials_not_a_dict_is_named():
    raises_ours(lambda: dem.solve_network(chain(), 1.0, [([0], 1.0), ([3], 0.0)]), r"potentials must be a dict")


def test_electrode_mask_of_wrong_length_refused():
    raises_ours(lambda: dem.solve_network(chain(), 1.0, {"a": (np.array([True, False]), 1.0), "b": ([3], 0.0)}),
                r"mask must have shape \(4,\)")


def test_sweep_empty_sizes_refused(user_case, tmp_path):
    raises_ours(_sweep(user_case, tmp_path / "out", sizes=[]), r"sizes must .*at least one")


def test_sweep_accepts_numpy_integers(user_case, tmp_path):
    df = _sweep(user_case, tmp_path / "out", sizes=list(np.array([40])), seeds=[1])()
    assert len(df) == 1


def test_tmp_cleanup_of_atomic_write(tmp_path):
    """An exception inside an atomic write leaves neither the target nor the temporary file."""
    from common.files import atomic_path

    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(tmp_path / "x.csv") as tmp:
            Path(tmp).write_text("half")
            raise RuntimeError("boom")
    assert os.listdir(tmp_path) == []
