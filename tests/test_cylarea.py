"""dem.laguerre.cylarea: the exact area of a cylinder surface inside a convex polytope, against closed forms
and quadrature."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import null_space
from scipy.spatial.transform import Rotation

from dem.laguerre.cylarea import cylinder_area

Z = np.array([0.0, 0.0, 1.0])
O = np.zeros(3)


def area(nrm, d, b=O, a=Z, R=1.0):
    nrm = np.ascontiguousarray(nrm, dtype=float)
    d = np.ascontiguousarray(d, dtype=float)
    return cylinder_area(nrm, d, len(d), np.asarray(b, float), np.asarray(a, float), float(R))


def box(lo, hi):
    n = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    d = np.array([hi[0], -lo[0], hi[1], -lo[1], hi[2], -lo[2]], float)
    return n, d


def plane(n, d):
    n = np.asarray(n, float)
    s = np.linalg.norm(n)
    return n / s, d / s


def add(nd, *planes):
    n, d = nd
    for pn, pd in planes:
        n = np.vstack([n, pn])
        d = np.append(d, pd)
    return n, d


def moved(n, d, b, a, rot, shift):
    """The configuration under x -> rot x + shift."""
    Qm = rot.as_matrix()
    n2 = n @ Qm.T
    return n2, d + n2 @ shift, Qm @ b + shift, Qm @ a


def reference(n, d, b, a, R, npts=200_000):
    """R ∫ L(φ) dφ by the midpoint rule on a fine grid, split at the roots of the axis-parallel planes
    (where L jumps), so that only kinks remain inside the pieces (O(h^2))."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    u, v = null_space(a[None, :]).T
    al = n @ a
    par = np.abs(al) < 1e-12
    cuts = [0.0, 2 * math.pi]
    for p in np.flatnonzero(par):
        g, s, be = R * n[p] @ u, R * n[p] @ v, d[p] - n[p] @ b
        rho = math.hypot(g, s)
        if abs(be) < rho:
            th, c = math.atan2(s, g), math.acos(be / rho)
            cuts += [(th + c) % (2 * math.pi), (th - c) % (2 * math.pi)]
    cuts = np.unique(cuts)
    total = 0.0
    for f0, f1 in zip(cuts[:-1], cuts[1:], strict=True):
        m = max(8, int(npts * (f1 - f0) / (2 * math.pi)))
        hh = (f1 - f0) / m
        phi = f0 + hh * (np.arange(m) + 0.5)
        pts = b[:, None] + R * (np.outer(u, np.cos(phi)) + np.outer(v, np.sin(phi)))   # (3, m)
        rhs = d[:, None] - n @ pts                                                   # alpha z <= rhs
        ok = np.all(rhs[par] >= 0, axis=0)
        zu = (rhs[al > 1e-12] / al[al > 1e-12, None]).min(axis=0)
        zl = (rhs[al < -1e-12] / al[al < -1e-12, None]).max(axis=0)
        total += hh * np.sum(np.where(ok, np.maximum(0.0, zu - zl), 0.0))
    return R * total


def random_cell(rng, k=20, R=1.0, nparallel=0):
    """Planes nearly tangent to a ball of radius ~1.5 centred near the cylinder surface (axis z, R)."""
    ang = rng.uniform(0, 2 * math.pi)
    rad = R + rng.uniform(-0.6, 0.6)
    c = np.array([rad * math.cos(ang), rad * math.sin(ang), rng.uniform(-2, 2)])
    n = rng.normal(size=(k, 3))
    n[:nparallel, 2] = 0.0
    n /= np.linalg.norm(n, axis=1)[:, None]
    d = n @ c + 1.5 * rng.uniform(0.7, 1.1, k)
    d[:nparallel] = n[:nparallel] @ c + rng.uniform(0.2, 1.0, nparallel)
    assert (n[:, 2] > 1e-3).any() and (n[:, 2] < -1e-3).any()
    return n, d


# -- closed forms ----------------------------------------------------------------------------------------

