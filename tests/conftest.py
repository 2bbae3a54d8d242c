"""Shared fixtures: the paper's solids as containers, and packings made once per test process.

``packed(container, n, seed)`` returns a bonded domain and keeps it for the session (each xdist worker has its
own), so that the files that need the same packing (the 2000-element rod of the network and packing tests,
the 1000-element rod and box of the tessellation and face-electrode tests, ...) pack it once.  A cached domain
is shared: take copies before changing its arrays.  ``case_points`` runs a case's own ``run_point`` over sizes
and seeds into one frame, as the runner would.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import dem
from common.thermal import ROOM_TEMPERATURE_K

MM = 1e-3
#: the paper's rod (section 3.1): r = 1 mm, l = 5 mm along z from the origin
ROD = dem.Cylinder((0, 0, 0), (0, 0, 1), 1 * MM, 5 * MM)
#: a 4 x 1 x 1 mm bar along x
BAR = dem.Box((0, 0, 0), (4 * MM, 1 * MM, 1 * MM))

def _key(container) -> str:
    return repr(container)

@pytest.fixture(scope="session")
def packed():
    """``packed(container, n, seed=1, gap=0.0, bonded=True, **pack_kw) -> dem.Domain``, cached."""
    cache: dict = {}

    def get(container, n: int, seed: int = 1, gap: float = dem.DEFAULT_GAP, bonded: bool = True, **kw):
        key = (_key(container), n, seed, gap, bonded, tuple(sorted(kw.items())))
        if key not in cache:
            d = dem.pack(container, n=n, seed=seed, **kw)
            cache[key] = d.with_contacts(gap) if bonded else d
        return cache[key]

    return get

@pytest.fixture(scope="session")
def built(packed):
    """``built(container, n, seed=1, model="dem-paper") -> (domain, graph)``, cached like :func:`packed`."""
    cache: dict = {}

    def get(container, n: int, seed: int = 1, model: str = "dem-paper"):
        key = (_key(container), n, seed, model)
        if key not in cache:
            d = packed(container, n, seed)
            cache[key] = d, dem.build(d, model, container)
        return cache[key]

    return get


@pytest.fixture(scope="session")
def laguerre_bar(built):
    """The 4 x 1 x 1 mm bar, 1000 elements (seed 1), dem-laguerre: ``(domain, graph)``."""
    return built(BAR, 1000, model="dem-laguerre")


@pytest.fixture(scope="session")
def laguerre_rod(built):
    """The paper's rod, 1000 elements (seed 1), dem-laguerre: ``(domain, graph)``."""
    return built(ROD, 1000, model="dem-laguerre")


def cube_surface(lo, hi, dent=0.0):
    """A closed TriangleMesh of the box lo..hi, each face split into 4 triangles about its centre and labelled
    with the Box's face names; ``dent`` [m] pushes the centre of the top face (zmax) inwards: a non-convex
    solid of volume ``box - area(top) dent / 3``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corners = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    v = list(lo + corners * (hi - lo))
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    names = ("zmin", "zmax", "ymin", "ymax", "xmin", "xmax")
    tri, labels = [], []
    for q, f in enumerate(faces):
        c = np.mean([v[k] for k in f], axis=0)
        if q == 1:
            c = c - np.array([0, 0, dent])
        v.append(c)
        ci = len(v) - 1
        tri += [(f[k], f[(k + 1) % 4], ci) for k in range(4)]
        labels += [q] * 4
    return dem.TriangleMesh(np.array(v), np.array(tri), np.array(labels), dict(enumerate(names)))


@pytest.fixture(scope="session")
def cube_mesh():
    """``cube_mesh(lo, hi, dent=0.0)``: :func:`cube_surface`."""
    return cube_surface


@pytest.fixture(scope="session")
def solved_rod(packed):
    """The paper's rod, 400 elements (seed 3), dem-paper, 1 V across its ends, solved exactly (direct)."""
    d = packed(ROD, 400, seed=3)
    g = dem.build(d)
    top, bottom = dem.on_face(d, ROD, "top"), dem.on_face(d, ROD, "bottom")
    sol = dem.solve_network(g, 0.73e-6, {"top": (top, 1.0), "bottom": (bottom, 0.0)}, method="direct")
    return {"d": d, "g": g, "sol": sol, "top": top, "bottom": bottom, "VI": 1.0 * sol.electrode_current_A["top"],
            "fixed": {"top": (top, ROOM_TEMPERATURE_K), "bottom": (bottom, ROOM_TEMPERATURE_K)}}

@pytest.fixture(scope="session")
def case_points():
    """``case_points(case, model, sizes, seeds) -> DataFrame``: ``case.run_point`` at every (size, seed), with
    ``n_target`` and ``seed`` columns, as the runner assembles them."""

    def run(case, model: str, sizes, seeds=(1, 2, 3)) -> pd.DataFrame:
        frames = []
        for n in sizes:
            for s in seeds:
                df = pd.DataFrame(case.run_point(model, n, s))
                frames.append(df.assign(n_target=n, seed=s, model=model))
        return pd.concat(frames, ignore_index=True)

    return run

def per_seed(df: pd.DataFrame, quantity: str, n: int, col: str = "rel_error") -> np.ndarray:
    """One value per seed (sorted by seed) of ``quantity`` at size ``n``."""
    d = df[(df.quantity == quantity) & (df.n_target == n)].sort_values("seed")
    return d[col].to_numpy(dtype=float)

@pytest.fixture(scope="session")
def seeds_of():
    """``seeds_of(df, quantity, n, col="rel_error")``: one value per seed."""
    return per_seed


#: a copper bar's scene file (4 mm x 1 mm x 1 mm unless ``length``, a potential drop end to end); ``extra``:
#: more sections (``[measure]``, ``[sweep]``, ``[fem]``)
BAR_SCENE = """\
name = "{name}"
[material]
name = "copper"
rho_e = 1.7e-8
rho_c = 8960.0
c = 385.0
lam = 400.0
[solid]
add = [{{box = {{corner_m = [0, 0, 0], size_m = [{length}, 1e-3, 1e-3]}}}}]
[solid.faces]
a = {{x_m = 0.0}}
b = {{x_m = {length}}}
[electrodes]
a = {{face = "a", potential_V = 0.01}}
b = {{face = "b", potential_V = 0.0}}
"""


@pytest.fixture
def bar_scene(tmp_path):
    """``bar_scene(name, extra, length="4e-3")``: the path of a :data:`BAR_SCENE` file in ``tmp_path``."""
    def write(name: str = "bar", extra: str = "", length: str = "4e-3"):
        path = tmp_path / f"{name}.toml"
        path.write_text(BAR_SCENE.format(name=name, length=length) + extra)
        return path

    return write
