"""Resistor network (paper eqs. 2-10): exact limits, conservation, invariances, backends, bad input."""

import numpy as np
import pytest
import scipy.sparse as sp

from dem import Cylinder, Domain, TransportGraph, build, on_face, solve_network
from dem.surfaces import alpha, paper_surfaces, volume_fraction
from solvers import METHODS, LinearSolver

RHO = 0.73e-6  # 304L, paper table II [ohm m]
ROD = Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)


def chain(n_nodes, shape=1.0):
    pairs = np.stack([np.arange(n_nodes - 1), np.arange(1, n_nodes)], axis=1)
    return TransportGraph(pairs, np.full(n_nodes - 1, shape), np.ones(n_nodes), "hand")


@pytest.fixture(scope="module")
def rod(packed):
    d = packed(ROD, 2000)
    return d, build(d), on_face(d, ROD, "bottom"), on_face(d, ROD, "top")


def test_alpha_table_and_volume_fraction_identity():
    np.testing.assert_allclose(alpha([4, 6, 8, 12, 20]), [10.392, 4.0, 2.598, 1.388, 0.758], atol=6e-4)
    assert alpha(3)[()] == pytest.approx(13.588, abs=1e-3)  # the paper's "13.6 for a corner element"
    assert alpha(5)[()] == pytest.approx((6 * np.sqrt(3) + 4) / 2)
    n = np.arange(3, 21)
    np.testing.assert_allclose(n * alpha(n) * volume_fraction(n), 4 * np.pi, rtol=1e-14)
    assert volume_fraction(6)[()] == pytest.approx(np.pi / 6)  # sphere in its cube
    # below 3 and above 20 neighbours: clamped (documented decision)
    assert alpha(1)[()] == alpha(3)[()] and alpha(35)[()] == alpha(20)[()]


def test_chain_of_equal_resistors_is_series_law():
    g = chain(11, shape=2e-3)
    sol = solve_network(g, RHO, {"a": ([10], 1.0), "b": ([0], 0.0)}, method="direct")
    assert sol.resistance_ohm == pytest.approx(10 * RHO / 2e-3, rel=1e-12)
    np.testing.assert_allclose(sol.potential_V, np.linspace(0, 1, 11), atol=1e-14)


def test_two_resistors_in_parallel():
    g = TransportGraph(np.array([[0, 1], [0, 1]]), np.array([1.0, 3.0]), np.ones(2), "hand")
    sol = solve_network(g, 2.0, {"a": ([0], 1.0), "b": ([1], 0.0)}, method="direct")
    assert sol.resistance_ohm == pytest.approx(1 / (1 / 2.0 + 3 / 2.0), rel=1e-14)


def test_simple_cubic_lattice_surfaces():
    """Equal spheres on a cubic lattice: interior S = 4 r^2 (paper fig. 1), faces n = 5, e = 0.4, f = 2."""
    r = 1e-4
    g = np.arange(5) * 2 * r
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    d = Domain(x, np.full(len(x), r)).with_contacts(0.01)
    p = paper_surfaces(d)
    interior = np.all((x > 0.5 * r) & (x < 7.5 * r), axis=1)
    np.testing.assert_allclose(p["S_m2"][interior], 4 * r**2, rtol=1e-12)
    face = (np.sum((x < 0.5 * r) | (x > 7.5 * r), axis=1) == 1)
    np.testing.assert_allclose(p["e"][face], 0.4, rtol=1e-12)
    np.testing.assert_allclose(p["S_m2"][face], alpha(5)[()] * r**2 / 2, rtol=1e-12)
    corner = (np.sum((x < 0.5 * r) | (x > 7.5 * r), axis=1) == 3)
    np.testing.assert_allclose(p["e"][corner], np.sqrt(3) * 2 / 3, rtol=1e-12)  # 1.15 (paper: "1.2")
    # interior branch resistance rho l / S = rho 2r / 4r^2
    b = build(d)
    both = interior[b.pairs[:, 0]] & interior[b.pairs[:, 1]]
    np.testing.assert_allclose(b.shape_m[both], 2 * r, rtol=1e-12)


