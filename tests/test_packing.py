"""Packing generator (paper section 2.1): inside, density, coordination, reproducibility, files, bad input."""

import numpy as np
import pytest

from dem import Box, Cylinder, Difference, Domain, mean_radius, pack, quality
from dem.contacts import detect_contacts

ROD = Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3)


@pytest.fixture(scope="module")
def rod2000(packed):
    d = packed(ROD, 2000)
    return d, quality(d, ROD, samples=100_000)


def test_inside_tests_match_analytic_shapes():
    rng = np.random.default_rng(0)
    p = rng.uniform(-2e-3, 6e-3, (5000, 3))
    rho = np.hypot(p[:, 0], p[:, 1])
    inside = (rho < 1e-3) & (p[:, 2] > 0) & (p[:, 2] < 5e-3)
    assert np.array_equal(ROD.sdf(p) < 0, inside)
    # exact distance inside: min of radial and axial distances
    exact = np.minimum.reduce([1e-3 - rho, p[:, 2], 5e-3 - p[:, 2]])
    np.testing.assert_allclose(ROD.sdf(p)[inside], -exact[inside], atol=1e-15)
    box = Box((0, 0, 0), (1, 2, 3))
    hole = Cylinder((0.5, 1, -1), (0, 0, 1), 0.25, 5)
    with pytest.raises(ValueError, match="volume_m3 is required"):
        Difference(box, [hole])  # the hole pokes out: its volume is not the volume removed
    plate = Difference(box, [hole], volume_m3=6 - np.pi * 0.25**2 * 3)
    inner = Difference(box, [Box((0.1, 0.1, 0.1), (0.2, 0.2, 0.2))])
    assert inner.volume == pytest.approx(6 - 1e-3)
    q = np.array([[0.5, 1.0, 1.0], [0.9, 1.0, 1.0], [0.5, 0.3, 1.5]])
    np.testing.assert_allclose(plate.sdf(q), [0.25, -0.1, -0.3], atol=1e-15)


def test_all_elements_inside_and_mean_radius_from_eq1(rod2000):
    d, q = rod2000
    assert np.all(ROD.sdf(d.x) + d.r <= 1e-15)
    assert q["all_inside"]
    assert d.meta["packing"]["rbar_m"] == pytest.approx(mean_radius(ROD.volume, 2000))
    assert d.meta["packing"]["rbar_m"] == pytest.approx(106e-6, rel=0.01)  # paper table III: 106 um
    rbar = d.meta["packing"]["rbar_m"]
    assert d.r.min() >= 0.875 * rbar and d.r.max() <= 1.125 * rbar


def test_density_and_coordination_bands(rod2000):
    """Measured at 2000 elements, seeds 1-3: fraction ~0.637, core ~0.67, coordination 6.5-6.6 in 0-11
    (paper fig. 2: mean 6.7 in 2-11), 0-2 rattlers (no contact), e < 0.4 for 54 % (paper: 67 %)."""
    _, q = rod2000
    assert 0.62 <= q["fraction"] <= 0.65
    assert 0.63 <= q["fraction_core"] <= 0.69
    assert 6.2 <= q["coordination_mean"] <= 7.0
    assert q["coordination_max"] <= 12
    assert q["overlap_mean_rbar"] < 0.05 and q["overlap_max_rbar"] < 0.4
    assert q["eccentricity_below_0.4"] > 0.45 and q["eccentricity_above_1.2"] < 0.02
    assert q["isolated_elements"] <= 4  # 0.2 % of 2000
    assert q["largest_component"] >= 2000 - q["isolated_elements"] - 2


def test_seed_reproducible_and_seeds_differ():
    a = pack(ROD, n=300, seed=7)
    b = pack(ROD, n=300, seed=7)
    c = pack(ROD, n=300, seed=8)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.r, b.r)
    assert not np.allclose(a.x, c.x)