def test_box_around_cylinder():
    h, R = 2.0, 0.5
    n, d = box((-1, -1, 0), (1, 1, h))
    assert area(n, d, R=R) == pytest.approx(2 * math.pi * R * h, rel=1e-14)
    # offset axis, still inside the box
    assert area(n, d, b=(0.2, -0.3, 7.0), R=R) == pytest.approx(2 * math.pi * R * h, rel=1e-14)
    # cut by x <= 0: half;  by x <= 0.25: the arc cos φ <= 0.5;  by x <= -0.3: cos φ <= -0.6
    for c in (0.0, 0.25, -0.3, 0.49):
        frac = (2 * math.pi - 2 * math.acos(c / R)) / (2 * math.pi)
        got = area(*add((n, d), ([1, 0, 0], c)), R=R)
        assert got == pytest.approx(frac * 2 * math.pi * R * h, rel=1e-13)
    assert area(*add((n, d), ([1, 0, 0], 0.0)), R=R) == pytest.approx(math.pi * R * h, rel=1e-14)
    # a wedge of two planes through the axis: quarter
    got = area(*add((n, d), ([1, 0, 0], 0.0), ([0, 1, 0], 0.0)), R=R)
    assert got == pytest.approx(0.25 * 2 * math.pi * R * h, rel=1e-13)


def test_tangent_and_missing_planes():
    R = 0.5
    n, d = box((-1, -1, 0), (1, 1, 1))
    assert area(*add((n, d), ([1, 0, 0], R)), R=R) == pytest.approx(2 * math.pi * R, rel=1e-14)
    assert area(*add((n, d), ([-1, 0, 0], -R)), R=R) == 0.0      # x >= R: a line only
    assert area(*add((n, d), ([-1, 0, 0], -0.7)), R=R) == 0.0    # x >= 0.7: nothing


@pytest.mark.parametrize("R, c, t", [(1.0, 3.0, 0.5), (2.0, 1.0, 0.3), (1.0, 0.4, 1.0), (3.0, -1.0, 0.7),
                                     (1.5, 0.0, 2.0)])
def test_tilted_slab(R, c, t):
    """z <= c + t x, z >= 0 (+ far planes): A = ∫ R max(0, c + t R cos φ) dφ."""
    far = [plane([1, 0, 0], 10), plane([-1, 0, 0], 10), plane([0, 1, 0], 10), plane([0, -1, 0], 10),
           plane([0, 0, 1], 100), plane([0, 0, -1], 50)]
    n, d = add((np.empty((0, 3)), np.empty(0)), plane([-t, 0, 1], c), plane([0, 0, -1], 0.0), *far)
    got = area(n, d, R=R)
    if c >= t * R:
        assert got == pytest.approx(2 * math.pi * R * c, rel=1e-14)
    else:
        f0 = math.acos(-c / (t * R))
        exact = 2 * R * (c * f0 + t * R * math.sin(f0))
        num, _ = quad(lambda f: R * max(0.0, c + t * R * math.cos(f)), 0, 2 * math.pi,
                      points=[f0, 2 * math.pi - f0], epsabs=1e-14, epsrel=1e-13, limit=200)
        assert got == pytest.approx(exact, rel=1e-13)
        assert got == pytest.approx(num, rel=1e-10)


def test_whole_section():
    R = 1.0
    n, d = box((-2, -2, 0), (2, 2, 3))
    assert area(n, d, R=R) == pytest.approx(2 * math.pi * R * 3, rel=1e-14)
    # generic (tilted) end planes: the sections z >= 0.1 x and z <= 3 + 0.2 y still give 2 pi R 3
    n2, d2 = add((n[:4], d[:4]), plane([0, -0.2, 1], 3.0), plane([0.1, 0, -1], 0.0))
    assert area(n2, d2, R=R) == pytest.approx(2 * math.pi * R * 3, rel=1e-13)


def test_not_touching():
    R = 1.0
    rot = Rotation.from_rotvec([0.3, -0.5, 0.2])
    for lo, hi in [((-0.3, -0.3, -0.3), (0.3, 0.3, 0.3)), ((4, -0.5, 0), (5, 0.5, 1)),
                   ((-0.5, 1.2, 0), (0.5, 2, 1))]:
        n, d = box(lo, hi)
        assert area(n, d, R=R) == 0.0
        n2, d2, b2, a2 = moved(n, d, O, Z, rot, np.array([0.1, 0.2, 0.3]))
        assert area(n2, d2, b2, a2, R) == 0.0