def test_charge_conservation_and_kcl(rod):
    d, g, bot, top = rod
    sol = solve_network(g, RHO, {"top": (top, 1.0), "bottom": (bot, 0.0)}, method="direct")
    i_top, i_bot = sol.electrode_current_A["top"], sol.electrode_current_A["bottom"]
    assert abs(i_top + i_bot) <= 1e-10 * abs(i_top)
    assert sol.kcl_residual < 1e-10
    # node balance from branch currents
    net = np.bincount(g.pairs[:, 0], sol.branch_current_A, d.n) - np.bincount(g.pairs[:, 1], sol.branch_current_A,
                                                                              d.n)
    free = np.ones(d.n, bool)
    free[top] = free[bot] = False
    free &= ~sol.floating
    assert np.max(np.abs(net[free])) <= 1e-10 * abs(i_top)


def test_linearity_and_reciprocity(rod):
    d, g, bot, top = rod
    a = solve_network(g, RHO, {"top": (top, 1.0), "bottom": (bot, 0.0)}, method="direct")
    b = solve_network(g, RHO, {"top": (top, 7.5), "bottom": (bot, 0.0)}, method="direct")
    np.testing.assert_allclose(b.branch_current_A, 7.5 * a.branch_current_A, rtol=1e-9,
                               atol=1e-12 * np.abs(a.branch_current_A).max())
    assert b.resistance_ohm == pytest.approx(a.resistance_ohm, rel=1e-12)
    swapped = solve_network(g, RHO, {"bottom": (bot, 1.0), "top": (top, 0.0)}, method="direct")
    assert swapped.resistance_ohm == pytest.approx(a.resistance_ohm, rel=1e-10)


def test_rotation_translation_and_scale(rod):
    d, g, bot, top = rod
    ref = solve_network(g, RHO, {"top": (top, 1.0), "bottom": (bot, 0.0)}, method="direct").resistance_ohm
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    moved = Domain(d.x @ q.T + [0.3, -2.0, 5.0], d.r, d.bonds)
    r_moved = solve_network(build(moved), RHO, {"top": (top, 1.0), "bottom": (bot, 0.0)},
                            method="direct").resistance_ohm
    assert r_moved == pytest.approx(ref, rel=1e-10)
    for s in (1e-3, 1e3):
        scaled = Domain(d.x * s, d.r * s, d.bonds)
        r_s = solve_network(build(scaled), RHO, {"top": (top, 1.0), "bottom": (bot, 0.0)},
                            method="direct").resistance_ohm
        assert r_s == pytest.approx(ref / s, rel=1e-10)
    # resistivity: exact proportionality over 1e-8 .. 1e2 ohm m
    for rho in (1e-8, 1e2):
        r_rho = solve_network(g, rho, {"top": (top, 1.0), "bottom": (bot, 0.0)}, method="direct").resistance_ohm
        assert r_rho == pytest.approx(ref * rho / RHO, rel=1e-10)


@pytest.mark.parametrize("method", METHODS)
def test_every_backend_same_resistance(rod, method):
    d, g, bot, top = rod
    ref = solve_network(g, RHO, {"top": (top, 1.0), "bottom": (bot, 0.0)}, method="direct").resistance_ohm
    sol = solve_network(g, RHO, {"top": (top, 1.0), "bottom": (bot, 0.0)}, method=method, rtol=1e-12)
    assert sol.resistance_ohm == pytest.approx(ref, rel=1e-8)
    assert sol.solve.converged and sol.solve.residual < 1e-11


def test_small_rod_near_theory(rod):
    """CI convergence check: the paper's model at 2000 elements.  Measured +6.1 % (seed 1; seeds 1-3:
    +6.1..+6.8 %, reports/rod); the paper reports 12-16 % at 2000 and 4-6 % at 5000 (table III).
    Band: 0 to +15 %."""
    d, g, bot, top = rod
    sol = solve_network(g, RHO, {"top": (top, 1.0), "bottom": (bot, 0.0)})
    r_th = RHO * (5e-3 - 2 * d.rbar) / (np.pi * 1e-3**2)
    assert 0.0 < sol.resistance_ohm / r_th - 1 < 0.15


def test_floating_cluster_excluded_or_refused():
    g = TransportGraph(np.array([[0, 1], [1, 2], [3, 4]]), np.ones(3), np.ones(5), "hand")
    sol = solve_network(g, 1.0, {"a": ([0], 1.0), "b": ([2], 0.0)}, method="direct")
    assert sol.n_floating == 2 and np.all(np.isnan(sol.potential_V[3:])) and sol.resistance_ohm == 2.0
    assert np.all(sol.branch_current_A[2:] == 0)
    with pytest.raises(ValueError, match="touch no electrode"):
        solve_network(g, 1.0, {"a": ([0], 1.0), "b": ([2], 0.0)}, floating="refuse")


