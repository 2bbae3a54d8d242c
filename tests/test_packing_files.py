"""Packings from other codes' files (``dem.read_packing``): a packing of ours written as text, as a LIGGGHTS
dump and as a VTK point cloud and read back gives the same domain, and so the same resistance, for both
models; a file in millimetres read with ``unit_m=1e-3`` gives R to round-off; a file it cannot read is
refused, naming the file and what is wrong."""

import numpy as np
import pytest

import dem
from dem import read_packing

BOX = dem.Box((0, 0, 0), (1e-3, 1e-3, 2e-3))


@pytest.fixture(scope="module")
def packed():
    return dem.pack(BOX, n=400, seed=3)


def resistance(domain, model):
    d = domain.with_contacts()
    g = dem.build(d, model, BOX)
    return dem.solve_network(g, 7.3e-7, dem.electrodes(g, d, BOX, {"top": ("zmax", 1.0), "bottom": ("zmin", 0.0)}),
                             method="direct").resistance_ohm


def write_text(path, d, scale=1.0):
    np.savetxt(path, np.c_[d.x, d.r] * scale, fmt="%.17g")


def write_csv_with_header(path, d):
    ids = np.arange(d.n)
    lines = ["id,radius,z,y,x,type"] + [f"{i},{r!r},{z!r},{y!r},{x!r},1"
                                        for i, r, (x, y, z) in zip(ids, d.r.tolist(), d.x.tolist(), strict=True)]
    path.write_text("\n".join(lines) + "\n")


def write_dump(path, d):
    """Two snapshots, the atoms of the last shuffled: the reader takes the last, in id order."""
    def snapshot(step, x, order):
        x, r = x.tolist(), d.r.tolist()
        rows = [f"{i + 1} 1 {x[i][0]!r} {x[i][1]!r} {x[i][2]!r} 0 0 0 {r[i]!r}" for i in order]
        return [f"ITEM: TIMESTEP\n{step}", f"ITEM: NUMBER OF ATOMS\n{d.n}", "ITEM: BOX BOUNDS ff ff ff",
                "0 1e-3", "0 1e-3", "0 2e-3", "ITEM: ATOMS id type x y z vx vy vz radius", *rows]
    order = np.random.default_rng(0).permutation(d.n)
    path.write_text("\n".join(snapshot(0, d.x + 1e-4, range(d.n)) + snapshot(1000, d.x, order)) + "\n")


@pytest.mark.parametrize("name, write", [("p.txt", write_text), ("p.csv", write_csv_with_header),
                                         ("p.dump", write_dump), ("p.vtp", lambda p, d: d.export_vtp(p))])
def test_a_packing_read_back_is_the_same_domain_and_resistance(tmp_path, packed, name, write):
    write(tmp_path / name, packed)
    back = read_packing(tmp_path / name)
    np.testing.assert_array_equal(back.x, packed.x)
    np.testing.assert_array_equal(back.r, packed.r)
    for model in ("dem-paper", "dem-laguerre"):
        assert resistance(back, model) == resistance(packed, model)


def test_a_file_in_millimetres(tmp_path, packed):
    write_text(tmp_path / "mm.txt", packed, scale=1e3)
    back = read_packing(tmp_path / "mm.txt", unit_m=1e-3)
    np.testing.assert_allclose(back.x, packed.x, rtol=1e-15, atol=1e-18)
    for model in ("dem-paper", "dem-laguerre"):
        assert resistance(back, model) == pytest.approx(resistance(packed, model), rel=1e-12)
    with pytest.raises(ValueError, match=r"1e\+03 times its size: are the packing and the solid in the same length"):
        resistance(read_packing(tmp_path / "mm.txt"), "dem-paper")  # the unit forgotten: refused, not a number


@pytest.mark.parametrize("text, name, kw, match", [
    ("1 2 3 0.1\n", "p.txt", {"unit_m": 0.0}, r"unit_m \(the length of the file's unit\) must be a finite number > 0"),
    ("1 2 3 0.1\n", "p.txt", {"unit_m": "mm"}, r"unit_m .* must be a finite number > 0 \[m\], got 'mm'"),
    ("x y radius\n1 2 3\n", "p.txt", {}, r"its first line has no 'z' column \(columns: x, y, radius\)"),
    ("1 2 3\n", "p.txt", {}, r"expected at least 4 columns \(x y z r\), got 3"),
    ("1 2 3 0.1\n1 2 three 0.1\n", "p.txt", {}, r"is not numbers"),
    ("1 2 3 -0.1\n", "p.txt", {}, r"r \(radii\) must be finite and positive"),
    ("# only a comment\n", "p.txt", {}, r"holds no element"),
    ("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: ATOMS id xs ys zs radius\n1 0.1 0.1 0.1 0.1\n", "p.dump", {},
     r"scaled coordinates \(xs ys zs\); dump x y z"),
    ("ITEM: TIMESTEP\n0\n", "p.dump", {}, r"no 'ITEM: ATOMS' section"),
    ("1 2 3 0.1\n", "p.xyz", {}, r"unknown kind; give kind='text', 'liggghts' or 'vtk'"),
    ("1 2 3 0.1\n", "p.txt", {"kind": "stl"}, r"kind must be one of text, liggghts, vtk, got 'stl'"),
])
def test_a_file_it_cannot_read_is_refused_by_name(tmp_path, text, name, kw, match):
    (tmp_path / name).write_text(text)
    with pytest.raises(ValueError, match=match):
        read_packing(tmp_path / name, **kw)


def test_a_vtk_file_without_radii_and_a_missing_file(tmp_path, packed):
    dem.io.write_vtp(tmp_path / "bare.vtp", packed.x, point_data={"potential_V": np.zeros(packed.n)})
    with pytest.raises(ValueError, match=r"no radius array among its point data .* it has potential_V"):
        read_packing(tmp_path / "bare.vtp")
    with pytest.raises(FileNotFoundError, match=r"packing file .*nothing.txt' does not exist"):
        read_packing(tmp_path / "nothing.txt")
