"""The primitives' compiled distances and gradients against the numpy expressions they replaced: the same
bits.  The packing's quench is chaotic (a last-bit change grows to per-cent differences in the positions), so
"close" would not do: a container that answered differently in the last bit would pack differently."""

import numpy as np
import pytest

from dem import Box, Cylinder, Difference


def _box_sdf_numpy(b, x):
    c, h = 0.5 * (b.lo + b.hi), 0.5 * (b.hi - b.lo)
    q = np.abs(x - c) - h
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def _box_gradient_numpy(b, x):
    c, h = 0.5 * (b.lo + b.hi), 0.5 * (b.hi - b.lo)
    side = np.where(x >= c, 1.0, -1.0)
    q = np.abs(x - c) - h
    out = np.maximum(q, 0.0)
    norm = np.linalg.norm(out, axis=1)
    g = np.zeros_like(x)
    inside = norm == 0
    k = np.argmax(q[inside], axis=1)
    g[np.nonzero(inside)[0], k] = side[inside, k]
    g[~inside] = side[~inside] * out[~inside] / norm[~inside, None]
    return g


def _cylinder_local_numpy(c, x):
    d = x - c.base
    z = d @ c.axis
    radial = d - np.outer(z, c.axis)
    return d, z, radial, np.linalg.norm(radial, axis=1)


def _cylinder_sdf_numpy(c, x):
    _, z, _, rho = _cylinder_local_numpy(c, x)
    q = np.stack([rho - c.radius, np.abs(z - 0.5 * c.length) - 0.5 * c.length], axis=1)
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def _cylinder_gradient_numpy(c, x):
    _, z, radial, rho = _cylinder_local_numpy(c, x)
    any_normal = np.cross(c.axis, np.eye(3)[np.argmin(np.abs(c.axis))])
    e_rho = np.where(rho[:, None] > 0, radial / np.where(rho > 0, rho, 1.0)[:, None],
                     any_normal / np.linalg.norm(any_normal))
    e_z = np.where(z >= 0.5 * c.length, 1.0, -1.0)[:, None] * c.axis
    q_r, q_z = rho - c.radius, np.abs(z - 0.5 * c.length) - 0.5 * c.length
    o_r, o_z = np.maximum(q_r, 0.0), np.maximum(q_z, 0.0)
    norm = np.hypot(o_r, o_z)
    inside = norm == 0
    g = np.where((q_r >= q_z)[:, None], e_rho, e_z)
    g[~inside] = (o_r[~inside, None] * e_rho[~inside] + o_z[~inside, None] * e_z[~inside]) / norm[~inside, None]
    return g


def _points(lo, hi, rng, k=200_000):
    """Random points over a margin around ``[lo, hi]``, with points on the axes' planes, the faces and the
    centre (ties, zeros, -0.0), and ones on a coarse grid (exact ties between faces)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    span = hi - lo
    x = rng.uniform(lo - 0.3 * span, hi + 0.3 * span, (k, 3))
    axes = [np.linspace(a - 0.25 * s, b + 0.25 * s, 13) for a, b, s in zip(lo, hi, span, strict=True)]
    grid = np.stack(np.meshgrid(*axes), axis=-1).reshape(-1, 3)
    special = np.array([0.5 * (lo + hi), lo, hi, np.zeros(3), -np.zeros(3)])
    planes = x[:2000].copy()
    planes[:, 0] = 0.5 * (lo[0] + hi[0])
    planes[1000:, 1] = 0.5 * (lo[1] + hi[1])
    return np.concatenate([x, grid, special, planes])


BOXES = [Box((0, 0, 0), (1, 1, 1)), Box((-3.5, 0.25, 1e-3), (2.0, 0.75, 7.0)),
         Box((-1e-3, -2e-3, 0), (1e-3, 2e-3, 5e-3)).scaled(1 / 2.3e-5, 2.0**-20)]
CYLINDERS = [Cylinder((0, 0, 0), (0, 0, 1), 1.0, 5.0), Cylinder((0.1, -0.2, 0.05), (0.3, -0.2, 0.9), 44.0, 219.0),
             Cylinder((1, 2, 3), (1, 1, 1), 0.5, 0.25), Cylinder((0, 0, 0), (1, 0, 0), 2.0, 1.0),
             Cylinder((0, 0, 0), (0, 0, 1), 1e-3, 5e-3).scaled(1 / 2.2774e-5, 2.0**-20)]


@pytest.mark.parametrize("box", BOXES, ids=lambda b: "x".join(f"{w:.3g}" for w in b.hi - b.lo))
def test_the_compiled_box_is_numpys(box):
    x = _points(*box.bounds, np.random.default_rng(1))
    np.testing.assert_array_equal(box.sdf(x), _box_sdf_numpy(box, x), strict=True)
    np.testing.assert_array_equal(box.sdf_gradient(x), _box_gradient_numpy(box, x), strict=True)


@pytest.mark.parametrize("cyl", CYLINDERS, ids=lambda c: f"r{c.radius:.3g}-axis" + ",".join(f"{a:.2f}" for a in c.axis))
def test_the_compiled_cylinder_is_numpys(cyl):
    rng = np.random.default_rng(2)
    x = _points(*cyl.bounds, rng)
    on_axis = cyl.base + np.outer(rng.uniform(-0.5, 1.5, 500) * cyl.length, cyl.axis)
    x = np.concatenate([x, on_axis, [cyl.base, cyl.base + cyl.length * cyl.axis]])
    np.testing.assert_array_equal(cyl.sdf(x), _cylinder_sdf_numpy(cyl, x), strict=True)
    np.testing.assert_array_equal(cyl.sdf_gradient(x), _cylinder_gradient_numpy(cyl, x), strict=True)
    np.testing.assert_array_equal(cyl.face_distance("side", x),
                                  np.abs(_cylinder_local_numpy(cyl, x)[3] - cyl.radius), strict=True)


def test_the_compiled_distances_take_any_layout():
    """Fortran-ordered, strided and single points answer as C-ordered ones."""
    box, cyl = BOXES[1], CYLINDERS[1]
    x = _points(*cyl.bounds, np.random.default_rng(3), 5000)
    for part in (box, cyl, Difference(box, (Box((0, 0.3, 2), (1, 0.6, 3)),), volume_m3=1.0)):
        for y in (np.asfortranarray(x), x[::2], x[:1], x[:0], x.tolist()):
            np.testing.assert_array_equal(part.sdf(y), part.sdf(np.ascontiguousarray(y, dtype=float)))
            np.testing.assert_array_equal(part.sdf_gradient(y),
                                          part.sdf_gradient(np.ascontiguousarray(y, dtype=float)))