def test_broken_specimen_has_infinite_resistance():
    g = chain(6).without(np.array([False, False, True, False, False]))
    sol = solve_network(g, 1.0, {"a": ([0], 1.0), "b": ([5], 0.0)}, method="direct")
    assert sol.resistance_ohm == float("inf")
    assert np.all(np.isfinite(sol.potential_V)) and sol.electrode_current_A["a"] == pytest.approx(0, abs=1e-15)


@pytest.mark.parametrize("kwargs, match", [
    ({"rho_e": 0.0}, "rho_e must be a finite positive"),
    ({"rho_e": -1.0}, "rho_e must be a finite positive"),
    ({"rho_e": float("nan")}, "rho_e must be a finite positive"),
    ({"potentials": {"a": ([], 1.0), "b": ([2], 0.0)}}, "selects no element"),
    ({"potentials": {"a": ([0, 1], 1.0), "b": ([1], 0.0)}}, "share 1 elements"),
    ({"potentials": {"a": ([0], float("inf")), "b": ([2], 0.0)}},
     r"electrode 'a': potential must be a finite number \[V\], got inf"),
    ({"potentials": {"a": ([0], 1.0), "b": ([9], 0.0)}}, "indices must be integers"),
    ({"potentials": {}}, "at least one electrode"),
    ({"potentials": {"a": ([0], 1.0), "b": ([2], 1.0)}}, "same potential"),
    ({"method": "magic"}, "unknown solver method"),
])
def test_bad_input_refused(kwargs, match):
    args = {"rho_e": 1.0, "potentials": {"a": ([0], 1.0), "b": ([2], 0.0)}, **kwargs}
    with pytest.raises(ValueError, match=match):
        solve_network(chain(3), args.pop("rho_e"), args.pop("potentials"), **args)