def _sphere_mesh():
    from scipy.spatial import ConvexHull

    from dem.surface import TriangleMesh, orient_outward

    p = np.random.default_rng(2).normal(size=(400, 3))
    p *= 1e-3 / np.linalg.norm(p, axis=1, keepdims=True)
    return TriangleMesh(p, orient_outward(p, ConvexHull(p).simplices))


@pytest.mark.parametrize("solid", ["rod", "box minus cylinder", "triangle mesh"])
def test_the_packing_is_the_same_on_one_thread_and_on_several(monkeypatch, solid):
    """The pair forces and the Verlet list run on several threads above TEAM_MIN_ELEMENTS per thread, each
    thread on a share of the elements whose cut follows the load; a row of the list that overflows ROW_CAP is
    scanned again.  None of it may change a bit of the packing (the quench is chaotic: a last-bit difference
    would grow to per-cent differences in the positions)."""
    from dem.packing import team, verlet

    container = {"rod": ROD,
                 "box minus cylinder": Difference(Box((0, 0, 0), (2e-3, 2e-3, 1e-3)),
                                                  [Cylinder((1e-3, 1e-3, 0.2e-3), (0, 0, 1), 0.4e-3, 0.6e-3)]),
                 "triangle mesh": _sphere_mesh()}[solid]
    monkeypatch.setattr(team, "threads", lambda: 1)
    one = pack(container, n=1500, seed=5)
    monkeypatch.setattr(team, "threads", lambda: 3)
    monkeypatch.setattr(team, "TEAM_MIN_ELEMENTS", 100)
    monkeypatch.setattr(verlet, "ROW_CAP", 3)  # most rows overflow: the second scan
    several = pack(container, n=1500, seed=5)
    assert one.meta["packing"]["iterations"] == several.meta["packing"]["iterations"]
    assert np.array_equal(one.x, several.x) and np.array_equal(one.r, several.r)
    assert one.meta["packing"]["energy_per_element"] == several.meta["packing"]["energy_per_element"]


def test_count_from_mean_radius():
    box = Box((0, 0, 0), (1e-3, 1e-3, 1e-3))
    d = pack(box, rbar=0.1e-3, seed=1)
    assert d.n == round(0.63 * 1e-9 / (4 / 3 * np.pi * 1e-12))


def test_save_load_round_trip(tmp_path, rod2000):
    d, _ = rod2000
    d.save(tmp_path / "d.npz")
    e = Domain.load(tmp_path / "d.npz")
    assert np.array_equal(d.x, e.x) and np.array_equal(d.r, e.r) and np.array_equal(d.bonds, e.bonds)
    assert e.meta["packing"] == d.meta["packing"]
    d.export_vtp(tmp_path / "d.vtp", point_data={"z": d.x[:, 2]}, bonds_path=tmp_path / "b.vtp")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.vtp", "d.npz", "d.vtp"]  # no temporary left


def test_vtp_reads_back_bit_for_bit(tmp_path):
    """The ParaView files, read back by VTK's reader (ParaView's): the same points, vertices, bonds and arrays,
    bit for bit (flags as 0/1)."""
    import pyvista as pv

    d = pack(ROD, n=200, seed=1).with_contacts()
    broken = np.arange(len(d.bonds)) % 7 == 0
    d.export_vtp(tmp_path / "d.vtp", point_data={"potential_V": d.x[:, 2] / 5e-3},
                 bonds_path=tmp_path / "b.vtp", bond_data={"length": d.bond_length(), "broken": broken})
    m = pv.read(tmp_path / "d.vtp")
    assert m.n_points == d.n and m.n_verts == d.n
    np.testing.assert_array_equal(m.points, d.x)
    np.testing.assert_array_equal(m["radius"], d.r)
    np.testing.assert_array_equal(m["potential_V"], d.x[:, 2] / 5e-3)
    np.testing.assert_array_equal(m["neighbours"], d.neighbour_count())
    b = pv.read(tmp_path / "b.vtp")
    assert b.n_cells == len(d.bonds)
    np.testing.assert_array_equal(b.lines.reshape(-1, 3)[:, 1:], d.bonds)
    np.testing.assert_array_equal(b["length"], d.bond_length())
    np.testing.assert_array_equal(b["broken"], broken.astype(np.uint8))