def test_unbounded_and_empty():
    n, d = box((-1, -1, 0), (1, 1, 1))
    assert area(n[:0], d[:0]) == math.inf                              # no constraint at all
    assert area(n[5:], d[5:]) == math.inf                              # z >= 0 only
    assert area(n[:4], d[:4]) == math.inf                              # an infinite prism
    assert area(*add((n[:1], d[:1]), ([1, 0, 0], 0.2))) == math.inf    # half-spaces x <= ..
    assert area(*add((n[5:], d[5:]), ([-1, 0, 0], -2.0))) == 0.0       # x >= 2: never, even unbounded
    assert area(n, d, R=0.0) == 0.0
    assert area(n, d, R=-1.0) == 0.0


def test_extra_rows_are_ignored():
    """k smaller than the number of rows (the caller's preallocated buffers): the rest is ignored."""
    n0, d0 = random_cell(np.random.default_rng(5), k=12)
    junk = np.vstack([n0, [[0, 0, 1.0]]]), np.append(d0, -1e9)
    assert cylinder_area(junk[0], junk[1], len(d0), O, Z, 1.0) == area(n0, d0)


# -- random polytopes ------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("nparallel", [0, 3])
def test_random_polytopes(seed, nparallel):
    rng = np.random.default_rng(100 * seed + nparallel)
    R = [1.0, 0.7, 2.0][seed % 3]
    n, d = random_cell(rng, k=20, R=R, nparallel=nparallel)
    got = area(n, d, R=R)
    ref = reference(n, d, O, Z, R)
    assert got == pytest.approx(ref, rel=1e-6, abs=1e-9)
    # the same configuration rotated and translated (axis along a random direction, random b)
    for r in range(2):
        rot = Rotation.random(random_state=1000 * seed + r)
        shift = rng.uniform(-20, 20, 3)
        n2, d2, b2, a2 = moved(n, d, rng.normal() * Z, Z, rot, shift)
        assert area(n2, d2, b2, a2, R) == pytest.approx(got, rel=1e-12, abs=1e-13)


def test_random_polytopes_mostly_cut():
    """The generator does produce cells that the surface cuts partially (not all 0, not all sections)."""
    rng = np.random.default_rng(7)
    vals = []
    for _ in range(40):
        n, d = random_cell(rng, k=20)
        vals.append(area(n, d))
    vals = np.array(vals)
    assert np.isfinite(vals).all() and (vals > 0).sum() >= 20


def test_rotated_closed_forms():
    """Axis along a random direction through a random point: the z-aligned closed forms."""
    rng = np.random.default_rng(3)
    h, R = 2.0, 0.5
    n, d = add(box((-1, -1, 0), (1, 1, h)), ([1, 0, 0], 0.25))
    exact = (2 * math.pi - 2 * math.acos(0.25 / R)) * R * h
    for s in range(4):
        rot = Rotation.random(random_state=s)
        n2, d2, b2, a2 = moved(n, d, np.array([0.0, 0.0, rng.uniform(-5, 5)]), Z, rot,
                               rng.uniform(-50, 50, 3))
        assert area(n2, d2, b2, a2, R) == pytest.approx(exact, rel=1e-12)
        assert area(n2, d2, b2, -a2, R) == pytest.approx(exact, rel=1e-12)
    # tilted slab with scale: R = 30, coordinates ~ 100
    R, c, t = 30.0, 10.0, 0.8
    n, d = add((np.empty((0, 3)), np.empty(0)), plane([-t, 0, 1], c), plane([0, 0, -1], 0.0))
    f0 = math.acos(-c / (t * R))
    exact = 2 * R * (c * f0 + t * R * math.sin(f0))
    for s in range(3):
        rot = Rotation.random(random_state=10 + s)
        n2, d2, b2, a2 = moved(n, d, O, Z, rot, rng.uniform(-100, 100, 3))
        assert area(n2, d2, b2, a2, R) == pytest.approx(exact, rel=1e-12)