@pytest.mark.parametrize("loose", [False, True])
def test_reuse_gives_the_fresh_answer(rod, loose):
    """Re-solving after bonds break with ``reuse=`` (preconditioner and potentials of the previous solution)
    gives the fresh solve's resistance, also when an element has come loose since (restricted
    preconditioner)."""
    d, g, bot, top = rod
    el = {"top": (top, 1.0), "bottom": (bot, 0.0)}
    first = solve_network(g, 1e-6, el, rtol=1e-10)
    alive = np.ones(len(g.pairs), dtype=bool)
    alive[np.random.default_rng(3).choice(len(alive), len(alive) // 200, replace=False)] = False
    if loose:  # cut every bond of one free element
        k = int(first.free[len(first.free) // 2])
        alive &= ~np.any(g.pairs == k, axis=1)
    gi = g.after_breakage(alive)
    fresh = solve_network(gi, 1e-6, el, rtol=1e-10)
    again = solve_network(gi, 1e-6, el, rtol=1e-10, reuse=first)
    assert again.solver is not first.solver and again.solver._M is not None
    assert again.solve.setup_s < 0.2 * first.solve.setup_s  # the preconditioner was not built again
    assert (again.n_floating > first.n_floating) == loose
    assert again.resistance_ohm == pytest.approx(fresh.resistance_ohm, rel=1e-12)
    np.testing.assert_allclose(again.potential_V[again.free], fresh.potential_V[fresh.free], rtol=0, atol=1e-8)


def test_current_drive_on_a_chain_is_ohms_law():
    """A current I into node 10 of a chain of equal resistors, node 0 grounded: V = I R, linear in between,
    and the electrode's current is I; one solve."""
    g = chain(11, shape=2e-3)
    r = 10 * RHO / 2e-3
    sol = solve_network(g, RHO, {"ground": ([0], 0.0)}, currents={"drive": ([10], 0.25)}, method="direct")
    assert sol.electrode_potential_V["drive"] == pytest.approx(0.25 * r, rel=1e-12)
    np.testing.assert_allclose(sol.potential_V, np.linspace(0, 0.25 * r, 11), rtol=1e-12)
    assert sol.electrode_current_A["drive"] == pytest.approx(0.25, rel=1e-12)
    assert sol.electrode_current_A["ground"] == pytest.approx(-0.25, rel=1e-12)
    assert sol.resistance_ohm == pytest.approx(r, rel=1e-12) and sol.driven == ("drive",)
    assert sol.kcl_residual < 1e-12


def test_current_drive_equals_the_voltage_drive_that_gives_that_current(rod, laguerre_rod):
    """An equipotential electrode carrying I is the voltage drive whose current is I: the same field, to the
    solver's tolerance, for the elements touching a face (dem-paper) and for a face itself (dem-laguerre)."""
    from dem import face_electrode

    d, g, bot, top = rod
    ld, lg = laguerre_rod
    for graph, hi, lo in ((g, top, bot), (lg, face_electrode(lg, "top"), face_electrode(lg, "bottom"))):
        volt = solve_network(graph, RHO, {"top": (hi, 1.0), "bottom": (lo, 0.0)}, rtol=1e-13)
        amp = solve_network(graph, RHO, {"bottom": (lo, 0.0)}, currents={"top": (hi, volt.electrode_current_A["top"])},
                            rtol=1e-13)
        assert amp.electrode_potential_V["top"] == pytest.approx(1.0, rel=1e-9)
        np.testing.assert_allclose(amp.potential_V, volt.potential_V, atol=1e-9)
        assert amp.resistance_ohm == pytest.approx(volt.resistance_ohm, rel=1e-9)
        assert amp.kcl_residual < 1e-8


def test_two_current_electrodes_superpose(rod):
    """Two driven electrodes and a ground: the field of both currents is the sum of the fields of each."""
    d, g, bot, top = rod
    mid = np.nonzero(np.abs(d.x[:, 2] - 2.5e-3) < 0.5 * d.rbar)[0]
    both = solve_network(g, RHO, {"g": (bot, 0.0)}, currents={"t": (top, 2.0), "m": (mid, -0.5)}, rtol=1e-13)
    one = solve_network(g, RHO, {"g": (bot, 0.0)}, currents={"t": (top, 2.0), "m": (mid, 0.0)}, rtol=1e-13)
    two = solve_network(g, RHO, {"g": (bot, 0.0)}, currents={"t": (top, 0.0), "m": (mid, -0.5)}, rtol=1e-13)
    scale = np.nanmax(np.abs(both.potential_V))
    np.testing.assert_allclose(both.potential_V, one.potential_V + two.potential_V, atol=1e-9 * scale)
    assert both.electrode_current_A["g"] == pytest.approx(-1.5, rel=1e-9)
    # an electrode carrying no current is an equipotential patch at the field's local potential
    assert np.ptp(one.potential_V[mid]) == 0.0


def test_current_drive_needs_a_return_path_and_one_value_per_electrode(rod):
    d, g, bot, top = rod
    with pytest.raises(ValueError, match="nowhere to return"):
        solve_network(g, RHO, {}, currents={"t": (top, 1.0), "b": (bot, -1.0)})
    with pytest.raises(ValueError, match="both a potential and a current"):
        solve_network(g, RHO, {"t": (top, 1.0), "b": (bot, 0.0)}, currents={"t": (top, 1.0)})
    with pytest.raises(ValueError, match=r"electrode 't': current must be a finite number \[A\], got"):
        solve_network(g, RHO, {"b": (bot, 0.0)}, currents={"t": (top, float("nan"))})


def test_reuse_with_a_current_drive(rod):
    d, g, bot, top = rod
    a = solve_network(g, RHO, {"b": (bot, 0.0)}, currents={"t": (top, 1.0)})
    b = solve_network(g, RHO, {"b": (bot, 0.0)}, currents={"t": (top, 3.0)}, reuse=a)
    np.testing.assert_allclose(b.potential_V, 3 * a.potential_V, rtol=1e-8)


def test_ac_cg_needs_an_m_matrix_and_is_deterministic(rod):
    """The approximate Cholesky preconditioner (ac-cg) takes the networks' diagonally dominant M-matrices only,
    refuses another SPD matrix by name, and gives the same digits twice (its random elimination is seeded)."""
    import scipy.sparse as sp

    from dem.network import reduce_network
    from solvers import LinearSolver, is_sddm

    d, g, bot, top = rod
    rs = reduce_network(g, RHO, {"top": (top, 1.0), "bottom": (bot, 0.0)})
    assert is_sddm(rs.Kff)
    x1 = LinearSolver(rs.Kff, method="ac-cg", rtol=1e-8).solve(rs.rhs).x
    x2 = LinearSolver(rs.Kff, method="ac-cg", rtol=1e-8).solve(rs.rhs).x
    np.testing.assert_array_equal(x1, x2)
    spd = sp.csr_matrix(np.array([[2.0, 0.5], [0.5, 2.0]]))  # positive definite, positive off-diagonal
    assert not is_sddm(spd) and not is_sddm(sp.csr_matrix(np.array([[1.0, -2.0], [-2.0, 5.0]])))
    with pytest.raises(ValueError, match="ac-cg needs a symmetric diagonally dominant M-matrix"):
        LinearSolver(spd, method="ac-cg")


@pytest.mark.parametrize("parallel", [False, True])
def test_the_assembly_and_the_clusters_are_scipys(parallel):
    """``Kff`` is assembled without scipy's COO sort and the clusters found by union-find (both for speed,
    ``make bench``): the same matrix to the last bit (parallel branches, summed, included) and the same labels
    as scipy's conversion and ``connected_components``, on a random graph of many clusters."""
    from scipy.sparse.csgraph import connected_components

    from dem.network.assembly import reduced_matrix
    from dem.network.clusters import clusters

    rng = np.random.default_rng(4)
    nu, m = 400, 500
    a_p, a_q = rng.integers(0, nu, m), rng.integers(0, nu, m)
    keep = a_p != a_q
    if not parallel:  # one branch per pair of unknowns
        _, first = np.unique(np.sort(np.stack([a_p, a_q], 1), axis=1), axis=0, return_index=True)
        keep &= np.isin(np.arange(m), first)
    a_p, a_q = a_p[keep], a_q[keep]
    c, diag = rng.random(len(a_p)), 2 + rng.random(nu)
    K = reduced_matrix(nu, a_p, a_q, c, diag)
    ref = sp.csr_matrix((np.concatenate([-c, -c, diag]), (np.concatenate([a_p, a_q, np.arange(nu)]),
                                                          np.concatenate([a_q, a_p, np.arange(nu)]))), shape=(nu, nu))
    assert np.array_equal(K.indptr, ref.indptr) and np.array_equal(K.indices, ref.indices)
    assert np.array_equal(K.data, ref.data)
    n_comp, label = connected_components(sp.csr_matrix((np.ones(len(a_p)), (a_p, a_q)), shape=(nu, nu)),
                                         directed=False)
    ours = clusters(nu, a_p, a_q)
    assert n_comp > 20 and np.array_equal(ours, label)


def test_the_branch_sums_are_numpys():
    """The diagonal and the imposed potentials' share of the right-hand side come from one compiled pass
    (``dem.network.assembly.branch_sums``): the same bits as the bincounts they replaced, over branches between two
    unknowns, with one end imposed (-1) on either side, and with both ends the same unknown (left out); and
    ``Kff`` leaves out the branches that are not between two distinct unknowns."""
    from dem.network.assembly import branch_sums, reduced_matrix

    rng = np.random.default_rng(8)
    nu, m = 300, 2000
    a_p, a_q = rng.integers(0, nu, m), rng.integers(0, nu, m)
    a_p[rng.random(m) < 0.2] = -1  # an end at an imposed potential
    a_q[rng.random(m) < 0.2] = -1
    a_p[:40] = a_q[:40] = np.arange(40)  # a branch from an unknown to itself
    c, v_p, v_q = rng.random(m), rng.normal(size=m), rng.normal(size=m)
    both = (a_p >= 0) & (a_q >= 0) & (a_p != a_q)
    one_p, one_q = (a_p >= 0) & (a_q < 0), (a_q >= 0) & (a_p < 0)
    diag = np.zeros(nu)
    diag += np.bincount(a_p[both], c[both], nu) + np.bincount(a_q[both], c[both], nu)
    diag += np.bincount(a_p[one_p], c[one_p], nu) + np.bincount(a_q[one_q], c[one_q], nu)
    src = np.bincount(a_p[one_p], c[one_p] * v_q[one_p], nu) + np.bincount(a_q[one_q], c[one_q] * v_p[one_q], nu)
    ours, our_src, n_both = branch_sums(nu, a_p, a_q, c, v_p, v_q)
    assert n_both == both.sum() and one_p.sum() > 100 and one_q.sum() > 100
    assert np.array_equal(ours, diag) and np.array_equal(our_src, src)
    a, b = reduced_matrix(nu, a_p, a_q, c, diag), reduced_matrix(nu, a_p[both], a_q[both], c[both], diag)
    assert np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
    assert np.array_equal(a.data, b.data)


def test_solver_tolerances_are_refused_by_name():
    K = sp.identity(3, format="csr")
    for rtol in (0.0, 1.0, "1e-8", True, float("nan")):
        with pytest.raises(ValueError, match=r"rtol \(relative residual tolerance\) must be a number in \(0, 1\)"):
            LinearSolver(K, "cg", rtol=rtol)
    with pytest.raises(ValueError, match=r"maxiter .* must be an integer >= 1 \[-\], got 2.5"):
        LinearSolver(K, "cg", maxiter=2.5)
    assert LinearSolver(K, "cg", rtol=np.float32(1e-6), maxiter=np.int64(10)).maxiter == 10


def test_a_solve_runs_on_one_blas_thread_and_gives_the_threads_back():
    """Inside the solvers' block every BLAS has one thread (nested blocks too); after it, the threads the
    caller had; where the BLAS had one thread already, it is left alone."""
    from threadpoolctl import threadpool_info, threadpool_limits

    import solvers

    def blas():
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    with threadpool_limits(limits=2, user_api="blas"):
        before = blas()
        with solvers._one_blas_thread():
            assert set(blas()) == {1}
            with solvers._one_blas_thread():
                assert set(blas()) == {1}
            assert set(blas()) == {1}
        assert blas() == before
    with threadpool_limits(limits=1, user_api="blas"), solvers._one_blas_thread():
        assert set(blas()) == {1}
    K = sp.diags(np.full(5, 2.0)) - sp.eye(5, k=1) - sp.eye(5, k=-1)
    x = LinearSolver(K, method="direct").solve(np.ones(5)).x
    np.testing.assert_allclose(K @ x, np.ones(5), rtol=1e-12)


def _block_spd(nb=40, b=6, seed=3):
    """A block-sparse SPD matrix whose diagonal blocks couple their unknowns strongly (as a beam network's
    translations and rotations): a chain of nb nodes, b unknowns each."""
    rng = np.random.default_rng(seed)
    blocks = []
    for _ in range(nb - 1):
        g = rng.normal(size=(2 * b, b))
        blocks.append(g @ g.T)  # an element between two nodes: (2b, 2b), rank b, positive semi-definite
    K = sp.lil_matrix((nb * b, nb * b))
    for i, ke in enumerate(blocks):
        sl = slice(i * b, (i + 2) * b)
        K[sl, sl] = K[sl, sl].toarray() + ke
    K = K + sp.identity(nb * b) * 1e-2  # anchored
    return sp.csr_matrix(K)


def test_block_jacobi_cg_solves_as_the_factorisation_does_and_refuses_what_it_cannot_invert():
    """``jacobi-cg`` with ``blocksize``: the diagonal blocks inverted, the products in block storage; the answer is
    the direct one to the tolerance, from CSR or from BSR given as it is."""
    K = _block_spd()
    b = np.random.default_rng(0).normal(size=K.shape[0])
    exact = LinearSolver(K, "direct").solve(b).x
    for given in (K, K.tobsr(blocksize=(6, 6))):
        s = LinearSolver(given, "jacobi-cg", rtol=1e-10, maxiter=5000, blocksize=6)
        assert s.K.format == "bsr" and s.K.blocksize == (6, 6)
        r = s.solve(b)
        assert r.converged and r.residual <= 1e-9
        np.testing.assert_allclose(r.x, exact, rtol=0, atol=1e-6 * np.abs(exact).max())
    bsr = K.tobsr(blocksize=(6, 6))
    assert LinearSolver(bsr, "jacobi-cg", blocksize=6).K is bsr  # no copy per solver
    # the preconditioner is the inverse of the block diagonal: applied to K's diagonal blocks, the identity
    M = LinearSolver(K, "jacobi-cg", blocksize=6)._M
    D = sp.block_diag([K[i:i + 6, i:i + 6].toarray() for i in range(0, K.shape[0], 6)])
    np.testing.assert_allclose((M @ D).toarray(), np.eye(K.shape[0]), atol=1e-10)
    with pytest.raises(ValueError, match="blocksize > 1 is for method 'jacobi-cg' only"):
        LinearSolver(K, "amg-cg", blocksize=6)
    with pytest.raises(ValueError, match="size is a multiple of it"):
        LinearSolver(K, "jacobi-cg", blocksize=7)
    with pytest.raises(ValueError, match=r"blocksize \(of the block Jacobi preconditioner\) must be an integer >= 1"):
        LinearSolver(K, "jacobi-cg", blocksize=0)
    bad = K.tolil()
    bad[0, 0] = -1.0
    with pytest.raises(ValueError, match="diagonal 6 x 6 block that is not positive definite"):
        LinearSolver(bad.tocsr(), "jacobi-cg", blocksize=6)
