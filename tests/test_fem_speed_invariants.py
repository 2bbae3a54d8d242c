"""The FEM reference's fast paths give the numbers of the plain ones (issue 39): no wall time is checked here.

- ``fem_reference.assembly.Forms`` (the coupled solve's repeated assembly: reference gradients, ``J^-1 J^-T`` per
  quadrature point, one dense product, a fixed CSR pattern) against scikit-fem's ``BilinearForm`` /
  ``LinearForm`` and ``Basis.interpolate``, on curved P2 and on P1, with weights that vary per quadrature point;
  ``Reducer`` against ``P^T K P``.
- ``p1_coarse``: the P1 functions inside the P2 space (a linear field is reproduced exactly, imposed DOFs and
  lumped electrodes included); ``amg-cg`` with that coarse space (p-multigrid) reaches the direct solution.
- The coupled solve through these paths keeps its energy balance and matches the constant-property solve when
  the properties are constant (closed-form physics is in test_fem_coupled.py).
"""

import numpy as np
import pytest
import scipy.sparse as sp
from skfem import Basis, BilinearForm, ElementTetP1, ElementTetP2, LinearForm
from skfem.helpers import dot, grad

from common.thermal import ROOM_TEMPERATURE_K, Drive, Stepping
from fem_reference import load_mesh, solve_conduction, solve_coupled, solve_heat
from fem_reference.assembly import Forms, Reducer, p1_coarse
from fem_reference.conduction import Electrodes, drive
from geometry import MM, notch, rod
from materials import STEEL_304L, STEEL_304L_RHO_T
from solvers import LinearSolver


@BilinearForm
def _lap(u, v, w):
    return w["k"] * dot(grad(u), grad(v))


@BilinearForm
def _mass(u, v, w):
    return w["k"] * u * v


@LinearForm
def _load(v, w):
    return w["k"] * v


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    d = tmp_path_factory.mktemp("m")
    return {2: load_mesh(rod().mesh(0.6 * MM, order=2, path=d / "rod2.msh")),
            1: load_mesh(rod().mesh(0.6 * MM, order=1, path=d / "rod1.msh"))}


@pytest.mark.parametrize("order", [1, 2])
def test_forms_equal_scikit_fem(meshes, order):
    """Weighted Laplacian, mass, load, values and gradients at the quadrature points: scikit-fem's to round-off
    (measured 4e-16 of the largest entry)."""
    fem = meshes[order]
    basis = Basis(fem.mesh, ElementTetP2() if order == 2 else ElementTetP1())
    forms = Forms(basis)
    rng = np.random.default_rng(1)
    k = 1.0 + rng.random(np.asarray(basis.dx).shape)
    for mine, theirs in ((forms.laplace(k), _lap.assemble(basis, k=k)), (forms.mass(k), _mass.assemble(basis, k=k))):
        assert forms.of(mine)
        assert abs(mine - theirs).max() <= 1e-13 * abs(theirs).max()
    q = _load.assemble(basis, k=k)
    assert np.abs(forms.load(k) - q).max() <= 1e-13 * np.abs(q).max()
    u = rng.random(basis.N)
    f = basis.interpolate(u)
    assert np.abs(forms.values(u) - np.asarray(f)).max() <= 1e-13
    g = forms.gradient(u)
    assert np.abs(g - f.grad).max() <= 1e-13 * np.abs(f.grad).max()
    assert np.allclose(forms.grad_squared(u), (f.grad ** 2).sum(axis=0), rtol=1e-12, atol=0)
    A, B = forms.laplace(k), forms.mass(k)
    C = forms.combine((2.0, A), (-0.5, B))
    assert abs(C - (2.0 * A - 0.5 * B)).max() <= 1e-13 * abs(C).max()
    with pytest.raises(ValueError, match="not of this pattern"):
        forms.combine((1.0, A.tocsr().copy() * 1.0))


def test_reducer_equals_sparse_products(meshes):
    """``P^T K P`` for the electrodes' map (free DOFs and a current-driven electrode lumped into one unknown)."""
    fem = meshes[2]
    basis = Basis(fem.mesh, ElementTetP2())
    forms = Forms(basis)
    spec, driven = drive({"bottom": ("bottom", 0.0)}, {"top": ("top", 3.0)})
    el = Electrodes(fem, basis, spec, driven)
    K = forms.laplace(np.full(np.asarray(basis.dx).shape, 2.0))
    Kr, rhs = el.system(K, Reducer(forms, el.P))
    Kr0, rhs0 = el.system(sp.csr_matrix(K))
    assert abs(Kr - Kr0).max() <= 1e-14 * abs(Kr0).max()
    assert np.array_equal(rhs, rhs0)