def test_contact_rule():
    x = np.array([[0, 0, 0], [2.0, 0, 0], [4.05, 0, 0], [6.2, 0, 0]])
    r = np.ones(4)
    assert detect_contacts(x, r, gap=0.0).tolist() == [[0, 1]]
    assert detect_contacts(x, r, gap=0.03).tolist() == [[0, 1], [1, 2]]


@pytest.mark.parametrize("kwargs, match", [
    ({"n": 0}, r"n must be an integer >= 1 \[-\], got 0"),
    ({"n": -5}, r"n must be an integer >= 1 \[-\], got -5"),
    ({"n": 2.5}, r"n must be an integer >= 1 \[-\], got 2.5"),
    ({"n": True}, r"n must be an integer >= 1 \[-\], got True"),
    ({"rbar": -1.0}, r"rbar must be a finite number > 0 \[m\], got -1.0"),
    ({"rbar": "1e-4"}, r"rbar must be a finite number > 0 \[m\], got '1e-4'"),
    ({"rbar": 1.0}, "too large"),
    ({"n": 10, "rbar": 1e-4}, "exactly one of"),
    ({"n": 10, "dispersion": 1.0}, r"dispersion must be a number in \[0, 1\) \[-\]"),
    ({"n": 10, "dispersion": -0.1}, r"dispersion must be a number in \[0, 1\) \[-\]"),
    ({"n": 10, "seed": "a"}, r"seed must be an integer >= 0 \[-\], got 'a'"),
    ({"n": 10, "ftol": 0.0}, r"ftol must be a finite number > 0 \[rbar\], got 0.0"),
    ({"n": 10, "skin": -0.1}, r"skin must be a finite number >= 0 \[rbar\]"),
    ({"n": 10, "etol": 1.0}, r"etol must be a number in \[0, 1\) \[-\]"),
    ({"n": 10, "max_iter": 0}, r"max_iter \(iterations of the minimisation\) must be an integer >= 1 \[-\]"),
])
def test_bad_input_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        pack(ROD, **kwargs)


def test_radius_that_does_not_fit_stops():
    thin = Box((0, 0, 0), (1e-3, 1e-3, 1e-5))  # 10 um thick, the elements of n=2 are ~600 um
    with pytest.raises(ValueError, match="do not fit"):
        pack(thin, n=2, seed=0)


def test_zero_volume_container_refused():
    class Flat:
        volume = 0.0
        bounds = (np.zeros(3), np.ones(3))

    with pytest.raises(ValueError, match="volume must be positive"):
        pack(Flat(), n=10)
    with pytest.raises(ValueError, match="hi > lo"):
        Box((0, 0, 0), (1, 1, 0))


def test_unsettled_packing_stops_and_says_so():
    with pytest.warns(RuntimeWarning, match="stopped at max_iter = 5"):
        d = pack(ROD, n=200, seed=1, max_iter=5)
    assert not d.meta["packing"]["converged"] and np.all(ROD.sdf(d.x) + d.r <= 0)


@pytest.mark.parametrize("kwargs, match", [
    ({"samples": 0}, r"samples .* must be an integer >= 1 \[-\], got 0"),
    ({"samples": 1e5}, r"samples .* must be an integer >= 1 \[-\], got 100000.0"),
    ({"core_depth": -1.0}, r"core_depth must be a finite number >= 0 \[rbar\]"),
    ({"seed": True}, r"seed must be an integer >= 0 \[-\], got True"),
])
def test_quality_refuses_bad_parameters(rod2000, kwargs, match):
    with pytest.raises(ValueError, match=match):
        quality(rod2000[0], ROD, **kwargs)