def test_p1_coarse_reproduces_linear_fields(meshes, tmp_path):
    """A linear field on the vertices, prolonged, is its P2 interpolant at every DOF (the notch: plane faces, so the
    edge nodes are the edges' midpoints); with electrodes, imposed DOFs drop out and a lumped electrode is one
    coarse unknown.  A P1 basis has no coarse space of this kind."""
    fem = load_mesh(notch().mesh(0.5e-3, order=2, path=tmp_path / "notch.msh"))
    basis = Basis(fem.mesh, ElementTetP2())
    x = np.asarray(basis.doflocs)
    field = 1.0 + 3.0 * x[0] - 2.0 * x[1] + 0.5 * x[2]
    vertex = np.unique(np.asarray(basis.element_dofs)[:4])
    Pid = p1_coarse(basis, sp.identity(basis.N, format="csr"))
    assert Pid.shape == (basis.N, len(vertex))
    assert np.abs(Pid @ field[vertex] - field).max() <= 1e-12 * np.abs(field).max()
    spec, driven = drive({"left": ("left", 0.0)}, {"right": ("right", 3.0)})
    el = Electrodes(fem, basis, spec, driven)
    Pc = p1_coarse(basis, el.P)
    lumped = el.P.shape[1] - 1
    held = np.setdiff1d(vertex, np.concatenate([el.dofs["left"], el.dofs["right"]]))
    assert Pc.shape == (el.P.shape[1], len(held) + 1)
    assert Pc[lumped].nnz == 1 and Pc[lumped].data[0] == 1.0
    assert p1_coarse(Basis(meshes[1].mesh, ElementTetP1()), sp.identity(meshes[1].mesh.p.shape[1])) is None


def test_p_multigrid_matches_direct(meshes):
    """amg-cg with the P1 coarse space reaches the factorisation's solution (rtol 1e-10), in fewer iterations
    than smoothed aggregation alone."""
    fem = meshes[2]
    basis = Basis(fem.mesh, ElementTetP2())
    spec, driven = drive({"top": ("top", 1.0), "bottom": ("bottom", 0.0)}, None)
    el = Electrodes(fem, basis, spec, driven)
    K, b = el.system(Forms(basis).laplace(np.full(np.asarray(basis.dx).shape, 1 / STEEL_304L.rho_e)))
    exact = LinearSolver(K, "direct").solve(b).x
    pmg = LinearSolver(K, "amg-cg", rtol=1e-10, coarse=p1_coarse(basis, el.P)).solve(b)
    sa = LinearSolver(K, "amg-cg", rtol=1e-10).solve(b)
    assert pmg.converged and np.abs(pmg.x - exact).max() <= 1e-8 * np.abs(exact).max()
    assert pmg.iterations < sa.iterations
    with pytest.raises(ValueError, match="prolongation"):
        LinearSolver(K, "amg-cg", coarse=sp.identity(K.shape[0] + 1, format="csr"))


def test_coupled_fast_paths_keep_the_physics(tmp_path):
    """On the notch (curved P2, above the direct threshold: AMG with the P1 coarse space): rho_e(T) balances its
    energy to the solver tolerance; with constant properties the coupled solve is conduction + heat."""
    path = notch().mesh(0.25e-3, order=2, path=tmp_path / "notch.msh")
    pot = {"left": ("left", 0.0), "right": ("right", 1.0)}
    stepping = Stepping(t_end_s=0.004, dt_s=1e-3)
    hot = solve_coupled(path, STEEL_304L_RHO_T, Drive(pot), stepping=stepping, order=2, method="amg-cg")
    assert abs(hot.energy_imbalance) < 1e-8
    assert hot.rise_K.max() > 10.0
    frozen = STEEL_304L_RHO_T.at(ROOM_TEMPERATURE_K)
    const = solve_coupled(path, frozen, Drive(pot), stepping=stepping, order=2, method="amg-cg")
    cond = solve_conduction(path, frozen.rho_e, pot, order=2, method="amg-cg")
    heat = solve_heat(cond, frozen, t_end_s=0.004, dt_s=1e-3, method="amg-cg")
    assert np.abs(const.rise_K - heat.rise_K).max() <= 1e-8 * heat.rise_K.max()
    assert const.resistance_ohm[-1] == pytest.approx(cond.resistance_ohm, rel=1e-9)


def test_probes_across_a_hole(tmp_path):
    """A line across the plate's hole, curved P2: NaN inside the hole (beyond the curved wall's chordal error) and
    elsewhere the value of a linear field, which P2 holds exactly: the bounded search finds every cell."""
    from fem_reference import field_values, point_values
    from geometry import plate

    fem = load_mesh(plate().mesh(2 * MM, order=2, path=tmp_path / "plate.msh"))
    basis = Basis(fem.mesh, ElementTetP2())
    x = np.asarray(basis.doflocs)
    u = 2.0 + x[0] - 3.0 * x[1] + 0.5 * x[2]
    s = np.linspace(0.0, 22 * MM, 221)
    pts = np.stack([s, np.full_like(s, 11 * MM), np.full_like(s, 2.5 * MM)], axis=1)
    v = point_values(basis, u, pts, outside="nan")
    r = np.abs(s - 11 * MM)
    assert np.all(np.isnan(v[r < 2.9 * MM])) and np.all(np.isfinite(v[r > 3.1 * MM]))
    ok = np.isfinite(v)
    exact = 2.0 + pts[ok, 0] - 3.0 * pts[ok, 1] + 0.5 * pts[ok, 2]
    assert np.abs(v[ok] - exact).max() <= 1e-9
    with pytest.raises(ValueError, match="outside the mesh"):
        point_values(basis, u, pts)
    # several fields at once (the points located once): each one's point_values, NaN in the hole alike
    both = field_values(basis, {"u": u, "w": 3.0 * u - x[2]}, pts, outside="nan")
    np.testing.assert_array_equal(both["u"], v)
    np.testing.assert_array_equal(both["w"], point_values(basis, 3.0 * u - x[2], pts, outside="nan"))
    with pytest.raises(ValueError, match="outside the mesh"):
        field_values(basis, {"u": u}, pts)
